//! What a run would write and how long it would take, before doing it ([`estimate`]): the
//! pipeline is run on a few strips sampled from the texture (top, middle, bottom) into a scratch
//! directory, and the sizes and time are scaled to the full height.
//!
//! Sizes scale well (compression depends on local content, which the samples show). Time is an
//! upper estimate for textures that repeat colours across the image: uplift work follows distinct
//! colours, and a sample has proportionally more of them than the whole.

use crate::decode::{DecodedImage, Interleaved};
use crate::error::{check_cancel, TextureError};
use crate::options::TextureOptions;
use crate::pipeline::process_decoded;
use crate::strips::{self, Samples};
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;
use uplift_model::model::Model;

/// Rows per sampled strip (whole blocks of every compression).
const SAMPLE_ROWS: usize = 64;
/// Number of sampled strips.
const SAMPLES: usize = 3;

/// The estimate of one texture's run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Estimate {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Each output's file name and estimated size in bytes, in the order they are written.
    pub outputs: Vec<(String, u64)>,
    /// Estimated wall-clock seconds of the whole run on this machine as loaded now.
    pub seconds: f64,
    /// Rows the estimate was measured on.
    pub sampled_rows: u32,
}

impl Estimate {
    /// Sum of the estimated output sizes, bytes.
    pub fn total_bytes(&self) -> u64 {
        self.outputs.iter().map(|o| o.1).sum()
    }
}

/// Estimates the outputs and time of processing `bytes` (named `name_hint`) with `opts`,
/// without writing anything outside a scratch directory (removed afterwards).
pub fn estimate(
    model: &Model,
    bytes: &[u8],
    name_hint: &str,
    opts: &TextureOptions,
    cancel: &AtomicBool,
) -> Result<Estimate, TextureError> {
    opts.validate()?;
    let t = Instant::now();
    let mut whole = None;
    let pixels = strips::open(bytes, name_hint, opts.max_pixels, true, &mut whole)?;
    let info = pixels.info();
    let h = info.height as usize;
    // Sample windows: `SAMPLES` strips spread over the height (all rows of a short image).
    let starts: Vec<usize> = if h <= SAMPLES * SAMPLE_ROWS {
        vec![0]
    } else {
        (0..SAMPLES)
            .map(|k| (k * (h - SAMPLE_ROWS) / (SAMPLES - 1)) / 32 * 32)
            .collect()
    };
    let len = if starts.len() == 1 { h } else { SAMPLE_ROWS };
    let take = |y: usize| starts.iter().any(|&s| y >= s && y < s + len);
    let mut rgb = Collected::default();
    let mut alpha = info.alpha.then(Collected::default);
    let mut rows = 0usize;
    pixels.for_each_strip(1, |strip| {
        check_cancel(cancel)?;
        if take(strip.y0) {
            rgb.push(strip.rgb);
            if let (Some(a), Some(s)) = (alpha.as_mut(), strip.alpha) {
                a.push(s);
            }
            rows += 1;
        }
        Ok(())
    })?;
    let read_s = t.elapsed().as_secs_f64();
    let sample = DecodedImage {
        width: info.width,
        height: rows as u32,
        format: info.format,
        rgb: rgb.into_interleaved(),
        alpha: alpha.map(Collected::into_interleaved),
        encoding: info.encoding,
    };
    let dir = scratch_dir();
    let stem = Path::new(name_hint)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let quick = TextureOptions {
        durable: false,
        ..opts.clone()
    };
    let run = process_decoded(
        model,
        &sample,
        name_hint,
        &stem,
        &dir,
        &quick,
        &|_: &str, _: f64| {},
        cancel,
    );
    let sizes: Vec<(String, u64)> = match &run {
        Ok(r) => r
            .outputs
            .iter()
            .map(|p| {
                let name = p
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                let b = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
                (name, b)
            })
            .collect(),
        Err(_) => vec![],
    };
    let _ = std::fs::remove_dir_all(&dir);
    let report = run?;
    let scale = h as f64 / rows.max(1) as f64;
    let t = report.timings;
    // The decode pass was timed over the whole file (every row read); the rest on the sample.
    let seconds = read_s + (t.distinct_s + t.uplift_s + t.encode_s) * scale;
    Ok(Estimate {
        width: info.width,
        height: info.height,
        outputs: sizes
            .into_iter()
            .map(|(n, b)| (n, (b as f64 * scale).round() as u64))
            .collect(),
        seconds,
        sampled_rows: rows as u32,
    })
}

/// Samples gathered row by row.
#[derive(Default)]
enum Collected {
    #[default]
    Empty,
    U8(Vec<u8>),
    U16(Vec<u16>),
    F32(Vec<f32>),
}

impl Collected {
    fn push(&mut self, s: Samples) {
        match (&mut *self, s) {
            (Collected::Empty, Samples::U8(v)) => *self = Collected::U8(v.to_vec()),
            (Collected::Empty, Samples::U16(v)) => *self = Collected::U16(v.to_vec()),
            (Collected::Empty, Samples::F32(v)) => *self = Collected::F32(v.to_vec()),
            (Collected::U8(a), Samples::U8(v)) => a.extend_from_slice(v),
            (Collected::U16(a), Samples::U16(v)) => a.extend_from_slice(v),
            (Collected::F32(a), Samples::F32(v)) => a.extend_from_slice(v),
            _ => {}
        }
    }

    fn into_interleaved(self) -> Interleaved {
        match self {
            Collected::Empty => Interleaved::U8(vec![]),
            Collected::U8(v) => Interleaved::U8(v),
            Collected::U16(v) => Interleaved::U16(v),
            Collected::F32(v) => Interleaved::F32(v),
        }
    }
}

fn scratch_dir() -> std::path::PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    std::env::temp_dir().join(format!(
        "uplift-estimate-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ))
}
