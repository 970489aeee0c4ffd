//! Readers of measured reflectance constraint sets: the file formats studios bring.
//!
//! Four sources, one result: a list of [`Constraint`]s on the standard 380–780 nm / 5 nm grid
//! plus a [`ReadReport`] that says how many entries were read, which were skipped and why, and
//! what was done to the data (percent scaling, resampling, clamping). Nothing is dropped or
//! altered silently.
//!
//! - [`read_csv`]: a header row `name,380,385,…` (any regular or irregular grid covering
//!   380–780 nm), then one row per spectrum. Comma, semicolon or tab separated (chosen from the
//!   header; with semicolons a decimal comma is accepted), `"quoted"` names, `#` comment lines.
//! - [`read_art`]: ART-style text entries, the thesis's figure 3.1 (`Entry ID : <name>`, …,
//!   samples between `{` and `}`), divided by their `Maximum sample value`.
//! - [`read_cxf`]: X-Rite CxF3 XML, `Object`s carrying a `ReflectanceSpectrum`.
//! - [`builtin`]: the sets the `colorimetry` crate ships (Munsell matt atlas, CIE test colour
//!   samples, the 99 CES of CIE 224).
//!
//! [`read_path`] picks a reader for a file; [`merge`] combines several sets, skipping duplicate
//! names and merging identical spectra.
//!
//! Per-entry rules shared by every reader:
//! - a non-numeric, empty or non-finite sample skips the entry, naming the wavelength;
//! - samples that do not span 380–780 nm (or disagree with the declared count) skip the entry;
//! - values a hair outside `[0, 1]` (down to [`CLAMP_LOW`], up to [`CLAMP_HIGH`]) are clamped and
//!   noted; further out the entry is skipped with the value and wavelength;
//! - a second entry with the same name in one file is skipped (`duplicate name, first at line N`).
//!
//! Whole-file problems (unreadable, empty, no header, broken structure, a grid not covering
//! 380–780 nm, no usable entry at all) are [`ConstraintError`]s. No input makes these readers panic.

use crate::spectrum::{
    resample_to_standard, wavelengths, Samples, LAMBDA_MAX, LAMBDA_MIN, N_SAMPLES,
};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Names accepted by [`builtin`].
pub const BUILTIN_SETS: &[&str] = &["munsell", "tcs", "ces"];

/// A file (or an ART entry without a maximum sample value) whose values exceed this is in percent.
pub const PERCENT_THRESHOLD: f64 = 1.5;
/// Reflectances in `[CLAMP_LOW, 0)` are clamped to 0 with a note; lower ones skip the entry.
pub const CLAMP_LOW: f64 = -0.02;
/// Reflectances in `(1, CLAMP_HIGH]` are clamped to 1 with a note; higher ones skip the entry.
pub const CLAMP_HIGH: f64 = 1.02;
/// Two spectra whose 81 samples all agree within this are identical for [`merge`].
pub const IDENTICAL_TOLERANCE: f64 = 1e-9;

/// One measured reflectance on the standard grid, in `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    /// Name as given by the source (CSV first column, ART `Entry ID`, CxF `Object` `Name`, chip key).
    pub name: String,
    /// Where it came from: the file path or `builtin:<set>`.
    pub source: String,
    /// Reflectance on 380–780 nm at 5 nm.
    pub reflectance: Samples,
}

/// An entry that was not read, and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Skipped {
    /// The entry's name, or `line N` when it has none.
    pub entry: String,
    /// Why it was skipped (with the line, where the source has lines).
    pub reason: String,
}

/// What one reader did with one source.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReadReport {
    /// The file path or `builtin:<set>`.
    pub source: String,
    /// Number of constraints delivered from this source (after [`merge`], the ones it kept).
    pub read: usize,
    /// Entries not delivered, in the order found.
    pub skipped: Vec<Skipped>,
    /// What was done to the data: percent scaling, resampling, clamping, merging, …
    pub notes: Vec<String>,
}

impl ReadReport {
    fn new(source: &str) -> ReadReport {
        ReadReport {
            source: source.to_string(),
            ..Default::default()
        }
    }

    fn skip(&mut self, entry: impl Into<String>, reason: impl Into<String>) {
        self.skipped.push(Skipped {
            entry: entry.into(),
            reason: reason.into(),
        });
    }

    fn note(&mut self, note: impl Into<String>) {
        self.notes.push(note.into());
    }

    /// One line for logs: `file.csv: read 12, skipped 2, 1 note`.
    pub fn summary(&self) -> String {
        let notes = self.notes.len();
        format!(
            "{}: read {}, skipped {}, {} note{}",
            self.source,
            self.read,
            self.skipped.len(),
            notes,
            if notes == 1 { "" } else { "s" }
        )
    }
}

/// Why a whole source could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ConstraintError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The path asked for.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The file holds nothing but whitespace (or comments).
    #[error("{file}: the file is empty")]
    Empty {
        /// Source name.
        file: String,
    },
    /// A CSV file whose first row is not `name,<wavelength>,<wavelength>,…`.
    #[error("{file}, line {line}: no header row `name,380,385,…,780`: {detail}")]
    NoHeader {
        /// Source name.
        file: String,
        /// 1-based line.
        line: usize,
        /// What was found instead.
        detail: String,
    },
    /// The structure of the file is broken (bad XML, unbalanced braces, decreasing wavelengths, …).
    #[error("{file}, line {line}: {detail}")]
    Malformed {
        /// Source name.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        detail: String,
    },
    /// A CSV header whose wavelengths do not cover 380–780 nm.
    #[error("{file}: the wavelength grid {first}-{last} nm does not cover 380-780 nm")]
    GridRange {
        /// Source name.
        file: String,
        /// First wavelength of the file, nm.
        first: f64,
        /// Last wavelength of the file, nm.
        last: f64,
    },
    /// The source parsed but yielded no usable entry.
    #[error("{file}: no usable entries ({skipped} skipped){detail}")]
    NoEntries {
        /// Source name.
        file: String,
        /// How many entries were skipped.
        skipped: usize,
        /// The first reasons, or what was looked for.
        detail: String,
    },
    /// [`read_path`] could not tell the format.
    #[error("{file}: {detail}")]
    UnknownFormat {
        /// Source name.
        file: String,
        /// What was tried.
        detail: String,
    },
    /// [`builtin`] was asked for a set it does not know.
    #[error("unknown built-in constraint set {name:?}; known: {}", BUILTIN_SETS.join(", "))]
    UnknownBuiltin {
        /// The name asked for.
        name: String,
    },
}

/// What the readers return.
pub type ReadResult = Result<(Vec<Constraint>, ReadReport), ConstraintError>;

// ---------------------------------------------------------------------------------------------
// Shared per-entry pipeline: raw numbers at their own wavelengths → validated standard samples.
// ---------------------------------------------------------------------------------------------

/// One entry's numbers at its own wavelengths, before scaling and validation.
struct RawEntry {
    name: String,
    /// 1-based line of the entry in its file; 0 for built-ins.
    line: usize,
    lambdas: Vec<f64>,
    values: Vec<f64>,
    /// The values are divided by this (100 for percent, the ART maximum sample value).
    scale: f64,
}

/// One entry in file order: its numbers, or why it was skipped.
type Item = Result<RawEntry, Skipped>;

fn skipped(entry: impl Into<String>, reason: impl Into<String>) -> Item {
    Err(Skipped {
        entry: entry.into(),
        reason: reason.into(),
    })
}

impl RawEntry {
    fn max_value(&self) -> f64 {
        self.values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// ` (line N)`, or nothing for line 0.
fn at(line: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(" (line {line})")
    }
}

/// The name of an entry, or `line N` when it has none.
fn entry_label(name: &str, line: usize) -> String {
    if name.is_empty() {
        format!("line {line}")
    } else {
        name.to_string()
    }
}

/// Parses one sample written at `lambda`; the error names the wavelength.
fn parse_value(cell: &str, lambda: f64, decimal_comma: bool) -> Result<f64, String> {
    let t = cell.trim();
    if t.is_empty() {
        return Err(format!("empty value at {lambda} nm"));
    }
    let parsed = if decimal_comma {
        t.replace(',', ".").parse::<f64>()
    } else {
        t.parse::<f64>()
    };
    match parsed {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("non-finite value {t:?} at {lambda} nm")),
        Err(_) => Err(format!("non-numeric value {t:?} at {lambda} nm")),
    }
}

/// Parses every cell against its wavelength (the counts must already agree).
fn parse_values(cells: &[&str], lambdas: &[f64], decimal_comma: bool) -> Result<Vec<f64>, String> {
    cells
        .iter()
        .zip(lambdas)
        .map(|(c, &l)| parse_value(c, l, decimal_comma))
        .collect()
}

/// Wavelengths `start + i·step` for `n` samples.
fn regular_grid(start: f64, step: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| start + step * i as f64).collect()
}

