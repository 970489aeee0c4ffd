//! Python bindings of uplift (`uplift._uplift`, wrapped by the `uplift` package): load or fit a
//! model, then uplift numpy arrays of RGB to spectra. Batch work releases the GIL and runs on
//! rayon; errors are Python exceptions with the CLI's messages (`ValueError` naming the element
//! for bad values, `OSError` for files).

use numpy::ndarray::ArrayViewD;
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;
use uplift_model::model::{FitConfig, Lookup, ModelError, QueryError, RgbInput};
use uplift_spectral::colour::{Encoding, RgbError, RgbForm};
use uplift_spectral::spectrum::{wavelength, N_SAMPLES};
use uplift_texture::distinct::distinct;
use uplift_texture::Interleaved;

mod appearance;
mod data;
mod emission;
mod fetched;

/// Rows handed to one rayon task.
const CHUNK: usize = 2048;

/// The encoding named `text` (`srgb`, `linear` or `srgb8`, any case); `ValueError` otherwise.
fn parse_encoding(text: &str) -> PyResult<RgbForm> {
    let name = text.trim().to_ascii_lowercase();
    name.parse().map_err(|_| {
        PyValueError::new_err(format!(
            "encoding {name:?}: use \"srgb\", \"linear\" or \"srgb8\""
        ))
    })
}

/// Colours read from a numpy array: floats or 8-bit texels, in row-major order.
enum Colours {
    Float(Vec<[f64; 3]>),
    Byte(Vec<[u8; 3]>),
}

impl Colours {
    fn len(&self) -> usize {
        match self {
            Colours::Float(v) => v.len(),
            Colours::Byte(v) => v.len(),
        }
    }
}

/// The shape of a `(..., 3)` array without its last axis; `ValueError` otherwise.
fn leading_shape(shape: &[usize]) -> PyResult<Vec<usize>> {
    match shape.split_last() {
        Some((3, lead)) => Ok(lead.to_vec()),
        _ => Err(PyValueError::new_err(format!(
            "rgb must have shape (..., 3), not {shape:?}"
        ))),
    }
}

fn triples<T: Copy + Default>(a: ArrayViewD<'_, T>) -> Vec<[T; 3]> {
    // Logical (C) order whatever the strides, so non-contiguous views read correctly.
    let flat: Vec<T> = match a.as_slice() {
        Some(s) => s.to_vec(),
        None => a.iter().copied().collect(),
    };
    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// Reads a `(..., 3)` array: uint8 as texels, anything else through `numpy.asarray(rgb,
/// dtype=float64)` (so float32 arrays, lists and tuples work too).
fn read_colours(rgb: &Bound<'_, PyAny>) -> PyResult<(Vec<usize>, Colours)> {
    if let Ok(a) = rgb.extract::<PyReadonlyArrayDyn<'_, u8>>() {
        let lead = leading_shape(a.shape())?;
        return Ok((lead, Colours::Byte(triples(a.as_array()))));
    }
    let np = rgb.py().import("numpy")?;
    let floats = np.call_method1("asarray", (rgb, "float64"))?;
    let a = floats.extract::<PyReadonlyArrayDyn<'_, f64>>()?;
    let lead = leading_shape(a.shape())?;
    Ok((lead, Colours::Float(triples(a.as_array()))))
}

/// The index of row `i` in an array of leading shape `lead`, as `[i, j, k]`.
fn element(lead: &[usize], mut i: usize) -> String {
    let mut idx = vec![0; lead.len()];
    for (slot, &n) in idx.iter_mut().zip(lead).rev() {
        *slot = i % n.max(1);
        i /= n.max(1);
    }
    let parts: Vec<String> = idx.iter().map(|v| v.to_string()).collect();
    format!("rgb[{}]", parts.join(", "))
}

