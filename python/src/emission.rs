//! Emission models in Python (`uplift.EmissionModel`, `uplift.fit_emission`): linear RGB
//! radiance (unbounded) → emission spectra, float64, exact at the lamps' chromaticities.

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;
use uplift_emission::{lamps_named, EmissionError, Kind, Lamp};
use uplift_formats::{read_path_as, Quantity, Reading};
use uplift_spectral::spectrum::{sample_at_f64, wavelength, N_SAMPLES};

fn emission_error(e: EmissionError) -> PyErr {
    match e {
        EmissionError::Io { ref source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        EmissionError::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// `(..., 3)` float64 radiance rows of `rgb` (anything `numpy.asarray` takes) and their shape.
fn radiance(rgb: &Bound<'_, PyAny>) -> PyResult<(Vec<usize>, Vec<[f64; 3]>)> {
    let np = rgb.py().import("numpy")?;
    let a = np.call_method1("asarray", (rgb, "float64"))?;
    let a = a.extract::<numpy::PyReadonlyArrayDyn<'_, f64>>()?;
    let shape = a.as_array().shape().to_vec();
    let lead = match shape.split_last() {
        Some((3, lead)) => lead.to_vec(),
        _ => {
            return Err(PyValueError::new_err(format!(
                "rgb must have shape (..., 3), not {shape:?}"
            )))
        }
    };
    let flat: Vec<f64> = a.as_array().iter().copied().collect();
    Ok((
        lead,
        flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    ))
}

/// An emission model (immutable; safe to share between threads).
#[pyclass(frozen, module = "uplift._uplift")]
pub struct EmissionModel {
    inner: Arc<uplift_emission::EmissionModel>,
}

impl EmissionModel {
    /// Rows of `width` values per colour, `row(model, spectrum, out)` filling each; the first
    /// failing element's `ValueError` otherwise.
    fn rows<'py>(
        &self,
        py: Python<'py>,
        rgb: &Bound<'py, PyAny>,
        width: usize,
        row: impl Fn(&[f64; N_SAMPLES], &mut [f64]) + Sync,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (lead, colours) = radiance(rgb)?;
        let m = &*self.inner;
        let mut values = vec![0f64; colours.len() * width];
        let failed = py.detach(|| {
            values
                .par_chunks_mut(width.max(1))
                .zip(colours.par_iter())
                .enumerate()
                .filter_map(|(i, (out, c))| match m.spectrum(*c) {
                    Ok(s) => {
                        row(&s, out);
                        None
                    }
                    Err(e) => Some((i, e)),
                })
                .min_by_key(|(i, _)| *i)
        });
        if let Some((i, e)) = failed {
            let mut idx = vec![0; lead.len()];
            let mut k = i;
            for (slot, &n) in idx.iter_mut().zip(&lead).rev() {
                *slot = k % n.max(1);
                k /= n.max(1);
            }
            let at: Vec<String> = idx.iter().map(|v| v.to_string()).collect();
            return Err(PyValueError::new_err(format!(
                "rgb[{}]: {e}",
                at.join(", ")
            )));
        }
        let mut shape = lead;
        shape.push(width);
        PyArray1::from_vec(py, values).reshape(shape)
    }
}

#[pymethods]
impl EmissionModel {
    /// Loads an emission model file written by `uplift fit --emission` or `EmissionModel.save`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<EmissionModel> {
        let m = py
            .detach(|| uplift_emission::EmissionModel::load(&path))
            .map_err(emission_error)?;
        Ok(EmissionModel { inner: Arc::new(m) })
    }

    /// Writes the model file; returns its size in bytes.
    fn save(&self, path: PathBuf) -> PyResult<usize> {
        self.inner.save(&path).map_err(emission_error)
    }

    /// `(..., 3)` linear RGB radiance of the model's space (≥ 0, unbounded) → `(..., 81)`
    /// float64 emission spectra on 380–780 nm at 5 nm, whose RGB is the input's. Zero, negative,
    /// NaN and infinite radiance raise `ValueError` naming the element.
    fn spectrum<'py>(
        &self,
        py: Python<'py>,
        rgb: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        self.rows(py, rgb, N_SAMPLES, |s, out| out.copy_from_slice(s))
    }

    /// The spectra of `rgb` at `wavelengths` (nm, 1-D): `(..., len(wavelengths))` float64,
    /// linear between the 5 nm samples, clamped to 380–780 nm (what a renderer's emitter samples).
    fn eval<'py>(
        &self,
        py: Python<'py>,
        rgb: &Bound<'py, PyAny>,
        wavelengths: Vec<f64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        if let Some(bad) = wavelengths.iter().position(|l| !l.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "wavelengths[{bad}] = {} is not a number",
                wavelengths[bad]
            )));
        }
        self.rows(py, rgb, wavelengths.len(), |s, out| {
            for (o, l) in out.iter_mut().zip(&wavelengths) {
                *o = sample_at_f64(s, *l);
            }
        })
    }

    /// How one radiance's spectrum is made: `{"vertices": [names], "kinds": [...], "weights":
    /// [...], "scale": R + G + B}`.
    fn blend<'py>(&self, py: Python<'py>, rgb: [f64; 3]) -> PyResult<Bound<'py, PyDict>> {
        let b = self.inner.blend(rgb).map_err(emission_error)?;
        let v: Vec<_> = b
            .vertices
            .iter()
            .map(|i| &self.inner.vertices()[*i as usize])
            .collect();
        let d = PyDict::new(py);
        d.set_item(
            "vertices",
            v.iter().map(|x| x.name.clone()).collect::<Vec<_>>(),
        )?;
        d.set_item("kinds", v.iter().map(|x| x.kind.name()).collect::<Vec<_>>())?;
        d.set_item("weights", b.weights.to_vec())?;
        d.set_item("scale", b.scale)?;
        Ok(d)
    }

    /// Linear RGB of an emission spectrum (81 samples) in the model's space.
    fn rgb(&self, spectrum: [f64; N_SAMPLES]) -> [f64; 3] {
        self.inner.space().rgb(&spectrum).to_array()
    }

    /// Names of the lamps, in vertex order.
    #[getter]
    fn lamp_names(&self) -> Vec<String> {
        self.inner.lamps().map(|v| v.name.clone()).collect()
    }

    /// The lamps' spectra, each scaled to RGB sum 1, `(n, 81)` float64.
    #[getter]
    fn lamp_spectra<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v: Vec<f64> = self.inner.lamps().flat_map(|l| l.spectrum).collect();
        let n = v.len() / N_SAMPLES;
        PyArray1::from_vec(py, v).reshape(vec![n, N_SAMPLES])
    }

    /// The model's gamut (`srgb`, `acescg`, …).
    #[getter]
    fn gamut(&self) -> &'static str {
        self.inner.gamut().name()
    }

    /// The 81 wavelengths of the spectra, nm.
    #[getter]
    fn wavelengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, (0..N_SAMPLES).map(wavelength).collect())
    }

    fn __repr__(&self) -> String {
        let count = |k: Kind| self.inner.vertices().iter().filter(|v| v.kind == k).count();
        format!(
            "<uplift.EmissionModel: {}, {} lamps, {} vertices>",
            self.inner.gamut().name(),
            count(Kind::Lamp),
            self.inner.vertices().len()
        )
    }
}

/// Fits an emission model in `gamut`: the built-in lamps `lamps` names (`"all"`, `"none"` or
/// `"F11,LED-B3"`) plus the emission spectra of `constraints` files (any format `fit` reads,
/// each entry relative to its peak).
#[pyfunction]
#[pyo3(signature = (lamps = "all", constraints = Vec::new(), gamut = "srgb"))]
pub fn fit_emission(
    py: Python<'_>,
    lamps: &str,
    constraints: Vec<PathBuf>,
    gamut: &str,
) -> PyResult<EmissionModel> {
    let gamut = crate::data::gamut_of(gamut)?;
    let mut chosen: Vec<Lamp> = lamps_named(lamps).map_err(emission_error)?;
    let how = Reading {
        quantity: Quantity::Emission,
        ..Reading::default()
    };
    for f in &constraints {
        let (entries, _) = read_path_as(f, how).map_err(crate::appearance::constraint_error)?;
        for e in entries {
            chosen.push(Lamp::new(&e.name, &e.source, e.reflectance).map_err(emission_error)?);
        }
    }
    let m = py
        .detach(|| uplift_emission::EmissionModel::fit(gamut, &chosen))
        .map_err(emission_error)?;
    Ok(EmissionModel { inner: Arc::new(m) })
}
