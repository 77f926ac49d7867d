//! A dense Levenberg–Marquardt solver for nonlinear least squares `min ½‖r(x)‖²`.
//!
//! The caller implements [`LmProblem`]. The simple route is [`LmProblem::residuals`] plus
//! [`LmProblem::jacobian`] (dense, `m × n`). A problem with block structure (e.g. calibration:
//! per-view poses × shared intrinsics) overrides [`LmProblem::normal_equations`] to accumulate
//! `JᵀJ` and `Jᵀr` block by block without forming `J`, and may override
//! [`LmProblem::solve_damped`] (e.g. with a Schur complement). The step uses Marquardt's scaled
//! damping `(JᵀJ + λ·diag(JᵀJ)) δ = −Jᵀr`, as OpenCV's `CvLevMarq` / `LMSolver` do.

use nalgebra::{DMatrix, DVector};

use crate::GeomError;

/// A least-squares problem for [`levenberg_marquardt`].
pub trait LmProblem {
    /// Number of parameters `n`.
    fn num_params(&self) -> usize;
    /// Number of residuals `m`.
    fn num_residuals(&self) -> usize;
    /// Writes `r(x)` into `out` (length `m`).
    fn residuals(&self, x: &DVector<f64>, out: &mut DVector<f64>);
    /// Writes `∂r/∂x` into `jac` (`m × n`, zero-initialised by the caller).
    fn jacobian(&self, x: &DVector<f64>, jac: &mut DMatrix<f64>);

    /// Fills `jtj = JᵀJ` (`n × n`) and `jtr = Jᵀr` (`n`) at `x` and returns `‖r‖²`.
    ///
    /// The default forms the dense Jacobian; override it to exploit sparsity.
    fn normal_equations(
        &self,
        x: &DVector<f64>,
        jtj: &mut DMatrix<f64>,
        jtr: &mut DVector<f64>,
    ) -> f64 {
        let (m, n) = (self.num_residuals(), self.num_params());
        let mut r = DVector::zeros(m);
        self.residuals(x, &mut r);
        let mut j = DMatrix::zeros(m, n);
        self.jacobian(x, &mut j);
        *jtj = j.tr_mul(&j);
        *jtr = j.tr_mul(&r);
        r.norm_squared()
    }

    /// `‖r(x)‖²`; the default calls [`LmProblem::residuals`].
    fn cost(&self, x: &DVector<f64>) -> f64 {
        let mut r = DVector::zeros(self.num_residuals());
        self.residuals(x, &mut r);
        r.norm_squared()
    }

    /// Solves `a δ = b` for the damped normal matrix `a` (symmetric positive definite when the
    /// problem is well posed). Default: Cholesky. Returns `None` when `a` is not positive definite.
    fn solve_damped(&self, a: DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
        a.cholesky().map(|c| c.solve(b))
    }
}

/// Stopping rules and damping of [`levenberg_marquardt`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LmParams {
    /// Maximum number of accepted + rejected iterations (OpenCV `calibrateCamera`: 30 by default
    /// via `TermCriteria(COUNT+EPS, 30, DBL_EPSILON)`; we allow more by default, 100).
    pub max_iterations: usize,
    /// Stop when the relative step `‖δ‖ / (‖x‖ + eps)` falls below this (OpenCV: `DBL_EPSILON`).
    pub step_tolerance: f64,
    /// Stop when the relative cost decrease falls below this.
    pub cost_tolerance: f64,
    /// Initial damping λ (OpenCV `CvLevMarq`: 1e-3).
    pub initial_lambda: f64,
}

impl Default for LmParams {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            step_tolerance: 1e-12,
            cost_tolerance: 1e-15,
            initial_lambda: 1e-3,
        }
    }
}

impl LmParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), GeomError> {
        if self.max_iterations == 0 {
            return Err(GeomError::InvalidParam {
                field: "max_iterations",
                reason: "must be at least 1".into(),
            });
        }
        for (field, v) in [
            ("step_tolerance", self.step_tolerance),
            ("cost_tolerance", self.cost_tolerance),
            ("initial_lambda", self.initial_lambda),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(GeomError::InvalidParam {
                    field,
                    reason: format!("{v}: expected a finite value >= 0"),
                });
            }
        }
        Ok(())
    }
}

/// What [`levenberg_marquardt`] returns.
#[derive(Clone, Debug)]
pub struct LmReport {
    /// The parameters at the optimum.
    pub x: DVector<f64>,
    /// `‖r‖²` at the start.
    pub initial_cost: f64,
    /// `‖r‖²` at the optimum.
    pub final_cost: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Whether a tolerance was met (false: the iteration limit stopped it).
    pub converged: bool,
    /// `JᵀJ` at the optimum (undamped), for covariance estimates: `cov ≈ σ²·(JᵀJ)⁻¹` with
    /// `σ² = final_cost / (m − n)`.
    pub jtj: DMatrix<f64>,
}

