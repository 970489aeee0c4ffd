//! The spectral OpenEXR: the layout of Fichet, Pacanowski and Wilkie ("An OpenEXR Layout for
//! Spectral Images", JCGT 10(3), 2021).
//!
//! One single-part scan-line image with
//! - a reflective, non-polarised band per wavelength, named `T.<λ>nm` with the wavelength
//!   written with six decimals and a comma as the decimal separator (`T.550,000000nm`), as the
//!   layout and its reference implementation name it (`M00.` is the first Mueller-matrix element of
//!   polarised data; files this project wrote that way before are still read);
//! - plain `R`, `G`, `B` (linear, in the model's RGB space, whose primaries and white are in the
//!   standard `chromaticities` attribute) so that ordinary viewers show the texture, and `A` when
//!   the input has alpha;
//! - the header attribute `spectralLayoutVersion = "1.0"`. The layout's `emissiveUnits` and
//!   `polarisationHandedness` apply to emissive and polarised images only and are not written.
//!
//! The file is streamed block by block from the per-colour tables and each strip's per-pixel
//! index (it is never held in memory whole: 4096² texels × 81 half-float bands alone are 2.7 GB);
//! the encode pass generates and compresses the blocks of a strip in parallel and writes them in
//! order.

use crate::mip;
use crate::strips::Samples;
use crate::TextureError;
use exr::math::RoundingMode;
use exr::meta::attribute::{
    ChannelDescription, Chromaticities, LevelMode, SampleType, Text, TileDescription,
};
use exr::meta::header::Header;
use exr::meta::BlockDescription;
use exr::prelude::{AttributeValue, LineOrder, Vec2};
use serde::{Deserialize, Serialize};
use std::path::Path;
use uplift_spectral::spectrum::{Resampler, N_SAMPLES};

/// Prefix of a reflective, non-polarised band in the layout.
pub const REFLECTIVE_PREFIX: &str = "T";

/// Value of the `spectralLayoutVersion` header attribute.
pub const LAYOUT_VERSION: &str = "1.0";

/// Channel name of the reflective band at `lambda` nm: `T.550,000000nm`.
pub fn band_channel_name(lambda: f64) -> String {
    let number = format!("{lambda:.6}").replace('.', ",");
    format!("{REFLECTIVE_PREFIX}.{number}nm")
}

/// Wavelength in nm of a reflective band channel (`T.550,000000nm`; also `M00.550,000000nm`, as
/// this project wrote it before), or `None` for other channels.
pub fn parse_band_channel(name: &str) -> Option<f64> {
    let rest = name
        .strip_prefix("T.")
        .or_else(|| name.strip_prefix("M00."))?;
    let number = rest.strip_suffix("nm")?;
    if number.is_empty()
        || !number
            .chars()
            .all(|c| c.is_ascii_digit() || c == ',' || c == '.')
    {
        return None;
    }
    let v: f64 = number.replace(',', ".").parse().ok()?;
    v.is_finite().then_some(v)
}

/// Compression of the spectral OpenEXR (all lossless).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ExrCompression {
    /// No compression: the largest files, the fastest to write.
    None,
    /// Run-length encoding.
    Rle,
    /// zlib per scan line (`ZIPS`), compressed here as `Zip` is (files about 2% larger).
    Zips,
    /// zlib per 16 scan lines (`ZIP`), the common default of OpenEXR tools and the default here:
    /// compressed with this crate's literal-only deflate, it takes about 0.6× the CPU time of PIZ
    /// on noisy 81-band textures for a file about 3% larger (the README's texture table).
    #[default]
    Zip,
    /// Wavelet + Huffman per 32 scan lines (`PIZ`, by the `exr` crate): the smallest files.
    Piz,
}

impl ExrCompression {
    /// Parses `none`, `rle`, `zips`, `zip` or `piz`.
    pub fn parse(text: &str) -> Option<ExrCompression> {
        match text.to_ascii_lowercase().as_str() {
            "none" | "uncompressed" => Some(ExrCompression::None),
            "rle" => Some(ExrCompression::Rle),
            "zips" | "zip1" => Some(ExrCompression::Zips),
            "zip" | "zip16" => Some(ExrCompression::Zip),
            "piz" => Some(ExrCompression::Piz),
            _ => None,
        }
    }

