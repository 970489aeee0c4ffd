//! What to produce from a texture ([`TextureOptions`]) and the options checked and resolved
//! (`Plan`): the grid, the preview and heat-map illuminants, the output file names.

use crate::decode::DEFAULT_MAX_PIXELS;
use crate::error::TextureError;
use crate::preview::Relight;
use uplift_exr::ExrCompression;
use uplift_spectral::colour::{Encoding, Illuminant};
use uplift_spectral::spectrum::{Resampler, WavelengthGrid};

/// Default preview illuminants.
pub const DEFAULT_PREVIEWS: [&str; 3] = ["D65", "FL11", "A"];

/// Default resolution of the sigmoid table the heat map compares against.
pub const DEFAULT_HEATMAP_RES: usize = 32;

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
    /// Write the spectral EXR as 64 × 64 tiles with mip levels (2 × 2 box averages) instead of
    /// scan lines.
    pub tiled: bool,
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
    /// Rows per strip of the encode pass (rounded up to whole EXR blocks); `None` chooses about
    /// 96 MB of EXR samples per strip. Outputs do not depend on it.
    pub strip_rows: Option<usize>,
    /// Decode a PNG row by row (twice) instead of whole, so that memory does not grow with its
    /// size (default); outputs do not depend on it.
    pub stream: bool,
}

impl Default for TextureOptions {
    fn default() -> Self {
        TextureOptions {
            encoding: None,
            wavelengths: WavelengthGrid::default(),
            half: true,
            compression: ExrCompression::default(),
            tiled: false,
            previews: DEFAULT_PREVIEWS.iter().map(|s| s.to_string()).collect(),
            heatmap: None,
            heatmap_res: DEFAULT_HEATMAP_RES,
            spectral_exr: true,
            max_pixels: DEFAULT_MAX_PIXELS,
            durable: true,
            strip_rows: None,
            stream: true,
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

pub(crate) fn output_names(plan: &Plan, exr: bool, stem: &str) -> Vec<String> {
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

/// Options checked and resolved.
pub(crate) struct Plan {
    pub(crate) grid: WavelengthGrid,
    /// The grid's resampling taps.
    pub(crate) resampler: Resampler,
    pub(crate) previews: Vec<Relight>,
    pub(crate) heat: Option<Illuminant>,
}

pub(crate) fn plan(opts: &TextureOptions) -> Result<Plan, TextureError> {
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
        resampler: Resampler::new(&grid),
        previews,
        heat,
    })
}
