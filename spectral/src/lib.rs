//! Spectra and colour, as plain values and tables: the 380–780 nm / 5 nm spectral grid, CIE
//! colorimetry (observer, illuminants, RGB spaces and encodings, CIELAB, ΔE) and the
//! object-colour solid. No model, file format or I/O: every other crate of uplift builds on
//! these.
//!
//! - [`spectrum`]: the grid, resampling, requested grids (`start:end:step`).
//! - [`colour`]: the colorimetric conventions the whole project uses.
//! - [`solid`]: the object-colour solid (the RGB a reflectance in [0, 1] can reach).

pub mod colour;
pub mod solid;
pub mod spectrum;
