//! An exact solver for the mismatch region's linear program, built on its shape: a
//! bounded-variable primal simplex with three equality rows.
//!
//! ```text
//! maximise   gᵀ r
//! subject to M r = b,   0 ≤ r ≤ 1
//! ```
//!
//! over the `N` reflectance samples, `M` (3 × N) the RGB weights and `b` the RGB.
//!
//! **Vertices.** A basis is three columns `B` of `M`; every other sample sits at a bound, the set
//! `U` at 1 and the rest at 0, and the three basic samples follow from the equalities:
//! `r_B = B⁻¹ (b − Σ_{j∈U} M_j)`. So an optimum is bang-bang but for at most three samples.
//!
//! **Optimality.** The duals `λ = B⁻ᵀ g_B` price every column: its reduced cost
//! `d_j = g_j − λ · M_j` is what one unit of `r_j` gains once the basis absorbs it. The vertex is
//! optimal when no non-basic sample can move profitably, `d_j ≤ 0` at 0 and `d_j ≥ 0` at 1; then
//! `λ` attains the dual `min_λ λ · b + Σ_j max(0, g_j − λ · M_j)` with the same value.
//!
//! **A step.** A profitable `j` enters, moving by `t ≥ 0` in its direction `σ` (+1 from 0, −1
//! from 1); the basic samples move by `−t σ α`, `α = B⁻¹ M_j`. The ratio test takes the largest
//! `t` keeping them in their bounds: a basic sample reaches a bound and leaves the basis, or `j`
//! itself reaches its other bound (a bound flip, the basis unchanged).
//!
//! **Anti-cycling.** The entering sample is the one with the largest `|d_j|` (Dantzig), ties in
//! the ratio test going to the largest pivot (the best-conditioned next basis). Only a run of
//! degenerate steps (`t = 0`, the objective unchanged) can cycle; after [`DEGENERATE_RUN`] of
//! them in a row the solve switches for good to Bland's rule: the lowest-numbered profitable
//! sample enters, ties in the ratio test go to the lowest number, and that cannot cycle. The
//! objective never decreases and strictly increases between runs, so no basis repeats before the
//! switch either; an iteration cap guards against what rounding could still do.
//!
//! **Phase 1.** The first basis comes from three artificial columns `s_k e_k` (`s_k = ±1` the
//! sign of `b_k`, so they start at `|b_k| ≥ 0` with every sample at 0), the objective being to
//! drive their sum to 0. Any left above 0 (beyond [`RESIDUAL`] in RGB) means `b` is not
//! reachable, outside the object-colour solid. Afterwards they are fixed at 0, and each later objective starts from the previous
//! optimal basis, still feasible since `b` is unchanged: neighbouring directions take a few
//! pivots each.
//!
//! **Numerics.** f64 throughout; the 3 × 3 basis is inverted afresh at every step (no update to
//! drift), and refused when its condition number passes [`ILL_CONDITIONED`]. The result is
//! checked against the equalities before it is returned; any failure leaves the previous basis
//! in place and says why, for the caller to fall back on another solver.

use glam::{DMat3, DVec3};
use uplift_spectral::spectrum::N_SAMPLES;

/// The samples, then the three artificial columns of phase 1.
const COLUMNS: usize = N_SAMPLES + 3;

/// How far (in RGB) a result may miss `M r = b`: ten times below the 1e-9 the region promises,
/// and far above the rounding of a well-conditioned basis (`ε κ |b|`, κ near 1e2–1e4).
pub(crate) const RESIDUAL: f64 = 1e-10;

/// A profitable reduced cost is above this times `max |g_j|`. A vertex left with reduced costs
/// below it is within `N · 1e-11 · max |g|` of the optimum (each sample moves at most 1), about
/// 1e-10 of the support, while rounding in `d_j` is about `ε κ max |g|`, near 1e-14.
const PROFITABLE: f64 = 1e-11;