    pub(crate) fn exr(self) -> exr::compression::Compression {
        use exr::compression::Compression as C;
        match self {
            ExrCompression::None => C::Uncompressed,
            ExrCompression::Rle => C::RLE,
            ExrCompression::Zips => C::ZIP1,
            ExrCompression::Zip => C::ZIP16,
            ExrCompression::Piz => C::PIZ,
        }
    }
}

/// Where one channel's samples come from.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Source {
    Alpha,
    Rgb(usize),
    Band(usize),
}

/// What the writer needs per colour, for the whole image.
pub(crate) struct ExrSpec<'a> {
    pub width: usize,
    pub height: usize,
    /// Linear RGB per colour.
    pub rgb: &'a [[f32; 3]],
    /// Whether the image has alpha (an `A` channel).
    pub alpha: bool,
    /// Spectral bands per colour.
    pub spectra: &'a SpectraTable,
    /// Wavelengths of the bands, nm.
    pub wavelengths: &'a [f64],
    /// f16 (true) or f32 samples.
    pub half: bool,
    pub compression: ExrCompression,
    /// Tiles of [`mip::TILE`]² with mip levels instead of scan lines.
    pub tiled: bool,
    /// Chromaticities (red, green, blue, white xy) of the RGB channels.
    pub chromaticities: [[f64; 2]; 4],
    /// Computes a standard-grid spectrum for a colour when the table holds none.
    pub uplift: &'a (dyn Fn(u32, &mut [f32; N_SAMPLES]) + Sync),
}

/// What the writer needs per pixel, for the rows of one strip.
#[derive(Clone, Copy)]
pub(crate) struct StripRef<'a> {
    /// First row of the strip.
    pub y0: usize,
    /// Colour index per pixel of the strip.
    pub index: &'a [u32],
    /// Alpha per pixel of the strip, if any.
    pub alpha: Option<Samples<'a>>,
}

impl ExrSpec<'_> {
    /// Bytes per sample: 2 (half) or 4 (float).
    pub(crate) fn bytes_per_sample(&self) -> usize {
        if self.half {
            2
        } else {
            4
        }
    }

    /// Rows per compressed block: the tile side, or the scan lines per block of the compression.
    pub(crate) fn block_lines(&self) -> usize {
        if self.tiled {
            mip::TILE
        } else {
            self.compression.exr().scan_lines_per_block()
        }
    }

    /// Channels per pixel (R, G, B, optional A, the bands).
    pub(crate) fn channels(&self) -> usize {
        3 + self.alpha as usize + self.wavelengths.len()
    }

    /// The header of the spectral image and, per channel in header order, where it comes from.
    pub(crate) fn header(&self, path: &Path) -> Result<(Header, Vec<Source>), TextureError> {
        let sample_type = if self.half {
            SampleType::F16
        } else {
            SampleType::F32
        };
        let mut chans: Vec<(String, Source)> = vec![
            ("R".into(), Source::Rgb(0)),
            ("G".into(), Source::Rgb(1)),
            ("B".into(), Source::Rgb(2)),
        ];
        if self.alpha {
            chans.push(("A".into(), Source::Alpha));
        }
        for (k, &l) in self.wavelengths.iter().enumerate() {
            chans.push((band_channel_name(l), Source::Band(k)));
        }
        chans.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
        let mut list = exr::prelude::SmallVec::<[ChannelDescription; 5]>::new();
        for (name, src) in &chans {
            let text = Text::new_or_none(name).ok_or_else(|| TextureError::Encode {
                path: path.to_path_buf(),
                message: format!("channel name {name:?}"),
            })?;
            // Alpha is quantised linearly, colour and reflectance perceptually (lossless here).
            list.push(ChannelDescription::new(
                text,
                sample_type,
                matches!(src, Source::Alpha),
            ));
        }
        // Tiles of every level are written as they complete, levels interleaved.
        let (blocks, order) = if self.tiled {
            let tiles = TileDescription {
                tile_size: Vec2(mip::TILE, mip::TILE),
                level_mode: LevelMode::MipMap,
                rounding_mode: RoundingMode::Down,
            };
            (BlockDescription::Tiles(tiles), LineOrder::Unspecified)
        } else {
            (BlockDescription::ScanLines, LineOrder::Increasing)
        };
        let mut header = Header::new(Text::from("spectral"), Vec2(self.width, self.height), list)
            .with_encoding(self.compression.exr(), blocks, order);
        header.own_attributes.layer_name = None;
        header.own_attributes.software_name = Some(Text::from("uplift (texture)"));
        header.own_attributes.other.insert(
            Text::from("spectralLayoutVersion"),
            AttributeValue::Text(Text::from(LAYOUT_VERSION)),
        );
        let c = self.chromaticities.map(|p| Vec2(p[0] as f32, p[1] as f32));
        header.shared_attributes.chromaticities = Some(Chromaticities {
            red: c[0],
            green: c[1],
            blue: c[2],
            white: c[3],
        });
        Ok((header, chans.iter().map(|c| c.1).collect()))
    }
}

