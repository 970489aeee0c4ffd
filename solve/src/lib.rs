//! Nonlinear least squares for small dense problems: Levenberg–Marquardt in argmin's
//! framework, with a forward-difference Jacobian. The moment fits of the model and the sigmoid
//! baseline's fits both call [`least_squares`].

use argmin::core::{
    Error, Executor, IterState, Operator, Problem, Solver, State, TerminationReason,
    TerminationStatus, KV,
};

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

/// The cost `Σ r²` of residuals `r`.
pub fn sum_sq(r: &[f64]) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock's function as residuals: `r = (1 − x, 10 (y − x²))`, least at (1, 1).
    struct Rosenbrock;

    impl Operator for Rosenbrock {
        type Param = Vec<f64>;
        type Output = Vec<f64>;
        fn apply(&self, p: &Vec<f64>) -> Result<Vec<f64>, Error> {
            Ok(vec![1.0 - p[0], 10.0 * (p[1] - p[0] * p[0])])
        }
    }

    #[test]
    fn finds_the_rosenbrock_minimum() {
        let s = least_squares(Rosenbrock, vec![-1.2, 1.0], 1e-20, 200);
        assert!(s.cost < 1e-16, "{s:?}");
        assert!((s.params[0] - 1.0).abs() < 1e-6 && (s.params[1] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn stops_at_the_iteration_cap() {
        let s = least_squares(Rosenbrock, vec![-1.2, 1.0], 0.0, 2);
        assert!(s.iterations <= 2);
        assert!(s.cost.is_finite());
    }
}