/// The smallest pivot a basic column may leave on, measured with both columns scaled to unit
/// 1-norm (`|α_i| ‖M_{B_i}‖₁ / ‖M_j‖₁`, as the condition number in [`Simplex::inverse`]): a
/// pivot `p` can take that condition number up by `1/p`. A row with a smaller one is left out of
/// the ratio test: its sample barely moves, by at most `1e-7 ‖M_j‖₁` in RGB terms per step
/// (below 1e-8), and is clamped at the end, the residual check refusing the vertex should that
/// show beyond [`RESIDUAL`].
const PIVOT: f64 = 1e-7;

/// Steps shorter than this are degenerate (samples move in [0, 1]), and ratio-test candidates
/// this close count as ties.
const DEGENERATE: f64 = 1e-12;

/// Degenerate steps in a row after which Bland's rule takes over. Degenerate vertices are common
/// here (an RGB at the white or black has every basis degenerate), and most such runs end on
/// their own in a few steps; Bland's choices ignore pivot size, so they are kept for a real stall.
const DEGENERATE_RUN: usize = 50;

/// The largest condition number of a basis accepted (see [`Simplex::inverse`]). A basis this
/// near singular keeps about six digits of its basic samples (`ε κ ≈ 2e-6`); it only stops
/// pivoting on worse ones, the residual check after the solve deciding the rest.
const ILL_CONDITIONED: f64 = 1e10;

/// Pivots allowed per solve (bound flips included): phase 1 takes about one per sample ending at
/// 1, a warm-started direction a handful.
pub(crate) const ITERATION_LIMIT: usize = 20 * COLUMNS;

/// Why the simplex stopped without an answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Failure {
    /// No `r` in [0, 1] has `M r = b`.
    Infeasible,
    /// The iteration cap was reached.
    IterationLimit,
    /// A basis was too close to singular to trust.
    IllConditioned,
    /// The vertex found misses the equalities by more than [`RESIDUAL`].
    Inaccurate,
}

/// The linear program for one RGB, keeping its last optimal basis between objectives.
#[derive(Clone, Debug)]
pub(crate) struct Simplex {
    /// `M`'s columns, then the artificial ones.
    column: [DVec3; COLUMNS],
    /// Their 1-norms.
    norm: [f64; COLUMNS],
    /// Upper bounds: 1 for samples; for artificial columns ∞ in phase 1 until they leave, 0 after.
    upper: [f64; COLUMNS],
    /// `b`.
    rhs: DVec3,
    /// The basic columns.
    basis: [usize; 3],
    /// Non-basic columns at their upper bound (always false for basic ones).
    at_upper: [bool; COLUMNS],
    /// Pivots allowed per solve.
    pub(crate) limit: usize,
    /// Degenerate steps in a row before Bland's rule ([`DEGENERATE_RUN`]).
    bland_after: usize,
}

impl Simplex {
    /// Finds a first vertex of `weights r = rhs`, `0 ≤ r ≤ 1` (phase 1), or says there is none.
    /// The artificial columns are scaled to `M`'s largest entry, so that a basis mixing both is
    /// as well conditioned as one of samples alone.
    pub(crate) fn new(
        weights: &[[f64; N_SAMPLES]; 3],
        rhs: DVec3,
        limit: usize,
    ) -> Result<Simplex, Failure> {
        let scale = weights
            .iter()
            .flatten()
            .fold(0.0f64, |m, w| m.max(w.abs()))
            .max(f64::MIN_POSITIVE);
        let mut column = [DVec3::ZERO; COLUMNS];
        for (j, c) in column.iter_mut().enumerate().take(N_SAMPLES) {
            *c = DVec3::new(weights[0][j], weights[1][j], weights[2][j]);
        }
        for k in 0..3 {
            let sign = if rhs[k] < 0.0 { -1.0 } else { 1.0 };
            column[N_SAMPLES + k][k] = sign * scale;
        }
        let mut upper = [1.0; COLUMNS];
        upper[N_SAMPLES..].fill(f64::INFINITY);
        let mut simplex = Simplex {
            column,
            norm: column.map(|c| c.abs().element_sum()),
            upper,
            rhs,
            basis: [N_SAMPLES, N_SAMPLES + 1, N_SAMPLES + 2],
            at_upper: [false; COLUMNS],
            limit,
            bland_after: DEGENERATE_RUN,
        };
        // Phase 1: maximise −Σ artificials.
        let mut gain = [0.0; COLUMNS];
        gain[N_SAMPLES..].fill(-1.0);
        simplex.run(&gain)?;
        simplex.upper[N_SAMPLES..].fill(0.0);
        let inverse = simplex.inverse()?;
        let values = simplex.basic_values(&inverse);
        let left: f64 = (0..3)
            .filter(|&i| simplex.basis[i] >= N_SAMPLES)
            .map(|i| values[i].abs() * scale)
            .sum();
        if left > RESIDUAL {
            return Err(Failure::Infeasible);
        }
        Ok(simplex)
    }