/// Reads the whole set as percent (scale 100, with a note) when its largest value exceeds
/// [`PERCENT_THRESHOLD`].
fn detect_percent(items: &mut [Item], report: &mut ReadReport) {
    let mut max = f64::NEG_INFINITY;
    let mut at_entry = String::new();
    for r in items.iter().flatten() {
        let m = r.max_value();
        if m > max {
            max = m;
            at_entry.clone_from(&r.name);
        }
    }
    if max > PERCENT_THRESHOLD {
        report.note(format!(
            "file in percent: values up to {max} (entry {at_entry:?}) exceed {PERCENT_THRESHOLD}; \
             divided by 100"
        ));
        for r in items.iter_mut().flatten() {
            r.scale = 100.0;
        }
    }
}

/// Scales by `1/scale`, checks the range (clamping a hair outside `[0, 1]`), resamples to the
/// standard grid. On failure the entry is recorded as skipped and `None` returned.
fn finish(raw: RawEntry, source: &str, report: &mut ReadReport) -> Option<Constraint> {
    let scale = raw.scale;
    let label = entry_label(&raw.name, raw.line);
    let (first, last) = match (raw.lambdas.first(), raw.lambdas.last()) {
        (Some(&f), Some(&l)) => (f, l),
        _ => {
            report.skip(label, format!("no sample values{}", at(raw.line)));
            return None;
        }
    };
    let mut values = Vec::with_capacity(raw.values.len());
    let mut clamped = 0usize;
    let mut furthest: Option<(f64, f64, f64)> = None;
    for (&lambda, &v) in raw.lambdas.iter().zip(&raw.values) {
        let r = v / scale;
        if !(CLAMP_LOW..=CLAMP_HIGH).contains(&r) {
            let shown = if scale == 1.0 {
                format!("{v}")
            } else {
                format!("{v} (= {r} after dividing by {scale})")
            };
            report.skip(
                label,
                format!(
                    "value {shown} at {lambda} nm is outside [{CLAMP_LOW}, {CLAMP_HIGH}]{}",
                    at(raw.line)
                ),
            );
            return None;
        }
        if !(0.0..=1.0).contains(&r) {
            clamped += 1;
            let off = if r < 0.0 { -r } else { r - 1.0 };
            if !furthest.is_some_and(|(_, _, f)| off <= f) {
                furthest = Some((lambda, r, off));
            }
        }
        values.push(r.clamp(0.0, 1.0));
    }
    let Some(samples) = resample_to_standard(&raw.lambdas, &values) else {
        report.skip(
            label,
            format!(
                "wrong sample count: {} samples span {first}-{last} nm, {LAMBDA_MIN}-{LAMBDA_MAX} nm needed{}",
                values.len(),
                at(raw.line)
            ),
        );
        return None;
    };
    if let Some((lambda, r, _)) = furthest {
        report.note(format!(
            "entry {:?}: clamped {clamped} value{} slightly outside [0, 1] (furthest {r} at {lambda} nm)",
            raw.name,
            if clamped == 1 { "" } else { "s" }
        ));
    }
    Some(Constraint {
        name: raw.name,
        source: source.to_string(),
        reflectance: samples,
    })
}

/// Scales, validates, resamples, drops repeated names, and fails when nothing is left.
fn conclude(items: Vec<Item>, file: &str, mut report: ReadReport) -> ReadResult {
    let mut out = Vec::with_capacity(items.len());
    let mut first_line: HashMap<String, usize> = HashMap::new();
    for item in items {
        let raw = match item {
            Ok(raw) => raw,
            Err(s) => {
                report.skipped.push(s);
                continue;
            }
        };
        if let Some(&first) = first_line.get(&raw.name) {
            let reason = if first == 0 {
                format!("duplicate name{}", at(raw.line))
            } else {
                format!("duplicate name, first at line {first}{}", at(raw.line))
            };
            report.skip(raw.name, reason);
            continue;
        }
        let (name, line) = (raw.name.clone(), raw.line);
        if let Some(c) = finish(raw, file, &mut report) {
            first_line.insert(name, line);
            out.push(c);
        }
    }
    if out.is_empty() {
        let reasons: Vec<String> = report
            .skipped
            .iter()
            .take(3)
            .map(|s| format!("{}: {}", s.entry, s.reason))
            .collect();
        let detail = if reasons.is_empty() {
            String::new()
        } else {
            format!(": {}", reasons.join("; "))
        };
        return Err(ConstraintError::NoEntries {
            file: file.to_string(),
            skipped: report.skipped.len(),
            detail,
        });
    }
    report.read = out.len();
    Ok((out, report))
}

fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Lowercase with all whitespace removed: `Sta r t` → `start`, `Entry ID` → `entryid`.
fn squash(key: &str) -> String {
    key.chars()
        .filter(|c| !c.is_whitespace())
        .flat_map(char::to_lowercase)
        .collect()
}

/// A number with an optional `nm` unit: `380.0 nm`, `5nm`, `100.0`.
fn parse_number_with_unit(text: &str) -> Option<f64> {
    let t = text.trim();
    let t = t
        .strip_suffix("nm")
        .or_else(|| t.strip_suffix("NM"))
        .unwrap_or(t)
        .trim();
    t.parse::<f64>().ok().filter(|v| v.is_finite())
}

// ---------------------------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------------------------

/// The separator a header line uses: the most frequent of `,` `;` tab outside quotes (`,` on ties).
fn sniff_delimiter(header: &str) -> char {
    let (mut comma, mut semi, mut tab, mut quoted) = (0, 0, 0, false);
    for c in header.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => comma += 1,
            ';' if !quoted => semi += 1,
            '\t' if !quoted => tab += 1,
            _ => {}
        }
    }
    if semi > comma && semi >= tab {
        ';'
    } else if tab > comma && tab > semi {
        '\t'
    } else {
        ','
    }
}

/// Splits one CSV line; `"…"` fields may hold the delimiter and `""` for a quote.
fn split_csv(line: &str, delim: char) -> Result<Vec<String>, String> {
    let mut cells = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        if quoted {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    cur.push('"');
                    chars.next();
                } else {
                    quoted = false;
                }
            } else {
                cur.push(c);
            }
        } else if c == '"' && cur.trim().is_empty() {
            quoted = true;
            cur.clear();
        } else if c == delim {
            cells.push(std::mem::take(&mut cur));
        } else {
            cur.push(c);
        }
    }
    if quoted {
        return Err("unterminated quote".to_string());
    }
    cells.push(cur);
    while cells.len() > 1 && cells.last().is_some_and(|c| c.trim().is_empty()) {
        cells.pop();
    }
    Ok(cells)
}

/// Reads a CSV constraint set: header `name,380,385,…` (any increasing grid covering 380–780 nm,
/// cells may carry an `nm` unit), then `name,value,value,…` rows. A file whose values exceed 1.5
/// is in percent and divided by 100 (noted). Blank lines and `#` lines are ignored.
pub fn read_csv(text: &str, source: &str) -> ReadResult {
    let text = strip_bom(text);
    let empty = || ConstraintError::Empty {
        file: source.to_string(),
    };
    let mut report = ReadReport::new(source);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (hline, header) = lines.next().ok_or_else(empty)?;
    let delim = sniff_delimiter(header);
    let no_header = |detail: String| ConstraintError::NoHeader {
        file: source.to_string(),
        line: hline,
        detail,
    };
    let cells = split_csv(header, delim).map_err(no_header)?;
    if cells.len() < 3 {
        return Err(no_header(format!(
            "expected a name column then wavelengths, found {} column{}",
            cells.len(),
            if cells.len() == 1 { "" } else { "s" }
        )));
    }
    let mut lambdas = Vec::with_capacity(cells.len() - 1);
    for (k, c) in cells.iter().enumerate().skip(1) {
        match parse_number_with_unit(c) {
            Some(l) if (200.0..=2000.0).contains(&l) => lambdas.push(l),
            _ => {
                // One wavelength per row (`wavelength,chip1,chip2`) is a common layout: say so.
                let transposed = text
                    .lines()
                    .skip(hline)
                    .find(|l| !l.trim().is_empty())
                    .and_then(|l| split_csv(l, delim).ok())
                    .and_then(|cells| cells.first().and_then(|c| parse_number_with_unit(c)))
                    .is_some_and(|l| (200.0..=2000.0).contains(&l));
                let hint = if transposed {
                    "; the file looks transposed (one wavelength per row): \
                     one spectrum per row is expected"
                } else {
                    ""
                };
                return Err(no_header(format!(
                    "column {} is {:?}, not a wavelength in nm{hint}",
                    k + 1,
                    c.trim()
                )));
            }
        }
    }
    for (k, w) in lambdas.windows(2).enumerate() {
        if w[1] <= w[0] {
            return Err(ConstraintError::Malformed {
                file: source.to_string(),
                line: hline,
                detail: format!(
                    "wavelengths must increase: {} nm follows {} nm in column {}",
                    w[1],
                    w[0],
                    k + 3
                ),
            });
        }
    }
    let (first, last) = (lambdas[0], lambdas[lambdas.len() - 1]);
    if resample_to_standard(&lambdas, &vec![0.0; lambdas.len()]).is_none() {
        return Err(ConstraintError::GridRange {
            file: source.to_string(),
            first,
            last,
        });
    }
    if lambdas[..] != wavelengths()[..] {
        let steps: Vec<f64> = lambdas.windows(2).map(|w| w[1] - w[0]).collect();
        let regular = steps.iter().all(|s| (s - steps[0]).abs() < 1e-9);
        let grid = if regular {
            format!("at {} nm", steps[0])
        } else {
            "irregular".to_string()
        };
        report.note(format!(
            "resampled from {} wavelengths {first}-{last} nm ({grid}) to 380-780 nm at 5 nm by linear interpolation",
            lambdas.len()
        ));
    }
    let decimal_comma = delim == ';';
    let mut items: Vec<Item> = Vec::new();
    for (line, l) in lines {
        let cells = match split_csv(l, delim) {
            Ok(c) => c,
            Err(e) => {
                items.push(skipped(format!("line {line}"), format!("{e}{}", at(line))));
                continue;
            }
        };
        let name = cells.first().map(|s| s.trim()).unwrap_or("").to_string();
        if name.is_empty() {
            items.push(skipped(
                format!("line {line}"),
                format!("empty name{}", at(line)),
            ));
            continue;
        }
        let values: Vec<&str> = cells.iter().skip(1).map(String::as_str).collect();
        if values.len() != lambdas.len() {
            items.push(skipped(
                name,
                format!(
                    "wrong sample count: {} values for {} wavelengths{}",
                    values.len(),
                    lambdas.len(),
                    at(line)
                ),
            ));
            continue;
        }
        match parse_values(&values, &lambdas, decimal_comma) {
            Ok(values) => items.push(Ok(RawEntry {
                name,
                line,
                lambdas: lambdas.clone(),
                values,
                scale: 1.0,
            })),
            Err(reason) => items.push(skipped(name, format!("{reason}{}", at(line)))),
        }
    }
    detect_percent(&mut items, &mut report);
    conclude(items, source, report)
}

