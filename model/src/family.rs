//! The metameric family of a measured constraint: spectra that keep its shape while their RGB
//! moves, so a constraint can be honoured exactly at its own RGB and smoothly around it.
//!
//! For a constraint spectrum `S` with linear RGB `p`, the family member at RGB `x` is
//!
//! `F(x) = S + Σ_j (x − p)_j D_j`,   `D_j = w ⊙ Gᵀ A⁻¹ e_j`,   `w = S (1 − S)`,   `A = G diag(w) Gᵀ`
//!
//! where `G` holds the three reflectance → RGB weight rows. `D_j` is the smallest change of `S`,
//! in the norm weighted by the headroom `S(1 − S)`, that moves its RGB by one unit in channel `j`;
//! so `rgb(F(x)) = x` exactly, `F(p) = S`, and the change vanishes where `S` touches 0 or 1.
//! `F` is affine in `x`: trilinear interpolation of family members is again a family member.

use glam::{DMat3, DVec3};
use uplift_spectral::colour::RgbSpace;
use uplift_spectral::spectrum::{Samples, N_SAMPLES};

/// A constraint's family `F(x) = S + J (x − p)`.
#[derive(Clone, Debug)]
pub struct Family {
    /// RGB of the constraint spectrum.
    pub p: DVec3,
    /// The constraint spectrum.
    pub s: Samples,
    /// The three directions `D_R, D_G, D_B`.
    pub d: [Samples; 3],
}

impl Family {
    /// Builds the family of `s` in `space`.
    pub fn new(space: &RgbSpace, s: &Samples) -> Family {
        let g = &space.rgb_weights;
        let (w, ainv) = headroom_metric(g, s);
        let d = std::array::from_fn(|j| {
            let m = ainv.col(j);
            std::array::from_fn(|i| w[i] * (m.x * g[0][i] + m.y * g[1][i] + m.z * g[2][i]))
        });
        Family {
            p: space.rgb(s),
            s: *s,
            d,
        }
    }

    /// The family member at RGB `x` (may leave `[0, 1]` far from `p`; see [`Family::fits_at`]).
    #[inline]
    pub fn at(&self, x: DVec3) -> Samples {
        let dx = x - self.p;
        std::array::from_fn(|i| {
            self.s[i] + dx.x * self.d[0][i] + dx.y * self.d[1][i] + dx.z * self.d[2][i]
        })
    }

    /// Whether the family member at `x` is a valid reflectance (inside `[0, 1]`).
    pub fn fits_at(&self, x: DVec3) -> bool {
        self.at(x).iter().all(|v| (0.0..=1.0).contains(v))
    }
}

/// The headroom weights `w = S (1 − S)` (at least 1e-9, so `A` stays invertible) and `A⁻¹`,
/// `A = G diag(w) Gᵀ`, for the weight rows `g`.
fn headroom_metric(g: &[[f64; N_SAMPLES]; 3], s: &Samples) -> (Samples, DMat3) {
    let w: Samples = std::array::from_fn(|i| (s[i] * (1.0 - s[i])).max(1e-9));
    let mut a = DMat3::ZERO;
    for i in 0..N_SAMPLES {
        let gi = DVec3::new(g[0][i], g[1][i], g[2][i]);
        a += DMat3::from_cols(gi * gi.x, gi * gi.y, gi * gi.z) * w[i];
    }
    (w, a.inverse())
}

/// The RGB weight rows `G` of a space in `f32`, shared by every [`CompactFamily`] of it.
#[derive(Clone, Debug)]
pub struct WeightRows([[f32; N_SAMPLES]; 3]);

impl WeightRows {
    /// The rows of `space`.
    pub fn new(space: &RgbSpace) -> WeightRows {
        WeightRows(space.rgb_weights.map(|row| row.map(|v| v as f32)))
    }
}

