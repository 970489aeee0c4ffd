//! Textures: RGB(A) images → spectral OpenEXR, re-lit previews and ΔE2000 heat maps.
//!
//! The local pipeline the `uplift texture` command runs and the service's job system calls:
//!
//! 1. **decode** ([`decode()`]): PNG 8/16-bit, TIFF, JPEG, OpenEXR half/float (`R`, `G`, `B`,
//!    optional `A`). The size is read from the header first and checked against
//!    [`TextureOptions::max_pixels`] before any pixel is decoded.
//! 2. **distinct** ([`distinct`]): the distinct colours and a per-pixel index, so that all the
//!    colour work is in proportion to distinct colours, not pixels.
//! 3. **uplift**: each distinct colour in parallel (rayon) into a compact table: its spectrum on
//!    the output grid, its linear RGB, its preview colours and, on request, its ΔE2000 against
//!    the sigmoid baseline. 8-bit sRGB texels go through [`Model::uplift_srgb8`], so texels at a
//!    constraint's rounded RGB snap to its metameric family.
//! 4. **encode**: the outputs, per pixel by index, each written atomically (a temporary file in
//!    the output directory, then a rename):
//!    - `<stem>.spectral.exr`, the Fichet–Pacanowski–Wilkie layout ([`exr_out`]);
//!    - `<stem>.<ILLUMINANT>.png` per preview illuminant ([`preview`]), canonical names (`F11`
//!      for `FL11`);
//!    - `<stem>.delta-e2000-<ILLUMINANT>.png` when a heat map is asked for.
//!
//! Input encoding: integer samples (PNG, TIFF, JPEG) are sRGB-encoded and float samples
//! (OpenEXR, float TIFF) linear unless [`TextureOptions::encoding`] says otherwise. Values outside
//! `[0, 1]` (HDR or negative EXR values) and NaN are clamped (NaN → 0) and counted in
//! [`TextureReport::clamped_texels`]: a reflectance cannot exceed 1.
//!
//! Alpha passes through to every output (EXR `A`, RGBA previews and heat map).
//! [`process_texture`] and [`process_bytes`] check the cancel flag between stages and between
//! chunks of work and return [`TextureError::Cancelled`], leaving no partial output behind.

pub mod decode;
pub mod distinct;
pub mod exr_out;
pub mod preview;

pub use decode::{
    decode, decode_limited, probe, DecodedImage, InputFormat, Samples, DEFAULT_MAX_PIXELS,
};
pub use distinct::{Colours, Palette};
pub use exr_out::{
    band_channel_name, parse_band_channel, read_spectral_exr, ExrCompression, SpectralTexels,
};
pub use preview::{heat_colour, Relight, HEAT_SCALE, HEAT_SCALE_MAX};

use crate::colour::{delta_e2000, Colorimeter, Encoding, Illuminant, Lab};
use crate::model::Model;
use crate::sigmoid::SigmoidTable;
use crate::spectrum::{WavelengthGrid, N_SAMPLES};
use exr_out::{SpectraData, SpectraTable};
use rayon::prelude::*;
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Default preview illuminants.
pub const DEFAULT_PREVIEWS: [&str; 3] = ["D65", "FL11", "A"];

/// Default resolution of the sigmoid table the heat map compares against.
pub const DEFAULT_HEATMAP_RES: usize = 32;

/// Largest spectral table kept in memory; beyond it spectra are computed per pixel while the
/// EXR is written (slower, bounded memory: only for textures with tens of millions of colours).
pub const SPECTRA_BUDGET_BYTES: usize = 1 << 30;

#[cfg(test)]
thread_local! {
    /// Tests lower the budget to exercise the per-pixel path.
    static TEST_BUDGET: std::cell::Cell<Option<usize>> = const { std::cell::Cell::new(None) };
}

fn spectra_budget() -> usize {
    #[cfg(test)]
    if let Some(b) = TEST_BUDGET.with(|b| b.get()) {
        return b;
    }
    SPECTRA_BUDGET_BYTES
}

