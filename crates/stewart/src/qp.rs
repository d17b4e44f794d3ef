//! A reusable clarabel solver for the limiter's 6-variable QP: built once and
//! updated in place every solve, so the control tick neither allocates a
//! solver nor re-analyses the sparsity pattern.
//!
//! ```text
//! min 1/2 z^T P z + q^T z   s.t.   lo <= G z <= hi
//! ```
//!
//! with `P` diagonal (fixed), `G` a dense 6x6 matrix (updated every solve),
//! written for clarabel as `A = [G; -G]`, `b = [hi; -lo]`, 12 nonnegative cones.
//! Built once; each solve overwrites `q`, `A` and `b` in place through clarabel's
//! data-update API (no re-factorisation of the sparsity pattern, no new solver).
//!
//! Allocation: everything here is preallocated; clarabel 0.11's `solve()` itself
//! makes about one small heap allocation per call (its HashMap-based timers),
//! which cannot be switched off from outside. `tests/no_alloc.rs` asserts at
//! most one allocation per solve ([`crate::WorkspaceLimiter::solve_count`]).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Matrix6, SMatrix, SVector, Vector6};

/// Clarabel's status when it did not solve the QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpFailure {
    /// `max_iter` reached.
    MaxIterations,
    /// `time_limit` reached.
    MaxTime,
    /// Reported primal infeasible.
    PrimalInfeasible,
    /// Reported dual infeasible.
    DualInfeasible,
    /// Numerical error or insufficient progress.
    Numerical,
    /// Any other non-`Solved` status (including "almost solved" whose polish failed).
    Other,
}

pub(crate) struct BoxQp {
    solver: DefaultSolver<f64>,
    p_diag: Vector6<f64>,
    settings: DefaultSettings<f64>,
    /// CSC values of A (12x6 dense, column major).
    a_values: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// Solves since construction, failed ones included.
    solves: u64,
}

pub(crate) struct QpSolution {
    pub z: Vector6<f64>,
    pub iterations: u32,
}

/// Active-set polish of an interior-point solution (as in OSQP's "polish"):
/// take the constraints the IPM marks active (dual > slack), solve the
/// equality-constrained QP exactly from its 12x12 KKT system (stack-allocated),
/// and accept the result only if it is primal feasible and every multiplier has
/// the right sign, i.e. it verifiably satisfies the KKT conditions. Otherwise
/// the IPM solution is kept. This turns the IPM's ~tolerance accuracy on active
/// bounds into machine precision.
#[allow(clippy::too_many_arguments)]
fn polish(
    p_diag: &Vector6<f64>,
    q: &Vector6<f64>,
    g: &Matrix6<f64>,
    lo: &Vector6<f64>,
    hi: &Vector6<f64>,
    dual: &[f64],
    slack: &[f64],
) -> Option<Vector6<f64>> {
    // side[i]: +1 upper active, -1 lower active, 0 inactive
    let mut side = [0i8; 6];
    for i in 0..6 {
        if dual[i] > slack[i] {
            side[i] = 1;
        } else if dual[6 + i] > slack[6 + i] {
            side[i] = -1;
        }
    }
    let mut kkt = SMatrix::<f64, 12, 12>::zeros();
    let mut rhs = SVector::<f64, 12>::zeros();
    for i in 0..6 {
        kkt[(i, i)] = p_diag[i];
        rhs[i] = -q[i];
    }
    for i in 0..6 {
        if side[i] == 0 {
            kkt[(6 + i, 6 + i)] = 1.0;
        } else {
            for k in 0..6 {
                kkt[(6 + i, k)] = g[(i, k)];
                kkt[(k, 6 + i)] = g[(i, k)];
            }
            rhs[6 + i] = if side[i] > 0 { hi[i] } else { lo[i] };
        }
    }
    let sol = kkt.lu().solve(&rhs)?;
    let z = Vector6::from_iterator(sol.iter().take(6).copied());
    let gz = g * z;
    let tol = 1e-12 * (1.0 + z.amax());
    for i in 0..6 {
        let lambda = sol[6 + i];
        // stationarity P z + q + G_A^T lambda = 0 with lambda = mu_up - mu_lo,
        // mu >= 0: an active upper bound needs lambda >= 0, a lower one <= 0
        let dual_ok = match side[i] {
            1 => lambda >= -tol,
            -1 => lambda <= tol,
            _ => true,
        };
        if !dual_ok || !lambda.is_finite() || gz[i] < lo[i] - tol || gz[i] > hi[i] + tol {
            return None;
        }
    }
    Some(z)
}

/// Clarabel refused the QP at setup (its own error, as text: clarabel's error types are
/// neither `Clone` nor `PartialEq`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpSetupError {
    /// The settings builder refused a setting.
    #[error("clarabel settings: {0}")]
    Settings(String),
    /// The solver refused the problem.
    #[error("clarabel solver: {0}")]
    Solver(String),
}