// ---------------------------------------------------------------------------------------------
// ART-style text entries
// ---------------------------------------------------------------------------------------------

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
fn art_key_value(line: &str) -> Option<(String, &str)> {
    let (k, v) = line.split_once(':')?;
    Some((squash(k), v.trim()))
}

/// Turns one block into numbers at its wavelengths, or the reason it cannot be used.
fn art_entry(b: &ArtBlock, report: &mut ReadReport) -> Result<RawEntry, String> {
    let l = at(b.line);
    let kind = b
        .fields
        .iter()
        .filter(|(k, _, _)| k == "type")
        .map(|(_, v, _)| v)
        .find(|v| squash(v).contains("spectrum"));
    if let Some(kind) = kind {
        if !squash(kind).contains("reflect") {
            return Err(format!("not a reflectance spectrum (Type: {kind}){l}"));
        }
    }
    if b.fields
        .iter()
        .any(|(k, v, _)| k == "type" && squash(v) == "irregular")
    {
        return Err(format!(
            "irregular sampling is not supported (give Start and Increment){l}"
        ));
    }
    let number = |key: &str, label: &str| -> Result<f64, String> {
        let v = b
            .field(key)
            .ok_or_else(|| format!("no `{label} :` field{l}"))?;
        parse_number_with_unit(v).ok_or_else(|| format!("invalid {label} {v:?}{l}"))
    };
    let start = number("start", "Start")?;
    let step = number("increment", "Increment")?;
    if step <= 0.0 {
        return Err(format!("invalid Increment {step} (must be > 0){l}"));
    }
    let max_sample = match b.field("maximumsamplevalue") {
        None => None,
        Some(v) => match parse_number_with_unit(v) {
            Some(m) if m > 0.0 => Some(m),
            _ => {
                return Err(format!(
                    "invalid Maximum sample value {v:?} (must be a number > 0){l}"
                ))
            }
        },
    };
    if b.extra_data {
        return Err(format!(
            "more than one sample data block between {{ and }}{l}"
        ));
    }
    let (data, _) = b
        .data
        .as_ref()
        .ok_or_else(|| format!("no sample data between {{ and }}{l}"))?;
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
        return Err(format!("no sample values between {{ and }}{l}"));
    }
    let lambdas = regular_grid(start, step, n);
    if let Some(i) = empty_at {
        return Err(format!(
            "empty value at {} nm{l}",
            lambdas.get(i).copied().unwrap_or(start)
        ));
    }
    if let Some(v) = b.field("numberofsamples") {
        if parse_number_with_unit(v) != Some(n as f64) {
            return Err(format!(
                "wrong sample count: {n} values, `Number of samples` says {v}{l}"
            ));
        }
    }
    if let Some(v) = b.field("end") {
        let end = parse_number_with_unit(v).ok_or_else(|| format!("invalid End {v:?}{l}"))?;
        let last = lambdas.last().copied().unwrap_or(start);
        if (end - last).abs() > 1e-6 * step.max(1.0) {
            return Err(format!(
                "wrong sample count: {n} values from {start} nm at {step} nm end at {last} nm, `End` says {end} nm{l}"
            ));
        }
    }
    let values = parse_values(&tokens, &lambdas, false).map_err(|e| format!("{e}{l}"))?;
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
    let text = strip_bom(text);
    if text.trim().is_empty() {
        return Err(ConstraintError::Empty {
            file: source.to_string(),
        });
    }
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
            reason,
        }));
    }
    conclude(items, source, report)
}

// ---------------------------------------------------------------------------------------------
// CxF3
// ---------------------------------------------------------------------------------------------

/// A `ReflectanceSpectrum` as written, before its wavelength range is resolved.
struct CxfSpectrum {
    line: usize,
    color_spec: Option<String>,
    start: Option<String>,
    increment: Option<String>,
    name: Option<String>,
    text: String,
}

/// An `Object` as written.
struct CxfObject {
    name: Option<String>,
    id: Option<String>,
    line: usize,
    spectra: Vec<CxfSpectrum>,
    /// Other colour values (Lab, sRGB, …) and transmittance/emissive spectra, which are not read.
    other_values: usize,
}

/// 1-based line of a byte offset.
fn line_at(text: &str, pos: u64) -> usize {
    let end = usize::try_from(pos).unwrap_or(usize::MAX).min(text.len());
    1 + text
        .as_bytes()
        .get(..end)
        .map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count())
}

/// The attributes of a tag by local name (entities resolved).
fn xml_attributes(
    e: &quick_xml::events::BytesStart,
    malformed: &dyn Fn(String) -> ConstraintError,
) -> Result<HashMap<String, String>, ConstraintError> {
    let mut out = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|err| malformed(format!("XML attribute: {err}")))?;
        let key = String::from_utf8_lossy(a.key.local_name().as_ref()).into_owned();
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|err| malformed(format!("XML attribute {key}: {err}")))?;
        out.insert(key, value.trim().to_string());
    }
    Ok(out)
}

