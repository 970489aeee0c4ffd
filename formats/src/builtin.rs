//! The constraint sets the `colorimetry` crate ships: Munsell, CIE TCS, CIE 224 CES.

use crate::entry::{conclude, Item, RawEntry, Reading};
use crate::extend::Extrapolate;
use crate::report::{ConstraintError, ReadReport, ReadResult};
use uplift_spectral::spectrum::{wavelengths, N_SAMPLES};

/// Names accepted by [`builtin`].
pub const BUILTIN_SETS: &[&str] = &["munsell", "tcs", "ces"];

/// Every 5th value of a 401-sample (1 nm, 380–780 nm) `colorimetry` spectrum: the 5 nm grid.
fn every_fifth(one_nm: &[f64]) -> Vec<f64> {
    (0..N_SAMPLES)
        .map(|i| one_nm.get(5 * i).copied().unwrap_or(f64::NAN))
        .collect()
}

/// A set the `colorimetry` crate ships, by name (case-insensitive, see [`BUILTIN_SETS`]):
/// - `munsell`: the 1,269 chips of the Munsell matt atlas (University of Eastern Finland
///   measurements), named by key (`2.5R9/2`); all are returned, including the pair with identical
///   spectra (`10RP7/2`, `10RP7/4`): [`merge`](crate::merge()) folds such pairs;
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
        _ => {
            return Err(ConstraintError::UnknownBuiltin {
                name: name.to_string(),
                known: BUILTIN_SETS.join(", "),
            })
        }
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
    // The built-in sets are all measured over 380–780 nm: nothing to extend.
    conclude(
        items,
        &source,
        Reading {
            extrapolate: Extrapolate::None,
            ..Reading::default()
        },
        report,
    )
}
