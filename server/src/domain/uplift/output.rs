//! Computing an answer: spectra straight into the response bytes (JSON text or little-endian
//! `f32` rows), in parallel chunks for large batches, stopping early when cancelled.

use super::query::{Format, UpliftBatch, UpliftError};
use crate::domain::compute::Cancel;
use crate::domain::models::ServedModel;
use bytes::Bytes;
use rayon::prelude::*;
use std::sync::LazyLock;
use uplift_api::RgbForm;
use uplift_spectral::spectrum::{Resampler, WavelengthGrid, N_SAMPLES};

/// Colours per parallel chunk.
const CHUNK: usize = 512;
/// Output samples below which a batch is computed on one thread.
const PARALLEL_SAMPLES: usize = 8 * CHUNK * N_SAMPLES;

/// A computed answer: the body as chunks (written without copying them together).
pub struct Output {
    /// The body, in order.
    pub chunks: Vec<Bytes>,
    /// Colours answered.
    pub rows: usize,
    /// Samples per row.
    pub samples: usize,
    /// Rows that fell in a constraint's voxel.
    pub hits: usize,
    /// Rows outside a scene model's region (answered by its fallback).
    pub unmodelled: usize,
}

#[cfg(test)]
impl Output {
    /// Body length in bytes.
    pub fn len(&self) -> usize {
        self.chunks.iter().map(|c| c.len()).sum()
    }

    /// The body joined.
    pub fn to_vec(&self) -> Vec<u8> {
        self.chunks.concat()
    }
}

/// Uplifts colour `c` into `out`; says which constraint and whether modelled. `c` was checked
/// by [`super::input`] (in range, integers for `srgb8`), and the model clamps to its cube, so
/// nothing is clamped here.
#[inline]
fn uplift_one(
    served: &ServedModel,
    encoding: RgbForm,
    c: [f64; 3],
    out: &mut [f32; N_SAMPLES],
) -> uplift_model::Hit {
    let m = &served.model;
    match encoding {
        RgbForm::Fractions(e) => m.uplift(e.rgb_to_linear(c), out),
        RgbForm::Srgb8 => m.uplift_srgb8(c.map(|v| v as u8), out),
    }
}

/// One chunk of rows as written: spectra bytes, constraint-name bytes, modelled-flag bytes, and
/// what the rows said.
type Part = (Vec<u8>, Vec<u8>, Vec<u8>, Rows);

/// One row's spectrum on the batch's grid: the model's 81 samples, resampled when the grid is
/// not the standard one (buffers reused across rows).
struct Spectrum {
    resampler: Resampler,
    buf: [f32; N_SAMPLES],
    resampled: Vec<f32>,
}

impl Spectrum {
    fn new(grid: &WavelengthGrid) -> Spectrum {
        let resampler = Resampler::new(grid);
        let len = if resampler.is_standard() {
            0
        } else {
            resampler.len()
        };
        Spectrum {
            resampler,
            buf: [0f32; N_SAMPLES],
            resampled: vec![0f32; len],
        }
    }

    /// Uplifts row `i` of `batch`; returns what the model said and the samples.
    fn uplift(
        &mut self,
        served: &ServedModel,
        batch: &UpliftBatch,
        i: usize,
    ) -> (uplift_model::Hit, &[f32]) {
        let hit = uplift_one(served, batch.encoding, batch.rgb[i], &mut self.buf);
        if self.resampler.is_standard() {
            return (hit, &self.buf);
        }
        self.resampler.resample(&self.buf, &mut self.resampled);
        (hit, &self.resampled)
    }
}

/// Rows of one chunk: what was written and what the answers said.
#[derive(Default)]
struct Rows {
    hits: usize,
    unmodelled: usize,
    /// First row outside a scene model's region.
    first_unmodelled: Option<usize>,
}

impl Rows {
    fn note(&mut self, i: usize, hit: &uplift_model::Hit) {
        self.hits += hit.constraint.is_some() as usize;
        if !hit.modelled {
            self.unmodelled += 1;
            self.first_unmodelled.get_or_insert(i);
        }
    }
}

/// The standard grid's wavelengths as a JSON array.
static STANDARD_WAVELENGTHS_JSON: LazyLock<String> =
    LazyLock::new(|| wavelengths_json(&WavelengthGrid::default()));

fn wavelengths_json(grid: &WavelengthGrid) -> String {
    let mut s = String::with_capacity(grid.len() * 8 + 2);
    s.push('[');
    let mut b = ryu::Buffer::new();
    for (i, w) in grid.wavelengths().into_iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        s.push_str(b.format(w));
    }
    s.push(']');
    s
}

#[inline]
fn push_f32(out: &mut Vec<u8>, b: &mut ryu::Buffer, v: f32) {
    if v.is_finite() {
        out.extend_from_slice(b.format_finite(v).as_bytes());
    } else {
        out.extend_from_slice(b"null");
    }
}

/// Writes rows `range` of the job: spectra JSON into `spectra`, constraint names into `names`,
/// modelled flags into `modelled`, each element preceded by a comma unless it is row 0.
fn json_rows(
    served: &ServedModel,
    batch: &UpliftBatch,
    range: std::ops::Range<usize>,
    spectra: &mut Vec<u8>,
    names: &mut Vec<u8>,
    modelled: &mut Vec<u8>,
) -> Rows {
    let mut spectrum = Spectrum::new(&batch.grid);
    let mut b = ryu::Buffer::new();
    let mut rows = Rows::default();
    for i in range {
        let (hit, row) = spectrum.uplift(served, batch, i);
        rows.note(i, &hit);
        let k = hit.constraint;
        if i > 0 {
            spectra.push(b',');
            names.push(b',');
            modelled.push(b',');
        }
        modelled.extend_from_slice(if hit.modelled { b"true" } else { b"false" });
        spectra.push(b'[');
        for (j, &v) in row.iter().enumerate() {
            if j > 0 {
                spectra.push(b',');
            }
            push_f32(spectra, &mut b, v);
        }
        spectra.push(b']');
        match k.and_then(|k| served.constraint_json.get(k as usize)) {
            Some(n) => names.extend_from_slice(n.as_bytes()),
            None => names.extend_from_slice(b"null"),
        }
    }
    rows
}

