//! ART-style text entries (the thesis's figure 3.1): `Entry ID :` blocks with samples in `{…}`.

use crate::entry::Reading;
use crate::entry::{
    at, conclude, parse_number_with_unit, parse_values, regular_grid, skipped, source_text, squash,
    Item, RawEntry, PERCENT_THRESHOLD,
};
use crate::report::{ConstraintError, ReadReport, ReadResult, Skipped};

/// One `Entry ID :` block as written.
struct ArtBlock {
    name: String,
    line: usize,
    /// `(squashed key, value, line)` in order.
    fields: Vec<(String, String, usize)>,
    /// Sample text between `{` and `}`, with the line of the `{`.
    data: Option<(String, usize)>,
    extra_data: bool,
}

impl ArtBlock {
    fn field(&self, key: &str) -> Option<&str> {
        self.fields
            .iter()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, _)| v.as_str())
    }
}

/// Splits a line into `(squashed key, value)` at its first colon.
pub(crate) fn art_key_value(line: &str) -> Option<(String, &str)> {
    let (k, v) = line.split_once(':')?;
    Some((squash(k), v.trim()))
}

/// Turns one block into numbers at its wavelengths, or the reason it cannot be used (the
/// caller adds the line).
fn art_entry(b: &ArtBlock, report: &mut ReadReport) -> Result<RawEntry, String> {
    let kind = b
        .fields
        .iter()
        .filter(|(k, _, _)| k == "type")
        .map(|(_, v, _)| v)
        .find(|v| squash(v).contains("spectrum"));
    if let Some(kind) = kind {
        if !squash(kind).contains("reflect") {
            return Err(format!("not a reflectance spectrum (Type: {kind})"));
        }
    }
    if b.fields
        .iter()
        .any(|(k, v, _)| k == "type" && squash(v) == "irregular")
    {
        return Err("irregular sampling is not supported (give Start and Increment)".to_string());
    }
    let number = |key: &str, label: &str| -> Result<f64, String> {
        let v = b
            .field(key)
            .ok_or_else(|| format!("no `{label} :` field"))?;
        parse_number_with_unit(v).ok_or_else(|| format!("invalid {label} {v:?}"))
    };
    let start = number("start", "Start")?;
    let step = number("increment", "Increment")?;
    if step <= 0.0 {
        return Err(format!("invalid Increment {step} (must be > 0)"));
    }
    let max_sample = match b.field("maximumsamplevalue") {
        None => None,
        Some(v) => match parse_number_with_unit(v) {
            Some(m) if m > 0.0 => Some(m),
            _ => {
                return Err(format!(
                    "invalid Maximum sample value {v:?} (must be a number > 0)"
                ))
            }
        },
    };
    if b.extra_data {
        return Err("more than one sample data block between { and }".to_string());
    }
    let (data, _) = b
        .data
        .as_ref()
        .ok_or_else(|| "no sample data between { and }".to_string())?;
    // Comma separated (whitespace and newlines tolerated, a trailing comma too); an empty item
    // between two commas is an empty value.
    let parts: Vec<&str> = data.split(',').collect();
    let mut tokens: Vec<&str> = Vec::new();
    let mut empty_at = None;
    for (i, p) in parts.iter().enumerate() {
        if p.trim().is_empty() {
            if i + 1 < parts.len() && empty_at.is_none() {
                empty_at = Some(tokens.len());
            }
            continue;
        }
        tokens.extend(p.split_whitespace());
    }
    let n = tokens.len() + usize::from(empty_at.is_some());
    if n == 0 {
        return Err("no sample values between { and }".to_string());
    }
    let lambdas = regular_grid(start, step, n);
    if let Some(i) = empty_at {
        return Err(format!(
            "empty value at {} nm",
            lambdas.get(i).copied().unwrap_or(start)
        ));
    }
    if let Some(v) = b.field("numberofsamples") {
        if parse_number_with_unit(v) != Some(n as f64) {
            return Err(format!(
                "wrong sample count: {n} values, `Number of samples` says {v}"
            ));
        }
    }
    if let Some(v) = b.field("end") {
        let end = parse_number_with_unit(v).ok_or_else(|| format!("invalid End {v:?}"))?;
        let last = lambdas.last().copied().unwrap_or(start);
        if (end - last).abs() > 1e-6 * step.max(1.0) {
            return Err(format!(
                "wrong sample count: {n} values from {start} nm at {step} nm end at {last} nm, `End` says {end} nm"
            ));
        }
    }
    let values = parse_values(&tokens, &lambdas, false)?;
    let mut raw = RawEntry {
        name: b.name.clone(),
        line: b.line,
        lambdas,
        values,
        scale: 1.0,
    };
    raw.scale = match max_sample {
        Some(m) => m,
        None if raw.max_value() > PERCENT_THRESHOLD => {
            report.note(format!(
                "entry {:?}: no `Maximum sample value`; values up to {} exceed {PERCENT_THRESHOLD}, read as percent",
                b.name,
                raw.max_value()
            ));
            100.0
        }
        None => 1.0,
    };
    Ok(raw)
}

