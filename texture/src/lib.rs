//! Textures: RGB(A) images → spectral OpenEXR, re-lit previews and ΔE2000 heat maps.
//!
//! The local pipeline the `uplift texture` command runs and the service's job system calls. The
//! image is handled a strip of rows at a time, so memory does not grow with the pixel count:
//!
//! 1. **decode**: the size is read from the header first and checked against
//!    [`TextureOptions::max_pixels`] before any pixel is decoded. A non-interlaced PNG is then
//!    decoded row by row on each pass; JPEG, TIFF, OpenEXR and interlaced PNGs are decoded whole
//!    ([`decode()`]: PNG 8/16-bit, TIFF, JPEG, OpenEXR half/float `R`, `G`, `B`, optional `A`).
//! 2. **distinct**: one pass over the strips builds the table of distinct colours, shared by
//!    every strip afterwards, so that all the colour work is in proportion to distinct colours.
//! 3. **uplift**: each distinct colour in parallel (rayon) into a compact table: its spectrum on
//!    the output grid (within [`SPECTRA_BUDGET_BYTES`]; beyond it spectra are computed per texel
//!    while encoding), its linear RGB, its preview colours and, on request, its ΔE2000 against
//!    the sigmoid baseline. 8-bit sRGB texels go through [`Model::uplift_srgb8`], so texels at a
//!    constraint's rounded RGB snap to its metameric family.
//! 4. **encode**: a second pass over the strips writes every output at once, each atomically
//!    ([`uplift_durable::write_atomic_with`]): the spectral EXR's blocks compressed on every core,
//!    each PNG on its own thread:
//!    - `<stem>.spectral.exr`, the Fichet–Pacanowski–Wilkie layout ([`exr_out`]), scan lines or,
//!      with [`TextureOptions::tiled`], tiles with mip levels;
//!    - `<stem>.<ILLUMINANT>.png` per preview illuminant ([`preview`]), canonical names (`F11`
//!      for `FL11`);
//!    - `<stem>.delta-e2000-<ILLUMINANT>.png` when a heat map is asked for.
//!
//! Modules:
//! - [`options`]: [`TextureOptions`] and their check ([`TextureOptions::validate`]).
//! - [`report`]: [`TextureReport`], [`Timings`], [`HeatmapReport`], [`TextureError`].
//! - [`progress`]: the progress hook ([`Progress`]: [`Stage`], fractions, ETA in an [`Update`]).
//! - [`decode`](mod@decode): image bytes → [`DecodedImage`] ([`Interleaved`] samples at their stored depth).
//! - `strips`: where strips of pixels come from (a PNG row by row, or a decoded image).
//! - [`distinct`]: distinct colours ([`Colours`]): the shared table built strip by strip, and
//!   the whole-image [`Palette`].
//! - [`pipeline`]: [`process_decoded`] and the stages.
//! - `encode`: the encode pass, every output written from each strip.
//! - [`exr_out`]: the spectral OpenEXR layout, header and blocks, and its reader.
//! - `mip`: the mip levels of the tiled EXR.
//! - [`preview`]: re-lit sRGB previews and the heat-map colour scale.
//! - [`estimate`](mod@estimate): `--dry-run`, sizes and time measured on sampled strips.
//!
//! Input encoding: integer samples (PNG, TIFF, JPEG) are sRGB-encoded and float samples
//! (OpenEXR, float TIFF) linear unless [`TextureOptions::encoding`] says otherwise. Values outside
//! `[0, 1]` (HDR or negative EXR values) and NaN are clamped (NaN → 0) and counted in
//! [`TextureReport::clamped_texels`]: a reflectance cannot exceed 1.
//!
//! Alpha passes through to every output (EXR `A`, RGBA previews and heat map).
//! [`process_texture`], [`process_file`] and [`process_bytes`] check the cancel flag between
//! stages and strips and return [`TextureError::Cancelled`], leaving no partial output behind.

pub mod decode;
mod deflate;
pub mod distinct;
mod encode;
pub mod estimate;
mod exr_blocks;
pub mod exr_out;
mod mip;
pub mod options;
pub mod pipeline;
pub mod preview;
pub mod progress;
pub mod report;
mod strips;
mod zip_block;