/// What to produce from a texture and how.
#[derive(Clone, Debug, PartialEq)]
pub struct TextureOptions {
    /// How input values relate to light; `None`: by sample type (integer samples of PNG, TIFF,
    /// JPEG sRGB-encoded, float samples of OpenEXR and float TIFF linear).
    pub encoding: Option<Encoding>,
    /// Wavelengths of the spectral EXR's bands (resampled linearly from the 5 nm grid).
    pub wavelengths: WavelengthGrid,
    /// Spectral and RGB channels as f16 (default) or f32.
    pub half: bool,
    /// Compression of the spectral EXR (lossless).
    pub compression: ExrCompression,
    /// Preview illuminants by name (default D65, FL11, A); empty for none.
    pub previews: Vec<String>,
    /// Illuminant of the ΔE2000 heat map against the sigmoid baseline (e.g. `Some("FL11")`).
    pub heatmap: Option<String>,
    /// Resolution of the sigmoid table fitted for the heat map (2–64; 64 takes ~10 s).
    pub heatmap_res: usize,
    /// Write the spectral EXR.
    pub spectral_exr: bool,
    /// Largest pixel count accepted (checked on the header, before decoding).
    pub max_pixels: u64,
    /// Flush every output to disk (`fsync`) before renaming it into place.
    pub durable: bool,
}

impl Default for TextureOptions {
    fn default() -> Self {
        TextureOptions {
            encoding: None,
            wavelengths: WavelengthGrid::default(),
            half: true,
            compression: ExrCompression::default(),
            previews: DEFAULT_PREVIEWS.iter().map(|s| s.to_string()).collect(),
            heatmap: None,
            heatmap_res: DEFAULT_HEATMAP_RES,
            spectral_exr: true,
            max_pixels: DEFAULT_MAX_PIXELS,
            durable: true,
        }
    }
}

impl TextureOptions {
    /// Checks the options (illuminant names, grid, limits, at least one output) without any
    /// texture: the same check every `process_*` function starts with.
    pub fn validate(&self) -> Result<(), TextureError> {
        plan(self).map(|_| ())
    }

    /// File names of the outputs for a texture stem (`wood` → `wood.spectral.exr`,
    /// `wood.D65.png`, …), in the order they are written.
    pub fn output_names(&self, stem: &str) -> Result<Vec<String>, TextureError> {
        let p = plan(self)?;
        Ok(output_names(&p, self.spectral_exr, stem))
    }
}

fn output_names(plan: &Plan, exr: bool, stem: &str) -> Vec<String> {
    let stem = if stem.is_empty() { "texture" } else { stem };
    exr.then(|| format!("{stem}.spectral.exr"))
        .into_iter()
        .chain(
            plan.previews
                .iter()
                .map(|p| format!("{stem}.{}.png", p.illuminant)),
        )
        .chain(
            plan.heat
                .iter()
                .map(|h| format!("{stem}.delta-e2000-{}.png", h.name)),
        )
        .collect()
}

/// Wall-clock seconds per stage.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Timings {
    /// Reading and decoding the file.
    pub decode_s: f64,
    /// Finding distinct colours and indexing pixels.
    pub distinct_s: f64,
    /// Uplifting distinct colours (and their previews, heat-map values; the sigmoid fit).
    pub uplift_s: f64,
    /// Writing all outputs.
    pub encode_s: f64,
}

/// Figures of the ΔE2000 heat map.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct HeatmapReport {
    /// Canonical illuminant name.
    pub illuminant: String,
    /// Resolution of the sigmoid table compared against.
    pub sigmoid_res: usize,
    /// Mean ΔE2000 over texels.
    pub mean: f64,
    /// Largest ΔE2000 over texels.
    pub max: f64,
    /// How values map to colours.
    pub scale: String,
    /// ΔE2000 shown as white (and above).
    pub scale_max: f64,
}