/// Reads the reflectance spectra of a CxF3 file (X-Rite Color Exchange Format 3).
///
/// Every `Object` (its `Name`, else `Id`) with a `ReflectanceSpectrum` child gives one entry; an
/// object with several spectra (M0/M1/M2 conditions) gives one per spectrum, named
/// `<name> [<ColorSpecification>]`. The start wavelength is the spectrum's `StartWL`, else the
/// `StartWL` of its `ColorSpecification`'s `MeasurementSpec/WavelengthRange`; the increment is the
/// spectrum's `Increment`, else the `WavelengthRange`'s, else 10 nm (noted). Values are
/// whitespace separated, in fraction or percent (detected as for CSV). Objects without a
/// reflectance spectrum are reported as skipped. Element names are matched without namespace prefix.
pub fn read_cxf(text: &str, source: &str) -> ReadResult {
    use quick_xml::events::Event;
    let text = strip_bom(text);
    if text.trim().is_empty() {
        return Err(ConstraintError::Empty {
            file: source.to_string(),
        });
    }
    let mut report = ReadReport::new(source);
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().trim_text(true);

    let mut stack: Vec<String> = Vec::new();
    let mut root: Option<String> = None;
    let mut open_objects: Vec<CxfObject> = Vec::new();
    let mut objects: Vec<CxfObject> = Vec::new();
    let mut spectrum: Option<CxfSpectrum> = None;
    let mut color_spec: Option<String> = None;
    // ColorSpecification Id → (StartWL, Increment) of its WavelengthRange.
    let mut ranges: HashMap<String, (Option<String>, Option<String>)> = HashMap::new();
    let mut stray_spectra = 0usize;

    loop {
        let event = reader.read_event();
        let line = line_at(text, reader.buffer_position());
        let malformed = |detail: String| ConstraintError::Malformed {
            file: source.to_string(),
            line,
            detail,
        };
        let event = match event {
            Ok(e) => e,
            Err(err) => {
                return Err(ConstraintError::Malformed {
                    file: source.to_string(),
                    line: line_at(text, reader.error_position()),
                    detail: format!("XML: {err}"),
                })
            }
        };
        let (tag, empty) = match &event {
            Event::Start(t) => (Some(t), false),
            Event::Empty(t) => (Some(t), true),
            _ => (None, false),
        };
        if let Some(t) = tag {
            let name = String::from_utf8_lossy(t.local_name().as_ref()).into_owned();
            if root.is_none() {
                root = Some(name.clone());
            }
            let parent = stack.last().map(String::as_str);
            match name.as_str() {
                "Object" => {
                    let a = xml_attributes(t, &malformed)?;
                    open_objects.push(CxfObject {
                        name: a.get("Name").cloned(),
                        id: a.get("Id").cloned(),
                        line,
                        spectra: Vec::new(),
                        other_values: 0,
                    });
                }
                "ReflectanceSpectrum" if !open_objects.is_empty() => {
                    let mut a = xml_attributes(t, &malformed)?;
                    spectrum = Some(CxfSpectrum {
                        line,
                        color_spec: a.remove("ColorSpecification"),
                        start: a.remove("StartWL"),
                        increment: a.remove("Increment"),
                        name: a.remove("Name"),
                        text: String::new(),
                    });
                }
                "ReflectanceSpectrum" => stray_spectra += 1,
                "ColorSpecification" => {
                    color_spec = xml_attributes(t, &malformed)?.remove("Id");
                }
                "WavelengthRange" => {
                    if let Some(id) = &color_spec {
                        let mut a = xml_attributes(t, &malformed)?;
                        ranges.insert(id.clone(), (a.remove("StartWL"), a.remove("Increment")));
                    }
                }
                _ if parent == Some("ColorValues") => {
                    if let Some(o) = open_objects.last_mut() {
                        o.other_values += 1;
                    }
                }
                _ => {}
            }
            if empty {
                close_cxf_element(
                    &name,
                    &mut open_objects,
                    &mut objects,
                    &mut spectrum,
                    &mut color_spec,
                );
            } else {
                stack.push(name);
            }
            continue;
        }
        match event {
            Event::End(_) => {
                if let Some(name) = stack.pop() {
                    close_cxf_element(
                        &name,
                        &mut open_objects,
                        &mut objects,
                        &mut spectrum,
                        &mut color_spec,
                    );
                }
            }
            Event::Text(t) => {
                if let Some(s) = spectrum.as_mut() {
                    let decoded = t
                        .decode()
                        .map_err(|err| malformed(format!("XML text: {err}")))?;
                    s.text.push_str(&decoded);
                    s.text.push(' ');
                }
            }
            Event::CData(t) => {
                if let Some(s) = spectrum.as_mut() {
                    let decoded = t
                        .decode()
                        .map_err(|err| malformed(format!("XML CDATA: {err}")))?;
                    s.text.push_str(&decoded);
                    s.text.push(' ');
                }
            }
            Event::GeneralRef(r) => {
                if let Some(s) = spectrum.as_mut() {
                    let name = r
                        .decode()
                        .map_err(|err| malformed(format!("XML reference: {err}")))?
                        .into_owned();
                    match r.resolve_char_ref() {
                        Ok(Some(c)) => s.text.push(c),
                        _ => match quick_xml::escape::resolve_predefined_entity(&name) {
                            Some(v) => s.text.push_str(v),
                            None => {
                                s.text.push('&');
                                s.text.push_str(&name);
                                s.text.push(';');
                            }
                        },
                    }
                }
            }
            Event::Eof => {
                if let Some(open) = stack.last() {
                    return Err(malformed(format!("unexpected end of file inside <{open}>")));
                }
                break;
            }
            _ => {}
        }
    }
    if let Some(r) = root.as_deref().filter(|r| *r != "CxF") {
        report.note(format!(
            "root element is <{r}>, not <CxF>; read its Object elements anyway"
        ));
    }
    if stray_spectra > 0 {
        report.note(format!(
            "ignored {stray_spectra} ReflectanceSpectrum element(s) outside any Object"
        ));
    }
    if objects.is_empty() {
        return Err(ConstraintError::NoEntries {
            file: source.to_string(),
            skipped: 0,
            detail: ": no CxF3 <Object> element found".to_string(),
        });
    }

    let mut items: Vec<Item> = Vec::new();
    let mut default_increment = 0usize;
    for o in &objects {
        let base = match (&o.name, &o.id) {
            (Some(n), _) if !n.is_empty() => n.clone(),
            (_, Some(id)) if !id.is_empty() => format!("Object {id}"),
            _ => String::new(),
        };
        if o.spectra.is_empty() {
            let why = if o.other_values > 0 {
                "no ReflectanceSpectrum (only other colour values)"
            } else {
                "no ReflectanceSpectrum"
            };
            items.push(skipped(
                entry_label(&base, o.line),
                format!("{why}{}", at(o.line)),
            ));
            continue;
        }
        if base.is_empty() {
            items.push(skipped(
                format!("line {}", o.line),
                format!("Object without Name or Id{}", at(o.line)),
            ));
            continue;
        }
        let several = o.spectra.len() > 1;
        for (k, s) in o.spectra.iter().enumerate() {
            let name = if several {
                let tag = s
                    .color_spec
                    .clone()
                    .or_else(|| s.name.clone())
                    .unwrap_or_else(|| format!("{}", k + 1));
                format!("{base} [{tag}]")
            } else {
                base.clone()
            };
            let l = at(s.line);
            let range = s.color_spec.as_ref().and_then(|id| ranges.get(id));
            let start_text = s.start.clone().or_else(|| range.and_then(|r| r.0.clone()));
            let Some(start_text) = start_text else {
                items.push(skipped(name, format!("no StartWL (on the spectrum or its ColorSpecification's WavelengthRange){l}")));
                continue;
            };
            let Some(start) = parse_number_with_unit(&start_text) else {
                items.push(skipped(name, format!("invalid StartWL {start_text:?}{l}")));
                continue;
            };
            let step = match s
                .increment
                .clone()
                .or_else(|| range.and_then(|r| r.1.clone()))
            {
                Some(t) => match parse_number_with_unit(&t) {
                    Some(v) if v > 0.0 => v,
                    _ => {
                        items.push(skipped(name, format!("invalid Increment {t:?}{l}")));
                        continue;
                    }
                },
                None => {
                    default_increment += 1;
                    10.0
                }
            };
            let tokens: Vec<&str> = s.text.split_whitespace().collect();
            if tokens.is_empty() {
                items.push(skipped(name, format!("no sample values{l}")));
                continue;
            }
            let lambdas = regular_grid(start, step, tokens.len());
            match parse_values(&tokens, &lambdas, false) {
                Ok(values) => items.push(Ok(RawEntry {
                    name,
                    line: s.line,
                    lambdas,
                    values,
                    scale: 1.0,
                })),
                Err(e) => items.push(skipped(name, format!("{e}{l}"))),
            }
        }
    }
    if default_increment > 0 {
        report.note(format!(
            "no Increment given for {default_increment} spectr{}; assumed 10 nm (the CxF3 default)",
            if default_increment == 1 { "um" } else { "a" }
        ));
    }
    detect_percent(&mut items, &mut report);
    conclude(items, source, report)
}

/// Bookkeeping when a CxF element closes.
fn close_cxf_element(
    name: &str,
    open_objects: &mut Vec<CxfObject>,
    objects: &mut Vec<CxfObject>,
    spectrum: &mut Option<CxfSpectrum>,
    color_spec: &mut Option<String>,
) {
    match name {
        "ReflectanceSpectrum" => {
            if let (Some(s), Some(o)) = (spectrum.take(), open_objects.last_mut()) {
                o.spectra.push(s);
            }
        }
        "Object" => {
            if let Some(o) = open_objects.pop() {
                objects.push(o);
            }
        }
        "ColorSpecification" => *color_spec = None,
        _ => {}
    }
}

// ---------------------------------------------------------------------------------------------
// Files, built-ins, merging
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq)]
enum Format {
    Csv,
    Art,
    Cxf,
}

/// Guesses the format from the content: XML, ART entries or a delimited table.
fn sniff(text: &str) -> Option<Format> {
    let t = strip_bom(text).trim_start();
    if t.starts_with('<') {
        return Some(Format::Cxf);
    }
    if t.lines()
        .any(|l| art_key_value(l).is_some_and(|(k, _)| k == "entryid"))
    {
        return Some(Format::Art);
    }
    let first = t
        .lines()
        .find(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))?;
    first.contains([',', ';', '\t']).then_some(Format::Csv)
}

/// Bytes → text: UTF-8 (BOM stripped), UTF-16 with a BOM, else lossy UTF-8 with a note.
fn decode_text(bytes: &[u8]) -> (String, Option<String>) {
    let utf16 = |be: bool| -> String {
        let units: Vec<u16> = bytes
            .get(2..)
            .unwrap_or(&[])
            .chunks_exact(2)
            .map(|c| {
                if be {
                    u16::from_be_bytes([c[0], c[1]])
                } else {
                    u16::from_le_bytes([c[0], c[1]])
                }
            })
            .collect();
        String::from_utf16_lossy(&units)
    };
    match bytes {
        [0xFF, 0xFE, ..] => (
            utf16(false),
            Some("decoded from UTF-16 (little endian)".to_string()),
        ),
        [0xFE, 0xFF, ..] => (
            utf16(true),
            Some("decoded from UTF-16 (big endian)".to_string()),
        ),
        _ => match std::str::from_utf8(bytes) {
            Ok(s) => (strip_bom(s).to_string(), None),
            Err(_) => (
                strip_bom(&String::from_utf8_lossy(bytes)).to_string(),
                Some("file is not valid UTF-8: invalid bytes were replaced by U+FFFD".to_string()),
            ),
        },
    }
}

