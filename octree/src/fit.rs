//! Fitting spectra to RGB targets: a Levenberg–Marquardt solver in argmin's framework, the
//! moment-coefficient problem it solves, and the outward, round-by-round fit of a regular grid of
//! vertices (thesis algorithms 1 and 3).
//!
//! The residuals are the three RGB differences `rgb(reconstruct(c)) − target` in linear RGB of the
//! model's gamut (thesis 4.1.3: absolute per-channel residuals beat ΔE and Euclidean costs).
//! Coefficients outside the bounded moment space get large residuals, so LM rejects the step.

use crate::colour::RgbSpace;
use crate::moments::Mese;
use argmin::core::{
    CostFunction, Error, Executor, IterState, Operator, Problem, Solver, State, TerminationReason,
    TerminationStatus, KV,
};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Residual returned for parameters with no valid reconstruction.
const INFEASIBLE: f64 = 1e3;

/// Levenberg–Marquardt for small dense problems, with a forward-difference Jacobian.
///
/// The operator maps parameters to residuals; the cost is `Σ r²`. Each iteration solves
/// `(JᵀJ + λ diag(JᵀJ)) δ = −Jᵀ r`, accepts `δ` when the cost falls (λ ← λ/3) and otherwise
/// raises λ (×4) and tries again, a few times per iteration.
#[derive(Clone, Debug)]
pub struct LevenbergMarquardt {
    lambda: f64,
    step: f64,
    residual: Vec<f64>,
    stalled: bool,
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        LevenbergMarquardt {
            lambda: 1e-3,
            step: 1e-7,
            residual: vec![],
            stalled: false,
        }
    }
}

fn sum_sq(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Solves the small symmetric system `a x = b` by Gaussian elimination with partial pivoting.
fn solve_dense(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-300 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..n {
            let (top, bottom) = a.split_at_mut(row);
            let (pivot, target) = (&top[col], &mut bottom[0]);
            let f = target[col] / pivot[col];
            for (t, p) in target[col..n].iter_mut().zip(&pivot[col..n]) {
                *t -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

type LmState = IterState<Vec<f64>, (), (), (), (), f64>;

impl<O> Solver<O, LmState> for LevenbergMarquardt
where
    O: Operator<Param = Vec<f64>, Output = Vec<f64>>,
{
    fn name(&self) -> &str {
        "Levenberg-Marquardt"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        mut state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let p = state
            .take_param()
            .ok_or_else(|| Error::msg("LM needs an initial parameter vector"))?;
        self.residual = problem.apply(&p)?;
        let cost = sum_sq(&self.residual);
        Ok((state.param(p).cost(cost), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        mut state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let p = state
            .take_param()
            .ok_or_else(|| Error::msg("LM lost its parameters"))?;
        let r = self.residual.clone();
        let cost = sum_sq(&r);
        let (n, m) = (p.len(), r.len());
        // Forward-difference Jacobian, column by column.
        let mut jac = vec![vec![0.0; n]; m];
        for j in 0..n {
            let mut q = p.clone();
            q[j] += self.step;
            let rq = problem.apply(&q)?;
            for i in 0..m {
                jac[i][j] = (rq[i] - r[i]) / self.step;
            }
        }
        let mut jtj = vec![vec![0.0; n]; n];
        let mut jtr = vec![0.0; n];
        for i in 0..m {
            for a in 0..n {
                jtr[a] += jac[i][a] * r[i];
                for b in 0..n {
                    jtj[a][b] += jac[i][a] * jac[i][b];
                }
            }
        }
        for _ in 0..8 {
            let mut a = jtj.clone();
            for (k, row) in a.iter_mut().enumerate() {
                row[k] += self.lambda * jtj[k][k].max(1e-12);
            }
            let Some(delta) = solve_dense(a, jtr.iter().map(|v| -v).collect()) else {
                self.lambda *= 4.0;
                continue;
            };
            let q: Vec<f64> = p.iter().zip(&delta).map(|(a, b)| a + b).collect();
            let rq = problem.apply(&q)?;
            let cq = sum_sq(&rq);
            if cq < cost {
                self.lambda = (self.lambda / 3.0).max(1e-12);
                self.stalled = cost - cq < 1e-16 * cost.max(1e-300);
                self.residual = rq;
                return Ok((state.param(q).cost(cq), None));
            }
            self.lambda *= 4.0;
        }
        self.stalled = true;
        Ok((state.param(p).cost(cost), None))
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        if self.stalled {
            TerminationStatus::Terminated(TerminationReason::SolverConverged)
        } else {
            TerminationStatus::NotTerminated
        }
    }
}

/// Outcome of one least-squares run.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Best parameters found.
    pub params: Vec<f64>,
    /// Cost `Σ r²` at `params`.
    pub cost: f64,
    /// Iterations taken.
    pub iterations: u64,
}

/// Minimises `Σ r(p)²` from `init` with [`LevenbergMarquardt`], stopping at `target_cost`.
pub fn least_squares<O>(op: O, init: Vec<f64>, target_cost: f64, max_iters: u64) -> Solution
where
    O: Operator<Param = Vec<f64>, Output = Vec<f64>>,
{
    let fallback = init.clone();
    let run = Executor::new(op, LevenbergMarquardt::default())
        .configure(|s| s.param(init).max_iters(max_iters).target_cost(target_cost))
        .timer(false)
        .run();
    match run {
        Ok(res) => {
            let state = res.state();
            Solution {
                params: state.get_best_param().cloned().unwrap_or(fallback),
                cost: state.get_best_cost(),
                iterations: state.get_iter(),
            }
        }
        Err(_) => Solution {
            params: fallback,
            cost: f64::INFINITY,
            iterations: 0,
        },
    }
}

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
    use crate::colour::Gamut;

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
