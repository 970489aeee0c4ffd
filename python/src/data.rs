//! The colour data and colorimetry the package ships, for scripts that check an uplift (a
//! renderer's scene, its ground truth and its colour differences) without a second copy of the
//! tables: the built-in atlases, the CIE illuminants, reflectance → linear RGB or CIELAB, and
//! CIEDE2000. All on the model's 5 nm grid (380–780 nm, 81 samples), all float64.

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use uplift_model::model::to_srgb8 as query_srgb8;
use uplift_spectral::colour::{
    delta_e2000 as de2000, Colorimeter, Gamut, Illuminant, Lab, RgbSpace,
};
use uplift_spectral::spectrum::N_SAMPLES;

/// `(..., width)` float64 view of `a` (anything `numpy.asarray` takes): leading shape and rows.
fn rows(a: &Bound<'_, PyAny>, width: usize, what: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let np = a.py().import("numpy")?;
    let f = np.call_method1("asarray", (a, "float64"))?;
    let f = f.extract::<PyReadonlyArrayDyn<'_, f64>>()?;
    let shape = f.shape();
    match shape.split_last() {
        Some((&w, lead)) if w == width => {
            let flat = f.as_array().iter().copied().collect();
            Ok((lead.to_vec(), flat))
        }
        _ => Err(PyValueError::new_err(format!(
            "{what} must have shape (..., {width}), not {shape:?}"
        ))),
    }
}

fn shaped<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    lead: &[usize],
    width: Option<usize>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let mut shape = lead.to_vec();
    shape.extend(width);
    PyArray1::from_vec(py, values).reshape(shape)
}

/// A gamut by name; `ValueError` listing the names otherwise.
pub fn gamut_of(name: &str) -> PyResult<Gamut> {
    Gamut::parse(name).ok_or_else(|| {
        PyValueError::new_err(format!("unknown gamut {name:?}: use {}", Gamut::NAMES))
    })
}

fn illuminant_of(name: &str) -> PyResult<Illuminant> {
    Illuminant::by_name(name).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// A built-in atlas (`munsell`, `tcs`, `ces`) as `{"names": [...], "spectra": (n, 81)}`.
#[pyfunction]
fn atlas<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let (entries, _) =
        uplift_formats::builtin(name).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let names: Vec<&str> = entries.iter().map(|c| c.name.as_str()).collect();
    let flat: Vec<f64> = entries.iter().flat_map(|c| c.reflectance).collect();
    let d = PyDict::new(py);
    d.set_item("names", names)?;
    d.set_item(
        "spectra",
        shaped(py, flat, &[entries.len()], Some(N_SAMPLES))?,
    )?;
    Ok(d)
}

/// Relative spectral power of a shipped illuminant (`D65`, `F11`/`FL11`, `LED-B3`, …), `(81,)`.
#[pyfunction]
fn illuminant<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(PyArray1::from_vec(py, illuminant_of(name)?.spd.to_vec()))
}

/// Canonical names of the shipped illuminants.
#[pyfunction]
fn illuminant_names() -> Vec<&'static str> {
    Illuminant::names()
}

/// `(..., 81)` reflectances → `(..., 3)` linear RGB of `gamut` under D65 (what a model is fitted
/// to reproduce).
#[pyfunction]
#[pyo3(signature = (spectra, gamut = "srgb"))]
fn reflectance_rgb<'py>(
    py: Python<'py>,
    spectra: &Bound<'py, PyAny>,
    gamut: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let space = RgbSpace::shared(gamut_of(gamut)?);
    let (lead, flat) = rows(spectra, N_SAMPLES, "spectra")?;
    let out = flat
        .chunks_exact(N_SAMPLES)
        .flat_map(|s| space.rgb(s).to_array())
        .collect();
    shaped(py, out, &lead, Some(3))
}

/// `(..., 81)` reflectances → `(..., 3)` CIE XYZ under `illuminant` (CIE 1931 2°, the perfect
/// white at Y = 1).
#[pyfunction]
#[pyo3(signature = (spectra, illuminant = "D65"))]
fn reflectance_xyz<'py>(
    py: Python<'py>,
    spectra: &Bound<'py, PyAny>,
    illuminant: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    per_spectrum(py, spectra, illuminant, |meter, s| meter.xyz(s).to_array())
}

/// `(..., 81)` reflectances → `(..., 3)` CIELAB under `illuminant` (CIE 1931 2°, relative to
/// the perfect white under the same light).
#[pyfunction]
#[pyo3(signature = (spectra, illuminant = "D65"))]
fn reflectance_lab<'py>(
    py: Python<'py>,
    spectra: &Bound<'py, PyAny>,
    illuminant: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    per_spectrum(py, spectra, illuminant, |meter, s| {
        let lab = meter.lab(s);
        [lab.l, lab.a, lab.b]
    })
}