/// Appends rows `range` as little-endian f32 to `out`.
fn binary_rows(
    served: &ServedModel,
    batch: &UpliftBatch,
    range: std::ops::Range<usize>,
    out: &mut Vec<u8>,
) -> Rows {
    let mut spectrum = Spectrum::new(&batch.grid);
    let mut rows = Rows::default();
    for i in range {
        let (hit, row) = spectrum.uplift(served, batch, i);
        rows.note(i, &hit);
        let mut bytes = [0u8; N_SAMPLES * 4];
        for part in row.chunks(N_SAMPLES) {
            for (d, v) in bytes.chunks_exact_mut(4).zip(part) {
                d.copy_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&bytes[..part.len() * 4]);
        }
    }
    rows
}

/// Computes the answer. With `parallel`, large batches are split into chunks over the current
/// rayon pool (call it only from a pool thread); the batch stops early when `cancel` is set.
pub fn compute(
    served: &ServedModel,
    batch: &UpliftBatch,
    format: Format,
    parallel: bool,
    cancel: Option<&Cancel>,
) -> Result<Output, UpliftError> {
    let n = batch.rgb.len();
    let samples = batch.grid.len();
    let parallel = parallel && n * samples >= PARALLEL_SAMPLES;
    let cancelled = || cancel.is_some_and(|c| c.is_cancelled());
    let chunk_rows = if parallel { CHUNK } else { n.max(1) };
    let n_chunks = n.div_ceil(chunk_rows);
    // One chunk of rows: (spectra bytes, constraint-name bytes, modelled-flag bytes, rows).
    let work = |c: usize| -> Part {
        let range = c * chunk_rows..((c + 1) * chunk_rows).min(n);
        if cancelled() {
            return (Vec::new(), Vec::new(), Vec::new(), Rows::default());
        }
        match format {
            Format::Binary => {
                let mut out = Vec::with_capacity(range.len() * samples * 4);
                let r = binary_rows(served, batch, range, &mut out);
                (out, Vec::new(), Vec::new(), r)
            }
            Format::Json => {
                let mut s = Vec::with_capacity(range.len() * (samples * 11 + 4));
                let mut k = Vec::with_capacity(range.len() * 6);
                let mut m = Vec::with_capacity(range.len() * 5);
                let r = json_rows(served, batch, range, &mut s, &mut k, &mut m);
                (s, k, m, r)
            }
        }
    };
    let parts: Vec<Part> = if parallel {
        (0..n_chunks).into_par_iter().map(work).collect()
    } else {
        (0..n_chunks).map(work).collect()
    };
    if cancelled() {
        return Err(UpliftError::Abandoned);
    }
    let hits = parts.iter().map(|p| p.3.hits).sum();
    let unmodelled = parts.iter().map(|p| p.3.unmodelled).sum();
    if let Some(i) = parts.iter().find_map(|p| p.3.first_unmodelled) {
        if served.model.outside_policy() == uplift_model::model::OutsidePolicy::Error {
            return Err(UpliftError::Outside(format!("rgb[{i}] lies outside the region this scene model covers (it answers such colours with an error)")));
        }
    }
    let mut chunks = Vec::with_capacity(2 * parts.len() + 3);
    match format {
        Format::Binary => chunks.extend(parts.into_iter().map(|p| Bytes::from(p.0))),
        Format::Json => {
            let wl = if batch.grid.is_standard() {
                STANDARD_WAVELENGTHS_JSON.as_str()
            } else {
                &wavelengths_json(&batch.grid)
            };
            let mut head = Vec::with_capacity(wl.len() + served.id_json.len() + 32);
            head.extend_from_slice(b"{\"model\":");
            head.extend_from_slice(served.id_json.as_bytes());
            head.extend_from_slice(b",\"wavelengths\":");
            head.extend_from_slice(wl.as_bytes());
            head.extend_from_slice(b",\"spectra\":[");
            chunks.push(Bytes::from(head));
            let mut names =
                Vec::with_capacity(parts.iter().map(|p| p.1.len() + p.2.len()).sum::<usize>() + 40);
            let mut flags = Vec::with_capacity(parts.iter().map(|p| p.2.len()).sum::<usize>() + 20);
            names.extend_from_slice(b"],\"constraints\":[");
            for (s, k, m, _) in parts {
                chunks.push(Bytes::from(s));
                names.extend_from_slice(&k);
                flags.extend_from_slice(&m);
            }
            names.extend_from_slice(b"],\"modelled\":[");
            names.extend_from_slice(&flags);
            names.extend_from_slice(b"]}");
            chunks.push(Bytes::from(names));
        }
    }
    Ok(Output {
        chunks,
        rows: n,
        samples,
        hits,
        unmodelled,
    })
}

/// The `X-Wavelengths` header value, `start:end:step`.
pub fn grid_header(grid: &WavelengthGrid) -> String {
    format!("{}:{}:{}", grid.start, grid.end, grid.step)
}
