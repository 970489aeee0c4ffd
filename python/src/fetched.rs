//! `Model.fetch` → [`Fetched`]: colours looked up once (rgb2spec's fetch), evaluated later at any
//! wavelengths, per row or through an index (a renderer's texel → palette entry). What a row
//! keeps is what [`uplift_model::model::Lookup`] holds: 8 corner references and weights into the
//! model's vertex cache, or an owned 81-sample spectrum (a texel snapped into a constraint's
//! family, a scene model's answer outside its region).

use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::Arc;
use uplift_model::model::{eval_samples, Lookup, Source};
use uplift_spectral::spectrum::N_SAMPLES;

/// One fetched colour, without the borrow of the model.
#[derive(Clone)]
pub enum Entry {
    /// Corner indices into the vertex cache and their trilinear weights.
    Corners { index: [u32; 8], weight: [f32; 8] },
    /// A spectrum on the standard grid.
    Spectrum(Box<[f32; N_SAMPLES]>),
}

impl Entry {
    /// What a [`Lookup`] holds, kept past its borrow.
    pub fn of(lookup: &Lookup<'_>) -> Entry {
        match &lookup.source {
            Source::Corners(c) => Entry::Corners {
                index: c.index(),
                weight: c.weight(),
            },
            Source::Spectrum(s) => Entry::Spectrum(Box::new(*s)),
        }
    }
}

/// Colours fetched from a model: `len(f)` rows, each evaluated at wavelengths with
/// `f.eval(wavelengths, index=None)`. Holds the model alive.
#[pyclass(frozen, module = "uplift._uplift")]
pub struct Fetched {
    model: Arc<uplift_model::Model>,
    entries: Vec<Entry>,
}

impl Fetched {
    /// Rows `entries` of `model` (every corner index was built by the model, so in range).
    pub fn new(model: Arc<uplift_model::Model>, entries: Vec<Entry>) -> Fetched {
        Fetched { model, entries }
    }

    /// Entry `e` at each of `lambda_nm` into `out`.
    fn eval_entry(&self, e: &Entry, lambda_nm: &[f32], out: &mut [f32]) {
        match e {
            Entry::Corners { index, weight } => match self.model.corners(*index, *weight) {
                Some(c) => c.eval_many(lambda_nm, out),
                None => out.fill(f32::NAN),
            },
            Entry::Spectrum(s) => {
                for (o, &l) in out.iter_mut().zip(lambda_nm) {
                    *o = eval_samples(s, l);
                }
            }
        }
    }
}

#[pymethods]
impl Fetched {
    fn __len__(&self) -> usize {
        self.entries.len()
    }

    /// Reflectance at `wavelengths` (nm): a `(k,)` array gives every row at the same `k`
    /// wavelengths, a `(m, k)` array one row of wavelengths per evaluated row. Rows are all of
    /// them in order, or `index[j]` (an `(m,)` integer array) for output row `j`. Returns
    /// `(m, k)` float32; linear between the 5 nm samples, clamped to 380–780 nm.
    #[pyo3(signature = (wavelengths, index = None))]
    fn eval<'py>(
        &self,
        py: Python<'py>,
        wavelengths: &Bound<'py, PyAny>,
        index: Option<PyReadonlyArray1<'py, i64>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let np = py.import("numpy")?;
        let w = np.call_method1("asarray", (wavelengths, "float32"))?;
        let w = if w.getattr("ndim")?.extract::<usize>()? == 1 {
            w.call_method1("reshape", ((1, -1),))?
        } else {
            w
        };
        let w: PyReadonlyArray2<'py, f32> = w.extract().map_err(|_| {
            PyValueError::new_err("wavelengths must be a (k,) or (m, k) array of numbers")
        })?;
        let (wrows, k) = (w.shape()[0], w.shape()[1]);
        // Logical (C) order whatever the strides (a transposed view is common here).
        let lambda: Vec<f32> = w.as_array().iter().copied().collect();
        if let Some(bad) = lambda.iter().position(|l| !l.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "wavelengths element {bad} is not a finite number"
            )));
        }
        let rows: Vec<usize> = match &index {
            None => (0..self.entries.len()).collect(),
            Some(ix) => {
                let n = self.entries.len();
                let ix = ix.as_array();
                let mut rows = Vec::with_capacity(ix.len());
                for (j, &i) in ix.iter().enumerate() {
                    if i < 0 || i as usize >= n {
                        return Err(PyValueError::new_err(format!(
                            "index[{j}] = {i} lies outside 0..{n}"
                        )));
                    }
                    rows.push(i as usize);
                }
                rows
            }
        };
        let m = rows.len();
        if wrows != 1 && wrows != m {
            return Err(PyValueError::new_err(format!(
                "wavelengths has {wrows} rows; give 1 (shared) or one per evaluated row ({m})"
            )));
        }
        let mut out = vec![0f32; m * k];
        py.detach(|| {
            for (j, (&r, o)) in rows.iter().zip(out.chunks_exact_mut(k.max(1))).enumerate() {
                let l = if wrows == 1 {
                    &lambda[..k]
                } else {
                    &lambda[j * k..(j + 1) * k]
                };
                self.eval_entry(&self.entries[r], l, o);
            }
        });
        PyArray1::from_vec(py, out).reshape([m, k])
    }

    /// One blended value per wavelength: `Σ weights[t] · row rows[t]` at each of `wavelengths`
    /// (a renderer's filter taps at one shading point; plain lists, no array conversions).
    fn blend(
        &self,
        rows: Vec<usize>,
        weights: Vec<f32>,
        wavelengths: Vec<f32>,
    ) -> PyResult<Vec<f32>> {
        if rows.len() != weights.len() {
            return Err(PyValueError::new_err(format!(
                "{} rows but {} weights",
                rows.len(),
                weights.len()
            )));
        }
        let n = self.entries.len();
        let mut out = vec![0f32; wavelengths.len()];
        let mut one = vec![0f32; wavelengths.len()];
        for (&r, &w) in rows.iter().zip(&weights) {
            let e = self
                .entries
                .get(r)
                .ok_or_else(|| PyValueError::new_err(format!("row {r} lies outside 0..{n}")))?;
            self.eval_entry(e, &wavelengths, &mut one);
            for (o, v) in out.iter_mut().zip(&one) {
                *o += w * v;
            }
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("<uplift.Fetched: {} colours>", self.entries.len())
    }
}
