//! The Jakob & Hanika (2019) sigmoid baseline (thesis eq. 2.1), the model behind Mitsuba's and
//! pbrt's `rgb2spec`: a reflectance is `S(x) = ½ + x / (2 √(1 + x²))` of a quadratic
//! `x(t) = c₀ t² + c₁ t + c₂`, with `t = (λ − 380 nm) / (780 nm − 380 nm)` the wavelength
//! normalised to `[0, 1]` over this crate's grid (rgb2spec uses 360–830 nm and, in its files,
//! stores the polynomial in nanometres; the interpolation below is linear in the coefficients, so
//! the choice of variable does not change the lookups).
//!
//! [`fit_sigmoid`] matches one linear RGB with Levenberg–Marquardt on the three RGB residuals
//! (like the moment fits of [`crate::fit`]; rgb2spec uses CIELAB residuals and Gauss–Newton).
//! [`SigmoidTable`] is rgb2spec's precomputed `3 × res³` coefficient table with its trilinear,
//! allocation-free fetch and evaluation.
//!
//! One file a little over 700 lines, on purpose: the baseline (curve, single fit, table, fetch and
//! eval) is read and benchmarked as one unit against the model, and about a third is its tests.
//!
//! NaN handling: a NaN polynomial value is treated as 0 (reflectance ½) by [`Sigmoid::eval`],
//! NaN RGB components are treated as 0 by [`fit_sigmoid`] and [`SigmoidTable`]; nothing here
//! panics on NaN.

use crate::colour::RgbSpace;
use crate::fit::least_squares;
use crate::spectrum::{wavelength, Samples, LAMBDA_MAX, LAMBDA_MIN, N_SAMPLES};
use argmin::core::{Error, Operator};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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
    /// [`SigmoidTable::eval_into`] map to exactly 0 and 1 (rgb2spec uses ∓8192 for its `f32` eval).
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
/// Least squares on the three RGB residuals with [`crate::fit::least_squares`], stopping at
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

/// `3x² − 2x³`.
#[inline]
fn smoothstep(x: f64) -> f64 {
    x * x * (3.0 - 2.0 * x)
}

/// Evaluates `S((c₀ t + c₁) t + c₂)` in `f32` at the normalised wavelengths `t`.
///
/// Uses `q = 1/√(1 + x²)` and `S(−|x|) = ½ q² / (1 + |x| q)` (no cancellation in the dark tail);
/// `x` is clamped to `±f32::MAX` (NaN → −MAX), so ±∞ gives exactly 0 or 1 and nothing is NaN.
/// `v` clamped to `[0, 1]`, NaN → 0.
#[inline]
fn unit(v: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

#[inline]
fn eval_f32(c: [f32; 3], t: &[f32; N_SAMPLES], out: &mut [f32; N_SAMPLES]) {
    for (o, &t) in out.iter_mut().zip(t) {
        *o = eval_f32_at(c, t);
    }
}

/// One value of [`eval_f32`]: `S((c₀ t + c₁) t + c₂)` at normalised wavelength `t`.
#[inline(always)]
fn eval_f32_at(c: [f32; 3], t: f32) -> f32 {
    let [c0, c1, c2] = c;
    // Not `clamp`: NaN must become -f32::MAX (dark), which `clamp` would keep as NaN.
    #[allow(clippy::manual_clamp)]
    let x = ((c0 * t + c1) * t + c2).max(-f32::MAX).min(f32::MAX);
    let q = 1.0 / (1.0 + x * x).sqrt();
    let dark = 0.5 * q * q / (1.0 + x.abs() * q);
    if x < 0.0 {
        dark
    } else {
        1.0 - dark
    }
}

/// A fetched sigmoid-table colour ([`SigmoidTable::fetch`]): its interpolated `f32` coefficients,
/// evaluated at any wavelength like the octree's [`crate::model::Lookup`].
#[derive(Clone, Copy, Debug)]
pub struct SigmoidLookup<'t> {
    /// Coefficients `[c₀, c₁, c₂]` in the normalised wavelength.
    pub c: [f32; 3],
    t: &'t [f32; N_SAMPLES],
}