pub use decode::{
    decode, decode_limited, probe, DecodedImage, InputFormat, Interleaved, DEFAULT_MAX_PIXELS,
};
pub use distinct::{Colours, Palette};
pub use estimate::{estimate, Estimate};
pub use exr_out::{
    band_channel_name, parse_band_channel, read_spectral_exr, ExrCompression, SpectralTexels,
};
pub use options::{TextureOptions, DEFAULT_HEATMAP_RES, DEFAULT_PREVIEWS};
pub use pipeline::{process_decoded, SPECTRA_BUDGET_BYTES};
pub use preview::{heat_colour, Relight, HEAT_SCALE, HEAT_SCALE_MAX};
pub use progress::{Progress, Stage, Update};
pub use report::{HeatmapReport, TextureError, TextureReport, Timings};

use options::plan;
use progress::Monotone;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use uplift_model::model::Model;

/// Processes the texture file `input` into `out_dir` (created if missing).
///
/// `progress` gets the stage (`decode`, `distinct`, `uplift`, `encode`), the fractions done and
/// an estimate of the time left ([`Update`]; a `Fn(&str, f64)` closure gets the stage's name and
/// the overall fraction, 0..1, non-decreasing); `cancel` is polled between stages and strips.
pub fn process_texture(
    model: &Model,
    input: &Path,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    let name = input.display().to_string();
    process_file(model, input, &name, out_dir, opts, progress, cancel)
}

/// [`process_texture`] on a file whose own name is not the texture's (a job's upload):
/// `name_hint` is the file name used in messages and for the output names (its stem). A PNG
/// streams from the file, never read whole.
pub fn process_file(
    model: &Model,
    input: &Path,
    name_hint: &str,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    plan(opts)?;
    let t = Instant::now();
    let monotone = Monotone::new(progress);
    monotone.report(Stage::Decode, 0.0);
    if opts.stream {
        if let Some(pixels) = strips::open_png_file(input, name_hint, opts.max_pixels)? {
            let header_s = t.elapsed().as_secs_f64();
            let mut r = pipeline::process_pixels(
                model,
                &pixels,
                name_hint,
                &stem_of(name_hint),
                out_dir,
                opts,
                &monotone,
                cancel,
            )?;
            r.timings.decode_s += header_s;
            return Ok(r);
        }
    }
    let bytes = std::fs::read(input).map_err(|e| TextureError::Io {
        path: input.to_path_buf(),
        source: e,
    })?;
    let read_s = t.elapsed().as_secs_f64();
    let mut r = run_bytes(model, &bytes, name_hint, out_dir, opts, &monotone, cancel)?;
    r.timings.decode_s += read_s;
    Ok(r)
}

/// The stem of a file name, which names the outputs.
fn stem_of(name: &str) -> String {
    Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// [`process_texture`] on bytes held in memory (an upload); `name_hint` is the file name, used in
/// messages and for the output names (its stem).
pub fn process_bytes(
    model: &Model,
    bytes: &[u8],
    name_hint: &str,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    plan(opts)?;
    let monotone = Monotone::new(progress);
    run_bytes(model, bytes, name_hint, out_dir, opts, &monotone, cancel)
}

/// Opens the bytes as a strip source (a PNG streams; other formats are decoded whole) and runs
/// the pipeline on it.
fn run_bytes(
    model: &Model,
    bytes: &[u8],
    name_hint: &str,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &Monotone,
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    let t = Instant::now();
    progress.report(Stage::Decode, 0.0);
    let mut whole = None;
    let pixels = strips::open(bytes, name_hint, opts.max_pixels, opts.stream, &mut whole)?;
    let decode_s = t.elapsed().as_secs_f64();
    check_cancel(cancel)?;
    progress.report(Stage::Decode, 1.0);
    let mut r = pipeline::process_pixels(
        model,
        &pixels,
        name_hint,
        &stem_of(name_hint),
        out_dir,
        opts,
        progress,
        cancel,
    )?;
    r.timings.decode_s += decode_s;
    Ok(r)
}

pub(crate) fn check_cancel(cancel: &AtomicBool) -> Result<(), TextureError> {
    if cancel.load(Ordering::Relaxed) {
        Err(TextureError::Cancelled)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests;