/// A family as the direct field reads it: the spectrum and `A⁻¹` in `f32`, the directions formed
/// at evaluation from the space's [`WeightRows`],
///
/// `F(x)_i = S_i + w_i Σ_m G_m,i c_m`,   `c = A⁻¹ (x − p)`,   `w_i = S_i (1 − S_i)`,
///
/// which is [`Family::at`] with `D_j = w ⊙ Gᵀ A⁻¹ e_j` multiplied out. 384 bytes against
/// [`PackedFamily`]'s 1,320, so a 20,000-swatch library's families (7 MB) stay in a CPU's
/// last-level cache, where queries read them at random.
#[derive(Clone, Debug)]
pub struct CompactFamily {
    /// RGB of the constraint spectrum.
    pub p: DVec3,
    s: [f32; N_SAMPLES],
    /// Columns of `A⁻¹`.
    a_inv: [[f32; 3]; 3],
}

impl CompactFamily {
    /// The family of `s` in `space`, centred at `p` (the constraint's placed RGB).
    pub fn new(space: &RgbSpace, s: &Samples, p: DVec3) -> CompactFamily {
        let (_, ainv) = headroom_metric(&space.rgb_weights, s);
        CompactFamily {
            p,
            s: s.map(|v| v as f32),
            a_inv: std::array::from_fn(|j| ainv.col(j).as_vec3().to_array()),
        }
    }

    /// Its numbers as stored: `p`, the spectrum and the columns of `A⁻¹`.
    pub fn to_raw(&self) -> (DVec3, &[f32; N_SAMPLES], &[[f32; 3]; 3]) {
        (self.p, &self.s, &self.a_inv)
    }

    /// A family from [`CompactFamily::to_raw`]'s numbers.
    pub fn from_raw(p: DVec3, s: [f32; N_SAMPLES], a_inv: [[f32; 3]; 3]) -> CompactFamily {
        CompactFamily { p, s, a_inv }
    }

    /// Asks the CPU to start loading this family (a hint: no effect on results), so that a
    /// later evaluation finds it in cache.
    #[inline]
    pub fn prefetch(&self) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let start = (self as *const CompactFamily).cast::<i8>();
            for line in (0..std::mem::size_of::<CompactFamily>()).step_by(64) {
                // SAFETY: prefetching never faults, and every address lies inside `self`.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(start.add(line)) };
            }
        }
    }

    /// `c = A⁻¹ (x − p)`.
    #[inline(always)]
    fn coefficients(&self, x: DVec3) -> [f32; 3] {
        let dx = (x - self.p).as_vec3();
        let m = &self.a_inv;
        std::array::from_fn(|r| m[0][r] * dx.x + m[1][r] * dx.y + m[2][r] * dx.z)
    }

    /// The family member at `x` (in `f64` from the stored `f32`).
    pub fn at(&self, g: &WeightRows, x: DVec3) -> Samples {
        let c = self.coefficients(x);
        std::array::from_fn(|i| {
            let s = self.s[i];
            let w = (s * (1.0 - s)).max(1e-9);
            (s + w * (c[0] * g.0[0][i] + c[1] * g.0[1][i] + c[2] * g.0[2][i])) as f64
        })
    }

    /// `acc += phi · clamp(self.at(x), 0, 1)` in `f32`: for points where the member is a valid
    /// reflectance (the clamp only catches round-off), as the direct field's supports are.
    /// AVX2 where the CPU has it (detected at run time), with the same operations.
    #[inline]
    pub fn add_member(&self, g: &WeightRows, x: DVec3, phi: f32, acc: &mut [f32; N_SAMPLES]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is present.
            return unsafe { self.add_member_avx2(g, x, phi, acc) };
        }
        self.add_member_any(g, x, phi, acc)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn add_member_avx2(&self, g: &WeightRows, x: DVec3, phi: f32, acc: &mut [f32; N_SAMPLES]) {
        self.add_member_any(g, x, phi, acc)
    }

    #[inline(always)]
    fn add_member_any(&self, g: &WeightRows, x: DVec3, phi: f32, acc: &mut [f32; N_SAMPLES]) {
        let c = self.coefficients(x);
        let [r, gr, b] = &g.0;
        for (i, a) in acc.iter_mut().enumerate() {
            let s = self.s[i];
            let w = (s * (1.0 - s)).max(1e-9);
            let m = s + w * (c[0] * r[i] + c[1] * gr[i] + c[2] * b[i]);
            *a += phi * m.clamp(0.0, 1.0);
        }
    }
}

