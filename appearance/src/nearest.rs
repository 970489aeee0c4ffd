//! The nearest colours a constraint's RGB can reach, for targets outside its mismatch regions.
//!
//! "Nearest" is in CIELAB: the reflectance `r` in [0, 1] with the constraint's RGB minimising
//! `Σ_k |Lab_k(W_k r) − t_k|²` over its targets `k`. CIELAB is not linear in XYZ, so this is
//! Gauss–Newton: linearise each `Lab_k` at the current colour by its Jacobian `J_k`, solve the
//! convex quadratic program, repeat until the colours settle (a few rounds). The reported
//! distance is CIEDE2000.

use crate::program::{self, Dense, Outcome};
use crate::rows::{add_scaled, colour_rows, lab_rows, roughness};
use crate::target::{target_xyz, AppearanceConstraint, AppearanceError};
use glam::DVec3;
use uplift_spectral::colour::{Lab, RgbSpace};
use uplift_spectral::spectrum::N_SAMPLES;

/// Rounds of re-linearisation at most, and the CIELAB change that ends them.
const ROUNDS: usize = 12;
const SETTLED: f64 = 1e-7;

/// A tiny roughness weight: among the reflectances reaching the nearest colours, the smooth one
/// (it makes the program strictly convex; its pull on the colours is far below 0.001 ΔE).
const SMOOTHING: f64 = 1e-7;

/// The reflectance reaching the colours nearest `c`'s targets, and those colours (one per target).
pub(crate) fn nearest(
    space: &RgbSpace,
    c: &AppearanceConstraint,
) -> Result<(Vec<f64>, Vec<Lab>), AppearanceError> {
    let lights: Vec<_> = c.targets.iter().map(target_xyz).collect();
    let mut at: Vec<DVec3> = lights.iter().map(|(_, xyz)| *xyz).collect();
    let rough = roughness();
    let eq = colour_rows(&space.rgb_weights, c.rgb);
    let mut best = None;
    for _ in 0..ROUNDS {
        let mut p: Dense = vec![[0.0; N_SAMPLES]; N_SAMPLES];
        add_scaled(&mut p, &rough, SMOOTHING);
        let mut q = [0.0; N_SAMPLES];
        for ((light, _), (target, x)) in lights.iter().zip(c.targets.iter().zip(&at)) {
            let white = light.white();
            let j = Lab::jacobian(*x, white);
            let lab = Lab::from_xyz(*x, white);
            let a = lab_rows(&j, light.weights());
            // Lab(W r) ≈ lab + J (W r − x): minimise |A r − k|², k = J x + t − lab.
            let k = [
                j[0].dot(*x) + target.lab.l - lab.l,
                j[1].dot(*x) + target.lab.a - lab.a,
                j[2].dot(*x) + target.lab.b - lab.b,
            ];
            for row in 0..3 {
                for u in 0..N_SAMPLES {
                    q[u] -= 2.0 * a[row][u] * k[row];
                    for v in 0..N_SAMPLES {
                        p[u][v] += 2.0 * a[row][u] * a[row][v];
                    }
                }
            }
        }
        let r = match program::solve(Some(&p), &q, &eq) {
            Outcome::Solved(r) => r,
            Outcome::Infeasible => {
                return Err(AppearanceError::RgbUnreachable {
                    name: c.name.clone(),
                    rgb: c.rgb,
                })
            }
            Outcome::Failed(detail) => {
                return Err(AppearanceError::Solver {
                    name: c.name.clone(),
                    detail,
                })
            }
        };
        let next: Vec<DVec3> = lights.iter().map(|(light, _)| light.xyz(&r)).collect();
        let moved = lights
            .iter()
            .zip(next.iter().zip(&at))
            .map(|((light, _), (n, o))| {
                let w = light.white();
                uplift_spectral::colour::delta_e76(Lab::from_xyz(*n, w), Lab::from_xyz(*o, w))
            })
            .fold(0.0, f64::max);
        at = next;
        best = Some(r);
        if moved < SETTLED {
            break;
        }
    }
    let r = best.unwrap_or_else(|| vec![0.0; N_SAMPLES]);
    let labs = lights
        .iter()
        .zip(&at)
        .map(|((light, _), x)| Lab::from_xyz(*x, light.white()))
        .collect();
    Ok((r, labs))
}
