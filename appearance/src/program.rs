//! The one convex program every question here reduces to, handed to the Clarabel interior-point
//! solver:
//!
//! ```text
//! minimise   ½ rᵀ P r + qᵀ r
//! subject to E r = e,   0 ≤ r ≤ 1
//! ```
//!
//! over a reflectance `r` on the 5 nm grid. The equalities are colour matches (RGB under the
//! model's white, XYZ under another light); `P` is absent for a linear program (the mismatch
//! region's support in one direction).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use uplift_spectral::spectrum::N_SAMPLES;

/// One row of `E r = e`: weights per sample, and the value the weighted sum must take.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Equality {
    pub weights: [f64; N_SAMPLES],
    pub value: f64,
}

/// How a program ended.
#[derive(Clone, Debug)]
pub(crate) enum Outcome {
    /// The optimal reflectance (clamped into [0, 1] against the solver's tolerance).
    Solved(Vec<f64>),
    /// No reflectance in [0, 1] meets the equalities.
    Infeasible,
    /// The solver stopped without an answer (iteration limit, numerical trouble).
    Failed(String),
}

/// A dense symmetric `N × N` matrix, stored whole; only its upper triangle reaches the solver.
pub(crate) type Dense = Vec<[f64; N_SAMPLES]>;

/// Solves the program once. `p` is `None` for a linear program.
pub(crate) fn solve(p: Option<&Dense>, q: &[f64; N_SAMPLES], eq: &[Equality]) -> Outcome {
    match Program::new(p, q, eq, true) {
        Ok(mut program) => program.solve(None),
        Err(failed) => failed,
    }
}

/// A program set up once (scaling, the KKT system's structure) and solved for many linear terms
/// `q`: the mismatch region's support in one direction after another.
pub(crate) struct Program {
    solver: DefaultSolver<f64>,
}

impl Program {
    /// Sets the program up with linear term `q`. `refine` turns on iterative refinement of each
    /// step's linear solve: the quadratic programs keep it; the region's linear programs, solved
    /// hundreds at a time and checked against HiGHS to 1e-3, run twice as fast without it.
    pub(crate) fn new(
        p: Option<&Dense>,
        q: &[f64; N_SAMPLES],
        eq: &[Equality],
        refine: bool,
    ) -> Result<Program, Outcome> {
        let n = N_SAMPLES;
        let m = eq.len();
        let p = match p {
            Some(p) => upper_triangle(p),
            None => CscMatrix::zeros((n, n)),
        };
        // Rows of A: the m equalities (zero cone), then −r ≤ 0 and r ≤ 1 (non-negative cone on
        // the slacks s = b − A r). Zeros are kept as entries so that updates keep the pattern.
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::with_capacity(n * (m + 2));
        let mut nzval = Vec::with_capacity(n * (m + 2));
        colptr.push(0);
        for j in 0..n {
            for (i, e) in eq.iter().enumerate() {
                rowval.push(i);
                nzval.push(e.weights[j]);
            }
            rowval.push(m + j);
            nzval.push(-1.0);
            rowval.push(m + n + j);
            nzval.push(1.0);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(m + 2 * n, n, colptr, rowval, nzval);
        let mut b: Vec<f64> = eq.iter().map(|e| e.value).collect();
        b.extend(std::iter::repeat_n(0.0, n));
        b.extend(std::iter::repeat_n(1.0, n));
        let cones = [ZeroConeT(m), NonnegativeConeT(2 * n)];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .presolve_enable(false)
            .iterative_refinement_enable(refine)
            .input_sparse_dropzeros(false)
            .build()
            .map_err(|e| Outcome::Failed(format!("solver settings: {e}")))?;
        let solver = DefaultSolver::new(&p, q, &a, &b, &cones, settings)
            .map_err(|e| Outcome::Failed(format!("solver set-up: {e:?}")))?;
        Ok(Program { solver })
    }

    /// Solves with the linear term `q` (or the one it was set up with).
    pub(crate) fn solve(&mut self, q: Option<&[f64; N_SAMPLES]>) -> Outcome {
        if let Some(q) = q {
            if let Err(e) = self.solver.update_q(&q.to_vec()) {
                return Outcome::Failed(format!("solver update: {e}"));
            }
        }
        self.solver.solve();
        let solution = &self.solver.solution;
        match solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                Outcome::Solved(solution.x.iter().map(|v| v.clamp(0.0, 1.0)).collect())
            }
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Outcome::Infeasible
            }
            other => Outcome::Failed(format!("solver stopped: {other:?}")),
        }
    }
}

/// The upper triangle of a dense symmetric matrix, in compressed columns.
fn upper_triangle(p: &Dense) -> CscMatrix<f64> {
    let n = N_SAMPLES;
    let mut colptr = vec![0];
    let (mut rowval, mut nzval) = (vec![], vec![]);
    for j in 0..n {
        for (i, row) in p.iter().enumerate().take(j + 1) {
            if row[j] != 0.0 {
                rowval.push(i);
                nzval.push(row[j]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_is(value: f64) -> Equality {
        Equality {
            weights: [1.0 / N_SAMPLES as f64; N_SAMPLES],
            value,
        }
    }

    #[test]
    fn a_linear_program_reaches_its_vertex() {
        // Maximise the first half's sum with the mean fixed at 0.25: all the mass goes first.
        let mut q = [0.0; N_SAMPLES];
        q[..40].fill(-1.0);
        let Outcome::Solved(r) = solve(None, &q, &[mean_is(0.25)]) else {
            panic!("solvable")
        };
        let mean: f64 = r.iter().sum::<f64>() / N_SAMPLES as f64;
        assert!((mean - 0.25).abs() < 1e-7, "{mean}");
        assert!(r[40..].iter().all(|&v| v < 1e-6), "{r:?}");
    }

    #[test]
    fn an_impossible_mean_is_infeasible() {
        let q = [0.0; N_SAMPLES];
        assert!(matches!(
            solve(None, &q, &[mean_is(1.5)]),
            Outcome::Infeasible
        ));
    }

    #[test]
    fn a_quadratic_program_finds_the_closest_point() {
        // Minimise |r − 0.9|² with mean 0.5: the flat 0.5.
        let mut p: Dense = vec![[0.0; N_SAMPLES]; N_SAMPLES];
        for (i, row) in p.iter_mut().enumerate() {
            row[i] = 2.0;
        }
        let q = [-1.8; N_SAMPLES];
        let Outcome::Solved(r) = solve(Some(&p), &q, &[mean_is(0.5)]) else {
            panic!("solvable")
        };
        assert!(r.iter().all(|&v| (v - 0.5).abs() < 1e-6), "{r:?}");
    }
}
