//! The constrained uplift model: RGB → reflectance spectra that honour measured constraints.
//! No image, XML or file-format dependency: constraint files are read by `uplift-formats`,
//! textures by `uplift-texture`; spectra and colour come from `uplift-spectral`.
//!
//! Modules, from the ground up:
//! - [`moments`]: trigonometric moments and the bounded MESE reconstruction.
//! - [`base_grid`]: the moment-coefficient problem and the fit of the regular base grid.
//! - [`constraints`]: a measured constraint and when two spectra are identical.
//! - [`family`]: the metameric family of a constraint, exact at its RGB.
//! - [`represent`]: storing a measured spectrum as few moments, or as samples.
//! - [`lattice`]: the integer lattice of the RGB cube and its cells.
//! - [`tree`]: the adaptive octree over the RGB cube (topology, point location, vertices).
//! - [`model`]: the uplift model: fit, file format, queries.
//! - [`hash`]: a fast hash for maps keyed by packed integers.
//! - [`samples`]: fixed-seed colours, hero wavelengths and a synthetic library.

pub mod base_grid;
pub mod constraints;
pub mod family;
pub mod hash;
pub mod lattice;
pub mod model;
pub mod moments;
pub mod represent;
pub mod samples;
pub mod tree;

pub use model::{FitConfig, Hit, Model, ModelError};
