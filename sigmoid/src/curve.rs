//! One sigmoid-of-quadratic reflectance and its fit to one linear RGB.

use argmin::core::{Error, Operator};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use uplift_solve::least_squares;
use uplift_spectral::colour::RgbSpace;
use uplift_spectral::spectrum::{wavelength, Samples, LAMBDA_MAX, LAMBDA_MIN};

/// Euclidean linear-RGB distance at which a sigmoid fit counts as converged.
pub const FIT_TOLERANCE: f64 = 1e-7;

/// Levenberg–Marquardt iteration cap of one sigmoid fit.
pub const FIT_MAX_ITERS: u64 = 100;

/// Normalised wavelength `t ∈ [0, 1]` of `lambda_nm` (380 nm → 0, 780 nm → 1; not clamped).
#[inline]
pub fn normalised_wavelength(lambda_nm: f64) -> f64 {
    (lambda_nm - LAMBDA_MIN) / (LAMBDA_MAX - LAMBDA_MIN)
}

/// `S(x) = ½ + x / (2 √(1 + x²))` in a form without cancellation or overflow.
///
/// With `r = √(1 + x²)`, `S(−|x|) = 1 / (2 r (r + |x|))` exactly, and `S(x) = 1 − S(−x)`; for
/// `|x| ≳ 1e154` (or ±∞) `r` overflows and the result is exactly 0 or 1. NaN is treated as 0 (→ ½).
#[inline]
pub fn sigmoid(x: f64) -> f64 {
    if x.is_nan() {
        return 0.5;
    }
    let r = (1.0 + x * x).sqrt();
    let dark = 0.5 / (r * (r + x.abs()));
    if x < 0.0 {
        dark
    } else {
        1.0 - dark
    }
}

/// A sigmoid-of-quadratic reflectance: `S(c₀ t² + c₁ t + c₂)`, `t` the wavelength normalised to
/// `[0, 1]` over 380–780 nm (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sigmoid {
    /// Polynomial coefficients `[c₀, c₁, c₂]` of `t²`, `t`, `1`.
    pub c: [f64; 3],
}

impl Sigmoid {
    /// Reflectance at `lambda_nm`; always in `[0, 1]` (NaN wavelength or coefficients give ½).
    #[inline]
    pub fn eval(&self, lambda_nm: f64) -> f64 {
        self.eval_t(normalised_wavelength(lambda_nm))
    }

    /// Reflectance at normalised wavelength `t`.
    #[inline]
    fn eval_t(&self, t: f64) -> f64 {
        let [c0, c1, c2] = self.c;
        sigmoid((c0 * t + c1) * t + c2)
    }

    /// The reflectance on the standard 5 nm grid.
    pub fn eval_grid(&self) -> Samples {
        std::array::from_fn(|i| self.eval(wavelength(i)))
    }

    /// The sigmoid that is the constant `v` (clamped to `[0, 1]`, NaN → 0): `c = (0, 0, S⁻¹(v))`.
    ///
    /// Black and white get `c₂ = ∓f64::MAX`, which both [`Sigmoid::eval`] and
    /// [`SigmoidTable::eval_into`](crate::SigmoidTable::eval_into) map to exactly 0 and 1 (rgb2spec uses ∓8192 for its `f32` eval).
    pub fn constant(v: f64) -> Sigmoid {
        let v = unit(v);
        let c2 = if v <= 0.0 {
            -f64::MAX
        } else if v >= 1.0 {
            f64::MAX
        } else {
            (v - 0.5) / (v * (1.0 - v)).sqrt()
        };
        Sigmoid { c: [0.0, 0.0, c2] }
    }
}

/// The least-squares problem of one sigmoid fit: coefficients → RGB residuals against a target.
struct SigmoidProblem<'a> {
    space: &'a RgbSpace,
    target: DVec3,
}

impl Operator for SigmoidProblem<'_> {
    type Param = Vec<f64>;
    type Output = Vec<f64>;
    fn apply(&self, c: &Vec<f64>) -> Result<Vec<f64>, Error> {
        let at = |i: usize| c.get(i).copied().unwrap_or(0.0);
        let s = Sigmoid {
            c: [at(0), at(1), at(2)],
        };
        let d = self.space.rgb(&s.eval_grid()) - self.target;
        Ok(vec![d.x, d.y, d.z])
    }
}

/// Replaces NaN by 0.
#[inline]
fn no_nan(v: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        v
    }
}

/// Fits a sigmoid to the linear RGB `target` of `space` from the coefficients `prior`.
///
/// Least squares on the three RGB residuals with [`uplift_solve::least_squares`], stopping at
/// distance [`FIT_TOLERANCE`] or after [`FIT_MAX_ITERS`] iterations. Returns the sigmoid and the
/// Euclidean linear-RGB distance between its colour and the target. NaN components of `target`
/// and non-finite ones of `prior` are treated as 0.
pub fn fit_sigmoid(space: &RgbSpace, target: DVec3, prior: [f64; 3]) -> (Sigmoid, f64) {
    let target = DVec3::new(no_nan(target.x), no_nan(target.y), no_nan(target.z));
    let init: Vec<f64> = prior
        .iter()
        .map(|&v| if v.is_finite() { v } else { 0.0 })
        .collect();
    let problem = SigmoidProblem { space, target };
    let sol = least_squares(problem, init, FIT_TOLERANCE * FIT_TOLERANCE, FIT_MAX_ITERS);
    let at = |i: usize| sol.params.get(i).copied().unwrap_or(0.0);
    let s = Sigmoid {
        c: [at(0), at(1), at(2)],
    };
    let distance = (space.rgb(&s.eval_grid()) - target).length();
    (s, distance)
}

/// `v` clamped to `[0, 1]`, NaN → 0.
#[inline]
pub(crate) fn unit(v: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}
