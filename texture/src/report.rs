//! What processing a texture did ([`TextureReport`], [`Timings`], [`HeatmapReport`]).

use crate::decode::InputFormat;
use serde::Serialize;
use std::path::PathBuf;
use uplift_spectral::colour::Encoding;

/// Wall-clock seconds per stage.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Timings {
    /// Reading and decoding the file (for a streamed PNG: its first pass; the second runs
    /// during encoding, overlapped with it, and counts there).
    pub decode_s: f64,
    /// Finding distinct colours and indexing pixels.
    pub distinct_s: f64,
    /// Uplifting distinct colours (and their previews, heat-map values; the sigmoid fit).
    pub uplift_s: f64,
    /// Writing all outputs (all at once; for a streamed PNG, with its second decoding pass).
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
