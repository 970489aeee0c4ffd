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
//!    the output grid (within [`SPECTRA_BUDGET_BYTES`]; beyond it each strip's distinct colours
//!    are computed once while encoding), its linear RGB, its preview colours (a 3 × 81
//!    projection per illuminant) and, on request, its ΔE2000 against the sigmoid baseline.
//!    8-bit sRGB texels go through [`Model::uplift_srgb8`], so texels at a constraint's rounded
//!    RGB snap to its metameric family.
//! 4. **encode**: a second pass over the strips writes every output at once, each atomically
//!    ([`uplift_durable::write_atomic_with`]): the spectral EXR's blocks compressed on every core,
//!    each PNG on its own thread:
//!    - `<stem>.spectral.exr`, the Fichet–Pacanowski–Wilkie layout, written by the `uplift-exr`
//!      crate ([`uplift_exr`]), scan lines or, with [`TextureOptions::tiled`], tiles with mip
//!      levels;
//!    - `<stem>.<ILLUMINANT>.png` per preview illuminant ([`preview`]), canonical names (`F11`
//!      for `FL11`);
//!    - `<stem>.delta-e2000-<ILLUMINANT>.png` when a heat map is asked for.
//!
//! Modules:
//! - [`options`]: [`TextureOptions`] and their check ([`TextureOptions::validate`]).
//! - [`report`]: [`TextureReport`], [`Timings`], [`HeatmapReport`].
//! - `error`: [`TextureError`] and the cancel check.
//! - `process`: the entry points [`process_texture`], [`process_file`], [`process_bytes`].
//! - [`progress`]: the progress hook ([`Progress`]: [`Stage`], fractions, ETA in an [`Update`]).
//! - [`decode`](mod@decode): image bytes → [`DecodedImage`] ([`Interleaved`] samples at their stored depth).
//! - `strips`: where strips of pixels come from (a PNG row by row, or a decoded image).
//! - [`distinct`](mod@distinct): distinct colours ([`Colours`]): the shared table built strip by
//!   strip, and the whole-image pass [`distinct()`] giving its [`Palette`].
//! - [`pipeline`]: [`process_decoded`] and the stages.
//! - `encode`: the encode pass, every output written from each strip.
//! - `output`: outputs written atomically.
//! - [`preview`]: re-lit sRGB previews and the heat-map colour scale.
//! - [`emission`]: HDR environment maps through an emission model, to emissive `S0.` bands.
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
//!
//! [`Model::uplift_srgb8`]: uplift_model::model::Model::uplift_srgb8

pub mod decode;
pub mod distinct;
pub mod emission;
mod encode;
mod error;
pub mod estimate;
pub mod options;
mod output;
pub mod pipeline;
mod png_data;
pub mod preview;
mod process;
pub mod progress;
pub mod report;
mod strips;

pub use decode::{
    decode, decode_limited, probe, DecodedImage, InputFormat, Interleaved, DEFAULT_MAX_PIXELS,
};
pub use distinct::{distinct, Colours, Palette};
pub use emission::{emission_texture, EmissionTextureOptions, EmissionTextureReport};
pub use error::TextureError;
pub use estimate::{estimate, Estimate};
pub use options::{TextureOptions, DEFAULT_HEATMAP_RES, DEFAULT_PREVIEWS};
pub use pipeline::{process_decoded, SPECTRA_BUDGET_BYTES};
pub use preview::{heat_colour, Relight, HEAT_SCALE, HEAT_SCALE_MAX};
pub use process::{process_bytes, process_file, process_texture};
pub use progress::{Progress, Stage, Update};
pub use report::{HeatmapReport, TextureReport, Timings};
pub use uplift_exr::{
    band_channel_name, parse_band_channel, read_spectral_exr, ExrCompression, ExrError,
    SpectralTexels,
};

#[cfg(test)]
mod tests;
