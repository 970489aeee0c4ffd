//! The Jakob & Hanika (2019) sigmoid baseline (thesis eq. 2.1), the model behind Mitsuba's and
//! pbrt's `rgb2spec`: a reflectance is `S(x) = ½ + x / (2 √(1 + x²))` of a quadratic
//! `x(t) = c₀ t² + c₁ t + c₂`, with `t = (λ − 380 nm) / (780 nm − 380 nm)` the wavelength
//! normalised to `[0, 1]` over this crate's grid (rgb2spec uses 360–830 nm and, in its files,
//! stores the polynomial in nanometres; the interpolation below is linear in the coefficients, so
//! the choice of variable does not change the lookups).
//!
//! [`fit_sigmoid`] matches one linear RGB with Levenberg–Marquardt on the three RGB residuals
//! (like the moment fits of the model's moment fits; rgb2spec uses CIELAB residuals and Gauss–Newton).
//! [`SigmoidTable`] is rgb2spec's precomputed `3 × res³` coefficient table with its trilinear,
//! allocation-free fetch and evaluation.
//!
//! - `curve`: one sigmoid ([`Sigmoid`]) and its fit to one colour ([`fit_sigmoid`]);
//! - `table`: the precomputed table ([`SigmoidTable`]) and a fetched colour ([`SigmoidLookup`]).
//!
//! NaN handling: a NaN polynomial value is treated as 0 (reflectance ½) by [`Sigmoid::eval`],
//! NaN RGB components are treated as 0 by [`fit_sigmoid`] and [`SigmoidTable`]; nothing here
//! panics on NaN.

mod curve;
mod table;
#[cfg(test)]
mod tests;

pub use curve::{
    fit_sigmoid, normalised_wavelength, sigmoid, Sigmoid, FIT_MAX_ITERS, FIT_TOLERANCE,
};
pub use table::{SigmoidLookup, SigmoidTable};
