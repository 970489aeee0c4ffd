//! The uplift query: parsing (JSON body or query string), validation with messages that name
//! the element, and computing spectra straight into the response bytes (JSON text or
//! little-endian `f32` rows), in parallel chunks for large batches.

use crate::problem::{Kind, Problem};
use crate::state::{Cancel, Limits, Served};
use bytes::Bytes;
use octree::spectrum::{WavelengthGrid, N_SAMPLES};
use octree::Encoding;
use rayon::prelude::*;
use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::LazyLock;
use utoipa::{IntoParams, ToSchema};

/// Colours per parallel chunk.
const CHUNK: usize = 512;
/// Output samples below which a batch is computed on one thread.
const PARALLEL_SAMPLES: usize = 8 * CHUNK * N_SAMPLES;
/// Output samples up to which a request is answered inline on the async thread (tens of µs).
pub const INLINE_SAMPLES: usize = 64 * N_SAMPLES;
/// Body bytes up to which a JSON body is parsed inline.
pub const INLINE_BODY_BYTES: usize = 8 * 1024;

/// How the numbers of `rgb` are to be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum RgbEncoding {
    /// Values in [0, 1] through the sRGB transfer curve (PNG, JPEG, TIFF texels as fractions).
    #[default]
    Srgb,
    /// Linear values in [0, 1] (OpenEXR, renderers).
    Linear,
    /// Integer 8-bit sRGB values 0..=255; texels equal to a constraint's rounded value snap to
    /// that constraint's metameric family.
    Srgb8,
}

impl RgbEncoding {
    /// Name as written in requests.
    pub fn name(self) -> &'static str {
        match self {
            RgbEncoding::Srgb => "srgb",
            RgbEncoding::Linear => "linear",
            RgbEncoding::Srgb8 => "srgb8",
        }
    }
}

/// A wavelength grid `start:end:step` in nm, within 380–780 (default 380:780:5, 81 samples).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Wavelengths {
    /// First wavelength, nm (≥ 380).
    pub start: f64,
    /// Last wavelength, nm (≤ 780; included when the step lands on it).
    pub end: f64,
    /// Spacing, nm (> 0).
    pub step: f64,
}

/// `POST /v1/models/{id}/uplift` body.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"rgb": [[0.2, 0.4, 0.6], [1.0, 0.5, 0.0]], "encoding": "srgb", "wavelengths": {"start": 380, "end": 780, "step": 5}}))]
pub struct UpliftRequest {
    /// Colours, each `[r, g, b]`: in [0, 1] for `srgb` and `linear`, integers 0..=255 for `srgb8`.
    #[serde(deserialize_with = "deserialize_rgb")]
    #[schema(schema_with = rgb_schema)]
    pub rgb: Vec<[f64; 3]>,
    /// How to read `rgb` (default `srgb`).
    #[serde(default)]
    pub encoding: RgbEncoding,
    /// Wavelengths of the returned spectra (default 380:780:5).
    #[serde(default)]
    pub wavelengths: Option<Wavelengths>,
}

fn rgb_schema() -> utoipa::openapi::schema::Array {
    use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Type};
    let triple = ArrayBuilder::new()
        .items(ObjectBuilder::new().schema_type(Type::Number))
        .min_items(Some(3))
        .max_items(Some(3))
        .description(Some("[r, g, b]"));
    ArrayBuilder::new()
        .items(triple)
        .description(Some(
            "Colours, each [r, g, b]: in [0, 1] for srgb and linear, integers 0..=255 for srgb8",
        ))
        .build()
}

/// Query of `GET /v1/models/{id}/uplift`.
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct UpliftQuery {
    /// One colour as `r,g,b`, e.g. `0.2,0.4,0.6` (or `51,102,153` with `encoding=srgb8`).
    #[param(example = "0.2,0.4,0.6")]
    pub rgb: String,
    /// How to read `rgb`: `srgb` (default), `linear` or `srgb8`.
    #[param(inline)]
    pub encoding: Option<RgbEncoding>,
    /// Wavelengths as `start:end:step` in nm (default `380:780:5`).
    #[param(example = "380:780:5")]
    pub wavelengths: Option<String>,
}

