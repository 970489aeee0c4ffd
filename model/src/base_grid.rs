//! The base grid's fit: the moment-coefficient problem ([`uplift_solve::least_squares`] solves
//! it) and the outward, round-by-round fit of a regular grid of vertices (thesis algorithms 1
//! and 3).
//!
//! The residuals are the three RGB differences `rgb(reconstruct(c)) − target` in linear RGB of the
//! model's gamut (thesis 4.1.3: absolute per-channel residuals beat ΔE and Euclidean costs).
//! Coefficients outside the bounded moment space get large residuals, so LM rejects the step.

use crate::moments::Mese;
use argmin::core::{CostFunction, Error, Operator};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use uplift_solve::{least_squares, sum_sq};
use uplift_spectral::colour::RgbSpace;

/// Residual returned for parameters with no valid reconstruction.
const INFEASIBLE: f64 = 1e3;

/// The moment-coefficient problem: coefficients → RGB residuals against a target.
pub struct MomentProblem<'a> {
    /// Space whose linear RGB is matched.
    pub space: &'a RgbSpace,
    /// Target linear RGB.
    pub target: DVec3,
}

impl Operator for MomentProblem<'_> {
    type Param = Vec<f64>;
    type Output = Vec<f64>;
    fn apply(&self, c: &Vec<f64>) -> Result<Vec<f64>, Error> {
        Ok(match Mese::new(c) {
            Ok(m) => {
                let d = self.space.rgb(&m.eval_grid()) - self.target;
                vec![d.x, d.y, d.z]
            }
            Err(_) => vec![INFEASIBLE; 3],
        })
    }
}

impl CostFunction for MomentProblem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, c: &Vec<f64>) -> Result<f64, Error> {
        Ok(sum_sq(&self.apply(c)?))
    }
}

/// Settings of the vertex fits.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct FitOptions {
    /// A vertex is fitted when its RGB lies within this Euclidean distance of its target (linear RGB).
    pub threshold: f64,
    /// Iteration cap per LM run.
    pub max_iters: u64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            threshold: 1e-6,
            max_iters: 60,
        }
    }
}

/// One fitted vertex: coefficients and how far its RGB stayed from the target.
#[derive(Clone, Debug)]
pub struct VertexFit {
    /// Moment coefficients (3 for regular vertices).
    pub coeffs: Vec<f64>,
    /// Euclidean linear-RGB distance between reconstruction and target.
    pub distance: f64,
}

/// Fits coefficients to `target` from `prior`.
pub fn fit_coefficients(
    space: &RgbSpace,
    target: DVec3,
    prior: &[f64],
    opts: &FitOptions,
) -> VertexFit {
    let problem = MomentProblem { space, target };
    let sol = least_squares(
        problem,
        prior.to_vec(),
        opts.threshold * opts.threshold,
        opts.max_iters,
    );
    VertexFit {
        coeffs: sol.params,
        distance: sol.cost.sqrt(),
    }
}

/// A regular grid of `(n + 1)³` vertices over the unit RGB cube, fitted outward from its centre.
#[derive(Clone, Debug)]
pub struct GridFit {
    /// Cells per axis.
    pub cells: u32,
    /// Three coefficients per vertex, index `x + (n+1)(y + (n+1) z)`; black and white are exact
    /// constants and carry `c_0 = 0` / `c_0 = 1`, which [`crate::model`] treats as such.
    pub coeffs: Vec<[f64; 3]>,
    /// Fitting distance per vertex (linear RGB).
    pub distance: Vec<f64>,
    /// Number of outward rounds.
    pub rounds: u32,
}

impl GridFit {
    /// Vertices whose fitting distance exceeds `threshold`.
    pub fn failures(&self, threshold: f64) -> usize {
        self.distance.iter().filter(|d| **d > threshold).count()
    }

    /// Vertices fitted (the others were not needed).
    pub fn fitted(&self) -> usize {
        self.distance.iter().filter(|d| !d.is_nan()).count()
    }
}

/// Prior of the centre vertex, mid grey (thesis 3.1.2).
pub const CENTRE_PRIOR: [f64; 3] = [0.5, 0.0, 0.0];