/// What processing a texture did.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TextureReport {
    /// The input's name (path or upload name).
    pub input: String,
    /// Container format.
    pub format: InputFormat,
    /// Bits per stored sample (8, 16 or 32).
    pub bits: u32,
    /// Encoding the values were read with.
    pub encoding: Encoding,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixel count.
    pub pixels: u64,
    /// Whether the input had alpha (passed through).
    pub alpha: bool,
    /// Number of distinct RGB values.
    pub distinct_colours: usize,
    /// Texels that fell into a constraint's leaf (or snapped to its family).
    pub constrained_texels: u64,
    /// Texels with values outside `[0, 1]` or NaN, clamped before uplifting.
    pub clamped_texels: u64,
    /// Files written, in order.
    pub outputs: Vec<PathBuf>,
    /// Heat-map figures, when one was made.
    pub heatmap: Option<HeatmapReport>,
    /// Time per stage.
    pub timings: Timings,
}

/// Why a texture could not be processed.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    /// The bytes are not a readable image (truncated, corrupt, empty).
    #[error("{name}: cannot decode: {message}")]
    Decode {
        /// Input name.
        name: String,
        /// What went wrong.
        message: String,
    },
    /// A format, or a feature of a format, this pipeline does not read.
    #[error("{name}: unsupported: {message}")]
    Unsupported {
        /// Input name.
        name: String,
        /// What is not supported.
        message: String,
    },
    /// Larger than the pixel limit.
    #[error("{name}: too large: {message}")]
    TooLarge {
        /// Input name.
        name: String,
        /// Size and limit.
        message: String,
    },
    /// Reading the input or writing an output failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// An encoder refused the data (not an I/O failure).
    #[error("{}: cannot encode: {message}", path.display())]
    Encode {
        /// The output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// An option is invalid (unknown illuminant, bad grid, nothing to write…).
    #[error("invalid option: {0}")]
    BadOption(String),
    /// The cancel flag was raised.
    #[error("cancelled")]
    Cancelled,
}

impl TextureError {
    /// True for errors caused by the input or the options (a client error), false for I/O and
    /// encoder failures and cancellation.
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            TextureError::Decode { .. }
                | TextureError::Unsupported { .. }
                | TextureError::TooLarge { .. }
                | TextureError::BadOption(_)
        )
    }
}

impl From<distinct::Cancelled> for TextureError {
    fn from(_: distinct::Cancelled) -> Self {
        TextureError::Cancelled
    }
}

/// Options checked and resolved.
struct Plan {
    grid: WavelengthGrid,
    previews: Vec<Relight>,
    heat: Option<Illuminant>,
}

fn plan(opts: &TextureOptions) -> Result<Plan, TextureError> {
    let g = opts.wavelengths;
    let grid = WavelengthGrid::new(g.start, g.end, g.step)
        .map_err(|e| TextureError::BadOption(e.to_string()))?;
    let mut previews: Vec<Relight> = vec![];
    for name in &opts.previews {
        let ill =
            Illuminant::by_name(name.trim()).map_err(|e| TextureError::BadOption(e.to_string()))?;
        if !previews.iter().any(|p| p.illuminant == ill.name) {
            previews.push(Relight::new(&ill));
        }
    }
    let heat = match &opts.heatmap {
        Some(n) => Some(
            Illuminant::by_name(n.trim()).map_err(|e| TextureError::BadOption(e.to_string()))?,
        ),
        None => None,
    };
    if heat.is_some() && !(2..=64).contains(&opts.heatmap_res) {
        return Err(TextureError::BadOption(format!(
            "heat-map sigmoid resolution {} is not in 2..=64",
            opts.heatmap_res
        )));
    }
    if opts.max_pixels == 0 || opts.max_pixels > u32::MAX as u64 {
        return Err(TextureError::BadOption(format!(
            "max pixels {} is not in 1..=2^32-1",
            opts.max_pixels
        )));
    }
    if !opts.spectral_exr && previews.is_empty() && heat.is_none() {
        return Err(TextureError::BadOption(
            "nothing to write: no spectral EXR, previews nor heat map".into(),
        ));
    }
    Ok(Plan {
        grid,
        previews,
        heat,
    })
}