/// JSON response of the uplift endpoints (written directly by [`compute`]; this type documents
/// it and is what the tests read it back into).
#[derive(Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UpliftResponse {
    /// Model id that answered.
    pub model: String,
    /// Wavelength of each spectrum sample, nm.
    pub wavelengths: Vec<f64>,
    /// One reflectance spectrum per colour, sampled at `wavelengths`.
    pub spectra: Vec<Vec<f32>>,
    /// Per colour: the name of the constraint whose voxel it fell in (its measured spectrum or
    /// metameric family shaped the result), or null.
    pub constraints: Vec<Option<String>>,
    /// Per colour: whether the model covers it. Always true for full models; a scene model
    /// answers colours outside its region with a sigmoid fit (false here) or refuses them.
    pub modelled: Vec<bool>,
}

/// A checked query, ready to compute.
#[derive(Debug)]
pub struct Job {
    /// Colours as given.
    pub rgb: Vec<[f64; 3]>,
    /// How to read them.
    pub encoding: RgbEncoding,
    /// Output grid.
    pub grid: WavelengthGrid,
}

/// Response format, from `Accept`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `application/json`.
    Json,
    /// `application/octet-stream`: little-endian f32 rows.
    Binary,
}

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

impl Output {
    /// Body length in bytes.
    pub fn len(&self) -> usize {
        self.chunks.iter().map(|c| c.len()).sum()
    }

    /// True for an empty body (never: JSON always has braces; binary of zero rows is empty).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The body joined (for tests and small answers).
    pub fn to_vec(&self) -> Vec<u8> {
        self.chunks.concat()
    }
}

/// An HTTP body of ready chunks with an exact length (so `Content-Length` is set and each chunk
/// is written as is).
pub struct ChunkBody {
    chunks: std::collections::VecDeque<Bytes>,
    remaining: u64,
}

impl ChunkBody {
    /// A body of these chunks.
    pub fn new(chunks: Vec<Bytes>) -> ChunkBody {
        let remaining = chunks.iter().map(|c| c.len() as u64).sum();
        ChunkBody {
            chunks: chunks.into_iter().filter(|c| !c.is_empty()).collect(),
            remaining,
        }
    }
}

impl http_body::Body for ChunkBody {
    type Data = Bytes;
    type Error = std::convert::Infallible;

