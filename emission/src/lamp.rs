//! Measured emission spectra, the constraints of an emission model: the shipped CIE
//! illuminants, or spectra read from files by the caller.

use crate::error::EmissionError;
use uplift_spectral::colour::Illuminant;
use uplift_spectral::spectrum::N_SAMPLES;

/// One measured emission spectrum on the 5 nm grid, at any scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Lamp {
    /// Its name (`F11`, `LED-B3`, or the name in the file).
    pub name: String,
    /// Where it came from (`builtin:cie`, a file path).
    pub source: String,
    /// Relative spectral power, ≥ 0, not all zero.
    pub spd: [f64; N_SAMPLES],
}

/// The shipped illuminants an emission model is constrained by when no files are given: A, D50,
/// D65, F1–F12, F3.1–F3.15 and the LED series. E (equal energy) is not a lamp and is left out;
/// daylight by CCT is the daylight locus of the base field, not a constraint.
pub fn builtin_lamps() -> Vec<Lamp> {
    Illuminant::all()
        .into_iter()
        .filter(|i| i.name != "E")
        .map(|i| Lamp {
            name: i.name.to_string(),
            source: "builtin:cie".into(),
            spd: i.spd,
        })
        .collect()
}

/// The built-in lamps `spec` names: `all`, `none`, or comma-separated names (`F11,LED-B3`;
/// `FL11` is accepted for `F11`).
pub fn lamps_named(spec: &str) -> Result<Vec<Lamp>, EmissionError> {
    let all = builtin_lamps();
    match spec.trim().to_ascii_lowercase().as_str() {
        "all" => return Ok(all),
        "none" => return Ok(vec![]),
        _ => {}
    }
    let mut out = vec![];
    for name in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let unknown = || EmissionError::Lamp {
            name: name.to_string(),
            why: format!(
                "not a built-in lamp; use all, none or names of {}",
                all.iter()
                    .map(|l| l.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        let canonical = Illuminant::by_name(name).map_err(|_| unknown())?.name;
        out.push(
            all.iter()
                .find(|l| l.name == canonical)
                .ok_or_else(unknown)?
                .clone(),
        );
    }
    Ok(out)
}

impl Lamp {
    /// A lamp from `(name, source, samples)`, checked: finite, non-negative, not all zero.
    pub fn new(name: &str, source: &str, spd: [f64; N_SAMPLES]) -> Result<Lamp, EmissionError> {
        let bad = |why: &str| EmissionError::Lamp {
            name: name.to_string(),
            why: why.to_string(),
        };
        if let Some(i) = spd.iter().position(|v| !v.is_finite()) {
            return Err(bad(&format!("sample {i} is {}", spd[i])));
        }
        if let Some(i) = spd.iter().position(|v| *v < 0.0) {
            return Err(bad(&format!(
                "sample {i} is negative ({}): an emission spectrum is ≥ 0",
                spd[i]
            )));
        }
        if spd.iter().all(|v| *v == 0.0) {
            return Err(bad("every sample is 0"));
        }
        Ok(Lamp {
            name: name.to_string(),
            source: source.to_string(),
            spd,
        })
    }
}
