//! Instrument files: the reflectance spectra of a CGATS.17 table, as X-Rite i1Profiler exports
//! them (`SPECTRAL_NM_400` or `nm400` fields) and as ArgyllCMS writes its `.ti3` measurement files
//! (`CTI3`, `SPEC_400` fields) and `.sp` spectrum files (`SPECT`, one set).

use crate::cgats::{tables, Table};
use crate::entry::Reading;
use crate::entry::{conclude, detect_percent, parse_number_with_unit, source_text, Item, RawEntry};
use crate::extend::check_grid;
use crate::report::{ConstraintError, ReadReport, ReadResult};

/// Field-name prefixes of spectral fields, longest first: `SPECTRAL_NM_400`, `SPECTRAL_NM400`,
/// `SPECTRAL_400`, `SPEC_400` (ArgyllCMS), `NM_400`, `nm400` (i1Profiler).
const SPECTRAL_PREFIXES: [&str; 6] = [
    "SPECTRAL_NM_",
    "SPECTRAL_NM",
    "SPECTRAL_",
    "SPEC_",
    "NM_",
    "NM",
];

/// The wavelength a spectral field is named by (`SPECTRAL_NM_400` → 400), if it is one.
pub(crate) fn spectral_wavelength(field: &str) -> Option<f64> {
    let upper = field.to_ascii_uppercase();
    let rest = SPECTRAL_PREFIXES
        .iter()
        .find_map(|p| upper.strip_prefix(p))?;
    let nm = rest.trim_start_matches('_').replace('_', ".");
    parse_number_with_unit(&nm).filter(|l| (200.0..=2000.0).contains(l))
}

/// A table's spectral fields: `(column, wavelength)` in wavelength order.
type Spectral = Vec<(usize, f64)>;

/// Reads the reflectance spectra of a CGATS.17 file (i1Profiler export, ArgyllCMS `.ti3` or
/// `.sp`): the first table with spectral fields gives one entry per data set, named by its
/// `SAMPLE_NAME`, else `SAMPLE_ID`, else the file's stem (numbered when there are several sets).
/// Wavelengths come from `SPECTRAL_START_NM`, `SPECTRAL_END_NM` and `SPECTRAL_BANDS` when
/// given (the field names must agree), else from the field names. Values are divided by
/// `SPECTRAL_NORM` when given, else read in fraction or percent as CSV is. Strict: a missing
/// spectral field or a non-numeric value is an error naming file, line and field. A range short
/// of 380–780 nm is extended ([`Extrapolate::Nearest`](crate::Extrapolate::Nearest)).
pub fn read_cgats(text: &str, source: &str) -> ReadResult {
    read_cgats_with(text, source, Reading::default())
}