/// The checked input of row `i`.
fn input(colours: &Colours, enc: RgbForm, i: usize) -> Result<RgbInput, String> {
    match (colours, enc) {
        (Colours::Byte(v), RgbForm::Fractions(Encoding::Linear)) => {
            Ok(RgbInput::Linear(v[i].map(|c| c as f64 / 255.0)))
        }
        (Colours::Byte(v), RgbForm::Fractions(Encoding::Srgb) | RgbForm::Srgb8) => {
            Ok(RgbInput::Srgb8(v[i]))
        }
        (Colours::Float(v), RgbForm::Fractions(e)) => Ok(RgbInput::encoded(v[i], e)),
        (Colours::Float(v), RgbForm::Srgb8) => {
            let mut q = [0u8; 3];
            for ((o, &c), name) in q.iter_mut().zip(&v[i]).zip(["r", "g", "b"]) {
                if c.is_nan() {
                    return Err("NaN is not a colour".into());
                }
                if !(0.0..=255.0).contains(&c) {
                    return Err(format!("{name} = {c} lies outside [0, 255]"));
                }
                if c.fract() != 0.0 {
                    return Err("srgb8 values must be integers 0–255".into());
                }
                *o = c as u8;
            }
            Ok(RgbInput::Srgb8(q))
        }
    }
}

