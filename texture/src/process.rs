//! The entry points: a texture file or bytes in memory through the whole pipeline, with the
//! options checked first and the cancel flag polled between stages and strips.

use crate::error::{check_cancel, TextureError};
use crate::options::{plan, TextureOptions};
use crate::pipeline;
use crate::progress::{Monotone, Progress, Stage};
use crate::report::TextureReport;
use crate::strips;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use uplift_model::model::Model;

/// Processes the texture file `input` into `out_dir` (created if missing).
///
/// `progress` gets the stage (`decode`, `distinct`, `uplift`, `encode`), the fractions done and
/// an estimate of the time left ([`Update`](crate::progress::Update); a `Fn(&str, f64)` closure gets the stage's name and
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