/// Processes the texture file `input` into `out_dir` (created if missing).
///
/// `progress(stage, fraction)` is called with the stage (`decode`, `distinct`, `uplift`,
/// `encode`) and the overall fraction done (0..1, non-decreasing); `cancel` is polled between
/// stages and chunks.
pub fn process_texture(
    model: &Model,
    input: &Path,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &(dyn Fn(&str, f64) + Sync),
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    plan(opts)?;
    let t = Instant::now();
    progress("decode", 0.0);
    let bytes = std::fs::read(input).map_err(|e| TextureError::Io {
        path: input.to_path_buf(),
        source: e,
    })?;
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let read_s = t.elapsed().as_secs_f64();
    let mut r = process_named(
        model,
        &bytes,
        &input.display().to_string(),
        &stem,
        out_dir,
        opts,
        progress,
        cancel,
    )?;
    r.timings.decode_s += read_s;
    Ok(r)
}

/// [`process_texture`] on bytes held in memory (an upload); `name_hint` is the file name, used in
/// messages and for the output names (its stem).
pub fn process_bytes(
    model: &Model,
    bytes: &[u8],
    name_hint: &str,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &(dyn Fn(&str, f64) + Sync),
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    let stem = Path::new(name_hint)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    process_named(
        model, bytes, name_hint, &stem, out_dir, opts, progress, cancel,
    )
}

#[allow(clippy::too_many_arguments)]
fn process_named(
    model: &Model,
    bytes: &[u8],
    name: &str,
    stem: &str,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &(dyn Fn(&str, f64) + Sync),
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    plan(opts)?;
    let t = Instant::now();
    progress("decode", 0.0);
    let image = decode_limited(bytes, name, opts.max_pixels)?;
    let decode_s = t.elapsed().as_secs_f64();
    check_cancel(cancel)?;
    progress("decode", 0.1);
    let mut r = process_decoded(model, &image, name, stem, out_dir, opts, progress, cancel)?;
    r.timings.decode_s = decode_s;
    Ok(r)
}

fn check_cancel(cancel: &AtomicBool) -> Result<(), TextureError> {
    if cancel.load(Ordering::Relaxed) {
        Err(TextureError::Cancelled)
    } else {
        Ok(())
    }
}

/// Per distinct colour: what the outputs need besides the spectrum.
#[derive(Clone, Copy, Default)]
struct Derived {
    /// Linear RGB (clamped) for the EXR's R, G, B.
    rgb: [f32; 3],
    /// Bit 0: constrained; bit 1: clamped.
    flags: u8,
    /// ΔE2000 against the sigmoid under the heat-map illuminant.
    heat: f32,
}

const CONSTRAINED: u8 = 1;
const CLAMPED: u8 = 2;

/// Linear RGB in `[0, 1]` of distinct colour `i`, and whether it had to be clamped.
fn linear_of(colours: &Colours, i: usize, enc: Encoding) -> ([f64; 3], bool) {
    let unit: [f64; 3] = match colours {
        Colours::U8(c) => c[i].map(|v| v as f64 / 255.0),
        Colours::U16(c) => c[i].map(|v| v as f64 / 65535.0),
        Colours::F32(c) => c[i].map(|v| v as f64),
    };
    let mut clamped = false;
    let lin = unit.map(|v| {
        let x = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
        if x != v {
            clamped = true;
        }
        enc.to_linear(x).clamp(0.0, 1.0)
    });
    (lin, clamped)
}

/// Pipes a sub-range of the overall progress to a stage.
fn sub<'a>(
    progress: &'a (dyn Fn(&str, f64) + Sync),
    stage: &'a str,
    from: f64,
    to: f64,
) -> impl Fn(f64) + Sync + 'a {
    move |f: f64| progress(stage, from + (to - from) * f.clamp(0.0, 1.0))
}