/// Runs `write(lookup, row)` for every colour in parallel into the `width`-value rows of `out`;
/// the first failing row's message (`ValueError`) otherwise.
fn batch(
    model: &uplift_model::Model,
    colours: &Colours,
    enc: RgbForm,
    lead: &[usize],
    width: usize,
    out: &mut [f32],
    write: impl Fn(&Lookup<'_>, &mut [f32]) + Sync,
) -> PyResult<()> {
    let n = colours.len();
    if width == 0 {
        // Nothing to write, but every colour is still checked.
        let bad = (0..n).into_par_iter().find_first(|&i| {
            input(colours, enc, i)
                .and_then(|x| model.query(x).map_err(|e| e.to_string()))
                .is_err()
        });
        return match bad {
            Some(i) => Err(row_error(model, colours, enc, lead, i)),
            None => Ok(()),
        };
    }
    let failed = out
        .par_chunks_mut(CHUNK * width)
        .enumerate()
        .filter_map(|(c, block)| {
            for (j, row) in block.chunks_exact_mut(width).enumerate() {
                let i = c * CHUNK + j;
                let ok = input(colours, enc, i)
                    .ok()
                    .and_then(|x| model.query(x).ok());
                match ok {
                    Some(l) => write(&l, row),
                    None => return Some(i),
                }
            }
            None
        })
        .min();
    match failed {
        Some(i) => Err(row_error(model, colours, enc, lead, i)),
        None => Ok(()),
    }
}

fn row_error(
    model: &uplift_model::Model,
    colours: &Colours,
    enc: RgbForm,
    lead: &[usize],
    i: usize,
) -> PyErr {
    let why = match input(colours, enc, i) {
        Err(m) => m,
        Ok(x) => match model.query(x) {
            // The CLI's words (`uplift query`), with the element in place of the line.
            Err(QueryError::Rgb(RgbError::NotFinite { value, .. })) if value.is_nan() => {
                "NaN is not a colour".into()
            }
            Err(QueryError::Rgb(
                RgbError::NotFinite { channel, value } | RgbError::OutOfRange { channel, value },
            )) => format!("{channel} = {value} lies outside [0, 1]"),
            Err(e) => e.to_string(),
            Ok(_) => "no error on a second look (please report)".into(),
        },
    };
    PyValueError::new_err(format!("{}: {why}", element(lead, i)))
}

/// 81-sample rows of every colour into `out`: 8-bit textures of [`DEDUPLICATE_FROM`] texels or
/// more through [`deduplicated`],
/// everything else (and any texture with a failing texel) through [`batch`].
fn texture(
    model: &uplift_model::Model,
    colours: &Colours,
    enc: RgbForm,
    lead: &[usize],
    out: &mut [f32],
    grid: impl Fn(&Lookup<'_>, &mut [f32]) + Sync,
) -> PyResult<()> {
    if let (Colours::Byte(texels), RgbForm::Fractions(Encoding::Srgb) | RgbForm::Srgb8) =
        (colours, enc)
    {
        if texels.len() >= DEDUPLICATE_FROM && deduplicated(model, texels, out) {
            return Ok(());
        }
    }
    batch(model, colours, enc, lead, N_SAMPLES, out, grid)
}

/// Fewest texels for [`deduplicated`]: its copy of the texels (3 bytes a texel), colour index
/// (4) and first-occurrence index (4) then stay below a tenth of the output (324 bytes a texel).
const DEDUPLICATE_FROM: usize = 1 << 22;

/// Large 8-bit textures repeat colours: uplifts each distinct texel once, into the row of its
/// first occurrence, and copies that row to the others. The distinct colours are the texture
/// crate's ([`uplift_texture::distinct::distinct`], the pass `uplift texture` runs). The output
/// is its own table, so the extra memory is per texel (3 % of the output) whatever the number of
/// colours. Returns false when a texel fails (the caller's per-texel pass then writes every row
/// and reports the right element).
fn deduplicated(model: &uplift_model::Model, texels: &[[u8; 3]], out: &mut [f32]) -> bool {
    let n = texels.len();
    if out.len() != n * N_SAMPLES || u32::try_from(n).is_err() {
        return false;
    }
    let rgb = Interleaved::U8(texels.as_flattened().to_vec());
    let Ok(palette) = distinct(&rgb, &|_| {}, &AtomicBool::new(false)) else {
        return false;
    };
    drop(rgb);
    // first[i]: the texel where texel i's colour first occurs (i itself for a first occurrence):
    // the least texel of each colour, found by every thread at once (an atomic minimum per
    // colour, written only when it lowers), then read back per texel.
    let first: Vec<u32> = {
        let least: Vec<AtomicU32> = (0..palette.colours.len())
            .map(|_| AtomicU32::new(u32::MAX))
            .collect();
        palette.index.par_iter().enumerate().for_each(|(i, &c)| {
            let least = &least[c as usize];
            if least.load(Ordering::Relaxed) > i as u32 {
                least.fetch_min(i as u32, Ordering::Relaxed);
            }
        });
        palette
            .index
            .par_iter()
            .map(|&c| least[c as usize].load(Ordering::Relaxed))
            .collect()
    };
    let ok = out
        .par_chunks_mut(N_SAMPLES)
        .zip(texels.par_iter())
        .zip(first.par_iter())
        .enumerate()
        .filter(|&(i, (_, &f))| f as usize == i)
        .all(
            |(_, ((row, &q), _))| match model.query(RgbInput::Srgb8(q)) {
                Ok(l) => {
                    if let Ok(row) = <&mut [f32; N_SAMPLES]>::try_from(row) {
                        l.eval_grid(row);
                    }
                    true
                }
                Err(_) => false,
            },
        );
    if !ok {
        return false;
    }
    /// The output's rows, shared by the copying threads.
    struct Rows(*mut f32);
    // SAFETY: see the copy below: the threads write disjoint rows and read only rows no thread
    // writes.
    unsafe impl Sync for Rows {}
    let rows = Rows(out.as_mut_ptr());
    first.par_iter().enumerate().for_each(|(i, &f)| {
        let f = f as usize;
        if f != i {
            let rows = &rows;
            // SAFETY: `f` and `i` are below `n`, so both rows lie in `out` (`n * N_SAMPLES`
            // values). Row `f` is a first occurrence, written above and only read here; row `i`
            // is not one and is written by this iteration alone. The rows differ (`f != i`).
            unsafe {
                std::ptr::copy_nonoverlapping(
                    rows.0.add(f * N_SAMPLES),
                    rows.0.add(i * N_SAMPLES),
                    N_SAMPLES,
                );
            }
        }
    });
    true
}

/// The array of `values` with shape `lead + [width]`.
fn shaped<'py>(
    py: Python<'py>,
    values: Vec<f32>,
    lead: &[usize],
    width: usize,
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let mut shape = lead.to_vec();
    shape.push(width);
    PyArray1::from_vec(py, values).reshape(shape)
}

fn model_error(e: ModelError) -> PyErr {
    match e {
        ModelError::Io { ref source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        ModelError::Config(_) => PyValueError::new_err(e.to_string()),
        other => PyOSError::new_err(other.to_string()),
    }
}

/// A fitted uplift model (immutable; safe to share between threads).
#[pyclass(frozen, module = "uplift._uplift")]
struct Model {
    inner: Arc<uplift_model::Model>,
}

#[pymethods]
impl Model {
    /// Loads a model file written by `uplift fit` or `Model.save`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Model> {
        let m = py
            .detach(|| uplift_model::Model::load(&path))
            .map_err(model_error)?;
        Ok(Model { inner: Arc::new(m) })
    }

    /// Writes the model file; returns its size in bytes. `with_cache=True` stores what loading
    /// builds too (a bigger file that loads in milliseconds: `uplift fit --with-cache`).
    #[pyo3(signature = (path, with_cache = false))]
    fn save(&self, py: Python<'_>, path: PathBuf, with_cache: bool) -> PyResult<usize> {
        let form = if with_cache {
            uplift_model::model::FileForm::WithCache
        } else {
            uplift_model::model::FileForm::Compact
        };
        py.detach(|| self.inner.save_as(&path, form))
            .map_err(model_error)
    }

    /// `(..., 3)` RGB → `(..., 81)` float32 spectra on 380–780 nm at 5 nm; into `out` (a
    /// C-contiguous, writeable float32 array of that shape, returned) when given.
    #[pyo3(signature = (rgb, encoding = "srgb", out = None))]
    fn uplift<'py>(
        &self,
        py: Python<'py>,
        rgb: &Bound<'py, PyAny>,
        encoding: &str,
        out: Option<Bound<'py, PyArrayDyn<f32>>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let enc = parse_encoding(encoding)?;
        let (lead, colours) = read_colours(rgb)?;
        let m = &*self.inner;
        let grid = |l: &Lookup<'_>, row: &mut [f32]| {
            if let Ok(row) = <&mut [f32; N_SAMPLES]>::try_from(row) {
                l.eval_grid(row);
            }
        };
        if let Some(out) = out {
            let mut want = lead.clone();
            want.push(N_SAMPLES);
            if out.shape() != want.as_slice() {
                return Err(PyValueError::new_err(format!(
                    "out has shape {:?}; uplift writes {want:?}",
                    out.shape()
                )));
            }
            {
                let mut w = out
                    .try_readwrite()
                    .map_err(|e| PyValueError::new_err(format!("out is not writeable: {e}")))?;
                let slice = w
                    .as_slice_mut()
                    .map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
                py.detach(|| texture(m, &colours, enc, &lead, slice, grid))?;
            }
            return Ok(out);
        }
        let mut values = vec![0f32; colours.len() * N_SAMPLES];
        py.detach(|| texture(m, &colours, enc, &lead, &mut values, grid))?;
        shaped(py, values, &lead, N_SAMPLES)
    }

    /// `(..., 3)` RGB at the wavelengths `wavelengths` (nm, 1-D) → `(..., len(wavelengths))`
    /// float32: linear between the 5 nm samples, clamped to 380–780 nm.
    #[pyo3(signature = (rgb, wavelengths, encoding = "srgb"))]
    fn eval<'py>(
        &self,
        py: Python<'py>,
        rgb: &Bound<'py, PyAny>,
        wavelengths: Vec<f32>,
        encoding: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let enc = parse_encoding(encoding)?;
        if let Some(bad) = wavelengths.iter().position(|l| !l.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "wavelengths[{bad}] = {} is not a number",
                wavelengths[bad]
            )));
        }
        let (lead, colours) = read_colours(rgb)?;
        let m = &*self.inner;
        let w = wavelengths.len();
        let mut values = vec![0f32; colours.len() * w];
        py.detach(|| {
            batch(m, &colours, enc, &lead, w, &mut values, |l, row| {
                l.eval_many(&wavelengths, row)
            })
        })?;
        shaped(py, values, &lead, w)
    }

    /// Looks up `(..., 3)` RGB once → a [`fetched::Fetched`] of `n` rows (the colours in C
    /// order), to be evaluated later at any wavelengths (`Fetched.eval`).
    #[pyo3(signature = (rgb, encoding = "srgb"))]
    fn fetch(
        &self,
        py: Python<'_>,
        rgb: &Bound<'_, PyAny>,
        encoding: &str,
    ) -> PyResult<fetched::Fetched> {
        let enc = parse_encoding(encoding)?;
        let (lead, colours) = read_colours(rgb)?;
        let m = &*self.inner;
        let entries: Result<Vec<_>, usize> = py.detach(|| {
            (0..colours.len())
                .into_par_iter()
                .map(|i| {
                    input(&colours, enc, i)
                        .ok()
                        .and_then(|x| m.query(x).ok())
                        .map(|l| fetched::Entry::of(&l))
                        .ok_or(i)
                })
                .collect()
        });
        match entries {
            Ok(e) => Ok(fetched::Fetched::new(self.inner.clone(), e)),
            Err(i) => Err(row_error(m, &colours, enc, &lead, i)),
        }
    }

    /// The 81 wavelengths of the spectra, nm.
    #[getter]
    fn wavelengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, (0..N_SAMPLES).map(wavelength).collect())
    }

    /// What `uplift inspect` prints (the model summary), as a dict.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner.summary())
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// Names of the model's constraints, in index order.
    #[getter]
    fn constraint_names(&self) -> Vec<String> {
        self.inner
            .constraints()
            .iter()
            .map(|c| c.name.clone())
            .collect()
    }

    /// Linear RGB of each constraint (where its spectrum comes back exactly), `(n, 3)` float64.
    #[getter]
    fn constraint_rgb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let c = self.inner.constraints();
        let v: Vec<f64> = (0..c.len() as u32)
            .filter_map(|k| self.inner.constraint_rgb(k))
            .flat_map(|p| p.to_array())
            .collect();
        PyArray1::from_vec(py, v).reshape(vec![c.len(), 3])
    }

    /// The metamer mismatch region of one colour under `illuminant`: a dict with `boundary`
    /// (per direction `xyz`, `lab`, `reflectance`), `extent`, and `answer` and `sigmoid` placed in
    /// it, as `uplift mismatch --json` prints.
    #[pyo3(signature = (rgb, illuminant, encoding = "srgb", directions = 200))]
    fn mismatch(
        &self,
        py: Python<'_>,
        rgb: [f64; 3],
        illuminant: &str,
        encoding: &str,
        directions: usize,
    ) -> PyResult<Py<PyAny>> {
        appearance::mismatch(
            py,
            &self.inner,
            rgb,
            parse_encoding(encoding)?,
            illuminant,
            directions,
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "<uplift.Model: {}, {} constraints, {} leaves>",
            self.inner.data().config.gamut.name(),
            self.inner.constraints().len(),
            self.inner.tree().leaves().len()
        )
    }
}

