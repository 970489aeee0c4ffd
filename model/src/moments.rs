//! Trigonometric moments of a mirrored, unwarped reflectance and their bounded MESE reconstruction
//! (Peters, Merzbach, Hanika, Dachsbacher, "Using Moments to Represent Bounded Signals for Spectral
//! Rendering", ACM TOG 38(4), 2019).
//!
//! Wavelength maps to phase `φ(λ) = π (λ − 380)/(780 − 380) − π ∈ [−π, 0]`; the signal is mirrored,
//! so `m` moments are the `m + 1` real numbers `c_j = (1/π) ∫_{−π}^{0} g(φ) cos(jφ) dφ`. We call a
//! vector of them *coefficients*: "3 coefficients" means `c_0, c_1, c_2`.
//!
//! [`Mese::new`] does the per-spectrum work (exponential moments, Levinson recursion) once;
//! [`Mese::eval`] is the `O(m)` per-wavelength part.

use num_complex::Complex64;
use std::f64::consts::PI;
use uplift_spectral::spectrum::{Samples, LAMBDA_MAX, LAMBDA_MIN, N_SAMPLES};

/// Phase of wavelength `lambda` (nm), in `[−π, 0]`.
#[inline]
pub fn phase(lambda: f64) -> f64 {
    PI * (lambda - LAMBDA_MIN) / (LAMBDA_MAX - LAMBDA_MIN) - PI
}

/// Phase of sample `i` of the standard grid.
#[inline]
pub fn grid_phase(i: usize) -> f64 {
    PI * i as f64 / (N_SAMPLES - 1) as f64 - PI
}

/// `e^{−iφ}` at every [`grid_phase`], computed once: the base fit and the representation search
/// evaluate millions of spectra on the grid, and a sine and cosine per sample were a tenth of
/// their time.
fn grid_phasors() -> &'static [Complex64; N_SAMPLES] {
    static TABLE: std::sync::OnceLock<[Complex64; N_SAMPLES]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| Complex64::from_polar(1.0, -grid_phase(i))))
}

/// `count` coefficients `c_0 … c_{count−1}` of a standard-grid spectrum joined by straight lines,
/// integrated exactly: each segment `g = aφ + b` contributes
/// `[(aφ + b) sin(jφ)/j + a cos(jφ)/j²]` (and `[aφ²/2 + bφ]` for `j = 0`).
pub fn coefficients(samples: &Samples, count: usize) -> Vec<f64> {
    (0..count).map(|j| coefficient(samples, j)).collect()
}

/// Coefficient `c_j` alone, as [`coefficients`] computes it (the same bits): `c_j` does not
/// depend on how many coefficients are taken, so a growing count needs only the new ones.
pub fn coefficient(samples: &Samples, j: usize) -> f64 {
    let jf = j as f64;
    let mut c = 0.0;
    for i in 0..N_SAMPLES - 1 {
        let (p0, p1) = (grid_phase(i), grid_phase(i + 1));
        let (g0, g1) = (samples[i], samples[i + 1]);
        let a = (g1 - g0) / (p1 - p0);
        let b = g0 - a * p0;
        c += if j == 0 {
            (a * p1 * p1 / 2.0 + b * p1) - (a * p0 * p0 / 2.0 + b * p0)
        } else {
            let prim = |p: f64| (a * p + b) * (jf * p).sin() / jf + a * (jf * p).cos() / (jf * jf);
            prim(p1) - prim(p0)
        };
    }
    c / PI
}

/// Why coefficients have no bounded reconstruction (they lie outside the moment space of
/// functions with values in `[0, 1]`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("coefficients lie outside the moment space of reflectances in [0, 1]")]
pub struct NotBounded;

/// A bounded MESE reconstruction with its per-spectrum precomputation done.
#[derive(Clone, Debug)]
pub struct Mese {
    /// Exponential moments `e_0 … e_m` (with `e_0` doubled, as the Herglotz transform uses it).
    e: Vec<Complex64>,
    /// `q_j = 2π r_j` from Levinson's recursion.
    q: Vec<Complex64>,
}