    /// The `r` maximising `gainᵀ r` (phase 2), from the last optimal basis. On failure the basis
    /// is left as it was.
    pub(crate) fn maximise(
        &mut self,
        gain: &[f64; N_SAMPLES],
    ) -> Result<[f64; N_SAMPLES], Failure> {
        let saved = (self.basis, self.at_upper);
        let mut full = [0.0; COLUMNS];
        full[..N_SAMPLES].copy_from_slice(gain);
        let solved = self.run(&full).and_then(|()| self.vertex());
        if solved.is_err() {
            (self.basis, self.at_upper) = saved;
        }
        solved
    }

    /// Pivots until no non-basic column is profitable under `gain`.
    fn run(&mut self, gain: &[f64; COLUMNS]) -> Result<(), Failure> {
        let profitable = PROFITABLE * gain.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        let mut degenerate_run = 0;
        let mut pivots = 0;
        loop {
            let inverse = self.inverse()?;
            let values = self.basic_values(&inverse);
            let duals = inverse.transpose() * DVec3::from_array(self.basis.map(|j| gain[j]));
            let bland = degenerate_run >= self.bland_after;
            let Some((entering, direction)) = self.entering(gain, duals, profitable, bland) else {
                return Ok(());
            };
            if pivots == self.limit {
                return Err(Failure::IterationLimit);
            }
            pivots += 1;
            let alpha = inverse * self.column[entering];
            let (step, leaving) = self.ratio_test(entering, direction * alpha, values, bland);
            match leaving {
                None => self.at_upper[entering] = !self.at_upper[entering],
                Some((row, to_upper)) => {
                    let out = self.basis[row];
                    self.at_upper[out] = to_upper;
                    if out >= N_SAMPLES {
                        self.upper[out] = 0.0; // an artificial that left never returns
                    }
                    self.basis[row] = entering;
                    self.at_upper[entering] = false;
                }
            }
            if step > DEGENERATE && !bland {
                degenerate_run = 0;
            } else {
                degenerate_run += 1;
            }
        }
    }