/// Minimises `‖r(x)‖²` from `x0`.
///
/// Errors: invalid params, a non-finite initial cost, or a length mismatch of `x0`.
pub fn levenberg_marquardt<P: LmProblem + ?Sized>(
    problem: &P,
    x0: DVector<f64>,
    params: &LmParams,
) -> Result<LmReport, GeomError> {
    params.validate()?;
    let n = problem.num_params();
    if x0.len() != n {
        return Err(GeomError::LengthMismatch {
            what: "levenberg_marquardt x0",
            a: x0.len(),
            b: n,
        });
    }
    let mut x = x0;
    let mut jtj = DMatrix::zeros(n, n);
    let mut jtr = DVector::zeros(n);
    let mut cost = problem.normal_equations(&x, &mut jtj, &mut jtr);
    if !cost.is_finite() {
        return Err(GeomError::SolverFailed {
            what: "levenberg_marquardt",
            reason: "non-finite initial cost".into(),
        });
    }
    let initial_cost = cost;
    let mut lambda = params.initial_lambda;
    let mut converged = false;
    let mut it = 0;
    while it < params.max_iterations {
        it += 1;
        let mut a = jtj.clone();
        for i in 0..n {
            let d = jtj[(i, i)];
            a[(i, i)] = d + lambda * d.max(1e-12);
        }
        let Some(delta) = problem.solve_damped(a, &(-&jtr)) else {
            lambda *= 10.0;
            if lambda > 1e16 {
                break;
            }
            continue;
        };
        let x_new = &x + &delta;
        let new_cost = problem.cost(&x_new);
        if new_cost.is_finite() && new_cost <= cost {
            let rel_step = delta.norm() / (x.norm() + 1e-12);
            let rel_cost = (cost - new_cost) / cost.max(1e-300);
            x = x_new;
            cost = problem.normal_equations(&x, &mut jtj, &mut jtr);
            lambda = (lambda / 10.0).max(1e-15);
            if rel_step < params.step_tolerance || rel_cost < params.cost_tolerance || cost == 0.0 {
                converged = true;
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e16 {
                // No descent possible from here: at a (numerical) minimum.
                converged = true;
                break;
            }
        }
    }
    Ok(LmReport {
        x,
        initial_cost,
        final_cost: cost,
        iterations: it,
        converged,
        jtj,
    })
}

#[cfg(test)]
mod tests {
    //! The Rosenbrock function has its exact minimum at (1, 1) with cost 0; exponential curve
    //! fitting without noise recovers the generating parameters exactly (to 1e-8).
    use super::*;

    struct Rosenbrock;
    impl LmProblem for Rosenbrock {
        fn num_params(&self) -> usize {
            2
        }
        fn num_residuals(&self) -> usize {
            2
        }
        fn residuals(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
            out[0] = 10.0 * (x[1] - x[0] * x[0]);
            out[1] = 1.0 - x[0];
        }
        fn jacobian(&self, x: &DVector<f64>, j: &mut DMatrix<f64>) {
            j[(0, 0)] = -20.0 * x[0];
            j[(0, 1)] = 10.0;
            j[(1, 0)] = -1.0;
            j[(1, 1)] = 0.0;
        }
    }

    #[test]
    fn rosenbrock_minimum() {
        let r = levenberg_marquardt(
            &Rosenbrock,
            DVector::from_vec(vec![-1.2, 1.0]),
            &LmParams::default(),
        )
        .unwrap();
        assert!(
            (r.x[0] - 1.0).abs() < 1e-8 && (r.x[1] - 1.0).abs() < 1e-8,
            "{}",
            r.x
        );
        assert!(r.final_cost < 1e-16);
        assert!(r.converged);
    }

    struct ExpFit {
        t: Vec<f64>,
        y: Vec<f64>,
    }
    impl LmProblem for ExpFit {
        fn num_params(&self) -> usize {
            2
        }
        fn num_residuals(&self) -> usize {
            self.t.len()
        }
        fn residuals(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
            for (i, (&t, &y)) in self.t.iter().zip(&self.y).enumerate() {
                out[i] = x[0] * (x[1] * t).exp() - y;
            }
        }
        fn jacobian(&self, x: &DVector<f64>, j: &mut DMatrix<f64>) {
            for (i, &t) in self.t.iter().enumerate() {
                j[(i, 0)] = (x[1] * t).exp();
                j[(i, 1)] = x[0] * t * (x[1] * t).exp();
            }
        }
    }

    #[test]
    fn exponential_fit_recovers_parameters() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let y = t.iter().map(|&t| 2.5 * (-1.3 * t).exp()).collect();
        let p = ExpFit { t, y };
        let r = levenberg_marquardt(&p, DVector::from_vec(vec![1.0, 0.0]), &LmParams::default())
            .unwrap();
        assert!(
            (r.x[0] - 2.5).abs() < 1e-8 && (r.x[1] + 1.3).abs() < 1e-8,
            "{}",
            r.x
        );
    }

    #[test]
    fn rejects_bad_input() {
        assert!(levenberg_marquardt(&Rosenbrock, DVector::zeros(3), &LmParams::default()).is_err());
        let bad = LmParams {
            max_iterations: 0,
            ..Default::default()
        };
        assert!(levenberg_marquardt(&Rosenbrock, DVector::zeros(2), &bad).is_err());
    }
}