    fn poll_frame(
        mut self: std::pin::Pin<&mut Self>,
        _cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Option<Result<http_body::Frame<Bytes>, Self::Error>>> {
        let next = self.chunks.pop_front();
        if let Some(b) = &next {
            self.remaining -= b.len() as u64;
        }
        std::task::Poll::Ready(next.map(|b| Ok(http_body::Frame::data(b))))
    }

    fn is_end_stream(&self) -> bool {
        self.chunks.is_empty()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        http_body::SizeHint::with_exact(self.remaining)
    }
}

// ---------------------------------------------------------------------------------------------
// Parsing
// ---------------------------------------------------------------------------------------------

/// Parses a JSON body into a checked job.
pub fn parse_body(body: &[u8], limits: &Limits) -> Result<Job, Problem> {
    let req: UpliftRequest = serde_json::from_slice(body).map_err(|e| {
        let kind = match e.classify() {
            serde_json::error::Category::Data => Kind::InvalidValue,
            _ => Kind::MalformedJson,
        };
        Problem::new(kind, e.to_string())
    })?;
    let grid = match req.wavelengths {
        None => WavelengthGrid::default(),
        Some(w) => WavelengthGrid::new(w.start, w.end, w.step)
            .map_err(|e| Problem::invalid(format!("wavelengths: {e}")))?,
    };
    let job = Job {
        rgb: req.rgb,
        encoding: req.encoding,
        grid,
    };
    check(&job, limits, true)?;
    Ok(job)
}

/// Builds a checked single-colour job from the query string's fields.
pub fn parse_query(q: UpliftQuery, limits: &Limits) -> Result<Job, Problem> {
    let parts: Vec<&str> = q.rgb.split(',').collect();
    if parts.len() != 3 {
        return Err(Problem::invalid(format!(
            "rgb must be 3 comma-separated numbers r,g,b; got {} value{} in {:?}",
            parts.len(),
            if parts.len() == 1 { "" } else { "s" },
            shorten(&q.rgb)
        )));
    }
    let mut rgb = [0.0; 3];
    for (i, p) in parts.iter().enumerate() {
        rgb[i] = p.trim().parse::<f64>().map_err(|_| {
            Problem::invalid(format!("rgb[{i}] = {:?} is not a number", shorten(p)))
        })?;
    }
    let grid = match &q.wavelengths {
        None => WavelengthGrid::default(),
        Some(w) => {
            WavelengthGrid::parse(w).map_err(|e| Problem::invalid(format!("wavelengths: {e}")))?
        }
    };
    let job = Job {
        rgb: vec![rgb],
        encoding: q.encoding.unwrap_or_default(),
        grid,
    };
    check(&job, limits, false)?;
    Ok(job)
}

fn shorten(s: &str) -> String {
    if s.chars().count() <= 40 {
        s.to_string()
    } else {
        s.chars().take(40).chain("…".chars()).collect()
    }
}

/// Checks sizes and every value; `batch` selects `rgb[i][j]` (body) or `rgb[j]` (query) naming.
pub fn check(job: &Job, limits: &Limits, batch: bool) -> Result<(), Problem> {
    let n = job.rgb.len();
    if n > limits.max_colours {
        return Err(Problem::new(
            Kind::TooManyColours,
            format!(
                "rgb has {n} colours; at most {} are allowed per request (--max-colours)",
                limits.max_colours
            ),
        ));
    }
    let samples = n.saturating_mul(job.grid.len());
    if samples > limits.max_samples() {
        return Err(Problem::new(
            Kind::TooManyColours,
            format!(
                "{n} colours × {} wavelengths = {samples} samples; at most {} are allowed per request (--max-colours × 81)",
                job.grid.len(),
                limits.max_samples()
            ),
        ));
    }
    let name = |i: usize, j: usize| {
        if batch {
            format!("rgb[{i}][{j}]")
        } else {
            format!("rgb[{j}]")
        }
    };
    for (i, c) in job.rgb.iter().enumerate() {
        for (j, &v) in c.iter().enumerate() {
            let ok = match job.encoding {
                RgbEncoding::Srgb | RgbEncoding::Linear => (0.0..=1.0).contains(&v),
                RgbEncoding::Srgb8 => (0.0..=255.0).contains(&v) && v.fract() == 0.0,
            };
            if ok {
                continue;
            }
            let what = if !v.is_finite() {
                "is not a finite number".to_string()
            } else if job.encoding == RgbEncoding::Srgb8 {
                "is not an integer in 0..=255 (encoding srgb8)".to_string()
            } else {
                "lies outside [0, 1]".to_string()
            };
            return Err(Problem::invalid(format!("{} = {v} {what}", name(i, j))));
        }
    }
    Ok(())
}

/// Deserializes `rgb` into one flat allocation, naming the colour in length and type errors.
fn deserialize_rgb<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 3]>, D::Error> {
    struct Outer;
    impl<'de> Visitor<'de> for Outer {
        type Value = Vec<[f64; 3]>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an array of [r, g, b] arrays")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 16));
            while let Some(t) = seq.next_element_seed(Triple(out.len()))? {
                out.push(t);
            }
            Ok(out)
        }
    }
    d.deserialize_seq(Outer)
}

struct Triple(usize);

impl<'de> DeserializeSeed<'de> for Triple {
    type Value = [f64; 3];
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<[f64; 3], D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for Triple {
    type Value = [f64; 3];
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "an array of 3 numbers [r, g, b] at rgb[{}]", self.0)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; 3], A::Error> {
        let i = self.0;
        let mut out = [0.0; 3];
        for (j, o) in out.iter_mut().enumerate() {
            match seq.next_element_seed(Channel(i, j))? {
                Some(v) => *o = v,
                None => {
                    return Err(de::Error::custom(format!(
                        "rgb[{i}] has {j} values; expected 3 (r, g, b)"
                    )))
                }
            }
        }
        let mut extra = 0;
        while seq.next_element::<IgnoredAny>()?.is_some() {
            extra += 1;
        }
        if extra > 0 {
            return Err(de::Error::custom(format!(
                "rgb[{i}] has {} values; expected 3 (r, g, b)",
                3 + extra
            )));
        }
        Ok(out)
    }
}

struct Channel(usize, usize);

impl<'de> DeserializeSeed<'de> for Channel {
    type Value = f64;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<f64, D::Error> {
        d.deserialize_f64(self)
    }
}

impl Visitor<'_> for Channel {
    type Value = f64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a number at rgb[{}][{}]", self.0, self.1)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
}

// ---------------------------------------------------------------------------------------------
// Computing
// ---------------------------------------------------------------------------------------------

/// Output samples of a job.
pub fn job_samples(job: &Job) -> usize {
    job.rgb.len().saturating_mul(job.grid.len())
}