impl BoxQp {
    /// Builds the solver. `p_diag` must be positive.
    pub fn new(
        p_diag: &Vector6<f64>,
        max_iter: u32,
        time_limit_s: f64,
    ) -> Result<Self, QpSetupError> {
        let n = 6;
        let m = 12;
        let p = CscMatrix::new(
            n,
            n,
            (0..=n).collect(),
            (0..n).collect(),
            p_diag.iter().copied().collect(),
        );
        // dense A pattern with a well-conditioned placeholder (identity blocks
        // plus small fill, so no structural zero is an actual zero)
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::with_capacity(n * m);
        let mut a_values = Vec::with_capacity(n * m);
        colptr.push(0);
        for c in 0..n {
            for r in 0..m {
                rowval.push(r);
                let g = if r % 6 == c { 1.0 } else { 0.01 };
                a_values.push(if r < 6 { g } else { -g });
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(m, n, colptr, rowval, a_values.clone());
        let q = vec![0.0; n];
        let b = vec![1.0; m];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(max_iter)
            .time_limit(time_limit_s)
            .build()
            .map_err(|e| QpSetupError::Settings(e.to_string()))?;
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings.clone())
            .map_err(|e| QpSetupError::Solver(format!("{e:?}")))?;
        Ok(Self {
            solver,
            p_diag: *p_diag,
            settings,
            a_values,
            q,
            b,
            solves: 0,
        })
    }

    /// Solves since construction, failed ones included.
    pub fn solves(&self) -> u64 {
        self.solves
    }

    pub fn set_max_iter(&mut self, max_iter: u32) {
        self.settings.max_iter = max_iter;
        // max_iter is a mutable setting; update_settings cannot fail for it
        let _ = self.solver.update_settings(self.settings.clone());
    }

    /// Solves with new `q`, `G`, `lo`, `hi`. Allocation-free apart from what
    /// clarabel does inside `solve`.
    pub fn solve(
        &mut self,
        q: &Vector6<f64>,
        g: &Matrix6<f64>,
        lo: &Vector6<f64>,
        hi: &Vector6<f64>,
    ) -> Result<QpSolution, QpFailure> {
        self.solves += 1;
        for c in 0..6 {
            for r in 0..6 {
                self.a_values[c * 12 + r] = g[(r, c)];
                self.a_values[c * 12 + 6 + r] = -g[(r, c)];
            }
        }
        for i in 0..6 {
            self.q[i] = q[i];
            self.b[i] = hi[i];
            self.b[6 + i] = -lo[i];
        }
        let ok = self.solver.update_q(&self.q).is_ok()
            && self.solver.update_A(&self.a_values).is_ok()
            && self.solver.update_b(&self.b).is_ok();
        if !ok {
            return Err(QpFailure::Other);
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        let z = match sol.status {
            SolverStatus::Solved => {
                let z = polish(&self.p_diag, q, g, lo, hi, &sol.z, &sol.s)
                    .unwrap_or_else(|| Vector6::from_column_slice(&sol.x));
                if !z.iter().all(|v| v.is_finite()) {
                    return Err(QpFailure::Numerical);
                }
                z
            }
            SolverStatus::AlmostSolved => self.almost_solved(q, g, lo, hi)?,
            SolverStatus::MaxIterations => return Err(QpFailure::MaxIterations),
            SolverStatus::MaxTime => return Err(QpFailure::MaxTime),
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Err(QpFailure::PrimalInfeasible)
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                return Err(QpFailure::DualInfeasible)
            }
            SolverStatus::NumericalError | SolverStatus::InsufficientProgress => {
                return Err(QpFailure::Numerical)
            }
            _ => return Err(QpFailure::Other),
        };
        Ok(QpSolution {
            z,
            iterations: sol.iterations,
        })
    }

    /// "Almost solved" (reduced accuracy): the active-set polish when it
    /// verifiably meets the KKT conditions, else the interior-point point itself
    /// if it satisfies the linearised bounds (slightly suboptimal, never
    /// infeasible: the limiter's exact IK check follows in any case).
    fn almost_solved(
        &self,
        q: &Vector6<f64>,
        g: &Matrix6<f64>,
        lo: &Vector6<f64>,
        hi: &Vector6<f64>,
    ) -> Result<Vector6<f64>, QpFailure> {
        let sol = &self.solver.solution;
        if let Some(z) = polish(&self.p_diag, q, g, lo, hi, &sol.z, &sol.s) {
            return Ok(z);
        }
        let z = Vector6::from_column_slice(&sol.x);
        let gz = g * z;
        let inside = (0..6).all(|i| gz[i] >= lo[i] && gz[i] <= hi[i]);
        if inside && z.iter().all(|v| v.is_finite()) {
            Ok(z)
        } else {
            Err(QpFailure::Other)
        }
    }
}
