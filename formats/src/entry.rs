//! The per-entry check every reader calls: an entry's numbers at its own wavelengths
//! (`RawEntry`) are scaled, range-checked (clamping a hair outside `[0, 1]`), resampled to the
//! standard grid and de-duplicated by name (`conclude`); percent files are detected
//! (`detect_percent`). Also the small text helpers the readers share.

use crate::extend::{to_standard, Extrapolate, EXTEND_FROM, EXTEND_TO};
use crate::report::{ConstraintError, Extension, ReadReport, ReadResult, Skipped};
use std::collections::HashMap;
use uplift_model::constraints::Constraint;
use uplift_spectral::spectrum::{LAMBDA_MAX, LAMBDA_MIN};

/// A file (or an ART entry without a maximum sample value) whose values exceed this is in percent.
pub const PERCENT_THRESHOLD: f64 = 1.5;
/// Reflectances in `[CLAMP_LOW, 0)` are clamped to 0 with a note; lower ones skip the entry.
pub const CLAMP_LOW: f64 = -0.02;
/// Reflectances in `(1, CLAMP_HIGH]` are clamped to 1 with a note; higher ones skip the entry.
pub const CLAMP_HIGH: f64 = 1.02;

/// What a file's numbers are: reflectances in [0, 1] (or percent), or emission at any scale.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Quantity {
    /// Reflectance or transmittance: range-checked to [0, 1], percent files detected.
    #[default]
    Reflectance,
    /// Relative spectral power: each entry divided by its own peak, then read as above (values
    /// below 0 by more than 2 % of the peak skip the entry).
    Emission,
}

/// How a file is read: what to do with short ranges, and what its numbers are.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Reading {
    /// Spectra short of 380–780 nm.
    pub extrapolate: Extrapolate,
    /// Reflectance or emission.
    pub quantity: Quantity,
}

/// One entry's numbers at its own wavelengths, before scaling and validation.
pub(crate) struct RawEntry {
    pub(crate) name: String,
    /// 1-based line of the entry in its file; 0 for built-ins.
    pub(crate) line: usize,
    pub(crate) lambdas: Vec<f64>,
    pub(crate) values: Vec<f64>,
    /// The values are divided by this (100 for percent, the ART maximum sample value).
    pub(crate) scale: f64,
}

/// One entry in file order: its numbers, or why it was skipped.
pub(crate) type Item = Result<RawEntry, Skipped>;

pub(crate) fn skipped(entry: impl Into<String>, reason: impl Into<String>) -> Item {
    Err(Skipped {
        entry: entry.into(),
        reason: reason.into(),
    })
}

impl RawEntry {
    pub(crate) fn max_value(&self) -> f64 {
        self.values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// ` (line N)`, or nothing for line 0.
pub(crate) fn at(line: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(" (line {line})")
    }
}

/// The name of an entry, or `line N` when it has none.
pub(crate) fn entry_label(name: &str, line: usize) -> String {
    if name.is_empty() {
        format!("line {line}")
    } else {
        name.to_string()
    }
}

/// Parses one sample written at `lambda`; the error names the wavelength.
pub(crate) fn parse_value(cell: &str, lambda: f64, decimal_comma: bool) -> Result<f64, String> {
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
pub(crate) fn parse_values(
    cells: &[&str],
    lambdas: &[f64],
    decimal_comma: bool,
) -> Result<Vec<f64>, String> {
    cells
        .iter()
        .zip(lambdas)
        .map(|(c, &l)| parse_value(c, l, decimal_comma))
        .collect()
}

/// Wavelengths `start + i·step` for `n` samples.
pub(crate) fn regular_grid(start: f64, step: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| start + step * i as f64).collect()
}

/// Reads the whole set as percent (scale 100, with a note) when its largest value exceeds
/// [`PERCENT_THRESHOLD`].
pub(crate) fn detect_percent(items: &mut [Item], report: &mut ReadReport) {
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
/// standard grid (extending short ranges as `extrapolate` says, counted in the report). On
/// failure the entry is recorded as skipped and `None` returned.
pub(crate) fn finish(
    raw: RawEntry,
    source: &str,
    extrapolate: Extrapolate,
    report: &mut ReadReport,
) -> Option<Constraint> {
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
    let Some((samples, extended)) = to_standard(&raw.lambdas, &values, extrapolate) else {
        let needed = match extrapolate {
            Extrapolate::None => format!("{LAMBDA_MIN}-{LAMBDA_MAX} nm needed"),
            Extrapolate::Nearest => format!("at least {EXTEND_FROM}-{EXTEND_TO} nm needed"),
        };
        report.skip(
            label,
            format!(
                "wrong sample count: {} samples span {first}-{last} nm, {needed}{}",
                values.len(),
                at(raw.line)
            ),
        );
        return None;
    };
    if extended {
        let e = report.extended.get_or_insert(Extension {
            entries: 0,
            first_nm: first,
            last_nm: last,
        });
        e.entries += 1;
        e.first_nm = e.first_nm.min(first);
        e.last_nm = e.last_nm.max(last);
    }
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

/// Scales, validates, resamples (extending as `extrapolate` says), drops repeated names, and
/// fails when nothing is left.
pub(crate) fn conclude(
    items: Vec<Item>,
    file: &str,
    how: Reading,
    mut report: ReadReport,
) -> ReadResult {
    let mut items = items;
    if how.quantity == Quantity::Emission {
        report.note("emission spectra: each entry taken relative to its own peak");
        for raw in items.iter_mut().flatten() {
            let peak = raw.max_value();
            raw.scale = if peak.is_finite() && peak > 0.0 {
                peak
            } else {
                1.0
            };
        }
    }
    let extrapolate = how.extrapolate;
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
        if let Some(c) = finish(raw, file, extrapolate, &mut report) {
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
    if let Some(e) = report.extended {
        report.note(format!(
            "extended {} entr{} measured over {}-{} nm to 380-780 nm by repeating the nearest \
             measured value (CIE 015)",
            e.entries,
            if e.entries == 1 { "y" } else { "ies" },
            e.first_nm,
            e.last_nm
        ));
    }
    report.read = out.len();
    Ok((out, report))
}

/// The text a reader starts from: its byte-order mark stripped; whitespace alone is
/// [`ConstraintError::Empty`].
pub(crate) fn source_text<'a>(text: &'a str, source: &str) -> Result<&'a str, ConstraintError> {
    let text = strip_bom(text);
    if text.trim().is_empty() {
        return Err(ConstraintError::Empty {
            file: source.to_string(),
        });
    }
    Ok(text)
}

/// `text` without a leading byte-order mark.
pub(crate) fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Lowercase with all whitespace removed: `Sta r t` → `start`, `Entry ID` → `entryid`.
pub(crate) fn squash(key: &str) -> String {
    key.chars()
        .filter(|c| !c.is_whitespace())
        .flat_map(char::to_lowercase)
        .collect()
}

/// A number with an optional `nm` unit: `380.0 nm`, `5nm`, `100.0`.
pub(crate) fn parse_number_with_unit(text: &str) -> Option<f64> {
    let t = text.trim();
    let t = t
        .strip_suffix("nm")
        .or_else(|| t.strip_suffix("NM"))
        .unwrap_or(t)
        .trim();
    t.parse::<f64>().ok().filter(|v| v.is_finite())
}
