//! The options of a job as stored with it, and the pipeline options they give.

use serde::{Deserialize, Serialize};
use uplift_spectral::colour::Encoding;
use uplift_spectral::spectrum::WavelengthGrid;
use uplift_texture::TextureOptions;

/// The options of a job as stored with it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct JobParams {
    /// `srgb` or `linear`; `None`: by the input's sample type.
    pub encoding: Option<String>,
    /// Bands of the spectral EXR: start, end, step (nm).
    pub wavelengths: [f64; 3],
    /// f16 (true) or f32 channels.
    pub half: bool,
    /// Write the spectral EXR.
    pub exr: bool,
    /// Preview illuminants (empty: none).
    pub previews: Vec<String>,
    /// Heat-map illuminant, when asked for.
    pub heatmap: Option<String>,
    /// Spectral EXR compression (`None`: the pipeline's default).
    #[serde(default)]
    pub compression: Option<String>,
    /// A tiled spectral EXR with mip levels.
    #[serde(default)]
    pub tiled: bool,
}

impl JobParams {
    /// The pipeline options.
    pub fn options(&self, max_pixels: u64) -> Result<TextureOptions, String> {
        let encoding = match &self.encoding {
            None => None,
            Some(e) => Some(
                Encoding::parse(e)
                    .ok_or_else(|| format!("encoding {e:?} is neither srgb nor linear"))?,
            ),
        };
        let [s, e, st] = self.wavelengths;
        let wavelengths = WavelengthGrid::new(s, e, st)
            .map_err(|err| format!("wavelengths {s}:{e}:{st}: {err}"))?;
        let defaults = TextureOptions::default();
        let compression = match &self.compression {
            None => defaults.compression,
            Some(c) => uplift_texture::ExrCompression::parse(c)
                .ok_or_else(|| format!("compression {c:?} is not piz, zip, zips, rle or none"))?,
        };
        let opts = TextureOptions {
            encoding,
            wavelengths,
            compression,
            tiled: self.tiled,
            half: self.half,
            previews: self.previews.clone(),
            heatmap: self.heatmap.clone(),
            spectral_exr: self.exr,
            max_pixels,
            durable: true,
            ..defaults
        };
        opts.validate().map_err(|e| e.to_string())?;
        Ok(opts)
    }
}