impl Mese {
    /// Precomputes the reconstruction of coefficients `c_0 … c_m`.
    ///
    /// Fails when the Toeplitz matrix of exponential moments is not positive definite, i.e. the
    /// coefficients describe no reflectance bounded to `[0, 1]` (this includes `c_0 ∉ (0, 1)`).
    pub fn new(c: &[f64]) -> Result<Mese, NotBounded> {
        if c.is_empty() || !c.iter().all(|v| v.is_finite()) || c[0] <= 0.0 || c[0] >= 1.0 {
            return Err(NotBounded);
        }
        let m = c.len() - 1;
        let mut e = vec![Complex64::new(0.0, 0.0); m + 1];
        e[0] = Complex64::from_polar(1.0 / (4.0 * PI), PI * (c[0] - 0.5));
        for k in 1..=m {
            let mut sum = Complex64::new(0.0, 0.0);
            for j in 0..k {
                let factor = Complex64::new(0.0, 2.0 * PI * (k - j) as f64 / k as f64);
                sum += factor * c[k - j] * e[j];
            }
            e[k] = sum;
        }
        e[0] *= 2.0;

        // Levinson's recursion: first column of the inverse Toeplitz matrix, up to scale.
        let mut r = vec![Complex64::new(0.0, 0.0); m + 1];
        r[0] = Complex64::new(1.0 / e[0].re, 0.0);
        for n in 1..=m {
            let mut d = r[0] * e[n];
            for j in 1..n {
                d += r[j] * e[n - j];
            }
            let denom = 1.0 - d.norm_sqr();
            if denom <= 1e-14 || !denom.is_finite() {
                return Err(NotBounded);
            }
            let f = 1.0 / denom;
            let old = r.clone();
            for j in 1..n {
                r[j] = f * (old[j] - old[n - j].conj() * d);
            }
            r[n] = -f * old[0] * d;
            r[0] = f * old[0];
        }
        let q = r.into_iter().map(|v| 2.0 * PI * v).collect();
        Ok(Mese { e, q })
    }

    /// Number of coefficients this reconstruction was built from.
    pub fn len(&self) -> usize {
        self.e.len()
    }

    /// Always false (at least `c_0`).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Reflectance at phase `phi`, in `[0, 1]`: `atan2(Im H, Re H)/π + 1/2` with the Herglotz
    /// transform `H = e_0 + 2 Σ_{j=1}^{m} p_{m−j} e_j / p_m`, `p_j = q_j + p_{j−1} z̄`, `z = e^{iφ}`.
    #[inline]
    pub fn eval(&self, phi: f64) -> f64 {
        self.eval_at(Complex64::from_polar(1.0, -phi))
    }

    /// [`Mese::eval`] at the phase whose conjugate unit phasor `e^{−iφ}` is `zc`.
    #[inline]
    fn eval_at(&self, zc: Complex64) -> f64 {
        let m = self.e.len() - 1;
        // p_j for j = 0..=m; the sum needs p_{m-j} for j = 1..=m, i.e. p_0..p_{m-1}.
        let mut p = self.q[0];
        let mut sum = Complex64::new(0.0, 0.0);
        // Accumulate Σ_{j=1}^{m} p_{m−j} e_j: p_k pairs with e_{m−k}.
        for k in 0..m {
            sum += p * self.e[m - k];
            p = self.q[k + 1] + p * zc;
        }
        let h = self.e[0] + 2.0 * sum / p;
        h.im.atan2(h.re) / PI + 0.5
    }

    /// Reconstruction on the standard grid.
    pub fn eval_grid(&self) -> Samples {
        let phasors = grid_phasors();
        std::array::from_fn(|i| self.eval_at(phasors[i]))
    }
}