/// Runs distinct → uplift → encode on a decoded image; `name` is used in messages and reports,
/// `stem` for the output file names (empty → `texture`). The report's decode time is 0.
#[allow(clippy::too_many_arguments)]
pub fn process_decoded(
    model: &Model,
    image: &DecodedImage,
    name: &str,
    stem: &str,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &(dyn Fn(&str, f64) + Sync),
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    let plan = plan(opts)?;
    let stem = if stem.is_empty() { "texture" } else { stem };
    // Workers report from several threads: forward only non-decreasing fractions, one at a time.
    let last = std::sync::Mutex::new(f64::NEG_INFINITY);
    let monotone = |stage: &str, f: f64| {
        if let Ok(mut l) = last.lock() {
            if f >= *l {
                *l = f;
                progress(stage, f);
            }
        }
    };
    let progress: &(dyn Fn(&str, f64) + Sync) = &monotone;
    decode::check_size(name, image.width, image.height, opts.max_pixels)?;
    let n_pixels = image.pixels() as usize;
    if image.rgb.len() != 3 * n_pixels || image.alpha.as_ref().is_some_and(|a| a.len() != n_pixels)
    {
        return Err(TextureError::Decode {
            name: name.into(),
            message: "sample count does not match the size".into(),
        });
    }
    let enc = opts.encoding.unwrap_or(image.encoding);
    let mut timings = Timings::default();

    // Distinct colours.
    let t = Instant::now();
    progress("distinct", 0.1);
    let palette = distinct::distinct(&image.rgb, &sub(progress, "distinct", 0.1, 0.2), cancel)?;
    timings.distinct_s = t.elapsed().as_secs_f64();
    check_cancel(cancel)?;

    // Uplift.
    let t = Instant::now();
    progress("uplift", 0.2);
    let sigmoid = match &plan.heat {
        Some(_) => {
            let s = SigmoidTable::fit(model.space(), opts.heatmap_res);
            check_cancel(cancel)?;
            Some(s)
        }
        None => None,
    };
    let judge = plan.heat.as_ref().map(Colorimeter::new);
    let n = palette.colours.len();
    let bands = plan.grid.len();
    let store = opts.spectral_exr
        && n.saturating_mul(bands)
            .saturating_mul(if opts.half { 2 } else { 4 })
            <= spectra_budget();
    let layers = plan.previews.len() + plan.heat.is_some() as usize;
    let colours = &palette.colours;
    let spectrum_of =
        |i: usize, out: &mut [f32; N_SAMPLES]| -> (crate::model::Hit, [f64; 3], bool) {
            let (lin, clamped) = linear_of(colours, i, enc);
            let hit = match (colours, enc) {
                (Colours::U8(c), Encoding::Srgb) => model.uplift_srgb8(c[i], out),
                _ => model.uplift(lin, out),
            };
            (hit, lin, clamped)
        };
    let mut derived = vec![Derived::default(); n];
    let mut looks = vec![[0u8; 3]; n * layers.max(1)];
    let mut data = match (store, opts.half) {
        (true, true) => SpectraData::F16(vec![0u16; n * bands]),
        (true, false) => SpectraData::F32(vec![0f32; n * bands]),
        (false, _) => SpectraData::OnTheFly,
    };
    const C: usize = 4096;
    let chunks = n.div_ceil(C);
    let done = AtomicUsize::new(0);
    let up = sub(progress, "uplift", 0.2, 0.5);
    {
        enum Rows<'a> {
            F16(&'a mut [u16]),
            F32(&'a mut [f32]),
            None,
        }
        let rows: Vec<Rows> = match &mut data {
            SpectraData::F16(v) => v.chunks_mut(C * bands).map(Rows::F16).collect(),
            SpectraData::F32(v) => v.chunks_mut(C * bands).map(Rows::F32).collect(),
            SpectraData::OnTheFly => (0..chunks).map(|_| Rows::None).collect(),
        };
        derived
            .par_chunks_mut(C)
            .zip(looks.par_chunks_mut(C * layers.max(1)))
            .zip(rows.into_par_iter())
            .enumerate()
            .for_each(|(ci, ((der, look), mut rows))| {
                if cancel.load(Ordering::Relaxed) {
                    return;
                }
                let mut s = [0f32; N_SAMPLES];
                let mut s64 = [0f64; N_SAMPLES];
                let mut sig = [0f32; N_SAMPLES];
                let mut res: Vec<f32> = Vec::with_capacity(bands);
                for (j, d) in der.iter_mut().enumerate() {
                    let i = ci * C + j;
                    let (hit, lin, clamped) = spectrum_of(i, &mut s);
                    d.rgb = lin.map(|v| v as f32);
                    d.flags =
                        (hit.constraint.is_some() as u8 * CONSTRAINED) | (clamped as u8 * CLAMPED);
                    for (p, r) in plan.previews.iter().enumerate() {
                        look[j * layers + p] = r.srgb8(&s);
                    }
                    if let (Some(sg), Some(judge)) = (&sigmoid, &judge) {
                        sg.eval_into(lin, &mut sig);
                        for (a, &b) in s64.iter_mut().zip(&s) {
                            *a = b as f64;
                        }
                        let lab_m = judge.lab(&s64);
                        for (a, &b) in s64.iter_mut().zip(&sig) {
                            *a = b as f64;
                        }
                        let lab_s: Lab = judge.lab(&s64);
                        let de = delta_e2000(lab_m, lab_s);
                        d.heat = de as f32;
                        look[j * layers + layers - 1] = heat_colour(de);
                    }
                    match &mut rows {
                        Rows::None => {}
                        Rows::F16(out) => {
                            res.clear();
                            plan.grid.resample_into(&s, &mut res);
                            for (o, &v) in out[j * bands..(j + 1) * bands].iter_mut().zip(&res) {
                                *o = exr::prelude::f16::from_f32(v).to_bits();
                            }
                        }
                        Rows::F32(out) => {
                            res.clear();
                            plan.grid.resample_into(&s, &mut res);
                            out[j * bands..(j + 1) * bands].copy_from_slice(&res);
                        }
                    }
                }
                let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                up(k as f64 / chunks.max(1) as f64);
            });
    }
    check_cancel(cancel)?;
    let index = &palette.index;
    let (constrained, clamped, heat_sum, heat_max) = index
        .par_chunks(1 << 16)
        .map(|ch| {
            let mut acc = (0u64, 0u64, 0f64, 0f64);
            for &i in ch {
                let d = &derived[i as usize];
                acc.0 += (d.flags & CONSTRAINED != 0) as u64;
                acc.1 += (d.flags & CLAMPED != 0) as u64;
                acc.2 += d.heat as f64;
                acc.3 = acc.3.max(d.heat as f64);
            }
            acc
        })
        .reduce(
            || (0, 0, 0.0, 0.0),
            |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3.max(b.3)),
        );
    timings.uplift_s = t.elapsed().as_secs_f64();
    check_cancel(cancel)?;

    // Encode.
    let t = Instant::now();
    progress("encode", 0.5);
    std::fs::create_dir_all(out_dir).map_err(|e| TextureError::Io {
        path: out_dir.to_path_buf(),
        source: e,
    })?;
    let mut outputs = vec![];
    let pngs = layers;
    let exr_share = if opts.spectral_exr {
        if pngs == 0 {
            1.0
        } else {
            0.8
        }
    } else {
        0.0
    };
    let png_share = if pngs == 0 {
        0.0
    } else {
        (1.0 - exr_share) / pngs as f64
    };
    let (w, h) = (image.width as usize, image.height as usize);
    if opts.spectral_exr {
        let path = out_dir.join(format!("{stem}.spectral.exr"));
        let space = model.space();
        let white = space.d65.white();
        let sum = white.x + white.y + white.z;
        let p = space.gamut.primaries();
        let table = SpectraTable {
            grid: plan.grid,
            data,
        };
        let uplift = |c: u32, out: &mut [f32; N_SAMPLES]| {
            spectrum_of(c as usize, out);
        };
        let input = exr_out::ExrInput {
            width: w,
            height: h,
            index,
            rgb: &derived.iter().map(|d| d.rgb).collect::<Vec<_>>(),
            alpha: image.alpha.as_ref(),
            spectra: &table,
            wavelengths: &plan.grid.wavelengths(),
            half: opts.half,
            compression: opts.compression,
            chromaticities: [p[0], p[1], p[2], [white.x / sum, white.y / sum]],
            uplift: &uplift,
        };
        let f = sub(progress, "encode", 0.5, 0.5 + 0.5 * exr_share);
        write_atomic(&path, opts.durable, |file| {
            let mut bw = BufWriter::with_capacity(1 << 20, file);
            exr_out::write_spectral_exr(&mut bw, &input, &path, &f, cancel)?;
            bw.flush().map_err(|e| TextureError::Io {
                path: path.clone(),
                source: e,
            })?;
            bw.into_inner().map_err(|e| TextureError::Io {
                path: path.clone(),
                source: e.into_error(),
            })
        })?;
        outputs.push(path);
    }
    let names = output_names(&plan, false, stem);
    for (layer, file_name) in names.iter().enumerate() {
        check_cancel(cancel)?;
        let path = out_dir.join(file_name);
        let ch = if image.alpha.is_some() { 4 } else { 3 };
        let mut buf = vec![0u8; w * h * ch];
        buf.par_chunks_mut(w * ch).enumerate().for_each(|(y, row)| {
            for (x, px) in row.chunks_exact_mut(ch).enumerate() {
                let p = y * w + x;
                let c = index[p] as usize;
                px[..3].copy_from_slice(&looks[c * layers + layer]);
                if let Some(a) = &image.alpha {
                    px[3] = a.to_u8(p);
                }
            }
        });
        write_atomic(&path, opts.durable, |file| {
            write_png(file, &path, &buf, image.width, image.height, ch)
        })?;
        outputs.push(path);
        let start = 0.5 + 0.5 * (exr_share + png_share * (layer + 1) as f64);
        progress("encode", start.min(1.0));
    }
    timings.encode_s = t.elapsed().as_secs_f64();
    progress("encode", 1.0);

    let heatmap = plan.heat.as_ref().map(|h| HeatmapReport {
        illuminant: h.name.to_string(),
        sigmoid_res: opts.heatmap_res,
        mean: heat_sum / n_pixels.max(1) as f64,
        max: heat_max,
        scale: HEAT_SCALE.to_string(),
        scale_max: HEAT_SCALE_MAX,
    });
    Ok(TextureReport {
        input: name.to_string(),
        format: image.format,
        bits: image.rgb.bits(),
        encoding: enc,
        width: image.width,
        height: image.height,
        pixels: image.pixels(),
        alpha: image.alpha.is_some(),
        distinct_colours: n,
        constrained_texels: constrained,
        clamped_texels: clamped,
        outputs,
        heatmap,
        timings,
    })
}

