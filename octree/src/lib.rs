//! Constrained spectral uplifting, the core: RGB → reflectance spectra that honour measured
//! constraints. No image, XML or file-format dependency: constraint files are read by the
//! `formats` crate, textures by the `texture` crate.
//!
//! Modules, from the ground up:
//! - [`spectrum`]: the 380–780 nm / 5 nm grid, resampling, requested grids (`start:end:step`).
//! - [`colour`]: colorimetry (observer, illuminants, RGB spaces, encodings, CIELAB, ΔE).
//! - [`solid`]: the object-colour solid (the RGB a reflectance in [0, 1] can reach).
//! - [`moments`]: trigonometric moments and the bounded MESE reconstruction.
//! - [`fit`]: nonlinear least squares (argmin) for moment coefficients.
//! - [`sigmoid`]: the Jakob & Hanika sigmoid baseline and its fitted table.
//! - [`constraints`]: a measured constraint and when two spectra are identical.
//! - [`family`]: the metameric family of a constraint, exact at its RGB.
//! - [`represent`]: storing a measured spectrum as few moments, or as samples.
//! - [`tree`]: the adaptive octree over the RGB cube (topology, point location, vertices).
//! - [`model`]: the uplift model: fit, file format, queries.
//! - [`hash`]: a fast hash for maps keyed by packed integers.
//! - [`evaluate`]: measurements of any uplift method (round trip, continuity, reproduction).

pub mod colour;
pub mod constraints;
pub mod evaluate;
pub mod family;
pub mod fit;
pub mod hash;
pub mod lattice;
pub mod model;
pub mod moments;
pub mod represent;
pub mod sigmoid;
pub mod solid;
pub mod spectrum;
pub mod tree;

pub use colour::{Encoding, Gamut};
pub use model::{FitConfig, Hit, Model, ModelError};