/// [`read_cgats`] with a choice of what to do with grids short of 380–780 nm.
pub(crate) fn read_cgats_with(text: &str, source: &str, how: Reading) -> ReadResult {
    let text = source_text(text, source)?;
    let malformed = |line: usize, detail: String| ConstraintError::Malformed {
        file: source.to_string(),
        line,
        detail,
    };
    let all = tables(text, source)?;
    let Some((index, table)) = all
        .iter()
        .enumerate()
        .find(|(_, t)| t.fields.iter().any(|f| spectral_wavelength(f).is_some()))
    else {
        let line = all.first().map_or(1, |t| t.format_line);
        return Err(malformed(
            line,
            "no spectral field (SPECTRAL_NM_400, SPECTRAL_400, SPEC_400 or nm400) in any \
             BEGIN_DATA_FORMAT"
                .to_string(),
        ));
    };
    let mut report = ReadReport::new(source);
    if all.len() > 1 {
        report.note(format!(
            "read table {} of {} (the first with spectral fields)",
            index + 1,
            all.len()
        ));
    }
    let spectral = spectral_fields(table, &malformed)?;
    let lambdas = wavelengths(table, &spectral, &malformed)?;
    let (first, last) = (lambdas[0], lambdas[lambdas.len() - 1]);
    check_grid(first, last, how.extrapolate, source)?;
    let others = table.fields.len() - spectral.len();
    report.note(format!(
        "`{}` table of {} fields: {} spectral, {first}-{last} nm; {others} other{} not read",
        if table.kind.is_empty() {
            "CGATS"
        } else {
            &table.kind
        },
        table.fields.len(),
        spectral.len(),
        if others == 1 { "" } else { "s" }
    ));
    let name_column = ["SAMPLE_NAME", "SAMPLE_ID"]
        .iter()
        .find_map(|n| table.fields.iter().position(|f| f.eq_ignore_ascii_case(n)));
    let stem = std::path::Path::new(source)
        .file_stem()
        .map_or(source.to_string(), |s| s.to_string_lossy().into_owned());
    let mut items: Vec<Item> = Vec::with_capacity(table.sets.len());
    for (k, (line, set)) in table.sets.iter().enumerate() {
        let mut values = Vec::with_capacity(spectral.len());
        for &(column, lambda) in &spectral {
            let cell = set.get(column).map_or("", String::as_str);
            let field = &table.fields[column];
            match cell.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                _ => {
                    return Err(malformed(
                        *line,
                        format!("field {field} ({lambda} nm): {cell:?} is not a finite number"),
                    ))
                }
            }
        }
        let name = match name_column.and_then(|c| set.get(c)) {
            Some(n) if !n.trim().is_empty() => n.trim().to_string(),
            _ if table.sets.len() == 1 => stem.clone(),
            _ => format!("{stem} {}", k + 1),
        };
        items.push(Ok(RawEntry {
            name,
            line: *line,
            lambdas: lambdas.clone(),
            values,
            scale: 1.0,
        }));
    }
    match number_keyword(table, "SPECTRAL_NORM", &malformed)? {
        Some(norm) if norm > 0.0 => {
            if norm != 1.0 {
                report.note(format!("divided by SPECTRAL_NORM {norm}"));
            }
            for r in items.iter_mut().flatten() {
                r.scale = norm;
            }
        }
        Some(norm) => {
            let line = table.keyword("SPECTRAL_NORM").map_or(0, |(_, l)| l);
            return Err(malformed(line, format!("SPECTRAL_NORM {norm} must be > 0")));
        }
        None => detect_percent(&mut items, &mut report),
    }
    conclude(items, source, how, report)
}

/// The spectral fields of a table in wavelength order; two fields of one wavelength are an error.
fn spectral_fields(
    table: &Table,
    malformed: &dyn Fn(usize, String) -> ConstraintError,
) -> Result<Spectral, ConstraintError> {
    let mut spectral: Spectral = table
        .fields
        .iter()
        .enumerate()
        .filter_map(|(c, f)| spectral_wavelength(f).map(|l| (c, l)))
        .collect();
    spectral.sort_by(|a, b| a.1.total_cmp(&b.1));
    for w in spectral.windows(2) {
        if w[1].1 - w[0].1 < 1e-6 {
            return Err(malformed(
                table.format_line,
                format!(
                    "fields {} and {} are both {} nm",
                    table.fields[w[0].0], table.fields[w[1].0], w[0].1
                ),
            ));
        }
    }
    Ok(spectral)
}

/// A numeric keyword's value, an error when it is not a number.
fn number_keyword(
    table: &Table,
    key: &str,
    malformed: &dyn Fn(usize, String) -> ConstraintError,
) -> Result<Option<f64>, ConstraintError> {
    match table.keyword(key) {
        None => Ok(None),
        Some((v, line)) => parse_number_with_unit(v)
            .map(Some)
            .ok_or_else(|| malformed(line, format!("{key} {v:?} is not a number"))),
    }
}

