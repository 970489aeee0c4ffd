//! The spectral OpenEXR writer of uplift: multichannel images in the Fichet–Pacanowski–Wilkie
//! layout ("An OpenEXR Layout for Spectral Images", JCGT 10(3), 2021), streamed strip by strip.
//!
//! What it writes ([`write_spectral_exr`]): one single-part image whose channels are
//! - a reflective band per wavelength, `T.<λ>nm` ([`band_channel_name`]);
//! - linear `R`, `G`, `B`, with their primaries and white in `chromaticities`, and `A` when the
//!   image has alpha;
//!
//! all half or all float (an emissive image, [`ExrSpec::emissive`], has `S0.<λ>nm` bands and
//! `emissiveUnits` instead), and the attribute `spectralLayoutVersion = "1.0"`. The layout is
//! scan lines in increasing order or, with [`ExrSpec::tiled`], [`TILE`]² tiles with mip levels
//! (OpenEXR's round-down sizes, each level a 2 × 2 box average of the one above). Blocks are
//! uncompressed, RLE, ZIPS, ZIP or PIZ ([`ExrCompression`]), all lossless; ZIP and ZIPS go
//! through this crate's own literal-only deflate, many times faster than a zlib on the noisy
//! bytes of spectral blocks, and decoded by any inflater.
//!
//! Pixels are colour indices into per-colour tables ([`ExrSpec`]: linear RGB and spectra per
//! colour, or a function that computes a colour's spectrum when the table would be too large:
//! then each strip's distinct colours are computed once, into a table of the strip's own),
//! delivered a strip of rows at a time ([`Strip`]); the file is never whole in memory.
//! [`read_spectral_exr`] reads the bands of such a file back.
//!
//! Modules: `spec` (the input and the header), `bands` (where a strip's spectra come from),
//! `blocks` (a strip's blocks), `mip` (the lower levels), `zip_block` and `deflate` (the ZIP
//! compression), `write` (the streaming writer), `read`, `layout` (channel names),
//! `compression`, `error`.

mod bands;
mod blocks;
mod compression;
mod deflate;
mod error;
mod layout;
mod mip;
mod read;
mod spec;
mod write;
mod zip_block;

#[cfg(test)]
mod test_data;

pub use compression::ExrCompression;
pub use error::ExrError;
pub use layout::{
    band_channel_name, emissive_channel_name, parse_band_channel, parse_emissive_channel,
    EMISSIVE_PREFIX, EMISSIVE_UNITS, LAYOUT_VERSION, REFLECTIVE_PREFIX,
};
pub use read::{read_spectral_exr, SpectralTexels};
pub use spec::{ExrSpec, SpectraData, SpectraTable, Strip, TILE};
pub use write::{write_spectral_exr, StripSource};