/// Reconstructs coefficients on the standard grid (convenience for [`Mese::new`] + [`Mese::eval_grid`]).
pub fn reconstruct(c: &[f64]) -> Result<Samples, NotBounded> {
    Ok(Mese::new(c)?.eval_grid())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn smooth(a: f64, b: f64, f: f64) -> Samples {
        std::array::from_fn(|i| {
            let t = i as f64 / 80.0;
            (a + b * (f * t * 6.0).sin()).clamp(0.01, 0.99)
        })
    }

    /// The grid's tabled phasors give the bits of evaluating at each grid phase.
    #[test]
    fn eval_grid_is_eval_at_each_grid_phase() {
        let c = coefficients(&smooth(0.4, 0.3, 1.7), 12);
        let m = Mese::new(&c).unwrap();
        let grid = m.eval_grid();
        for (i, v) in grid.iter().enumerate() {
            assert_eq!(v.to_bits(), m.eval(grid_phase(i)).to_bits(), "sample {i}");
        }
    }

    #[test]
    fn constants_reproduce_for_every_count() {
        for r in [0.01, 0.2, 0.5, 0.83, 0.99] {
            for count in 1..=32 {
                let c = coefficients(&[r; N_SAMPLES], count);
                assert!((c[0] - r).abs() < 1e-12);
                assert!(c[1..].iter().all(|v| v.abs() < 1e-12), "{c:?}");
                let s = reconstruct(&c).unwrap();
                assert!(
                    s.iter().all(|v| (v - r).abs() < 1e-9),
                    "r={r} count={count}"
                );
            }
        }
    }

    #[test]
    fn black_and_white_are_outside_the_open_moment_space() {
        assert_eq!(Mese::new(&[0.0, 0.0, 0.0]).unwrap_err(), NotBounded);
        assert_eq!(Mese::new(&[1.0, 0.0, 0.0]).unwrap_err(), NotBounded);
        assert!(Mese::new(&[0.5, 0.9, 0.0]).is_err());
    }

    /// Moments of the reconstruction (on a fine grid) equal the input moments.
    #[test]
    fn moment_matching() {
        let s = smooth(0.45, 0.3, 1.3);
        for count in [3, 6, 11, 21, 31] {
            let c = coefficients(&s, count);
            let mese = Mese::new(&c).unwrap();
            let n = 20_000;
            let mut back = vec![0.0; count];
            for k in 0..n {
                let p0 = -PI + PI * k as f64 / n as f64;
                let p1 = -PI + PI * (k + 1) as f64 / n as f64;
                let mid = 0.5 * (p0 + p1);
                let g = mese.eval(mid);
                for (j, b) in back.iter_mut().enumerate() {
                    *b += g * (j as f64 * mid).cos() * (p1 - p0) / PI;
                }
            }
            for j in 0..count {
                assert!(
                    (back[j] - c[j]).abs() < 2e-4,
                    "count {count} j {j}: {} vs {}",
                    back[j],
                    c[j]
                );
            }
        }
    }

    #[test]
    fn error_falls_with_count() {
        let s = smooth(0.4, 0.35, 2.1);
        let err = |count| {
            let r = reconstruct(&coefficients(&s, count)).unwrap();
            r.iter()
                .zip(&s)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        assert!(err(6) < err(3));
        assert!(err(16) < err(6));
        assert!(err(31) < 0.05, "{}", err(31));
    }

    proptest! {
        #[test]
        fn reconstruction_is_bounded(vals in proptest::collection::vec(0.0f64..=1.0, 9), count in 2usize..24) {
            // A random bounded spectrum: piecewise linear through 9 knots.
            let s: Samples = std::array::from_fn(|i| {
                let x = i as f64 / 10.0;
                let k = (x.floor() as usize).min(7);
                let t = x - k as f64;
                vals[k] * (1.0 - t) + vals[k + 1] * t
            });
            let c = coefficients(&s, count);
            if let Ok(m) = Mese::new(&c) {
                for k in 0..400 {
                    let v = m.eval(-PI + PI * k as f64 / 399.0);
                    prop_assert!((0.0..=1.0).contains(&v), "{v}");
                }
            } else {
                // Only spectra touching 0 or 1 everywhere-ish may sit on the moment-space boundary.
                prop_assert!(c[0] < 1e-3 || c[0] > 1.0 - 1e-3 || s.iter().all(|v| *v < 1e-3 || *v > 1.0 - 1e-3));
            }
        }
    }
}