/// Fits a model to built-in atlases (`munsell`, `tcs`, `ces`), constraint files (CSV, ART,
/// CxF3, CGATS.17, ArgyllCMS `.ti3`/`.sp`; short ranges extended) and appearance files (CSV or JSON) in a gamut (`srgb`, `p3`, `rec2020`, `acescg`,
/// `aces2065-1` or an OCIO name). Base depth, field and fallback as `uplift fit`'s flags.
#[pyfunction]
#[pyo3(signature = (atlas = Vec::new(), constraints = Vec::new(), gamut = "srgb", depth = 5, field = "auto", appearance = Vec::new(), appearance_fallback = "fail"))]
#[allow(clippy::too_many_arguments)]
fn fit(
    py: Python<'_>,
    atlas: Vec<String>,
    constraints: Vec<PathBuf>,
    gamut: &str,
    depth: u32,
    field: &str,
    appearance: Vec<PathBuf>,
    appearance_fallback: &str,
) -> PyResult<Model> {
    let gamut = data::gamut_of(gamut)?;
    use uplift_model::model::FieldKind;
    let field = FieldKind::parse(field).ok_or_else(|| {
        PyValueError::new_err(format!("field {field:?}: use {}", FieldKind::NAMES))
    })?;
    let mut sets = vec![];
    for a in &atlas {
        sets.push(uplift_formats::builtin(a).map_err(|e| PyValueError::new_err(e.to_string()))?);
    }
    for f in &constraints {
        sets.push(uplift_formats::read_path(f).map_err(appearance::constraint_error)?);
    }
    let (app_sets, records) =
        py.detach(|| appearance::read_sets(&appearance, gamut, appearance_fallback))?;
    sets.extend(app_sets);
    let (all, reports) = uplift_formats::merge(sets);
    let config = FitConfig {
        gamut,
        base_depth: depth,
        field,
        ..Default::default()
    };
    let mut m = py
        .detach(|| uplift_model::Model::fit(&config, &all, &|_, _, _| {}))
        .map_err(model_error)?;
    m.record_appearance(records);
    m.report_mut().sources = uplift_formats::honour::source_fits(&m, &all, &reports);
    Ok(Model { inner: Arc::new(m) })
}

/// The native module.
#[pymodule]
fn _uplift(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<fetched::Fetched>()?;
    m.add_class::<emission::EmissionModel>()?;
    m.add_function(wrap_pyfunction!(emission::fit_emission, m)?)?;
    data::register(m)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(appearance::solve_appearance, m)?)?;
    m.add("SAMPLES", N_SAMPLES)?;
    Ok(())
}

#[cfg(test)]
mod tests;