impl SigmoidLookup<'_> {
    /// Reflectance at `lambda_nm` (the sigmoid itself, not clamped to 380–780 nm; NaN gives 0).
    #[inline]
    pub fn eval(&self, lambda_nm: f32) -> f32 {
        let t = (lambda_nm - LAMBDA_MIN as f32) * (1.0 / (LAMBDA_MAX - LAMBDA_MIN) as f32);
        eval_f32_at(self.c, t)
    }

    /// [`SigmoidLookup::eval`] at each of `lambda_nm` into `out` (up to the shorter of the two).
    #[inline]
    pub fn eval_many(&self, lambda_nm: &[f32], out: &mut [f32]) {
        for (o, &l) in out.iter_mut().zip(lambda_nm) {
            *o = self.eval(l);
        }
    }

    /// The 81 samples on the standard grid (as [`SigmoidTable::eval_into`]).
    #[inline]
    pub fn eval_grid(&self, out: &mut [f32; N_SAMPLES]) {
        eval_f32(self.c, self.t, out);
    }
}

/// rgb2spec's precomputed coefficient table over the unit RGB cube of one space.
///
/// For a linear RGB the largest component `i` selects one of 3 tables; within it
/// `z = rgb[i]`, `x = rgb[(i+1)%3]/z · (res−1)`, `y = rgb[(i+2)%3]/z · (res−1)`. The `x`, `y` axes
/// are regular, the `z` axis is sampled at `scale[k] = smoothstep(smoothstep(k/(res−1)))` (dense
/// near black and white), and the 3 coefficients are interpolated trilinearly. Entry
/// `((i·res + k)·res + y)·res + x` holds 3 `f32` coefficients in the normalised wavelength `t`.
#[derive(Clone)]
pub struct SigmoidTable {
    res: usize,
    scale: Vec<f64>,
    data: Vec<f32>,
    distance: Vec<f32>,
    t: [f32; N_SAMPLES],
}

impl std::fmt::Debug for SigmoidTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SigmoidTable")
            .field("res", &self.res)
            .field("bytes", &self.bytes())
            .field("worst_distance", &self.worst_distance())
            .finish()
    }
}

impl SigmoidTable {
    /// Fits the `3 · res³` entries in the linear RGB of `space` (`res` below 2 is raised to 2).
    ///
    /// As rgb2spec: for each table and each `(x, y)` column (columns in parallel), the fit starts
    /// at `z` index `res/5` from the prior `(0, 0, 0)` (grey ½), walks up through `z` using each
    /// solution as the next prior, then restarts from `(0, 0, 0)` at `res/5` and walks down to 0.
    /// One addition: an entry that misses [`FIT_TOLERANCE`] from the walked prior is refitted from
    /// the grey of its mean and from `(0, 0, 0)`, keeping the closest (the shared LM stalls on a
    /// few hundred near-black entries otherwise).
    pub fn fit(space: &RgbSpace, res: usize) -> SigmoidTable {
        let res = res.max(2);
        let n = (res - 1) as f64;
        let scale: Vec<f64> = (0..res)
            .map(|k| smoothstep(smoothstep(k as f64 / n)))
            .collect();
        let columns: Vec<(usize, usize, usize)> = (0..3)
            .flat_map(|l| (0..res).flat_map(move |j| (0..res).map(move |i| (l, j, i))))
            .collect();
        let fitted: Vec<Vec<([f64; 3], f64)>> = columns
            .par_iter()
            .map(|&(l, j, i)| {
                let (x, y) = (i as f64 / n, j as f64 / n);
                let target = |k: usize| {
                    let b = scale[k];
                    let mut rgb = [0.0; 3];
                    rgb[l] = b;
                    rgb[(l + 1) % 3] = x * b;
                    rgb[(l + 2) % 3] = y * b;
                    DVec3::from_array(rgb)
                };
                let fit = |k: usize, prior: [f64; 3]| {
                    let target = target(k);
                    let mut best = fit_sigmoid(space, target, prior);
                    // Not in rgb2spec: LM can stall from the walked prior (seen near black); retry
                    // from the grey of the target's mean, then from (0, 0, 0); keep the closest.
                    let grey =
                        Sigmoid::constant((target.element_sum() / 3.0).clamp(1e-6, 1.0 - 1e-6));
                    for retry in [grey.c, [0.0; 3]] {
                        if best.1 <= FIT_TOLERANCE {
                            break;
                        }
                        let other = fit_sigmoid(space, target, retry);
                        if other.1 < best.1 {
                            best = other;
                        }
                    }
                    (best.0.c, best.1)
                };
                let mut out = vec![([0.0; 3], f64::INFINITY); res];
                let start = res / 5;
                let mut prior = [0.0; 3];
                for (k, o) in out.iter_mut().enumerate().skip(start) {
                    *o = fit(k, prior);
                    prior = o.0;
                }
                prior = [0.0; 3];
                for k in (0..=start).rev() {
                    out[k] = fit(k, prior);
                    prior = out[k].0;
                }
                out
            })
            .collect();
        let entries = 3 * res * res * res;
        let mut data = vec![0.0f32; 3 * entries];
        let mut distance = vec![0.0f32; entries];
        for (&(l, j, i), column) in columns.iter().zip(&fitted) {
            for (k, (c, d)) in column.iter().enumerate() {
                let e = ((l * res + k) * res + j) * res + i;
                for (slot, v) in data[3 * e..3 * e + 3].iter_mut().zip(c) {
                    *slot = *v as f32;
                }
                distance[e] = *d as f32;
            }
        }
        let t = std::array::from_fn(|i| normalised_wavelength(wavelength(i)) as f32);
        SigmoidTable {
            res,
            scale,
            data,
            distance,
            t,
        }
    }

