//! Constrained spectral uplifting: RGB → reflectance spectra that honour measured constraints.
//!
//! Modules, from the ground up:
//! - [`spectrum`]: the 380–780 nm / 5 nm grid and resampling.
//! - [`colour`]: colorimetry (observer, illuminants, RGB spaces, CIELAB, ΔE).
//! - [`moments`]: trigonometric moments and the bounded MESE reconstruction.
//! - [`sigmoid`]: the Jakob & Hanika sigmoid baseline and its fitted table.
//! - [`fit`]: nonlinear least squares (argmin) for moment coefficients.

pub mod atomic;
pub mod colour;
pub mod constraints;
pub mod family;
pub mod fit;
pub mod model;
pub mod moments;
pub mod represent;
pub mod sigmoid;
pub mod spectrum;
pub mod tree;

pub use colour::{Encoding, Gamut};
pub use model::{FitConfig, Hit, Model, ModelError};
pub mod evaluate;