/// A family as the model stores and blends it: [`Family`]'s numbers in `f32`, on purpose. Half
/// the bytes (a library's 18,550 families: 24 MB instead of 48, read millions of times by the
/// load's blend) and twice the vector lanes, while every value it feeds is cached in 16-bit fixed
/// point (steps of 1.5e-5, far above `f32`'s 6e-8 relative round-off).
#[derive(Clone, Debug)]
pub struct PackedFamily {
    /// RGB of the constraint spectrum (kept in `f64`: distances to it decide the blend).
    pub p: DVec3,
    s: [f32; N_SAMPLES],
    d: [[f32; N_SAMPLES]; 3],
}

impl From<&Family> for PackedFamily {
    fn from(f: &Family) -> PackedFamily {
        PackedFamily {
            p: f.p,
            s: f.s.map(|v| v as f32),
            d: f.d.map(|d| d.map(|v| v as f32)),
        }
    }
}

impl PackedFamily {
    /// The family member at RGB `x`, as [`Family::at`] (in `f64` from the stored `f32`).
    pub fn at(&self, x: DVec3) -> Samples {
        let dx = x - self.p;
        std::array::from_fn(|i| {
            self.s[i] as f64
                + dx.x * self.d[0][i] as f64
                + dx.y * self.d[1][i] as f64
                + dx.z * self.d[2][i] as f64
        })
    }

    /// `acc += phi · bounded_mix(base, self.at(x))` in `f32`, without building the mixed
    /// spectrum: a member inside `[0, 1]` (the common case) is added as it is, and only one that
    /// leaves it takes [`bounded_step`] towards `base`. The model's load blends millions of
    /// family members. On x86-64 CPUs with AVX2 (detected at run time) the loops run eight
    /// samples at a time, with the same operations, so the same bits.
    pub fn add_bounded(
        &self,
        base: &[f32; N_SAMPLES],
        x: DVec3,
        phi: f32,
        acc: &mut [f32; N_SAMPLES],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is present.
            return unsafe { self.add_bounded_avx2(base, x, phi, acc) };
        }
        self.add_bounded_any(base, x, phi, acc)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn add_bounded_avx2(
        &self,
        base: &[f32; N_SAMPLES],
        x: DVec3,
        phi: f32,
        acc: &mut [f32; N_SAMPLES],
    ) {
        self.add_bounded_any(base, x, phi, acc)
    }

    /// [`PackedFamily::add_bounded`]: the member into the stack and whether it leaves `[0, 1]`,
    /// then the sum, through the bounded step only when it does.
    #[inline(always)]
    fn add_bounded_any(
        &self,
        base: &[f32; N_SAMPLES],
        x: DVec3,
        phi: f32,
        acc: &mut [f32; N_SAMPLES],
    ) {
        let dx = (x - self.p).as_vec3();
        let member: [f32; N_SAMPLES] = std::array::from_fn(|i| {
            self.s[i] + dx.x * self.d[0][i] + dx.y * self.d[1][i] + dx.z * self.d[2][i]
        });
        let outside = member
            .iter()
            .fold(false, |o, m| o | !(0.0..=1.0).contains(m));
        if !outside {
            for i in 0..N_SAMPLES {
                acc[i] += phi * member[i];
            }
            return;
        }
        let s = bounded_step(&base.map(|v| v as f64), &member.map(|v| v as f64)) as f32;
        for i in 0..N_SAMPLES {
            acc[i] += phi * (base[i] + s * (member[i] - base[i])).clamp(0.0, 1.0);
        }
    }
}

/// Moves from `base` towards `target` as far as the result stays inside `[0, 1]`:
/// returns `base + s (target − base)` with the largest `s ∈ [0, 1]` that does, and `s`.
///
/// When both spectra have the same RGB, so does the result (RGB is linear).
pub fn bounded_mix(base: &Samples, target: &Samples) -> (Samples, f64) {
    let s = bounded_step(base, target);
    (
        std::array::from_fn(|i| (base[i] + s * (target[i] - base[i])).clamp(0.0, 1.0)),
        s,
    )
}

