//! What the writer is given: the image's per-colour tables ([`ExrSpec`]), each strip's
//! per-pixel colour index ([`Strip`]), and from them the file's header and channel order.
//!
//! One single-part image in the Fichet–Pacanowski–Wilkie layout with
//! - a reflective, non-polarised band per wavelength, `T.<λ>nm` ([`band_channel_name`]);
//! - plain `R`, `G`, `B` (linear, in the caller's RGB space, whose primaries and white are in
//!   the standard `chromaticities` attribute) so that ordinary viewers show the texture, and
//!   `A` when the image has alpha;
//! - the header attribute `spectralLayoutVersion = "1.0"`.
//!
//! An emissive image ([`ExrSpec::emissive`], the emission models' HDR environment maps) has an
//! emissive band per wavelength instead, `S0.<λ>nm` ([`emissive_channel_name`]), and the
//! attribute `emissiveUnits = "W.m^-2.sr^-1"`. `polarisationHandedness` applies to polarised
//! images only and is not written.
//!
//! Channels are in the order OpenEXR requires (byte order of their names), all half or all
//! float; scan lines in increasing order, or [`TILE`]² tiles with mip levels (round-down sizes)
//! in no particular order.

use crate::compression::ExrCompression;
use crate::error::ExrError;
use crate::layout::{band_channel_name, emissive_channel_name, EMISSIVE_UNITS, LAYOUT_VERSION};
use exr::math::RoundingMode;
use exr::meta::attribute::{
    ChannelDescription, Chromaticities, LevelMode, SampleType, Text, TileDescription,
};
use exr::meta::header::Header;
use exr::meta::BlockDescription;
use exr::prelude::{AttributeValue, LineOrder, Vec2};
use std::path::Path;
use uplift_spectral::spectrum::{Resampler, N_SAMPLES};

/// Tile side of the tiled EXR, pixels.
pub const TILE: usize = 64;

/// Where one channel's samples come from.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Source {
    Alpha,
    Rgb(usize),
    Band(usize),
}

/// The spectral image to write: its size, options and per-colour tables. Pixels refer to
/// colours by index (a [`Strip`]'s `index`).
pub struct ExrSpec<'a> {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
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
    /// Compression of every block.
    pub compression: ExrCompression,
    /// Tiles of [`TILE`]² with mip levels instead of scan lines.
    pub tiled: bool,
    /// Emissive bands (`S0.<λ>nm`, radiance) instead of reflective ones (`T.<λ>nm`).
    pub emissive: bool,
    /// Chromaticities (red, green, blue, white xy) of the RGB channels.
    pub chromaticities: [[f64; 2]; 4],
    /// Computes a standard-grid spectrum for a colour when the table holds none (once per strip
    /// for each colour in it).
    pub uplift: &'a (dyn Fn(u32, &mut [f32; N_SAMPLES]) + Sync),
}

/// The per-colour spectral bands on the output grid.
pub struct SpectraTable {
    /// Resamples onto the output grid (used when spectra are computed on the fly).
    pub resampler: Resampler,
    /// The bands, `resampler.len()` per colour.
    pub data: SpectraData,
}

/// Storage of the per-colour spectral bands.
pub enum SpectraData {
    /// Half floats, as bits.
    F16(Vec<u16>),
    /// Floats.
    F32(Vec<f32>),
    /// Not stored (the table would exceed the memory budget): computed when writing, each
    /// strip's distinct colours once into a table of the strip's own.
    OnTheFly,
}

/// Rows `y0 .. y0 + rows` of the image, as the writer reads them.
#[derive(Clone, Copy, Debug)]
pub struct Strip<'a> {
    /// First row of the strip.
    pub y0: usize,
    /// Rows in the strip.
    pub rows: usize,
    /// Colour index per pixel of the strip (`rows × width`).
    pub index: &'a [u32],
    /// Alpha per pixel of the strip (0..1), when the image has it.
    pub alpha: Option<&'a [f32]>,
}

impl ExrSpec<'_> {
    /// Bytes per sample: 2 (half) or 4 (float).
    pub fn bytes_per_sample(&self) -> usize {
        if self.half {
            2
        } else {
            4
        }
    }

    /// Rows per compressed block: the tile side, or the scan lines per block of the compression.
    pub fn block_lines(&self) -> usize {
        if self.tiled {
            TILE
        } else {
            self.compression.exr().scan_lines_per_block()
        }
    }

    /// Channels per pixel (R, G, B, optional A, the bands).
    pub fn channels(&self) -> usize {
        3 + self.alpha as usize + self.wavelengths.len()
    }

    /// The header of the spectral image and, per channel in header order, where it comes from.
    pub(crate) fn header(&self, path: &Path) -> Result<(Header, Vec<Source>), ExrError> {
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
            let name = if self.emissive {
                emissive_channel_name(l)
            } else {
                band_channel_name(l)
            };
            chans.push((name, Source::Band(k)));
        }
        chans.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
        let mut list = exr::prelude::SmallVec::<[ChannelDescription; 5]>::new();
        for (name, src) in &chans {
            let text = Text::new_or_none(name).ok_or_else(|| ExrError::Encode {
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
                tile_size: Vec2(TILE, TILE),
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
        if self.emissive {
            header.own_attributes.other.insert(
                Text::from("emissiveUnits"),
                AttributeValue::Text(Text::from(EMISSIVE_UNITS)),
            );
        }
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
