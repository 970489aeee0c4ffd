//! Appearance constraint files: an RGB, and the colours it must take under other lights.
//!
//! CSV, one row per (illuminant, target) pair; rows with the same name form one constraint:
//!
//! ```text
//! name,r,g,b,illuminant,L,a,b[,encoding]
//! sofa,0.21,0.20,0.19,F11,52.0,0.0,0.0
//! sofa,0.21,0.20,0.19,LED-B3,52.3,0.5,-0.4
//! ```
//!
//! `r,g,b` are linear in the model's gamut unless an `encoding` column says `srgb` (values in
//! [0, 1] through the sRGB curve) or `srgb8` (the same, 0–255); `L,a,b` are CIELAB under that
//! illuminant relative to its own white (CIE 1931 2°, no chromatic adaptation). The first `b`
//! column is blue, the one after `illuminant` is b* (`L*`, `a*`, `b*` are accepted too).
//!
//! JSON: `[{"name", "rgb": [r, g, b], "encoding"?, "targets": [{"illuminant", "lab": [L, a, b]}]}]`.
//!
//! Unlike spectra files, nothing is skipped: a bad row is an error naming the file, the line and
//! the field, since a silently dropped target would be a colour quietly left to chance.

use crate::csv::{sniff_delimiter, split_csv};
use crate::entry::source_text;
use crate::report::{ConstraintError, ReadReport};
use glam::DVec3;
use rayon::prelude::*;
use serde::Deserialize;
use std::path::Path;
use uplift_appearance::{smoothest, AppearanceConstraint, Fallback, Target};
use uplift_model::constraints::Constraint;
use uplift_model::model::AppearanceRecord;
use uplift_spectral::colour::{Encoding, Gamut, Lab, RgbSpace};

/// One appearance constraint as read, before its RGB meets a model's gamut.
#[derive(Clone, Debug)]
pub struct AppearanceSpec {
    /// Name.
    pub name: String,
    /// Where it came from: the file, and the line (CSV) or entry number (JSON) of its first row.
    pub source: String,
    /// First line (CSV) or 1-based entry (JSON) of its rows.
    pub line: usize,
    /// The RGB numbers as written.
    pub rgb: [f64; 3],
    /// Their encoding: `None` for linear in the model's gamut.
    pub encoding: Option<String>,
    /// The targets.
    pub targets: Vec<Target>,
}

impl AppearanceSpec {
    /// The constraint for a model fitted in `gamut`: its RGB made linear.
    pub fn resolve(&self, gamut: Gamut) -> Result<AppearanceConstraint, ConstraintError> {
        let bad = |detail: String| ConstraintError::Malformed {
            file: self.source.clone(),
            line: self.line,
            detail: format!("field encoding of {}: {detail}", self.name),
        };
        let rgb = match self.encoding.as_deref().map(str::trim) {
            None => self.rgb,
            Some(e) if e.eq_ignore_ascii_case("srgb8") => {
                Encoding::Srgb.rgb_to_linear(self.rgb.map(|v| v / 255.0))
            }
            Some(e) => Encoding::parse_for(e, gamut)
                .map_err(bad)?
                .rgb_to_linear(self.rgb),
        };
        Ok(AppearanceConstraint {
            name: self.name.clone(),
            rgb: DVec3::from_array(rgb),
            targets: self.targets.clone(),
        })
    }

    /// Solves the constraint for a model in `space`: its spectrum as an ordinary constraint
    /// (source `appearance:<file>`), and the record of what each target asked and got.
    pub fn solve(
        &self,
        space: &RgbSpace,
        fallback: Fallback,
    ) -> Result<(Constraint, AppearanceRecord), ConstraintError> {
        let c = self.resolve(space.gamut)?;
        let solved =
            smoothest(space, &c, fallback).map_err(|source| ConstraintError::Appearance {
                file: self.source.clone(),
                line: self.line,
                source,
            })?;
        let constraint = Constraint {
            name: self.name.clone(),
            source: format!("appearance:{}", self.source),
            reflectance: solved.reflectance,
        };
        let record = AppearanceRecord {
            name: self.name.clone(),
            source: format!("{}:{}", self.source, self.line),
            rgb: c.rgb.to_array(),
            targets: solved.targets,
        };
        Ok((constraint, record))
    }
}

/// Solves every spec (in parallel) for a model in `space`, in order; the first failure (in input
/// order) stops it.
pub fn solve_appearance(
    specs: &[AppearanceSpec],
    space: &RgbSpace,
    fallback: Fallback,
) -> Result<(Vec<Constraint>, Vec<AppearanceRecord>), ConstraintError> {
    let solved: Vec<_> = specs.par_iter().map(|s| s.solve(space, fallback)).collect();
    let mut constraints = Vec::with_capacity(specs.len());
    let mut records = Vec::with_capacity(specs.len());
    for s in solved {
        let (c, r) = s?;
        constraints.push(c);
        records.push(r);
    }
    Ok((constraints, records))
}