/// Uplifts colour `c` (already checked) into `out`; says which constraint and whether modelled.
#[inline]
fn uplift_one(
    served: &Served,
    encoding: RgbEncoding,
    c: [f64; 3],
    out: &mut [f32; N_SAMPLES],
) -> octree::Hit {
    let m = &served.model;
    match encoding {
        RgbEncoding::Linear => m.uplift(Encoding::Linear.rgb_to_linear(c), out),
        RgbEncoding::Srgb => m.uplift(Encoding::Srgb.rgb_to_linear(c), out),
        RgbEncoding::Srgb8 => m.uplift_srgb8(c.map(|v| v.clamp(0.0, 255.0) as u8), out),
    }
}

/// One chunk of a JSON answer: its spectra, constraint and modelled texts, and its rows.
type JsonPart = (Vec<u8>, Vec<u8>, Vec<u8>, Rows);

/// Rows of one chunk: what was written and what the answers said.
#[derive(Default)]
struct Rows {
    hits: usize,
    unmodelled: usize,
    /// First row outside a scene model's region.
    first_unmodelled: Option<usize>,
}

impl Rows {
    fn note(&mut self, i: usize, hit: &octree::Hit) {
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
    served: &Served,
    job: &Job,
    range: std::ops::Range<usize>,
    spectra: &mut Vec<u8>,
    names: &mut Vec<u8>,
    modelled: &mut Vec<u8>,
) -> Rows {
    let mut buf = [0f32; N_SAMPLES];
    let mut resampled = Vec::with_capacity(if job.grid.is_standard() {
        0
    } else {
        job.grid.len()
    });
    let mut b = ryu::Buffer::new();
    let mut rows = Rows::default();
    for i in range {
        let hit = uplift_one(served, job.encoding, job.rgb[i], &mut buf);
        rows.note(i, &hit);
        let k = hit.constraint;
        if i > 0 {
            spectra.push(b',');
            names.push(b',');
            modelled.push(b',');
        }
        modelled.extend_from_slice(if hit.modelled { b"true" } else { b"false" });
        spectra.push(b'[');
        let row: &[f32] = if job.grid.is_standard() {
            &buf
        } else {
            resampled.clear();
            job.grid.resample_into(&buf, &mut resampled);
            &resampled
        };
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
    served: &Served,
    job: &Job,
    range: std::ops::Range<usize>,
    out: &mut Vec<u8>,
) -> Rows {
    let mut buf = [0f32; N_SAMPLES];
    let mut resampled = Vec::with_capacity(if job.grid.is_standard() {
        0
    } else {
        job.grid.len()
    });
    let mut rows = Rows::default();
    for i in range {
        let hit = uplift_one(served, job.encoding, job.rgb[i], &mut buf);
        rows.note(i, &hit);
        let row: &[f32] = if job.grid.is_standard() {
            &buf
        } else {
            resampled.clear();
            job.grid.resample_into(&buf, &mut resampled);
            &resampled
        };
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
    served: &Served,
    job: &Job,
    format: Format,
    parallel: bool,
    cancel: Option<&Cancel>,
) -> Result<Output, Problem> {
    let n = job.rgb.len();
    let samples = job.grid.len();
    let parallel = parallel && n * samples >= PARALLEL_SAMPLES;
    let cancelled = || cancel.is_some_and(|c| c.is_cancelled());
    let chunk_rows = if parallel { CHUNK } else { n.max(1) };
    let n_chunks = n.div_ceil(chunk_rows);
    // One chunk of rows: (spectra bytes, constraint-name bytes, modelled-flag bytes, rows).
    let work = |c: usize| -> (Vec<u8>, Vec<u8>, Vec<u8>, Rows) {
        let range = c * chunk_rows..((c + 1) * chunk_rows).min(n);
        if cancelled() {
            return (Vec::new(), Vec::new(), Vec::new(), Rows::default());
        }
        match format {
            Format::Binary => {
                let mut out = Vec::with_capacity(range.len() * samples * 4);
                let r = binary_rows(served, job, range, &mut out);
                (out, Vec::new(), Vec::new(), r)
            }
            Format::Json => {
                let mut s = Vec::with_capacity(range.len() * (samples * 11 + 4));
                let mut k = Vec::with_capacity(range.len() * 6);
                let mut m = Vec::with_capacity(range.len() * 5);
                let r = json_rows(served, job, range, &mut s, &mut k, &mut m);
                (s, k, m, r)
            }
        }
    };
    let parts: Vec<JsonPart> = if parallel {
        (0..n_chunks).into_par_iter().map(work).collect()
    } else {
        (0..n_chunks).map(work).collect()
    };
    if cancelled() {
        return Err(Problem::new(
            Kind::Timeout,
            "the request was abandoned before its batch finished",
        ));
    }
    let hits = parts.iter().map(|p| p.3.hits).sum();
    let unmodelled = parts.iter().map(|p| p.3.unmodelled).sum();
    if let Some(i) = parts.iter().find_map(|p| p.3.first_unmodelled) {
        if served.model.outside_policy() == octree::model::OutsidePolicy::Error {
            return Err(Problem::new(
                Kind::InvalidValue,
                format!("rgb[{i}] lies outside the region this scene model covers (it answers such colours with an error)"),
            ));
        }
    }
    let mut chunks = Vec::with_capacity(2 * parts.len() + 3);
    match format {
        Format::Binary => chunks.extend(parts.into_iter().map(|p| Bytes::from(p.0))),
        Format::Json => {
            let wl = if job.grid.is_standard() {
                STANDARD_WAVELENGTHS_JSON.as_str()
            } else {
                &wavelengths_json(&job.grid)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::make_served;
    use octree::{FitConfig, Model};
    use std::time::Duration;

    fn limits(max_colours: usize) -> Limits {
        Limits {
            max_body_bytes: 1 << 20,
            max_colours,
            timeout: Duration::from_secs(1),
            max_concurrent: 8,
        }
    }

    fn served() -> Served {
        let model = Model::fit(
            &FitConfig {
                base_depth: 2,
                ..Default::default()
            },
            &[],
            &|_, _, _| {},
        )
        .expect("fit");
        make_served("t\"q".into(), model, true, None)
    }

    fn detail(r: Result<Job, Problem>) -> (Kind, String) {
        let p = r.expect_err("a problem");
        (p.kind, p.detail)
    }

    #[test]
    fn scene_models_say_what_they_model() {
        use octree::model::{OutsidePolicy, Scene};
        let colours = [[0.2, 0.2, 0.2], [0.21, 0.19, 0.2]];
        let l = limits(10);
        let body = br#"{"rgb": [[0.2,0.2,0.2],[0.9,0.1,0.8]], "encoding": "linear"}"#;
        for outside in [OutsidePolicy::Sigmoid, OutsidePolicy::Error] {
            let scene = Scene {
                colours: &colours,
                texels8: &[],
                keep_all_constraints: false,
                outside,
            };
            let config = FitConfig {
                base_depth: 3,
                ..Default::default()
            };
            let model = Model::fit_scene(&config, &[], &scene, &|_, _, _| {}).expect("fit");
            let served = make_served("scene".into(), model, false, None);
            let job = parse_body(body, &l).expect("valid");
            match (outside, compute(&served, &job, Format::Json, false, None)) {
                (OutsidePolicy::Sigmoid, Ok(out)) => {
                    let text: Vec<u8> = out.chunks.iter().flat_map(|c| c.to_vec()).collect();
                    let v: UpliftResponse = serde_json::from_slice(&text).expect("json");
                    assert_eq!(v.modelled, vec![true, false]);
                    assert_eq!(out.unmodelled, 1);
                }
                (OutsidePolicy::Error, Err(p)) => {
                    assert_eq!(p.kind, Kind::InvalidValue);
                    assert!(
                        p.detail.starts_with("rgb[1] lies outside the region"),
                        "{}",
                        p.detail
                    );
                }
                (policy, other) => panic!("{policy:?}: unexpected {:?}", other.map(|o| o.rows)),
            }
        }
    }

    #[test]
    fn body_errors_name_the_element() {
        let l = limits(10);
        let (k, d) = detail(parse_body(br#"{"rgb": [[0,0,0],[0.5,1.5,0]]}"#, &l));
        assert_eq!(
            (k, d.as_str()),
            (Kind::InvalidValue, "rgb[1][1] = 1.5 lies outside [0, 1]")
        );
        let (k, d) = detail(parse_body(br#"{"rgb": [[0,0]]}"#, &l));
        assert_eq!(k, Kind::InvalidValue);
        assert!(d.starts_with("rgb[0] has 2 values; expected 3"), "{d}");
        let (k, _) = detail(parse_body(br#"{"rgb": [[0,0,0]"#, &l));
        assert_eq!(k, Kind::MalformedJson);
        let (k, d) = detail(parse_body(
            br#"{"rgb": [[1,2,3.5]], "encoding": "srgb8"}"#,
            &l,
        ));
        assert_eq!(
            (k, d.as_str()),
            (
                Kind::InvalidValue,
                "rgb[0][2] = 3.5 is not an integer in 0..=255 (encoding srgb8)"
            )
        );
        let many = format!("{{\"rgb\": [{}]}}", ["[0,0,0]"; 11].join(","));
        assert_eq!(
            detail(parse_body(many.as_bytes(), &l)).0,
            Kind::TooManyColours
        );
        let job = parse_body(br#"{"rgb": [[0,128,255]], "encoding": "srgb8", "wavelengths": {"start": 400, "end": 700, "step": 10}}"#, &l)
            .expect("valid");
        assert_eq!(
            (job.rgb[0], job.encoding, job.grid.len()),
            ([0.0, 128.0, 255.0], RgbEncoding::Srgb8, 31)
        );
    }

    #[test]
    fn query_errors_name_the_channel() {
        let l = limits(10);
        let q = |rgb: &str| UpliftQuery {
            rgb: rgb.into(),
            encoding: None,
            wavelengths: None,
        };
        assert_eq!(
            detail(parse_query(q("0.1,inf,0"), &l)).1,
            "rgb[1] = inf is not a finite number"
        );
        assert!(parse_query(q("0.1,0.2,-0"), &l).is_ok(), "-0 is 0");
        assert!(parse_query(q(" 0.1, 0.2 ,0.3"), &l).is_ok());
        assert_eq!(detail(parse_query(q("1,2,3,4"), &l)).0, Kind::InvalidValue);
    }

    #[test]
    fn parallel_json_and_binary_agree_with_serial() {
        let s = served();
        let rgb: Vec<[f64; 3]> = (0..5000)
            .map(|i| {
                [
                    (i % 13) as f64 / 12.0,
                    (i % 7) as f64 / 6.0,
                    (i % 5) as f64 / 4.0,
                ]
            })
            .collect();
        let job = Job {
            rgb,
            encoding: RgbEncoding::Srgb,
            grid: WavelengthGrid::default(),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("pool");
        let par = pool
            .install(|| compute(&s, &job, Format::Json, true, None))
            .expect("json")
            .to_vec();
        let ser = compute(&s, &job, Format::Json, false, None)
            .expect("json")
            .to_vec();
        assert_eq!(par, ser);
        // The hand-written JSON has exactly the documented shape.
        let r: UpliftResponse = serde_json::from_slice(&par).expect("documented shape");
        assert_eq!(
            (
                r.model.as_str(),
                r.spectra.len(),
                r.constraints.len(),
                r.wavelengths.len()
            ),
            ("t\"q", 5000, 5000, 81)
        );
        let bin = pool
            .install(|| compute(&s, &job, Format::Binary, true, None))
            .expect("binary");
        assert_eq!(
            (bin.rows, bin.samples, bin.len()),
            (5000, 81, 5000 * 81 * 4)
        );
        let floats: Vec<f32> = bin
            .to_vec()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        for i in [0, 511, 512, 4999] {
            assert_eq!(&floats[i * 81..(i + 1) * 81], &r.spectra[i][..], "row {i}");
        }
        // A resampled grid.
        let job = Job {
            grid: WavelengthGrid::new(400.0, 700.0, 2.5).expect("grid"),
            ..job
        };
        let bin = compute(&s, &job, Format::Binary, false, None).expect("binary");
        assert_eq!(bin.len(), 5000 * 121 * 4);
        let r: UpliftResponse = serde_json::from_slice(
            &compute(&s, &job, Format::Json, false, None)
                .expect("json")
                .to_vec(),
        )
        .expect("shape");
        assert_eq!(r.wavelengths.len(), 121);
        assert_eq!(r.wavelengths[1], 402.5);
    }

    #[test]
    fn a_cancelled_batch_stops() {
        let s = served();
        let job = Job {
            rgb: vec![[0.5; 3]; 10_000],
            encoding: RgbEncoding::Linear,
            grid: WavelengthGrid::default(),
        };
        let cancel = Cancel::default();
        cancel.cancel();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool");
        let r = pool.install(|| compute(&s, &job, Format::Binary, true, Some(&cancel)));
        assert_eq!(r.err().map(|p| p.kind), Some(Kind::Timeout));
    }
}
