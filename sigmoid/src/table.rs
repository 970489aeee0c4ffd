//! rgb2spec's precomputed coefficient table: fitted once, fetched and evaluated without
//! allocation.

use glam::DVec3;
use rayon::prelude::*;
use uplift_spectral::colour::RgbSpace;
use uplift_spectral::spectrum::{wavelength, LAMBDA_MAX, LAMBDA_MIN, N_SAMPLES};

use crate::curve::{fit_sigmoid, normalised_wavelength, unit, Sigmoid, FIT_TOLERANCE};

/// `3x² − 2x³`.
#[inline]
fn smoothstep(x: f64) -> f64 {
    x * x * (3.0 - 2.0 * x)
}

/// Evaluates `S((c₀ t + c₁) t + c₂)` in `f32` at the normalised wavelengths `t`.
///
/// Uses `q = 1/√(1 + x²)` and `S(−|x|) = ½ q² / (1 + |x| q)` (no cancellation in the dark tail);
/// `x` is clamped to `±f32::MAX` (NaN → −MAX), so ±∞ gives exactly 0 or 1 and nothing is NaN.
#[inline]
pub(crate) fn eval_f32(c: [f32; 3], t: &[f32; N_SAMPLES], out: &mut [f32; N_SAMPLES]) {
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
/// evaluated at any wavelength like the octree's `Lookup` (uplift-model).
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
    pub(crate) scale: Vec<f64>,
    pub(crate) data: Vec<f32>,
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