/// `(..., 81)` reflectances → `(..., 3)`: `f` of each under `illuminant`'s colorimeter.
fn per_spectrum<'py>(
    py: Python<'py>,
    spectra: &Bound<'py, PyAny>,
    illuminant: &str,
    f: impl Fn(&Colorimeter, &[f64]) -> [f64; 3],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let meter = Colorimeter::new(&illuminant_of(illuminant)?);
    let (lead, flat) = rows(spectra, N_SAMPLES, "spectra")?;
    let out = flat
        .chunks_exact(N_SAMPLES)
        .flat_map(|s| f(&meter, s))
        .collect();
    shaped(py, out, &lead, Some(3))
}

/// `(..., 3)` CIE XYZ → `(..., 3)` linear RGB of `gamut` (the white XYZ of reflectance 1 under
/// D65 maps to `(1, 1, 1)`).
#[pyfunction]
#[pyo3(signature = (xyz, gamut = "srgb"))]
fn xyz_to_rgb<'py>(
    py: Python<'py>,
    xyz: &Bound<'py, PyAny>,
    gamut: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let space = RgbSpace::shared(gamut_of(gamut)?);
    let (lead, flat) = rows(xyz, 3, "xyz")?;
    let out = flat
        .chunks_exact(3)
        .flat_map(|v| (space.xyz_to_rgb * glam::DVec3::new(v[0], v[1], v[2])).to_array())
        .collect();
    shaped(py, out, &lead, Some(3))
}

/// `(..., 3)` CIE XYZ → `(..., 3)` CIELAB relative to the white `white` (XYZ, same scale).
#[pyfunction]
fn xyz_to_lab<'py>(
    py: Python<'py>,
    xyz: &Bound<'py, PyAny>,
    white: [f64; 3],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if white.iter().any(|w| !(w.is_finite() && *w > 0.0)) {
        return Err(PyValueError::new_err(format!(
            "white {white:?} must be three positive numbers"
        )));
    }
    let (lead, flat) = rows(xyz, 3, "xyz")?;
    let w = glam::DVec3::from_array(white);
    let out = flat
        .chunks_exact(3)
        .flat_map(|v| {
            let lab = Lab::from_xyz(glam::DVec3::new(v[0], v[1], v[2]), w);
            [lab.l, lab.a, lab.b]
        })
        .collect();
    shaped(py, out, &lead, Some(3))
}

/// `(..., 3)` linear RGB → `(..., 3)` uint8 sRGB texels (clamped into `[0, 1]`, encoded, rounded):
/// the texel a constraint's colour becomes in an 8-bit texture.
#[pyfunction]
fn to_srgb8<'py>(py: Python<'py>, rgb: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    let (lead, flat) = rows(rgb, 3, "rgb")?;
    if let Some(bad) = flat.iter().position(|v| v.is_nan()) {
        return Err(PyValueError::new_err(format!("rgb element {bad} is NaN")));
    }
    let out: Vec<u8> = flat
        .chunks_exact(3)
        .flat_map(|v| query_srgb8(glam::DVec3::new(v[0], v[1], v[2])))
        .collect();
    let mut shape = lead;
    shape.push(3);
    PyArray1::from_vec(py, out).reshape(shape)
}

/// CIEDE2000 between two `(..., 3)` CIELAB arrays of the same shape → `(...)`.
#[pyfunction]
fn delta_e2000<'py>(
    py: Python<'py>,
    lab1: &Bound<'py, PyAny>,
    lab2: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let (lead1, p) = rows(lab1, 3, "lab1")?;
    let (lead2, q) = rows(lab2, 3, "lab2")?;
    if lead1 != lead2 {
        return Err(PyValueError::new_err(format!(
            "lab1 and lab2 differ in shape: {lead1:?} against {lead2:?}"
        )));
    }
    let lab = |v: &[f64]| Lab {
        l: v[0],
        a: v[1],
        b: v[2],
    };
    let out = p
        .chunks_exact(3)
        .zip(q.chunks_exact(3))
        .map(|(a, b)| de2000(lab(a), lab(b)))
        .collect();
    shaped(py, out, &lead1, None)
}

/// Adds this module's functions to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(atlas, m)?)?;
    m.add_function(wrap_pyfunction!(illuminant, m)?)?;
    m.add_function(wrap_pyfunction!(illuminant_names, m)?)?;
    m.add_function(wrap_pyfunction!(reflectance_rgb, m)?)?;
    m.add_function(wrap_pyfunction!(reflectance_lab, m)?)?;
    m.add_function(wrap_pyfunction!(reflectance_xyz, m)?)?;
    m.add_function(wrap_pyfunction!(xyz_to_lab, m)?)?;
    m.add_function(wrap_pyfunction!(xyz_to_rgb, m)?)?;
    m.add_function(wrap_pyfunction!(delta_e2000, m)?)?;
    m.add_function(wrap_pyfunction!(to_srgb8, m)?)?;
    Ok(())
}
