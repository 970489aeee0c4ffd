//! The linear pieces the programs are built from: colour-matching equalities and the roughness
//! of a reflectance.

use crate::program::{Dense, Equality};
use glam::DVec3;
use uplift_spectral::spectrum::N_SAMPLES;

/// Three equalities `w_c · r = v_c`, one per row of `weights` (RGB or XYZ weights of a light).
pub(crate) fn colour_rows(weights: &[[f64; N_SAMPLES]; 3], value: DVec3) -> [Equality; 3] {
    std::array::from_fn(|c| Equality {
        weights: weights[c],
        value: value[c],
    })
}

/// `P = 2 DᵀD` for the second differences `(D r)_i = r_i − 2 r_{i+1} + r_{i+2}`, so that
/// `½ rᵀ P r = Σ (D r)_i²`, the roughness the smoothest reflectance minimises.
pub(crate) fn roughness() -> Dense {
    let mut p: Dense = vec![[0.0; N_SAMPLES]; N_SAMPLES];
    for i in 0..N_SAMPLES - 2 {
        let d = [(i, 1.0), (i + 1, -2.0), (i + 2, 1.0)];
        for &(a, va) in &d {
            for &(b, vb) in &d {
                p[a][b] += 2.0 * va * vb;
            }
        }
    }
    p
}

/// `out += s · M`, elementwise.
pub(crate) fn add_scaled(out: &mut Dense, m: &Dense, s: f64) {
    for (o, r) in out.iter_mut().zip(m) {
        for (x, y) in o.iter_mut().zip(r) {
            *x += s * y;
        }
    }
}

/// The rows `J W` (3 × N): how CIELAB, linearised by its Jacobian `J`, moves with the reflectance
/// through XYZ weights `W`.
pub(crate) fn lab_rows(j: &[DVec3; 3], w: &[[f64; N_SAMPLES]; 3]) -> [[f64; N_SAMPLES]; 3] {
    std::array::from_fn(|row| {
        std::array::from_fn(|i| j[row].dot(DVec3::new(w[0][i], w[1][i], w[2][i])))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roughness_of_a_line_is_zero_and_of_a_kink_is_its_squared_jump() {
        let p = roughness();
        let energy = |r: &[f64; N_SAMPLES]| {
            let mut e = 0.0;
            for a in 0..N_SAMPLES {
                for b in 0..N_SAMPLES {
                    e += 0.5 * r[a] * p[a][b] * r[b];
                }
            }
            e
        };
        let line: [f64; N_SAMPLES] = std::array::from_fn(|i| 0.1 + 0.01 * i as f64);
        assert!(energy(&line).abs() < 1e-12);
        let mut kink = [0.0; N_SAMPLES];
        kink[40] = 1.0; // second differences 1, −2, 1 around it
        assert!((energy(&kink) - 6.0).abs() < 1e-12);
    }
}