/// Fits every vertex of a regular grid with `cells` cells per axis (thesis algorithm 3).
///
/// Round `k` holds the vertices at Chebyshev distance `k` from the centre; each is fitted from the
/// coefficients of its already-fitted neighbours (the one towards the centre first, then the
/// others while the threshold is missed), in parallel within the round. `progress(done, total)` is
/// called after each round.
pub fn fit_grid(
    space: &RgbSpace,
    cells: u32,
    opts: &FitOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> GridFit {
    fit_grid_where(space, cells, opts, None, progress)
}

/// Vertex index `x + (n+1)(y + (n+1) z)` of the regular grid with `cells` cells per axis.
pub fn grid_index(cells: u32, x: u32, y: u32, z: u32) -> usize {
    let s = cells as usize + 1;
    x as usize + s * (y as usize + s * z as usize)
}

/// The vertices a fit of `wanted` needs: `wanted` and, for each, the chain of neighbours towards
/// the centre whose coefficients seed it. Fitting just these reproduces the full grid's values
/// there (the fit is deterministic and the first prior is always the neighbour towards the centre).
pub fn with_prior_chains(cells: u32, wanted: &[bool]) -> Vec<bool> {
    let n = cells as i64;
    let centre = n / 2;
    let side = (n + 1) as usize;
    let mut need = wanted.to_vec();
    for (i, _) in wanted.iter().enumerate().filter(|(_, w)| **w) {
        let mut v = [
            (i % side) as i64,
            ((i / side) % side) as i64,
            (i / side / side) as i64,
        ];
        while v != [centre; 3] {
            v = v.map(|c| c - (c - centre).signum());
            let j = grid_index(cells, v[0] as u32, v[1] as u32, v[2] as u32);
            if need[j] {
                break;
            }
            need[j] = true;
        }
    }
    need
}

/// [`fit_grid`] restricted to the vertices marked in `only` (all when `None`); the others keep
/// NaN coefficients and distances. `only` should be closed under prior chains ([`with_prior_chains`]).
pub fn fit_grid_where(
    space: &RgbSpace,
    cells: u32,
    opts: &FitOptions,
    only: Option<&[bool]>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> GridFit {
    let n = cells as i64;
    let side = (n + 1) as usize;
    let total = side * side * side;
    let idx = |x: i64, y: i64, z: i64| (x + (n + 1) * (y + (n + 1) * z)) as usize;
    let centre = n / 2;
    let cheb = |x: i64, y: i64, z: i64| {
        (x - centre)
            .abs()
            .max((y - centre).abs())
            .max((z - centre).abs())
    };
    let max_round = centre.max(n - centre);
    let mut coeffs = vec![[f64::NAN; 3]; total];
    let mut distance = vec![f64::NAN; total];
    let wanted = |i: usize| only.is_none_or(|m| m.get(i).copied().unwrap_or(false));
    let report_total = only.map_or(total, |m| m.iter().filter(|b| **b).count());
    let mut done = 0usize;
    for round in 0..=max_round {
        let mut members = vec![];
        for z in 0..=n {
            for y in 0..=n {
                for x in 0..=n {
                    if cheb(x, y, z) == round && wanted(idx(x, y, z)) {
                        members.push((x, y, z));
                    }
                }
            }
        }
        let fits: Vec<(usize, [f64; 3], f64)> = members
            .par_iter()
            .map(|&(x, y, z)| {
                let target = DVec3::new(x as f64, y as f64, z as f64) / n as f64;
                let i = idx(x, y, z);
                if target == DVec3::ZERO {
                    return (i, [0.0, 0.0, 0.0], 0.0);
                }
                if target == DVec3::ONE {
                    return (i, [1.0, 0.0, 0.0], 0.0);
                }
                if round == 0 {
                    let f = fit_coefficients(space, target, &CENTRE_PRIOR, opts);
                    return (i, [f.coeffs[0], f.coeffs[1], f.coeffs[2]], f.distance);
                }
                // Neighbours of the previous round, the one towards the centre first.
                let toward = |v: i64| v - (v - centre).signum();
                let mut priors = vec![idx(toward(x), toward(y), toward(z))];
                for dz in -1..=1 {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            let (a, b, c) = (x + dx, y + dy, z + dz);
                            let inside = (0..=n).contains(&a)
                                && (0..=n).contains(&b)
                                && (0..=n).contains(&c);
                            if inside && cheb(a, b, c) == round - 1 && idx(a, b, c) != priors[0] {
                                priors.push(idx(a, b, c));
                            }
                        }
                    }
                }
                let mut best = ([0.5, 0.0, 0.0], f64::INFINITY);
                for p in priors {
                    let prior = coeffs[p];
                    if !(prior[0] > 0.0 && prior[0] < 1.0) {
                        continue;
                    }
                    let f = fit_coefficients(space, target, &prior, opts);
                    if f.distance < best.1 {
                        best = ([f.coeffs[0], f.coeffs[1], f.coeffs[2]], f.distance);
                    }
                    if best.1 <= opts.threshold {
                        break;
                    }
                }
                if !best.1.is_finite() {
                    let f = fit_coefficients(space, target, &CENTRE_PRIOR, opts);
                    best = ([f.coeffs[0], f.coeffs[1], f.coeffs[2]], f.distance);
                }
                (i, best.0, best.1)
            })
            .collect();
        done += fits.len();
        for (i, c, d) in fits {
            coeffs[i] = c;
            distance[i] = d;
        }
        progress(done, report_total);
    }
    GridFit {
        cells,
        coeffs,
        distance,
        rounds: max_round as u32 + 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uplift_spectral::colour::Gamut;

    #[test]
    fn fits_mid_grey_exactly() {
        let space = RgbSpace::new(Gamut::Srgb);
        let f = fit_coefficients(
            &space,
            DVec3::splat(0.3),
            &CENTRE_PRIOR,
            &FitOptions::default(),
        );
        assert!(f.distance < 1e-6, "{f:?}");
        assert!((f.coeffs[0] - 0.3).abs() < 1e-4);
    }

    #[test]
    fn fits_a_saturated_colour() {
        let space = RgbSpace::new(Gamut::Srgb);
        let target = DVec3::new(0.6, 0.2, 0.1);
        let f = fit_coefficients(&space, target, &CENTRE_PRIOR, &FitOptions::default());
        assert!(f.distance < 1e-6, "{f:?}");
        let back = space.rgb(&crate::moments::reconstruct(&f.coeffs).unwrap());
        assert!((back - target).length() < 1e-6);
    }

    #[test]
    fn small_grid_fits_nearly_everywhere() {
        let space = RgbSpace::new(Gamut::Srgb);
        let g = fit_grid(&space, 4, &FitOptions::default(), &|_, _| {});
        assert_eq!(g.coeffs.len(), 125);
        assert!(g.distance.iter().all(|d| d.is_finite()));
        // Interior vertices are all reachable.
        for z in 1..4 {
            for y in 1..4 {
                for x in 1..4 {
                    let d = g.distance[x + 5 * (y + 5 * z)];
                    assert!(d < 1e-6, "({x},{y},{z}) {d}");
                }
            }
        }
    }
}