/// Reads a constraint file, choosing the reader by extension: `.csv`/`.tsv` → [`read_csv`],
/// `.art` → [`read_art`], `.cxf`/`.xml` → [`read_cxf`], `.txt` → [`read_art`] unless the content is
/// plainly a table or XML; any other extension → by content (XML, `Entry ID :` blocks, delimited).
/// The report's source is the path as given.
pub fn read_path(path: &Path) -> ReadResult {
    let bytes = std::fs::read(path).map_err(|source| ConstraintError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file = path.display().to_string();
    let (text, decode_note) = decode_text(&bytes);
    if text.trim().is_empty() {
        return Err(ConstraintError::Empty { file });
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let format = match ext.as_deref() {
        Some("csv" | "tsv") => Format::Csv,
        Some("cxf" | "xml") => Format::Cxf,
        Some("art") => Format::Art,
        Some("txt") => match sniff(&text) {
            Some(f @ (Format::Csv | Format::Cxf)) => f,
            _ => Format::Art,
        },
        _ => sniff(&text).ok_or_else(|| ConstraintError::UnknownFormat {
            file: file.clone(),
            detail: "unknown extension (expected .csv, .txt, .art, .cxf or .xml) and the content is neither \
                     XML, ART `Entry ID :` blocks nor a delimited table"
                .to_string(),
        })?,
    };
    let (constraints, mut report) = match format {
        Format::Csv => read_csv(&text, &file)?,
        Format::Art => read_art(&text, &file)?,
        Format::Cxf => read_cxf(&text, &file)?,
    };
    if let Some(n) = decode_note {
        report.notes.insert(0, n);
    }
    Ok((constraints, report))
}

/// Every 5th value of a 401-sample (1 nm, 380–780 nm) `colorimetry` spectrum: the 5 nm grid.
fn every_fifth(one_nm: &[f64]) -> Vec<f64> {
    (0..N_SAMPLES)
        .map(|i| one_nm.get(5 * i).copied().unwrap_or(f64::NAN))
        .collect()
}

/// A set the `colorimetry` crate ships, by name (case-insensitive, see [`BUILTIN_SETS`]):
/// - `munsell`: the 1,269 chips of the Munsell matt atlas (University of Eastern Finland
///   measurements), named by key (`2.5R9/2`); all are returned, including the pair with identical
///   spectra (`10RP7/2`, `10RP7/4`): [`merge`] folds such pairs;
/// - `tcs`: the 14 CIE test colour samples of CIE 13.3, `TCS01`…`TCS14`;
/// - `ces`: the 99 colour evaluation samples of CIE 224 (TM-30), `CES01`…`CES99`.
///
/// Sources are `builtin:<name>`. The data goes through the same range checks as files.
pub fn builtin(name: &str) -> ReadResult {
    use colorimetry::colorant::{Munsell, MunsellCollection, CES, TCS};
    use colorimetry::traits::Filter;
    let key = name.trim().to_ascii_lowercase();
    let (entries, note): (Vec<(String, Vec<f64>)>, &str) = match key.as_str() {
        "munsell" => (
            (0..MunsellCollection::len())
                .map(|i| {
                    let chip = Munsell::new(i);
                    (chip.key().to_string(), every_fifth(chip.spectrum().as_array()))
                })
                .collect(),
            "Munsell matt atlas (University of Eastern Finland measurements, as shipped by the colorimetry crate)",
        ),
        "tcs" => (
            TCS.iter()
                .enumerate()
                .map(|(i, c)| (format!("TCS{:02}", i + 1), every_fifth(c.spectrum().as_array())))
                .collect(),
            "CIE 13.3 test colour samples TCS01-TCS14 (as shipped by the colorimetry crate)",
        ),
        "ces" => (
            CES.iter()
                .enumerate()
                .map(|(i, c)| (format!("CES{:02}", i + 1), every_fifth(c.spectrum().as_array())))
                .collect(),
            "CIE 224 colour evaluation samples CES01-CES99 (as shipped by the colorimetry crate)",
        ),
        _ => return Err(ConstraintError::UnknownBuiltin { name: name.to_string() }),
    };
    let source = format!("builtin:{key}");
    let mut report = ReadReport::new(&source);
    report.note(note);
    let grid = wavelengths().to_vec();
    let items: Vec<Item> = entries
        .into_iter()
        .map(|(name, values)| {
            Ok(RawEntry {
                name,
                line: 0,
                lambdas: grid.clone(),
                values,
                scale: 1.0,
            })
        })
        .collect();
    conclude(items, &source, report)
}

/// An `f64` ordered by [`f64::total_cmp`], to index spectra by their mean.
#[derive(Clone, Copy, Debug)]
struct Key(f64);

impl PartialEq for Key {
    fn eq(&self, other: &Self) -> bool {
        self.0.total_cmp(&other.0).is_eq()
    }
}
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Key {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

fn identical(a: &Samples, b: &Samples) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= IDENTICAL_TOLERANCE)
}

/// Combines constraint sets in order. A later entry whose name is already taken is skipped
/// (`duplicate name, first from <source>`); a later entry whose spectrum equals an earlier one
/// (all 81 samples within [`IDENTICAL_TOLERANCE`]) is merged into it: skipped with
/// `identical spectrum to <name>; merged`, with a note in its report. Each report's `read` is
/// reduced accordingly, so the `read` counts add up to the number of constraints returned.
pub fn merge(sets: Vec<(Vec<Constraint>, ReadReport)>) -> (Vec<Constraint>, Vec<ReadReport>) {
    let mut out: Vec<Constraint> = Vec::new();
    let mut reports = Vec::with_capacity(sets.len());
    let mut names: HashMap<String, String> = HashMap::new();
    let mut by_mean: BTreeMap<Key, Vec<usize>> = BTreeMap::new();
    // Samples within the tolerance give means within it too (plus rounding).
    let window = 2.0 * IDENTICAL_TOLERANCE;
    for (constraints, mut report) in sets {
        for c in constraints {
            if let Some(first) = names.get(&c.name) {
                report.skip(c.name, format!("duplicate name, first from {first}"));
                report.read = report.read.saturating_sub(1);
                continue;
            }
            let mean = c.reflectance.iter().sum::<f64>() / N_SAMPLES as f64;
            let twin = if mean.is_finite() {
                by_mean
                    .range(Key(mean - window)..=Key(mean + window))
                    .flat_map(|(_, v)| v.iter())
                    .copied()
                    .find(|&j| {
                        out.get(j)
                            .is_some_and(|o| identical(&o.reflectance, &c.reflectance))
                    })
            } else {
                None
            };
            if let Some(earlier) = twin.and_then(|j| out.get(j)) {
                report.note(format!(
                    "merged {:?} into {:?} (from {}): identical spectra",
                    c.name, earlier.name, earlier.source
                ));
                report.skip(
                    c.name,
                    format!("identical spectrum to {}; merged", earlier.name),
                );
                report.read = report.read.saturating_sub(1);
                continue;
            }
            if mean.is_finite() {
                by_mean.entry(Key(mean)).or_default().push(out.len());
            }
            names.insert(c.name.clone(), c.source.clone());
            out.push(c);
        }
        reports.push(report);
    }
    (out, reports)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `name,380,385,…,780` with the standard grid.
    fn header() -> String {
        let mut h = String::from("name");
        for l in wavelengths() {
            h.push_str(&format!(",{l}"));
        }
        h
    }

    fn row(name: &str, f: impl Fn(usize) -> f64) -> String {
        let mut r = name.to_string();
        for i in 0..N_SAMPLES {
            r.push_str(&format!(",{}", f(i)));
        }
        r
    }

    fn ramp(i: usize) -> f64 {
        0.05 + 0.9 * i as f64 / 80.0
    }

    #[test]
    fn csv_reads_a_standard_grid() {
        let text = format!(
            "{}\n{}\n{}\n",
            header(),
            row("ramp", ramp),
            row("grey", |_| 0.5)
        );
        let (c, r) = read_csv(&text, "t.csv").unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(r.read, 2);
        assert!(r.skipped.is_empty() && r.notes.is_empty(), "{r:?}");
        assert_eq!(c[0].name, "ramp");
        assert_eq!(c[0].source, "t.csv");
        assert!((c[0].reflectance[40] - ramp(40)).abs() < 1e-12);
        assert_eq!(c[1].reflectance, [0.5; N_SAMPLES]);
    }

    #[test]
    fn csv_detects_percent() {
        let text = format!("{}\n{}\n", header(), row("p", |i| 100.0 * ramp(i)));
        let (c, r) = read_csv(&text, "p.csv").unwrap();
        assert!((c[0].reflectance[10] - ramp(10)).abs() < 1e-12);
        assert!(r.notes.iter().any(|n| n.contains("percent")), "{r:?}");
    }

    #[test]
    fn csv_resamples_an_irregular_grid() {
        // 370, 390, 400, 403, …: irregular, wider than 380–780.
        let lambdas = [
            370.0, 390.0, 400.0, 403.0, 500.0, 600.0, 650.0, 700.0, 790.0,
        ];
        let mut text = String::from("sample");
        for l in lambdas {
            text.push_str(&format!(",{l} nm"));
        }
        text.push_str("\nlinear");
        for l in lambdas {
            text.push_str(&format!(",{}", (l - 300.0) / 1000.0));
        }
        let (c, r) = read_csv(&text, "irr.csv").unwrap();
        for (i, l) in wavelengths().iter().enumerate() {
            assert!((c[0].reflectance[i] - (l - 300.0) / 1000.0).abs() < 1e-12);
        }
        assert!(r.notes.iter().any(|n| n.contains("irregular")), "{r:?}");
    }

    #[test]
    fn csv_rejects_a_grid_not_covering_380_780() {
        let text = "name,400,500,600,700\na,0.1,0.2,0.3,0.4\n";
        match read_csv(text, "short.csv") {
            Err(e @ ConstraintError::GridRange { .. }) => {
                let m = e.to_string();
                assert!(m.contains("400-700 nm"), "{m}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn csv_skips_nan_negative_too_bright_and_wrong_count() {
        let text = [
            header(),
            row("good", ramp),
            row("nan", |i| if i == 34 { f64::NAN } else { 0.5 }),
            row("neg", |i| if i == 2 { -0.2 } else { 0.5 }),
            row("bright", |i| if i == 80 { 1.3 } else { 0.5 }),
            row("slightly", |i| {
                if i == 0 {
                    -0.01
                } else if i == 1 {
                    1.015
                } else {
                    0.5
                }
            }),
            "short,0.1,0.2".to_string(),
            row("text", |_| 0.5).replacen("0.5", "abc", 1),
            row("empty", |_| 0.5).replacen(",0.5", ",", 1),
            format!(",{}", row("x", |_| 0.5).split_once(',').unwrap().1),
        ]
        .join("\n");
        let (c, r) = read_csv(&text, "bad.csv").unwrap();
        let names: Vec<&str> = c.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["good", "slightly"]);
        let reason = |e: &str| {
            r.skipped
                .iter()
                .find(|s| s.entry == e)
                .map(|s| s.reason.clone())
                .unwrap()
        };
        assert!(
            reason("nan").contains("non-finite") && reason("nan").contains("550 nm"),
            "{r:?}"
        );
        assert!(
            reason("neg").contains("-0.2") && reason("neg").contains("390 nm"),
            "{r:?}"
        );
        assert!(
            reason("bright").contains("1.3") && reason("bright").contains("780 nm"),
            "{r:?}"
        );
        assert!(reason("short").contains("wrong sample count"), "{r:?}");
        assert!(
            reason("text").contains("non-numeric") && reason("text").contains("380 nm"),
            "{r:?}"
        );
        assert!(reason("empty").contains("empty value at 380 nm"), "{r:?}");
        assert!(reason("line 10").contains("empty name"), "{r:?}");
        assert_eq!(r.read, 2);
        assert_eq!(r.skipped.len(), 7);
        assert_eq!(c[1].reflectance[0], 0.0);
        assert_eq!(c[1].reflectance[1], 1.0);
        assert!(
            r.notes.iter().any(|n| n.contains("clamped 2 values")),
            "{r:?}"
        );
    }

    #[test]
    fn csv_skips_duplicate_names_and_handles_quotes_semicolons() {
        let text = format!("{}\n{}\n{}\n", header(), row("a", ramp), row("a", |_| 0.3));
        let (c, r) = read_csv(&text, "d.csv").unwrap();
        assert_eq!(c.len(), 1);
        assert_eq!(
            r.skipped[0].reason,
            "duplicate name, first at line 2 (line 3)"
        );

        let semi = format!(
            "{}\n{}\n",
            header().replace(',', ";"),
            row("\"Pantone; 100 C\"", |_| 0.25)
                .replace(',', ";")
                .replace("0.25", "0,25")
        );
        let (c, _) = read_csv(&semi, "s.csv").unwrap();
        assert_eq!(c[0].name, "Pantone; 100 C");
        assert_eq!(c[0].reflectance[5], 0.25);
    }

    #[test]
    fn csv_whole_file_errors() {
        assert!(matches!(
            read_csv("", "e"),
            Err(ConstraintError::Empty { .. })
        ));
        assert!(matches!(
            read_csv(" \n# only a comment\n", "e"),
            Err(ConstraintError::Empty { .. })
        ));
        assert!(matches!(
            read_csv("a,0.1,0.2\n", "e"),
            Err(ConstraintError::NoHeader { .. })
        ));
        assert!(matches!(
            read_csv("name,380,abc,780\n", "e"),
            Err(ConstraintError::NoHeader { .. })
        ));
        assert!(matches!(
            read_csv("name\n", "e"),
            Err(ConstraintError::NoHeader { .. })
        ));
        match read_csv("nm,chip1,chip2\n380,0.1,0.2\n385,0.1,0.2\n", "t") {
            Err(e @ ConstraintError::NoHeader { .. }) => {
                assert!(e.to_string().contains("transposed"), "{e}")
            }
            other => panic!("{other:?}"),
        }
        match read_csv("name,380,600,500,780\n", "e") {
            Err(ConstraintError::Malformed { line: 1, .. }) => {}
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            read_csv(&header(), "e"),
            Err(ConstraintError::NoEntries { .. })
        ));
        let all_bad = format!("{}\n{}\n", header(), row("n", |_| f64::INFINITY));
        match read_csv(&all_bad, "e") {
            Err(e @ ConstraintError::NoEntries { skipped: 1, .. }) => {
                assert!(e.to_string().contains("non-finite"))
            }
            other => panic!("{other:?}"),
        }
    }

    fn art_entry_text(name: &str, max: &str, values: &[f64]) -> String {
        let data: Vec<String> = values.iter().map(|v| format!("{v:.6}")).collect();
        let mut lines = String::new();
        for chunk in data.chunks(6) {
            lines.push_str(&chunk.join(" , "));
            lines.push_str(" ,\n");
        }
        let lines = lines.trim_end().trim_end_matches(',').trim_end();
        format!(
            "Entry ID : {name}\n\
             ------------------------------------------------------------------------\n\
             Description : \"{name}\" patch of the Macbeth colour checker\n\
             Type : reflectance spectrum\n\
             Fluorescence data : no\n\
             Measurement device :\n\
             Measured by :\n\
             Measurement date :\n\
             \n\
             Sampling information\n\
             --------------------\n\
             Type : regular\n\
             Start : 380.0 nm\n\
             Increment : 5.0 nm\n\
             Maximum sample value : {max}\n\
             \n\
             ASCII sample data\n\
             -----------------\n\
             {{{lines}}}\n\n"
        )
    }

    #[test]
    fn art_reads_figure_3_1_entries() {
        let orange: Vec<f64> = (0..N_SAMPLES).map(|i| 6.143748 + 0.7 * i as f64).collect();
        let text = art_entry_text("orange", "100.0", &orange)
            + &art_entry_text("half", "1.0", &[0.5; N_SAMPLES]);
        let (c, r) = read_art(&text, "macbeth.txt").unwrap();
        assert_eq!(r.read, 2, "{r:?}");
        assert!(r.skipped.is_empty());
        assert_eq!(c[0].name, "orange");
        assert!((c[0].reflectance[0] - 0.06143748).abs() < 1e-12);
        assert!((c[0].reflectance[80] - (6.143748 + 56.0) / 100.0).abs() < 1e-9);
        assert_eq!(c[1].reflectance, [0.5; N_SAMPLES]);
    }

    #[test]
    fn art_resamples_other_grids_and_checks_counts() {
        // 10 nm from 380: 41 samples.
        let vals: Vec<f64> = (0..41).map(|i| 20.0 + i as f64).collect();
        let ten =
            art_entry_text("ten", "100", &vals).replace("Increment : 5.0 nm", "Increment : 10 nm");
        // 81 values declared at 10 nm would run to 1180 nm: fine (covers); 30 at 5 nm: too short.
        let short = art_entry_text("short", "100", &[50.0; 30]);
        let counted = art_entry_text("counted", "100", &[50.0; N_SAMPLES])
            .replace("Type : regular", "Type : regular\nNumber of samples : 80");
        let (c, r) = read_art(&(ten + &short + &counted), "g.art").unwrap();
        assert_eq!(c.len(), 1);
        assert!(
            (c[0].reflectance[1] - 0.205).abs() < 1e-12,
            "{}",
            c[0].reflectance[1]
        );
        let reason = |e: &str| {
            r.skipped
                .iter()
                .find(|s| s.entry == e)
                .map(|s| s.reason.clone())
                .unwrap()
        };
        assert!(reason("short").contains("wrong sample count"), "{r:?}");
        assert!(reason("counted").contains("Number of samples"), "{r:?}");
    }

    #[test]
    fn art_skips_bad_entries() {
        let mut nan = vec![10.0; N_SAMPLES];
        nan[4] = f64::NAN;
        let mut neg = vec![10.0; N_SAMPLES];
        neg[1] = -5.0;
        let mut bright = vec![10.0; N_SAMPLES];
        bright[80] = 110.0;
        let text = [
            art_entry_text("ok", "100", &[40.0; N_SAMPLES]),
            art_entry_text("nan", "100", &nan),
            art_entry_text("neg", "100", &neg),
            art_entry_text("bright", "100", &bright),
            art_entry_text("ok", "100", &[30.0; N_SAMPLES]),
            art_entry_text("dots", "100", &[30.0; 5]).replace("30.000000}", "30.000000, ...}"),
            art_entry_text("emit", "100", &[30.0; N_SAMPLES])
                .replace("reflectance spectrum", "emission spectrum"),
            art_entry_text("nomax", "0", &[30.0; N_SAMPLES]),
            art_entry_text("nostart", "100", &[30.0; N_SAMPLES]).replace("Start : 380.0 nm\n", ""),
            art_entry_text("nodata", "100", &[30.0; N_SAMPLES]).replace(['{', '}'], ""),
        ]
        .concat();
        let (c, r) = read_art(&text, "bad.txt").unwrap();
        assert_eq!(c.len(), 1, "{r:?}");
        assert_eq!(c[0].reflectance, [0.4; N_SAMPLES]);
        let reason = |e: &str| {
            r.skipped
                .iter()
                .find(|s| s.entry == e)
                .map(|s| s.reason.clone())
                .unwrap()
        };
        assert!(
            reason("nan").contains("non-finite") && reason("nan").contains("400 nm"),
            "{r:?}"
        );
        assert!(
            reason("neg").contains("-0.05") && reason("neg").contains("385 nm"),
            "{r:?}"
        );
        assert!(
            reason("bright").contains("110") && reason("bright").contains("780 nm"),
            "{r:?}"
        );
        assert!(
            reason("ok").starts_with("duplicate name, first at line 1"),
            "{r:?}"
        );
        assert!(
            reason("dots").contains("non-numeric") && reason("dots").contains("\"...\""),
            "{r:?}"
        );
        assert!(reason("emit").contains("not a reflectance"), "{r:?}");
        assert!(reason("nomax").contains("Maximum sample value"), "{r:?}");
        assert!(reason("nostart").contains("Start"), "{r:?}");
        assert!(reason("nodata").contains("no sample data"), "{r:?}");
        assert_eq!(r.skipped.len(), 9);
    }

    #[test]
    fn art_whole_file_errors() {
        assert!(matches!(
            read_art("\n\n", "a"),
            Err(ConstraintError::Empty { .. })
        ));
        assert!(matches!(
            read_art("just some text\n", "a"),
            Err(ConstraintError::NoEntries { .. })
        ));
        let unclosed = art_entry_text("a", "100", &[1.0; N_SAMPLES]).replace('}', "");
        match read_art(&unclosed, "a") {
            Err(ConstraintError::Malformed { line, detail, .. }) => {
                assert_eq!(line, 19);
                assert!(detail.contains("not closed"));
            }
            other => panic!("{other:?}"),
        }
        let twice = unclosed.clone() + &art_entry_text("b", "100", &[1.0; N_SAMPLES]);
        assert!(matches!(
            read_art(&twice, "a"),
            Err(ConstraintError::Malformed { line: 19, .. })
        ));
        assert!(matches!(
            read_art("{1,2}\nEntry ID : x\n", "a"),
            Err(ConstraintError::Malformed { line: 1, .. })
        ));
        assert!(matches!(
            read_art("Entry ID : x\n1,2}\n", "a"),
            Err(ConstraintError::Malformed { line: 2, .. })
        ));
    }

    fn cxf_doc(objects: &str) -> String {
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<cc:CxF xmlns:cc="http://colorexchangeformat.com/CxF3-core">
  <cc:FileInformation><cc:Creator>test</cc:Creator></cc:FileInformation>
  <cc:Resources>
    <cc:ObjectCollection>
{objects}
    </cc:ObjectCollection>
    <cc:ColorSpecificationCollection>
      <cc:ColorSpecification Id="CS_M0">
        <cc:MeasurementSpec>
          <cc:MeasurementType>Spectrum_Reflectance</cc:MeasurementType>
          <cc:WavelengthRange StartWL="380" Increment="10"/>
        </cc:MeasurementSpec>
      </cc:ColorSpecification>
      <cc:ColorSpecification Id="CS_5">
        <cc:MeasurementSpec><cc:WavelengthRange StartWL="380" Increment="5"/></cc:MeasurementSpec>
      </cc:ColorSpecification>
    </cc:ColorSpecificationCollection>
  </cc:Resources>
</cc:CxF>
"#
        )
    }

    fn cxf_object(name: &str, attrs: &str, values: &[f64]) -> String {
        let v: Vec<String> = values.iter().map(|x| format!("{x}")).collect();
        format!(
            r#"      <cc:Object ObjectType="Standard" Name="{name}" Id="{name}-id">
        <cc:ColorValues>
          <cc:ColorCIELab ColorSpecification="CS_M0"><cc:L>50</cc:L><cc:A>0</cc:A><cc:B>0</cc:B></cc:ColorCIELab>
          <cc:ReflectanceSpectrum {attrs}>{}</cc:ReflectanceSpectrum>
        </cc:ColorValues>
      </cc:Object>
"#,
            v.join(" ")
        )
    }

    #[test]
    fn cxf_reads_reflectance_spectra() {
        let ten: Vec<f64> = (0..41).map(|i| 0.1 + 0.02 * i as f64).collect();
        let objects = [
            cxf_object("PANTONE 100 C &amp; co", r#"ColorSpecification="CS_M0""#, &ten),
            cxf_object("five", r#"ColorSpecification="CS_5""#, &[0.3; N_SAMPLES]),
            cxf_object("own", r#"ColorSpecification="CS_5" StartWL="380" Increment="10""#, &ten),
            cxf_object("default", r#"StartWL="380""#, &ten),
            r#"<cc:Object Name="lab only" Id="x"><cc:ColorValues><cc:ColorCIELab><cc:L>1</cc:L></cc:ColorCIELab></cc:ColorValues></cc:Object>"#.to_string(),
        ]
        .concat();
        let (c, r) = read_cxf(&cxf_doc(&objects), "lib.cxf").unwrap();
        let names: Vec<&str> = c.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            ["PANTONE 100 C & co", "five", "own", "default"],
            "{r:?}"
        );
        assert!((c[0].reflectance[1] - 0.11).abs() < 1e-12);
        assert_eq!(c[1].reflectance, [0.3; N_SAMPLES]);
        assert_eq!(c[2].reflectance, c[0].reflectance);
        assert_eq!(c[3].reflectance, c[0].reflectance);
        assert!(r.notes.iter().any(|n| n.contains("assumed 10 nm")), "{r:?}");
        assert_eq!(r.skipped.len(), 1);
        assert!(
            r.skipped[0].reason.contains("only other colour values"),
            "{r:?}"
        );
    }

    #[test]
    fn cxf_percent_bad_values_and_several_spectra() {
        let pct: Vec<f64> = vec![45.0; 41];
        let mut nan: Vec<f64> = vec![40.0; 41];
        nan[20] = f64::NAN;
        let mut bright = vec![40.0; 41];
        bright[3] = 150.0;
        let two = r#"<cc:Object Name="two" Id="2"><cc:ColorValues>
              <cc:ReflectanceSpectrum ColorSpecification="CS_M0">__V__</cc:ReflectanceSpectrum>
              <cc:ReflectanceSpectrum ColorSpecification="CS_5">__W__</cc:ReflectanceSpectrum>
            </cc:ColorValues></cc:Object>"#
            .replace("__V__", &vec!["20"; 41].join(" "))
            .replace("__W__", &vec!["30"; 81].join("\n"));
        let objects = [
            cxf_object("pct", r#"ColorSpecification="CS_M0""#, &pct),
            cxf_object("nan", r#"ColorSpecification="CS_M0""#, &nan),
            cxf_object("bright", r#"ColorSpecification="CS_M0""#, &bright),
            cxf_object("short", r#"ColorSpecification="CS_M0""#, &pct[..31]),
            cxf_object("pct", r#"ColorSpecification="CS_M0""#, &pct),
            cxf_object("nostart", r#"ColorSpecification="nope""#, &pct),
            cxf_object("word", r#"ColorSpecification="CS_M0""#, &pct).replace(">45 ", ">x "),
            two,
        ]
        .concat();
        let (c, r) = read_cxf(&cxf_doc(&objects), "p.cxf").unwrap();
        let names: Vec<&str> = c.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["pct", "two [CS_M0]", "two [CS_5]"], "{r:?}");
        assert_eq!(c[0].reflectance, [0.45; N_SAMPLES]);
        assert!(r.notes.iter().any(|n| n.contains("percent")), "{r:?}");
        let reason = |e: &str| {
            r.skipped
                .iter()
                .find(|s| s.entry == e)
                .map(|s| s.reason.clone())
                .unwrap()
        };
        assert!(
            reason("nan").contains("non-finite") && reason("nan").contains("580 nm"),
            "{r:?}"
        );
        assert!(
            reason("bright").contains("150") && reason("bright").contains("410 nm"),
            "{r:?}"
        );
        assert!(
            reason("short").contains("wrong sample count") && reason("short").contains("380-680"),
            "{r:?}"
        );
        assert!(reason("pct").starts_with("duplicate name"), "{r:?}");
        assert!(reason("nostart").contains("StartWL"), "{r:?}");
        assert!(
            reason("word").contains("non-numeric") && reason("word").contains("380 nm"),
            "{r:?}"
        );
    }

    #[test]
    fn cxf_whole_file_errors() {
        assert!(matches!(
            read_cxf("  ", "x"),
            Err(ConstraintError::Empty { .. })
        ));
        assert!(matches!(
            read_cxf("<CxF><Resources></CxF>", "x"),
            Err(ConstraintError::Malformed { .. })
        ));
        match read_cxf("<CxF>\n<Resources>\n<Object Name='a'>\n", "x") {
            Err(ConstraintError::Malformed { detail, .. }) => {
                assert!(detail.contains("end of file"), "{detail}")
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            read_cxf("<CxF><Resources/></CxF>", "x"),
            Err(ConstraintError::NoEntries { .. })
        ));
        assert!(matches!(
            read_cxf("not xml at all", "x"),
            Err(ConstraintError::NoEntries { .. })
        ));
        assert!(matches!(
            read_cxf("<CxF><Object Name='a' Name='b'/></CxF>", "x"),
            Err(ConstraintError::Malformed { .. })
        ));
        match read_cxf("<CxF>\n<Object Name='a'/>\n</CxF>", "x") {
            Err(e @ ConstraintError::NoEntries { skipped: 1, .. }) => {
                assert!(e.to_string().contains("no ReflectanceSpectrum"))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn read_path_picks_readers_and_reports_io_errors() {
        let dir = std::env::temp_dir().join(format!("octree-constraints-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = format!("{}\n{}\n", header(), row("a", ramp));
        let art = art_entry_text("b", "100", &[50.0; N_SAMPLES]);
        let cxf = cxf_doc(&cxf_object(
            "c",
            r#"ColorSpecification="CS_5""#,
            &[0.2; N_SAMPLES],
        ));
        let cases = [
            ("a.csv", csv.clone(), "a"),
            ("a.txt", csv.clone(), "a"),
            ("b.txt", art.clone(), "b"),
            ("b.art", art.clone(), "b"),
            ("c.cxf", cxf.clone(), "c"),
            ("c.xml", cxf.clone(), "c"),
            ("sniffed.dat", cxf, "c"),
            ("sniffed2", art, "b"),
            ("sniffed3.spectra", csv.clone(), "a"),
        ];
        for (file, content, name) in cases {
            let p = dir.join(file);
            std::fs::write(&p, content).unwrap();
            let (c, r) = read_path(&p).unwrap();
            assert_eq!(c[0].name, name, "{file}");
            assert_eq!(r.source, p.display().to_string());
        }
        let bom = dir.join("bom.csv");
        std::fs::write(&bom, format!("\u{feff}{csv}")).unwrap();
        assert_eq!(read_path(&bom).unwrap().0.len(), 1);
        let unknown = dir.join("x.bin");
        std::fs::write(&unknown, "hello").unwrap();
        assert!(matches!(
            read_path(&unknown),
            Err(ConstraintError::UnknownFormat { .. })
        ));
        let missing = dir.join("missing.csv");
        match read_path(&missing) {
            Err(e @ ConstraintError::Io { .. }) => assert!(e.to_string().contains("missing.csv")),
            other => panic!("{other:?}"),
        }
        let empty = dir.join("empty.csv");
        std::fs::write(&empty, "").unwrap();
        assert!(matches!(
            read_path(&empty),
            Err(ConstraintError::Empty { .. })
        ));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn builtins_have_the_expected_sizes() {
        let (m, r) = builtin("munsell").unwrap();
        assert_eq!(m.len(), 1269);
        assert_eq!(r.read, 1269);
        assert!(r.skipped.is_empty(), "{r:?}");
        assert_eq!(m[0].name, "2.5R9/2");
        assert_eq!(r.source, "builtin:munsell");
        let (t, _) = builtin("TCS").unwrap();
        assert_eq!(t.len(), 14);
        assert_eq!(t[0].name, "TCS01");
        assert_eq!(t[13].name, "TCS14");
        let (c, _) = builtin("ces").unwrap();
        assert_eq!(c.len(), 99);
        assert_eq!(c[98].name, "CES99");
        for set in [&m, &t, &c] {
            for k in set.iter() {
                assert!(
                    k.reflectance.iter().all(|v| (0.0..=1.0).contains(v)),
                    "{}",
                    k.name
                );
            }
        }
        assert!(matches!(
            builtin("pantone"),
            Err(ConstraintError::UnknownBuiltin { .. })
        ));
        assert_eq!(BUILTIN_SETS.len(), 3);
    }

    #[test]
    fn merge_folds_the_identical_munsell_pair() {
        let (m, _) = merge(vec![builtin("munsell").unwrap()]);
        assert_eq!(m.len(), 1268);
        let (_, reports) = merge(vec![builtin("munsell").unwrap()]);
        let r = &reports[0];
        assert_eq!(r.read, 1268);
        assert_eq!(r.skipped.len(), 1, "{r:?}");
        assert_eq!(r.skipped[0].entry, "10RP7/4");
        assert_eq!(r.skipped[0].reason, "identical spectrum to 10RP7/2; merged");
        assert!(r.notes.iter().any(|n| n.contains("merged")), "{r:?}");
    }

    #[test]
    fn merge_skips_duplicate_names_across_sources() {
        let a = read_csv(
            &format!("{}\n{}\n{}\n", header(), row("x", ramp), row("y", |_| 0.2)),
            "a.csv",
        )
        .unwrap();
        let b = read_csv(
            &format!(
                "{}\n{}\n{}\n{}\n",
                header(),
                row("x", |_| 0.7),
                row("z", |_| 0.2 + 1e-10),
                row("w", |_| 0.9)
            ),
            "b.csv",
        )
        .unwrap();
        let (all, reports) = merge(vec![a, b]);
        let names: Vec<&str> = all.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["x", "y", "w"]);
        assert_eq!(reports[0].read, 2);
        assert_eq!(reports[1].read, 1);
        assert_eq!(
            reports[1].skipped[0].reason,
            "duplicate name, first from a.csv"
        );
        assert_eq!(
            reports[1].skipped[1].reason,
            "identical spectrum to y; merged"
        );
        assert_eq!(all[2].source, "b.csv");
    }

    #[test]
    fn nothing_panics_on_garbage() {
        let inputs = [
            "\u{0}\u{1}\u{2}",
            "name,380,780\n\"unterminated,0.1,0.2\n",
            "name,380,780\na,1e400,0.1\n",
            "name,380,780\na,-1e-400,0.1\n",
            "name,,,\n",
            "Entry ID : a\nStart : 380\nIncrement : 1e-300\n{1,2,3}\n",
            "Entry ID : a\nStart : 1e308\nIncrement : 1e308\n{1,2,3}\n",
            "Entry ID : a\nStart : 380\nIncrement : 5\n{,}\n",
            "Entry ID : a\nStart : 380\nIncrement : 5\n{}{}\n",
            "Entry ID :\n{1}\n",
            "<",
            "<?xml?><CxF><Object><ReflectanceSpectrum StartWL='380' Increment='0'>1 2</ReflectanceSpectrum></Object></CxF>",
            "<CxF><Object Name='a'><ReflectanceSpectrum StartWL='NaN'>&#x31; &lt; &bogus;</ReflectanceSpectrum></Object></CxF>",
            "<CxF><Object Name='é'><ReflectanceSpectrum StartWL='380' Increment='400'>0.5 0.5</ReflectanceSpectrum></Object></CxF>",
        ];
        for text in inputs {
            let _ = read_csv(text, "g");
            let _ = read_art(text, "g");
            let _ = read_cxf(text, "g");
            let _ = sniff(text);
        }
        // A two-sample CxF spectrum spanning 380-780 nm is a valid (coarse) entry.
        let (c, _) = read_cxf(inputs[13], "g").unwrap();
        assert_eq!(c[0].reflectance, [0.5; N_SAMPLES]);
        let _ = decode_text(&[0xFF, 0xFE, 0x41]);
        let _ = decode_text(&[0xC3]);
    }
}