/// The `s` of [`bounded_mix`]: the largest step in `[0, 1]` from `base` (clamped into `[0, 1]`)
/// towards `target` that stays inside `[0, 1]`.
pub fn bounded_step(base: &Samples, target: &Samples) -> f64 {
    let mut s: f64 = 1.0;
    for i in 0..N_SAMPLES {
        let (b, t) = (base[i].clamp(0.0, 1.0), target[i]);
        if t > 1.0 && t > b {
            s = s.min((1.0 - b) / (t - b));
        } else if t < 0.0 && t < b {
            s = s.min(b / (b - t));
        }
    }
    s.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use uplift_spectral::colour::Gamut;

    fn chip() -> Samples {
        std::array::from_fn(|i| 0.1 + 0.6 / (1.0 + (-(i as f64 - 50.0) / 6.0).exp()))
    }

    /// The packed family's fused blend gives `bounded_mix` followed by the sum to `f32` round-off,
    /// inside the family's reach (the member added as it is) and far outside it (the step cut).
    #[test]
    fn packed_add_bounded_is_bounded_mix_then_sum() {
        let space = RgbSpace::new(Gamut::Srgb);
        let f = Family::new(&space, &chip());
        let packed = PackedFamily::from(&f);
        let base: Samples = std::array::from_fn(|i| 0.02 + 0.9 * (i as f64 / 80.0).powi(2));
        for (k, dx) in [
            DVec3::ZERO,
            DVec3::new(0.01, -0.005, 0.002),
            DVec3::new(0.4, -0.3, 0.2),
            DVec3::new(-0.5, 0.6, 0.9),
        ]
        .into_iter()
        .enumerate()
        {
            let x = f.p + dx;
            let phi = 0.3 + 0.1 * k as f64;
            let mut want: Samples = std::array::from_fn(|i| i as f64 * 1e-3);
            let mut got = want.map(|v| v as f32);
            let (mixed, step) = bounded_mix(&base, &f.at(x));
            assert_eq!(step < 1.0, k >= 2, "offset {dx}: step {step}");
            for (w, m) in want.iter_mut().zip(mixed) {
                *w += phi * m;
            }
            packed.add_bounded(&base.map(|v| v as f32), x, phi as f32, &mut got);
            let worst = want
                .iter()
                .zip(&got)
                .map(|(a, b)| (a - *b as f64).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-6, "offset {dx}: {worst:e}");
            let at = packed.at(x);
            assert!(at.iter().zip(f.at(x)).all(|(a, b)| (a - b).abs() < 1e-6));
        }
    }

    #[test]
    fn family_is_exact_in_rgb_and_at_its_centre() {
        let space = RgbSpace::new(Gamut::Srgb);
        let f = Family::new(&space, &chip());
        assert!(f
            .at(f.p)
            .iter()
            .zip(chip().iter())
            .all(|(a, b)| (a - b).abs() < 1e-15));
        for x in [
            f.p + DVec3::new(0.01, -0.005, 0.002),
            f.p - DVec3::splat(0.02),
        ] {
            assert!((space.rgb(&f.at(x)) - x).length() < 1e-12);
            assert!(f.fits_at(x));
        }
    }

    #[test]
    fn bounded_mix_keeps_rgb_and_bounds() {
        let space = RgbSpace::new(Gamut::Srgb);
        // Target: mid grey plus a large wiggle whose RGB is projected out, so it leaves [0, 1].
        let f = Family::new(&space, &[0.5; N_SAMPLES]);
        let wiggle: Samples = std::array::from_fn(|i| 0.9 * (i as f64 / 3.0).sin());
        let x = f.p + space.rgb(&wiggle);
        let wild: Samples = std::array::from_fn(|i| 0.5 + wiggle[i] - (f.at(x)[i] - 0.5));
        assert!((space.rgb(&wild) - f.p).length() < 1e-9);
        assert!(wild.iter().any(|v| *v < 0.0 || *v > 1.0));
        let (m, s) = bounded_mix(&[0.5; N_SAMPLES], &wild);
        assert!(s > 0.0 && s < 1.0, "{s}");
        assert!(m.iter().all(|v| (0.0..=1.0).contains(v)));
        assert!(
            m.iter().any(|v| *v == 0.0 || *v == 1.0),
            "goes as far as the bounds allow"
        );
        assert!((space.rgb(&m) - f.p).length() < 1e-9);
    }
}