    /// The column to enter and its direction (+1 up from 0, −1 down from 1), if any is
    /// profitable: the largest `|d_j|`, or under Bland's rule the lowest `j`.
    fn entering(
        &self,
        gain: &[f64; COLUMNS],
        duals: DVec3,
        profitable: f64,
        bland: bool,
    ) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64, f64)> = None;
        for (j, (&g, &column)) in gain.iter().zip(&self.column).enumerate() {
            if self.upper[j] <= 0.0 || self.basis.contains(&j) {
                continue;
            }
            let direction = if self.at_upper[j] { -1.0 } else { 1.0 };
            let gain_per_step = direction * (g - duals.dot(column));
            if gain_per_step > profitable && best.is_none_or(|(_, _, g)| gain_per_step > g) {
                best = Some((j, direction, gain_per_step));
                if bland {
                    break;
                }
            }
        }
        best.map(|(j, direction, _)| (j, direction))
    }

    /// The step the entering column can take when the basic values move by `−t · rate`, and
    /// the row leaving with the bound it goes to (`None`: the entering column's own bound
    /// comes first). Ties go to the larger pivot (the stabler), or under Bland's rule to the
    /// lower-numbered column.
    fn ratio_test(
        &self,
        entering: usize,
        rate: DVec3,
        values: DVec3,
        bland: bool,
    ) -> (f64, Option<(usize, bool)>) {
        let mut step = self.upper[entering];
        let mut leaving: Option<(usize, bool)> = None;
        let pivot =
            |row: usize| (rate[row] * self.norm[self.basis[row]] / self.norm[entering]).abs();
        for row in 0..3 {
            let (a, column) = (rate[row], self.basis[row]);
            if pivot(row) <= PIVOT {
                continue;
            }
            let (t, to_upper) = if a > 0.0 {
                (values[row].max(0.0) / a, false)
            } else {
                ((self.upper[column] - values[row]).max(0.0) / -a, true)
            };
            let better_tie = match leaving {
                None => false, // a tie with the bound flip keeps the basis
                Some((r, _)) if bland => column < self.basis[r],
                Some((r, _)) => pivot(row) > pivot(r),
            };
            if t < step - DEGENERATE || (t <= step + DEGENERATE && better_tie) {
                step = t.min(step);
                leaving = Some((row, to_upper));
            }
        }
        (step, leaving)
    }

    /// `B⁻¹`, or a refusal when `B` is too close to singular. The condition number is that of
    /// `B D⁻¹`, `D` the columns' 1-norms, so that a sample whose weights are merely small (at
    /// the ends of the spectrum) does not count as singular: `κ₁ = ‖D B⁻¹‖₁`.
    fn inverse(&self) -> Result<DMat3, Failure> {
        let b = DMat3::from_cols_array_2d(&self.basis.map(|j| self.column[j].to_array()));
        let inverse = b.inverse();
        let norms = DVec3::from_array(self.basis.map(|j| self.norm[j]));
        let condition = (0..3)
            .map(|k| (norms * inverse.col(k).abs()).element_sum())
            .fold(0.0, f64::max);
        if !(condition.is_finite() && condition <= ILL_CONDITIONED) {
            return Err(Failure::IllConditioned);
        }
        Ok(inverse)
    }

    /// `r_B = B⁻¹ (b − Σ_{j∈U} M_j)`, with one step of iterative refinement: the explicit
    /// inverse alone leaves a residual near `ε κ`, the refined values one near `ε`.
    fn basic_values(&self, inverse: &DMat3) -> DVec3 {
        let at_upper: DVec3 = (0..COLUMNS)
            .filter(|&j| self.at_upper[j])
            .map(|j| self.upper[j] * self.column[j])
            .sum();
        let rhs = self.rhs - at_upper;
        let values = *inverse * rhs;
        let reached: DVec3 = (0..3).map(|i| values[i] * self.column[self.basis[i]]).sum();
        values + *inverse * (rhs - reached)
    }

    /// The current vertex as a reflectance, clamped into [0, 1] and checked against the
    /// equalities.
    fn vertex(&self) -> Result<[f64; N_SAMPLES], Failure> {
        let values = self.basic_values(&self.inverse()?);
        let mut r: [f64; N_SAMPLES] =
            std::array::from_fn(|j| if self.at_upper[j] { 1.0 } else { 0.0 });
        for (row, &j) in self.basis.iter().enumerate() {
            if j < N_SAMPLES {
                r[j] = values[row].clamp(0.0, 1.0);
            }
        }
        // A basic artificial column (at 0 within rounding) counts here as a miss.
        let reached: DVec3 = (0..N_SAMPLES).map(|j| r[j] * self.column[j]).sum();
        let missed = (reached - self.rhs).abs().max_element();
        if missed <= RESIDUAL {
            Ok(r)
        } else {
            Err(Failure::Inaccurate) // NaN included
        }
    }
}

#[cfg(test)]
mod tests;
