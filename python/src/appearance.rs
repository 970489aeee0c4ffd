//! Art-directed appearance in Python: appearance files into constraints for `fit`, and the
//! metamer mismatch region of one colour (`Model.mismatch`).

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;
use uplift_appearance::{smoothest, AppearanceConstraint, Fallback, Target};
use uplift_formats::appearance::ReadSet;
use uplift_formats::{read_appearance_set, ConstraintError};
use uplift_model::model::{AppearanceRecord, MismatchError, RgbInput};
use uplift_spectral::colour::{Gamut, Illuminant, Lab, RgbForm, RgbSpace};

/// A reader's or solver's error as the Python exception it deserves.
pub fn constraint_error(e: ConstraintError) -> PyErr {
    match e {
        ConstraintError::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// Reads and solves appearance files for a model in `gamut`: the constraint sets (for the merge)
/// and what each constraint asked and got.
pub fn read_sets(
    files: &[PathBuf],
    gamut: Gamut,
    fallback: &str,
) -> PyResult<(Vec<ReadSet>, Vec<AppearanceRecord>)> {
    let fallback = Fallback::parse(fallback).ok_or_else(|| {
        PyValueError::new_err(format!(
            "appearance_fallback {fallback:?}: use \"fail\" or \"nearest\""
        ))
    })?;
    let space = RgbSpace::shared(gamut);
    let (mut sets, mut records) = (vec![], vec![]);
    for f in files {
        let (set, r) = read_appearance_set(f, &space, fallback).map_err(constraint_error)?;
        sets.push(set);
        records.extend(r);
    }
    Ok((sets, records))
}

/// The mismatch region of `rgb` (read with `form`) under `illuminant`, as the JSON `uplift
/// mismatch --json` prints, parsed into Python objects.
pub fn mismatch(
    py: Python<'_>,
    model: &uplift_model::Model,
    rgb: [f64; 3],
    form: RgbForm,
    illuminant: &str,
    directions: usize,
) -> PyResult<Py<PyAny>> {
    let light =
        Illuminant::by_name(illuminant).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let input = RgbInput::from_form(rgb, form).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let report = py
        .detach(|| model.mismatch(input, &light, directions))
        .map_err(|e: MismatchError| PyValueError::new_err(e.to_string()))?;
    let text = serde_json::to_string(&report)
        .map_err(|e| PyValueError::new_err(format!("cannot encode the region: {e}")))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// Solves one appearance constraint: `rgb` linear in `gamut`, `targets` as `(illuminant, (L, a,
/// b))` pairs. Returns `{"reflectance", "targets": [{"illuminant", "requested", "reached",
/// "delta_e2000", "fell_back"}]}`; a target out of reach raises ValueError naming the nearest
/// reachable colour, unless `fallback="nearest"`.
#[pyfunction]
#[pyo3(signature = (rgb, targets, gamut = "srgb", fallback = "fail"))]
pub fn solve_appearance(
    py: Python<'_>,
    rgb: [f64; 3],
    targets: Vec<(String, (f64, f64, f64))>,
    gamut: &str,
    fallback: &str,
) -> PyResult<Py<PyAny>> {
    let fallback = Fallback::parse(fallback).ok_or_else(|| {
        PyValueError::new_err(format!(
            "fallback {fallback:?}: use \"fail\" or \"nearest\""
        ))
    })?;
    let space = RgbSpace::shared(crate::data::gamut_of(gamut)?);
    let mut list = vec![];
    for (light, (l, a, b)) in &targets {
        list.push(
            Target::new(
                light,
                Lab {
                    l: *l,
                    a: *a,
                    b: *b,
                },
            )
            .map_err(|e| PyValueError::new_err(e.to_string()))?,
        );
    }
    let c = AppearanceConstraint {
        name: "constraint".into(),
        rgb: glam::DVec3::from_array(rgb),
        targets: list,
    };
    let solved = py
        .detach(|| smoothest(&space, &c, fallback))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let text = serde_json::json!({
        "reflectance": solved.reflectance.to_vec(),
        "targets": solved.targets,
    })
    .to_string();
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}