    /// Resolution per axis.
    pub fn res(&self) -> usize {
        self.res
    }

    /// Bytes of the lookup data: the `f32` coefficients plus the `z` scale (not the fit distances).
    pub fn bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<f32>() + self.scale.len() * std::mem::size_of::<f64>()
    }

    /// Entries whose fitting distance (linear RGB) exceeds `threshold`.
    pub fn failures(&self, threshold: f64) -> usize {
        self.distance
            .iter()
            .filter(|&&d| d as f64 > threshold)
            .count()
    }

    /// Largest fitting distance (linear RGB) over all entries.
    pub fn worst_distance(&self) -> f64 {
        self.distance.iter().fold(0.0f64, |m, &d| m.max(d as f64))
    }

    /// Coefficients `[c₀, c₁, c₂]` (in `t`, see the module docs) for a linear RGB of the fitted space.
    ///
    /// Components are clamped to `[0, 1]` (NaN → 0). Greys, black and white included, use the
    /// closed form [`Sigmoid::constant`] as rgb2spec's `rgb2spec_fetch_mono` (and pbrt-v4) do, so
    /// they come out exact and `z = 0` (only black) never reaches the table; everything else is the
    /// trilinear lookup. No allocation.
    pub fn coefficients(&self, rgb: [f64; 3]) -> [f64; 3] {
        let rgb = rgb.map(unit);
        if rgb[0] == rgb[1] && rgb[1] == rgb[2] {
            return Sigmoid::constant(rgb[0]).c;
        }
        let mut i = 0;
        for j in 1..3 {
            if rgb[j] >= rgb[i] {
                i = j;
            }
        }
        let res = self.res;
        let z = rgb[i];
        if z <= 0.0 {
            // Unreachable (z = 0 means black, a grey); rgb2spec returns the first entry here.
            return Sigmoid::constant(0.0).c;
        }
        let n = (res - 1) as f64;
        let x = rgb[(i + 1) % 3] / z * n;
        let y = rgb[(i + 2) % 3] / z * n;
        let xi = (x as usize).min(res - 2);
        let yi = (y as usize).min(res - 2);
        let zi = self
            .scale
            .partition_point(|&s| s <= z)
            .saturating_sub(1)
            .min(res - 2);
        let (x1, y1) = (x - xi as f64, y - yi as f64);
        let width = self.scale[zi + 1] - self.scale[zi];
        let z1 = if width > 0.0 {
            ((z - self.scale[zi]) / width).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (x0, y0, z0) = (1.0 - x1, 1.0 - y1, 1.0 - z1);
        let base = ((i * res + zi) * res + yi) * res + xi;
        let (dx, dy, dz) = (1, res, res * res);
        let mut out = [0.0; 3];
        let corner = |e: usize, w: f64, out: &mut [f64; 3]| {
            if w != 0.0 {
                for (o, &v) in out.iter_mut().zip(&self.data[3 * e..3 * e + 3]) {
                    *o += w * v as f64;
                }
            }
        };
        corner(base, x0 * y0 * z0, &mut out);
        corner(base + dx, x1 * y0 * z0, &mut out);
        corner(base + dy, x0 * y1 * z0, &mut out);
        corner(base + dy + dx, x1 * y1 * z0, &mut out);
        corner(base + dz, x0 * y0 * z1, &mut out);
        corner(base + dz + dx, x1 * y0 * z1, &mut out);
        corner(base + dz + dy, x0 * y1 * z1, &mut out);
        corner(base + dz + dy + dx, x1 * y1 * z1, &mut out);
        out
    }

    /// The reflectance of a linear RGB on the standard grid, in `f32`, into `out` (the fast path:
    /// one table fetch, then 81 `f32` evaluations with `1/√`; no allocation). Values lie in `[0, 1]`;
    /// black and white give exactly 0 and 1, NaN components count as 0.
    pub fn eval_into(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) {
        self.fetch(rgb).eval_grid(out);
    }

    /// Linear RGB → its [`SigmoidLookup`] (the table fetch alone; NaN components count as 0).
    #[inline]
    pub fn fetch(&self, rgb: [f64; 3]) -> SigmoidLookup<'_> {
        SigmoidLookup {
            c: self.coefficients(rgb).map(|v| v as f32),
            t: &self.t,
        }
    }

    /// The interpolated sigmoid of a linear RGB (in `f64`, for analysis rather than rendering).
    pub fn sigmoid(&self, rgb: [f64; 3]) -> Sigmoid {
        Sigmoid {
            c: self.coefficients(rgb),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colour::{delta_e2000, Gamut, Lab};
    use rand::{Rng, SeedableRng};
    use std::sync::OnceLock;

    fn space() -> &'static RgbSpace {
        static S: OnceLock<RgbSpace> = OnceLock::new();
        S.get_or_init(|| RgbSpace::new(Gamut::Srgb))
    }

    fn table16() -> &'static SigmoidTable {
        static T: OnceLock<SigmoidTable> = OnceLock::new();
        T.get_or_init(|| SigmoidTable::fit(space(), 16))
    }

    fn grid_t() -> [f32; N_SAMPLES] {
        std::array::from_fn(|i| normalised_wavelength(wavelength(i)) as f32)
    }

    /// ΔE2000 (avg, max) of the D65 round trip over `n` random linear RGB values; checks [0, 1].
    fn round_trip(table: &SigmoidTable, n: usize, seed: u64) -> (f64, f64) {
        let space = space();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut out = [0.0f32; N_SAMPLES];
        let (mut sum, mut max) = (0.0, 0.0f64);
        for _ in 0..n {
            let rgb: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>());
            table.eval_into(rgb, &mut out);
            assert!(
                out.iter().all(|v| (0.0..=1.0).contains(v)),
                "{rgb:?}: {out:?}"
            );
            let spectrum: Samples = std::array::from_fn(|i| out[i] as f64);
            let want = space.lab_of_rgb(DVec3::from_array(rgb));
            let got = Lab::from_xyz(space.light.xyz(&spectrum), space.light.white());
            let de = delta_e2000(want, got);
            sum += de;
            max = max.max(de);
        }
        (sum / n as f64, max)
    }

    #[test]
    fn eval_stays_in_unit_interval_for_any_coefficients() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let t = grid_t();
        let mut out = [0.0f32; N_SAMPLES];
        let specials = [
            0.0,
            1e300,
            -1e300,
            f64::MAX,
            -f64::MAX,
            f64::INFINITY,
            -f64::INFINITY,
            f64::NAN,
        ];
        for n in 0..20_000 {
            let c: [f64; 3] = std::array::from_fn(|_| {
                if n % 10 == 0 {
                    specials[rng.random_range(0..specials.len())]
                } else {
                    let mag = 10f64.powf(rng.random_range(-3.0..300.0));
                    if rng.random::<bool>() {
                        mag
                    } else {
                        -mag
                    }
                }
            });
            let s = Sigmoid { c };
            for i in 0..N_SAMPLES {
                let v = s.eval(wavelength(i));
                assert!((0.0..=1.0).contains(&v), "{c:?} at {i}: {v}");
            }
            let lambda = rng.random_range(300.0..900.0);
            assert!((0.0..=1.0).contains(&s.eval(lambda)));
            eval_f32(c.map(|v| v as f32), &t, &mut out);
            assert!(
                out.iter().all(|v| (0.0..=1.0).contains(v)),
                "{c:?}: {out:?}"
            );
        }
    }

    #[test]
    fn stable_form_matches_the_textbook_one() {
        for i in -4000..=4000 {
            let x = i as f64 / 100.0;
            let naive = 0.5 + x / (2.0 * (1.0 + x * x).sqrt());
            assert!((sigmoid(x) - naive).abs() < 1e-15, "{x}");
            assert!((sigmoid(x) + sigmoid(-x) - 1.0).abs() < 1e-15);
        }
        // The dark tail keeps its relative precision where the textbook form cancels.
        let x = -1e6;
        assert!((sigmoid(x) / (0.25 / (x * x)) - 1.0).abs() < 1e-9);
        assert_eq!(sigmoid(f64::NEG_INFINITY), 0.0);
        assert_eq!(sigmoid(f64::INFINITY), 1.0);
        assert_eq!(sigmoid(f64::NAN), 0.5);
        let t = grid_t();
        let mut out = [0.0f32; N_SAMPLES];
        for c in [
            [3.0f32, -2.0, 0.5],
            [-50.0, 40.0, -5.0],
            [200.0, -210.0, 40.0],
        ] {
            eval_f32(c, &t, &mut out);
            let s = Sigmoid {
                c: c.map(|v| v as f64),
            };
            for (i, &o) in out.iter().enumerate() {
                assert!((o as f64 - s.eval(wavelength(i))).abs() < 1e-5, "{c:?} {i}");
            }
        }
    }

    #[test]
    fn fit_reproduces_colour_and_grey() {
        let space = space();
        for target in [
            DVec3::new(0.6, 0.2, 0.1),
            DVec3::splat(0.3),
            DVec3::new(0.05, 0.3, 0.8),
        ] {
            let (s, d) = fit_sigmoid(space, target, [0.0; 3]);
            let back = space.rgb(&s.eval_grid());
            assert!(
                d < 1e-5 && (back - target).length() < 1e-5,
                "{target}: {s:?} {d} {back}"
            );
        }
        let (s, _) = fit_sigmoid(space, DVec3::splat(0.3), [0.0; 3]);
        assert!(s.c[0].abs() < 1e-3 && s.c[1].abs() < 1e-3, "{s:?}");
    }

    #[test]
    fn constants_are_exact() {
        let t = table16();
        let mut out = [0.5f32; N_SAMPLES];
        t.eval_into([0.0; 3], &mut out);
        assert!(out.iter().all(|&v| v == 0.0), "{out:?}");
        t.eval_into([1.0; 3], &mut out);
        assert!(out.iter().all(|&v| v == 1.0), "{out:?}");
        assert!(Sigmoid::constant(0.0).eval_grid().iter().all(|&v| v == 0.0));
        assert!(Sigmoid::constant(1.0).eval_grid().iter().all(|&v| v == 1.0));
        for v in [1e-6, 0.18, 0.5, 0.9] {
            let g = Sigmoid::constant(v).eval_grid();
            assert!(g.iter().all(|s| (s - v).abs() < 1e-12), "{v}");
            t.eval_into([v; 3], &mut out);
            assert!(out.iter().all(|&s| (s as f64 - v).abs() < 1e-6), "{v}");
        }
    }

    #[test]
    fn nan_and_out_of_range_inputs_do_not_panic() {
        let t = table16();
        let mut out = [0.0f32; N_SAMPLES];
        assert_eq!(
            t.coefficients([f64::NAN, 0.5, 2.0]),
            t.coefficients([0.0, 0.5, 1.0])
        );
        t.eval_into([f64::NAN; 3], &mut out);
        assert!(out.iter().all(|&v| v == 0.0));
        t.eval_into([f64::INFINITY, f64::NEG_INFINITY, 0.3], &mut out);
        assert!(out.iter().all(|v| (0.0..=1.0).contains(v)));
        let (s, d) = fit_sigmoid(
            space(),
            DVec3::new(f64::NAN, 0.2, 0.1),
            [f64::NAN, 0.0, 0.0],
        );
        assert!(d.is_finite() && s.c.iter().all(|v| v.is_finite()));
        assert_eq!(
            Sigmoid {
                c: [f64::NAN, 0.0, 0.0]
            }
            .eval(500.0),
            0.5
        );
        assert_eq!(Sigmoid { c: [0.0; 3] }.eval(f64::NAN), 0.5);
    }

    #[test]
    fn small_table_round_trips_under_d65() {
        // Trilinear interpolation of the coefficients is the error here, falling ~4× per doubling
        // of res: measured avg 0.20 at res 16, 0.085 at 24, 0.046 at 32, 0.011 at 64.
        let t = table16();
        assert_eq!(t.res(), 16);
        assert_eq!(t.bytes(), 3 * 16 * 16 * 16 * 3 * 4 + 16 * 8);
        assert!(t.worst_distance() < 1e-5, "{}", t.worst_distance());
        let (avg, max) = round_trip(t, 500, 1);
        assert!(avg < 0.25 && max < 4.0, "avg {avg}, max {max}");
    }

    #[test]
    fn res32_table_round_trips_under_d65_within_a_tenth() {
        let t = SigmoidTable::fit(space(), 32);
        assert!(t.worst_distance() < 1e-5, "{}", t.worst_distance());
        let (avg, max) = round_trip(&t, 500, 1);
        assert!(avg < 0.1, "avg {avg}, max {max}");
    }

    #[test]
    fn table_reproduces_its_nodes() {
        // At a node the lookup returns the fitted entry, whose colour is the node's target.
        let t = table16();
        let space = space();
        let (k, j, i) = (12, 5, 9);
        let z = t.scale[k];
        let rgb = [z * 9.0 / 15.0, z * 5.0 / 15.0, z];
        let e = ((2 * 16 + k) * 16 + j) * 16 + i;
        let want: [f64; 3] = std::array::from_fn(|c| t.data[3 * e + c] as f64);
        let got = t.coefficients(rgb);
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() <= 1e-6 * want[c].abs().max(1.0),
                "{got:?} {want:?}"
            );
        }
        let back = space.rgb(&Sigmoid { c: got }.eval_grid());
        assert!((back - DVec3::from_array(rgb)).length() < 1e-4, "{back}");
    }

    #[test]
    fn fetch_eval_matches_eval_into() {
        let t = table16();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        for _ in 0..200 {
            let rgb: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>());
            t.eval_into(rgb, &mut a);
            let l = t.fetch(rgb);
            l.eval_grid(&mut b);
            assert_eq!(a, b);
            let lambdas = [380.0f32, 452.5, 780.0];
            let mut many = [0f32; 3];
            l.eval_many(&lambdas, &mut many);
            let s = t.sigmoid(rgb);
            for (&lambda, &v) in lambdas.iter().zip(&many) {
                assert!(
                    (v as f64 - s.eval(lambda as f64)).abs() < 1e-5,
                    "{rgb:?} {lambda}"
                );
            }
            assert!((many[0] - a[0]).abs() < 1e-6 && (many[2] - a[80]).abs() < 1e-6);
        }
    }

    /// `cargo test --release -p octree --lib sigmoid -- --ignored --nocapture`
    #[test]
    #[ignore = "report: fits the res-64 table (seconds in release)"]
    fn report_res64() {
        let space = space();
        let start = std::time::Instant::now();
        let t = SigmoidTable::fit(space, 64);
        let secs = start.elapsed().as_secs_f64();
        let (avg, max) = round_trip(&t, 5000, 2);
        println!(
            "res 64: fit {secs:.2} s, {} bytes, failures >1e-6: {}, >1e-4: {}, >1e-3: {}, worst {:.3e}; \
             D65 round trip over 5000: ΔE2000 avg {avg:.4}, max {max:.4}",
            t.bytes(),
            t.failures(1e-6),
            t.failures(1e-4),
            t.failures(1e-3),
            t.worst_distance()
        );
    }
}