/// An `exr` error as a [`TextureError`] about `path`.
pub(crate) fn exr_error(path: &Path, e: exr::error::Error) -> TextureError {
    match e {
        exr::error::Error::Io(io) => TextureError::Io {
            path: path.to_path_buf(),
            source: io,
        },
        other => TextureError::Encode {
            path: path.to_path_buf(),
            message: other.to_string(),
        },
    }
}

/// The per-colour spectral bands on the output grid.
pub(crate) struct SpectraTable {
    /// Resamples onto the output grid (used when spectra are computed on the fly).
    pub resampler: Resampler,
    /// The bands, `resampler.len()` per colour.
    pub data: SpectraData,
}

/// Storage of the per-colour spectral bands.
pub(crate) enum SpectraData {
    /// Half floats, as bits.
    F16(Vec<u16>),
    /// Floats.
    F32(Vec<f32>),
    /// Not stored (the table would exceed the memory budget): computed per pixel when writing.
    OnTheFly,
}

/// A spectral image as read back: width, height, band wavelengths (nm), one spectrum per texel
/// (row-major).
pub type SpectralTexels = (u32, u32, Vec<f64>, Vec<Vec<f32>>);

/// Reads a spectral OpenEXR written in this layout: `(width, height, wavelengths in nm, one
/// spectrum per texel in row-major order)`. Bands are the `T.<λ>nm` channels (the earlier
/// `M00.<λ>nm` spelling is accepted too), sorted by wavelength; other channels are ignored.
pub fn read_spectral_exr(path: &Path) -> Result<SpectralTexels, TextureError> {
    use exr::prelude::*;
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| TextureError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let decode_err = |m: String| TextureError::Decode {
        name: name.clone(),
        message: m,
    };
    let read = std::panic::catch_unwind(|| {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(&bytes))
    });
    let image = match read {
        Ok(Ok(i)) => i,
        Ok(Err(e)) => return Err(decode_err(e.to_string())),
        Err(_) => {
            return Err(decode_err(
                "OpenEXR decoder failed on malformed data".into(),
            ))
        }
    };
    let layer = image.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let mut bands: Vec<(f64, &FlatSamples)> = layer
        .channel_data
        .list
        .iter()
        .filter_map(|c| parse_band_channel(&c.name.to_string()).map(|l| (l, &c.sample_data)))
        .collect();
    if bands.is_empty() {
        return Err(TextureError::Unsupported {
            name,
            message: "no reflective spectral channels (T.<λ>nm) in this OpenEXR".into(),
        });
    }
    bands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = w * h;
    let mut spectra = vec![Vec::with_capacity(bands.len()); n];
    for (_, samples) in &bands {
        for (p, s) in spectra.iter_mut().enumerate() {
            let v = match samples {
                FlatSamples::F16(v) => v.get(p).map(|x| x.to_f32()),
                FlatSamples::F32(v) => v.get(p).copied(),
                FlatSamples::U32(v) => v.get(p).map(|&x| x as f32),
            };
            s.push(v.ok_or_else(|| decode_err("channel shorter than the image".into()))?);
        }
    }
    let wl = bands.iter().map(|b| b.0).collect();
    let to_u32 = |v: usize| u32::try_from(v).map_err(|_| decode_err("image too large".into()));
    Ok((to_u32(w)?, to_u32(h)?, wl, spectra))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_names_follow_the_layout() {
        assert_eq!(band_channel_name(550.0), "T.550,000000nm");
        assert_eq!(band_channel_name(382.5), "T.382,500000nm");
        assert_eq!(parse_band_channel("T.550,000000nm"), Some(550.0));
        assert_eq!(parse_band_channel("M00.550,000000nm"), Some(550.0));
        assert_eq!(parse_band_channel("T.382,5nm"), Some(382.5));
        assert_eq!(parse_band_channel("S0.550,000000nm"), None);
        assert_eq!(parse_band_channel("R"), None);
        assert_eq!(parse_band_channel("M00.nm"), None);
        assert_eq!(parse_band_channel("M00.5e2nm"), None);
    }
}