fn write_png(
    file: File,
    path: &Path,
    buf: &[u8],
    w: u32,
    h: u32,
    ch: usize,
) -> Result<File, TextureError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut bw = BufWriter::with_capacity(1 << 20, file);
    let colour = if ch == 4 {
        image::ExtendedColorType::Rgba8
    } else {
        image::ExtendedColorType::Rgb8
    };
    PngEncoder::new_with_quality(&mut bw, CompressionType::Fast, FilterType::Adaptive)
        .write_image(buf, w, h, colour)
        .map_err(|e| match e {
            image::ImageError::IoError(io) => TextureError::Io {
                path: path.to_path_buf(),
                source: io,
            },
            other => TextureError::Encode {
                path: path.to_path_buf(),
                message: other.to_string(),
            },
        })?;
    bw.into_inner().map_err(|e| TextureError::Io {
        path: path.to_path_buf(),
        source: e.into_error(),
    })
}

/// Writes `dest` atomically: `write` fills a new temporary file next to it (hidden, unique),
/// which is flushed (and with `durable`, synced) and renamed onto `dest`. On any error, or a
/// panic, the temporary file is removed and `dest` is untouched.
pub fn write_atomic(
    dest: &Path,
    durable: bool,
    write: impl FnOnce(File) -> Result<File, TextureError>,
) -> Result<(), TextureError> {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let io = |path: &Path, e: std::io::Error| TextureError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let dir = dest
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let file_name = dest
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let tmp = dir.join(format!(
        ".{file_name}.{}.{}.tmp",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    struct Guard<'a>(&'a Path, bool);
    impl Drop for Guard<'_> {
        fn drop(&mut self) {
            if !self.1 {
                let _ = std::fs::remove_file(self.0);
            }
        }
    }
    let file = File::options()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| io(&tmp, e))?;
    let mut guard = Guard(&tmp, false);
    let file = write(file)?;
    if durable {
        file.sync_all().map_err(|e| io(&tmp, e))?;
    }
    drop(file);
    std::fs::rename(&tmp, dest).map_err(|e| io(dest, e))?;
    guard.1 = true;
    if durable {
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