/// The wavelengths of the spectral fields. With `SPECTRAL_START_NM`, `SPECTRAL_END_NM` and
/// `SPECTRAL_BANDS`: `λ_i = start + i·(end − start)/(bands − 1)`, each field named within half a
/// band of its `λ_i` (a field missing is named). Without them: the names' wavelengths, and a gap
/// of a whole number of steps in an otherwise regular grid is a missing field.
fn wavelengths(
    table: &Table,
    spectral: &Spectral,
    malformed: &dyn Fn(usize, String) -> ConstraintError,
) -> Result<Vec<f64>, ConstraintError> {
    let at = table.format_line;
    let named: Vec<f64> = spectral.iter().map(|&(_, l)| l).collect();
    // A missing field is named as its neighbours are: `SPECTRAL_NM_` + wavelength.
    let prefix: String = spectral
        .first()
        .map(|&(c, _)| {
            table.fields[c]
                .chars()
                .take_while(|c| !c.is_ascii_digit())
                .collect()
        })
        .unwrap_or_default();
    let declared = (
        number_keyword(table, "SPECTRAL_START_NM", malformed)?,
        number_keyword(table, "SPECTRAL_END_NM", malformed)?,
        number_keyword(table, "SPECTRAL_BANDS", malformed)?,
    );
    if let (Some(start), Some(end), Some(bands)) = declared {
        let line = table.keyword("SPECTRAL_BANDS").map_or(at, |(_, l)| l);
        if bands < 2.0 || bands.fract() != 0.0 || end <= start || bands > 10_000.0 {
            return Err(malformed(
                line,
                format!("SPECTRAL_BANDS {bands} from {start} to {end} nm is not a grid"),
            ));
        }
        let step = (end - start) / (bands - 1.0);
        let grid: Vec<f64> = (0..bands as usize)
            .map(|i| start + step * i as f64)
            .collect();
        for &lambda in &grid {
            if !named.iter().any(|l| (l - lambda).abs() <= step / 2.0) {
                return Err(malformed(
                    at,
                    format!(
                        "missing spectral field {prefix}{} ({lambda} nm: SPECTRAL_BANDS {bands} \
                         from {start} to {end} nm, line {line})",
                        lambda.round()
                    ),
                ));
            }
        }
        if named.len() != grid.len() {
            return Err(malformed(
                at,
                format!(
                    "{} spectral fields, but SPECTRAL_BANDS {bands} (line {line})",
                    named.len()
                ),
            ));
        }
        return Ok(grid);
    }
    let steps: Vec<f64> = named.windows(2).map(|w| w[1] - w[0]).collect();
    let Some(&smallest) = steps.iter().min_by(|a, b| a.total_cmp(b)) else {
        return Err(malformed(
            at,
            format!("one spectral field ({}): a spectrum needs two", named[0]),
        ));
    };
    for (k, s) in steps.iter().enumerate() {
        let ratio = s / smallest;
        if ratio >= 1.5 && (ratio - ratio.round()).abs() < 1e-6 {
            let missing = named[k] + smallest;
            return Err(malformed(
                at,
                format!(
                    "missing spectral field {prefix}{missing} ({missing} nm: the fields step \
                     {smallest} nm from {} to {} nm)",
                    named[0],
                    named[named.len() - 1]
                ),
            ));
        }
    }
    Ok(named)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spectral_field_names_give_their_wavelength() {
        for (name, nm) in [
            ("SPECTRAL_NM_400", Some(400.0)),
            ("SPECTRAL_NM400", Some(400.0)),
            ("SPECTRAL_400", Some(400.0)),
            ("SPEC_383", Some(383.0)),
            ("nm403_3", Some(403.3)),
            ("NM_700", Some(700.0)),
            ("SAMPLE_ID", None),
            ("SPECTRAL_BANDS", None),
            ("nm5", None),
        ] {
            assert_eq!(spectral_wavelength(name), nm, "{name}");
        }
    }
}