/// Reads ART-style text entries (the thesis's figure 3.1):
///
/// ```text
/// Entry ID : orange
/// Type : reflectance spectrum
/// Sampling information
/// Type : regular
/// Start : 380.0 nm
/// Increment : 5.0 nm
/// Maximum sample value : 100.0
/// ASCII sample data
/// {6.143748, 5.192119, …}
/// ```
///
/// Keys are matched ignoring case and whitespace; other fields, rules and headings are ignored.
/// Samples are divided by the maximum sample value (without one, by 100 if they exceed 1.5).
/// Optional `End :` and `Number of samples :` fields are checked against the data.
pub fn read_art(text: &str, source: &str) -> ReadResult {
    read_art_with(text, source, Reading::default())
}

/// [`read_art`] with a choice of what to do with spectra short of 380–780 nm.
pub(crate) fn read_art_with(text: &str, source: &str, how: Reading) -> ReadResult {
    let text = source_text(text, source)?;
    let malformed = |line: usize, detail: String| ConstraintError::Malformed {
        file: source.to_string(),
        line,
        detail,
    };
    let mut report = ReadReport::new(source);
    let mut blocks: Vec<ArtBlock> = Vec::new();
    let mut open: Option<(String, usize)> = None;
    let mut preamble = 0usize;
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        let mut rest = line;
        loop {
            if let Some((buf, opened)) = open.as_mut() {
                if art_key_value(rest).is_some_and(|(k, _)| k == "entryid") {
                    return Err(malformed(
                        *opened,
                        format!("`{{` is not closed before the next `Entry ID` at line {ln}"),
                    ));
                }
                match rest.find('}') {
                    Some(p) => {
                        buf.push_str(&rest[..p]);
                        let data = (std::mem::take(buf), *opened);
                        open = None;
                        match blocks.last_mut() {
                            Some(b) if b.data.is_some() => b.extra_data = true,
                            Some(b) => b.data = Some(data),
                            None => {}
                        }
                        rest = &rest[p + 1..];
                        continue;
                    }
                    None => {
                        buf.push_str(rest);
                        buf.push('\n');
                        break;
                    }
                }
            }
            if let Some(p) = rest.find('{') {
                if blocks.is_empty() {
                    return Err(malformed(
                        ln,
                        "sample data `{` before the first `Entry ID :` line".to_string(),
                    ));
                }
                if rest[..p].contains('}') {
                    return Err(malformed(ln, "`}` without a matching `{`".to_string()));
                }
                open = Some((String::new(), ln));
                rest = &rest[p + 1..];
                continue;
            }
            if rest.contains('}') {
                return Err(malformed(ln, "`}` without a matching `{`".to_string()));
            }
            if let Some((key, value)) = art_key_value(rest) {
                if key == "entryid" {
                    let name = value
                        .trim_matches(|c| c == '"' || c == '\'')
                        .trim()
                        .to_string();
                    blocks.push(ArtBlock {
                        name,
                        line: ln,
                        fields: Vec::new(),
                        data: None,
                        extra_data: false,
                    });
                } else if let Some(b) = blocks.last_mut() {
                    b.fields.push((key, value.to_string(), ln));
                } else {
                    preamble += 1;
                }
            }
            break;
        }
    }
    if let Some((_, opened)) = open {
        return Err(malformed(
            opened,
            "`{` is not closed before the end of the file".to_string(),
        ));
    }
    if blocks.is_empty() {
        return Err(ConstraintError::NoEntries {
            file: source.to_string(),
            skipped: 0,
            detail: ": no `Entry ID :` line found".to_string(),
        });
    }
    if preamble > 0 {
        report.note(format!(
            "ignored {preamble} field line(s) before the first `Entry ID`"
        ));
    }
    let mut items: Vec<Item> = Vec::new();
    for b in &blocks {
        if b.name.is_empty() {
            items.push(skipped(
                format!("line {}", b.line),
                format!("empty Entry ID{}", at(b.line)),
            ));
            continue;
        }
        items.push(art_entry(b, &mut report).map_err(|reason| Skipped {
            entry: b.name.clone(),
            reason: format!("{reason}{}", at(b.line)),
        }));
    }
    conclude(items, source, how, report)
}
