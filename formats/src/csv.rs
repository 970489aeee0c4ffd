//! CSV reader: a header row `name,380,385,…`, then one spectrum per row.

use crate::entry::Reading;
use crate::entry::{
    at, conclude, detect_percent, parse_number_with_unit, parse_values, skipped, source_text, Item,
    RawEntry,
};
use crate::extend::check_grid;
use crate::report::{ConstraintError, ReadReport, ReadResult};
use uplift_spectral::spectrum::wavelengths;

/// The separator a header line uses: the most frequent of `,` `;` tab outside quotes (`,` on ties).
pub(crate) fn sniff_delimiter(header: &str) -> char {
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
pub(crate) fn split_csv(line: &str, delim: char) -> Result<Vec<String>, String> {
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
/// is in percent and divided by 100 (noted). Blank lines and `#` lines are ignored. A grid short
/// of 380–780 nm is extended ([`Extrapolate::Nearest`](crate::Extrapolate::Nearest)).
pub fn read_csv(text: &str, source: &str) -> ReadResult {
    read_csv_with(text, source, Reading::default())
}

/// [`read_csv`] with a choice of what to do with grids short of 380–780 nm.
pub(crate) fn read_csv_with(text: &str, source: &str, how: Reading) -> ReadResult {
    let text = source_text(text, source)?;
    // Comment lines alone are empty too.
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
    check_grid(first, last, how.extrapolate, source)?;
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
    conclude(items, source, how, report)
}