/// A set of constraints as readers return it, with its report.
pub type ReadSet = (Vec<Constraint>, ReadReport);

/// Reads an appearance file and solves it for a model in `space`: the constraints with the
/// report [`merge`](crate::merge()) takes (a note counts targets and fallbacks), and the records.
pub fn read_appearance_set(
    path: &Path,
    space: &RgbSpace,
    fallback: Fallback,
) -> Result<(ReadSet, Vec<AppearanceRecord>), ConstraintError> {
    let specs = read_appearance_path(path)?;
    let (constraints, records) = solve_appearance(&specs, space, fallback)?;
    let mut report = ReadReport::new(&path.display().to_string());
    report.read = constraints.len();
    let targets: usize = records.iter().map(|r| r.targets.len()).sum();
    let moved: usize = records
        .iter()
        .flat_map(|r| &r.targets)
        .filter(|t| t.fell_back)
        .count();
    report.note(format!(
        "{} appearance constraints with {targets} targets, each the smoothest reflectance meeting them",
        constraints.len()
    ));
    if moved > 0 {
        report.note(format!(
            "{moved} targets outside their mismatch regions were replaced by the nearest reachable colour (--appearance-fallback nearest)"
        ));
    }
    Ok(((constraints, report), records))
}

/// Reads an appearance file by extension (`.json` or anything else as CSV).
pub fn read_appearance_path(path: &Path) -> Result<Vec<AppearanceSpec>, ConstraintError> {
    let bytes = std::fs::read(path).map_err(|source| ConstraintError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file = path.display().to_string();
    let text = String::from_utf8(bytes).map_err(|e| ConstraintError::Malformed {
        file: file.clone(),
        line: 1,
        detail: format!("not UTF-8 text ({e})"),
    })?;
    let json = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if json {
        read_appearance_json(&text, &file)
    } else {
        read_appearance_csv(&text, &file)
    }
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Column {
    Name,
    R,
    G,
    B,
    Illuminant,
    L,
    A,
    BStar,
    Encoding,
}

const COLUMNS: &str = "name,r,g,b,illuminant,L,a,b (and optionally encoding)";

/// Reads the CSV layout (see the module documentation).
pub fn read_appearance_csv(text: &str, file: &str) -> Result<Vec<AppearanceSpec>, ConstraintError> {
    let text = source_text(text, file)?;
    let malformed = |line: usize, detail: String| ConstraintError::Malformed {
        file: file.to_string(),
        line,
        detail,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (hline, header) = lines.next().ok_or_else(|| ConstraintError::Empty {
        file: file.to_string(),
    })?;
    let delim = sniff_delimiter(header);
    let cells = split_csv(header, delim).map_err(|d| malformed(hline, d))?;
    let mut columns = vec![];
    for c in &cells {
        let key = c.trim().to_ascii_lowercase();
        let seen_light = columns.contains(&Column::Illuminant);
        columns.push(match key.as_str() {
            "name" => Column::Name,
            "r" => Column::R,
            "g" => Column::G,
            "b" if !seen_light => Column::B,
            "b" | "b*" => Column::BStar,
            "illuminant" | "light" => Column::Illuminant,
            "l" | "l*" => Column::L,
            "a" | "a*" => Column::A,
            "encoding" => Column::Encoding,
            _ => {
                return Err(malformed(
                    hline,
                    format!("unknown column {:?}; expected {COLUMNS}", c.trim()),
                ))
            }
        });
    }
    let find = |want: Column| columns.iter().position(|&c| c == want);
    let mut at = [0usize; 8];
    for (k, col) in [
        Column::Name,
        Column::R,
        Column::G,
        Column::B,
        Column::Illuminant,
        Column::L,
        Column::A,
        Column::BStar,
    ]
    .into_iter()
    .enumerate()
    {
        at[k] = find(col).ok_or_else(|| {
            malformed(
                hline,
                format!("the header lacks a {col:?} column; expected {COLUMNS}"),
            )
        })?;
    }
    let encoding_at = find(Column::Encoding);
    let names = ["name", "r", "g", "b", "illuminant", "L", "a", "b*"];
    let mut specs: Vec<AppearanceSpec> = vec![];
    for (line, row) in lines {
        let cells = split_csv(row, delim).map_err(|d| malformed(line, d))?;
        if cells.len() > columns.len() {
            return Err(malformed(
                line,
                format!(
                    "{} fields, but the header has {}",
                    cells.len(),
                    columns.len()
                ),
            ));
        }
        let cell = |k: usize| cells.get(at[k]).map(|c| c.trim()).unwrap_or("");
        let number = |k: usize| -> Result<f64, ConstraintError> {
            let text = cell(k);
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(malformed(
                    line,
                    format!("field {}: {text:?} is not a finite number", names[k]),
                )),
            }
        };
        let name = cell(0);
        if name.is_empty() {
            return Err(malformed(line, "field name: empty".into()));
        }
        let rgb = [number(1)?, number(2)?, number(3)?];
        let encoding = encoding_at
            .and_then(|k| cells.get(k))
            .map(|c| c.trim().to_string())
            .filter(|c| !c.is_empty());
        let lab = Lab {
            l: number(5)?,
            a: number(6)?,
            b: number(7)?,
        };
        let target = Target::new(cell(4), lab).map_err(|e| {
            let field = if cell(4).is_empty() || e.to_string().contains("illuminant") {
                "illuminant"
            } else {
                "L"
            };
            malformed(line, format!("field {field}: {e}"))
        })?;
        add_row(&mut specs, file, line, name, rgb, encoding, target)?;
    }
    if specs.is_empty() {
        return Err(ConstraintError::NoEntries {
            file: file.to_string(),
            skipped: 0,
            detail: ": the header is followed by no rows".into(),
        });
    }
    Ok(specs)
}

/// Adds one (illuminant, target) row to the constraint of its name, checking that the rows of a
/// name agree on RGB and encoding and do not repeat an illuminant.
fn add_row(
    specs: &mut Vec<AppearanceSpec>,
    file: &str,
    line: usize,
    name: &str,
    rgb: [f64; 3],
    encoding: Option<String>,
    target: Target,
) -> Result<(), ConstraintError> {
    let malformed = |detail: String| ConstraintError::Malformed {
        file: file.to_string(),
        line,
        detail,
    };
    let Some(spec) = specs.iter_mut().find(|s| s.name == name) else {
        specs.push(AppearanceSpec {
            name: name.to_string(),
            source: file.to_string(),
            line,
            rgb,
            encoding,
            targets: vec![target],
        });
        return Ok(());
    };
    if spec.rgb != rgb {
        return Err(malformed(format!(
            "fields r,g,b: {name} has RGB {rgb:?} here but {:?} at line {}; the rows of one \
             name must agree on RGB",
            spec.rgb, spec.line
        )));
    }
    if spec.encoding != encoding {
        return Err(malformed(format!(
            "field encoding: {name} has {encoding:?} here but {:?} at line {}",
            spec.encoding, spec.line
        )));
    }
    if spec
        .targets
        .iter()
        .any(|t| t.illuminant.name == target.illuminant.name)
    {
        return Err(malformed(format!(
            "field illuminant: {name} already has a target under {}",
            target.illuminant.name
        )));
    }
    spec.targets.push(target);
    Ok(())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonSpec {
    name: String,
    rgb: [f64; 3],
    #[serde(default)]
    encoding: Option<String>,
    targets: Vec<JsonTarget>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonTarget {
    illuminant: String,
    lab: [f64; 3],
}

/// Reads the JSON layout (see the module documentation); `line` is the 1-based entry number.
pub fn read_appearance_json(
    text: &str,
    file: &str,
) -> Result<Vec<AppearanceSpec>, ConstraintError> {
    let all: Vec<JsonSpec> =
        serde_json::from_str(text).map_err(|e| ConstraintError::Malformed {
            file: file.to_string(),
            line: e.line(),
            detail: format!("not an appearance list: {e}"),
        })?;
    let mut specs = vec![];
    for (k, s) in all.into_iter().enumerate() {
        let entry = k + 1;
        let malformed = |detail: String| ConstraintError::Entry {
            file: file.to_string(),
            entry,
            detail: format!("{}: {detail}", s.name),
        };
        if s.name.trim().is_empty() {
            return Err(malformed("field name: empty".into()));
        }
        if s.rgb.iter().any(|v| !v.is_finite()) {
            return Err(malformed("field rgb: not finite".into()));
        }
        if s.targets.is_empty() {
            return Err(malformed("field targets: empty".into()));
        }
        for t in &s.targets {
            let [l, a, b] = t.lab;
            let target = Target::new(&t.illuminant, Lab { l, a, b })
                .map_err(|e| malformed(format!("targets: {e}")))?;
            add_row(
                &mut specs,
                file,
                entry,
                s.name.trim(),
                s.rgb,
                s.encoding.clone(),
                target,
            )
            .map_err(|e| match e {
                ConstraintError::Malformed { detail, .. } => malformed(detail),
                other => other,
            })?;
        }
    }
    if specs.is_empty() {
        return Err(ConstraintError::Empty {
            file: file.to_string(),
        });
    }
    Ok(specs)
}
