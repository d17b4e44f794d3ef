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
//! Two ways to an answer ([`QpSolver`], `limiter.qp_solver`):
//! - **clarabel** (the solver of record): its interior-point solution, then the active-set
//!   polish on the rows it marks active (dual > slack, the upper bound first), kept where it
//!   passes the KKT test;
//! - **active set first** (the default): a warm-started primal-dual active-set step on the
//!   same KKT system ([`BoxQp::active_set`]), answering only where its solution passes the
//!   same KKT test with every row at least the strict margin ([`STRICT_RATIO`]) from
//!   changing side. There clarabel's polish marks the same rows active and solves the same
//!   system with the same arithmetic, so the answer is clarabel's, bit for bit; every other
//!   QP (a row near the edge of being active, `lo == hi`, no convergence in
//!   [`MAX_ACTIVE_SET_STEPS`]) goes to clarabel. A QP that clarabel would fail on (its
//!   iteration or time limit) but the step certifies gets the step's exact answer: there the
//!   two differ (the limiter holds with clarabel alone); not seen in the tests.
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

pub use crate::config::QpSolver;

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
    /// Which solver answers first.
    qp_solver: QpSolver,
    /// The sides of the last answer: the active-set step's warm start.
    warm_sides: Sides,
    /// Solves since construction, failed ones included.
    solves: u64,
    /// Of those, the ones clarabel ran.
    clarabel_solves: u64,
}

pub(crate) struct QpSolution {
    pub z: Vector6<f64>,
    pub iterations: u32,
}

/// Which bound of each row the KKT system holds as an equality: `1` the upper, `-1` the
/// lower, `0` neither (the row is free).
type Sides = [i8; 6];

/// One QP's data, in the scaled variables: `min 1/2 z^T diag(p) z + q^T z` subject to
/// `lo <= G z <= hi`.
#[derive(Clone, Copy)]
struct Qp<'a> {
    p_diag: &'a Vector6<f64>,
    q: &'a Vector6<f64>,
    g: &'a Matrix6<f64>,
    lo: &'a Vector6<f64>,
    hi: &'a Vector6<f64>,
}

impl Qp<'_> {
    /// The equality-constrained QP on `side`, solved exactly from its 12x12 KKT system
    /// (stack-allocated): `z` and the multipliers `lambda` of the stationarity condition
    /// `P z + q + G_A^T lambda = 0` (`lambda_i = 0` on free rows). `None` if the system is
    /// singular. Both the polish and the active-set step solve through here, so the same
    /// sides give the same `z`, bit for bit.
    fn kkt_solve(&self, side: &Sides) -> Option<(Vector6<f64>, Vector6<f64>)> {
        let mut kkt = SMatrix::<f64, 12, 12>::zeros();
        let mut rhs = SVector::<f64, 12>::zeros();
        for i in 0..6 {
            kkt[(i, i)] = self.p_diag[i];
            rhs[i] = -self.q[i];
        }
        for i in 0..6 {
            if side[i] == 0 {
                kkt[(6 + i, 6 + i)] = 1.0;
            } else {
                for k in 0..6 {
                    kkt[(6 + i, k)] = self.g[(i, k)];
                    kkt[(k, 6 + i)] = self.g[(i, k)];
                }
                rhs[6 + i] = if side[i] > 0 { self.hi[i] } else { self.lo[i] };
            }
        }
        let sol = kkt.lu().solve(&rhs)?;
        let z = Vector6::from_iterator(sol.iter().take(6).copied());
        let lambda = Vector6::from_iterator(sol.iter().skip(6).copied());
        Some((z, lambda))
    }

    /// The KKT test of a solution of [`Qp::kkt_solve`]: every row within its bounds (to
    /// `1e-12 (1 + |z|)`), every multiplier finite and of the right sign for its side
    /// (stationarity with `lambda = mu_up - mu_lo`, `mu >= 0`: an active upper bound needs
    /// `lambda >= 0`, a lower one `lambda <= 0`). `gz` is `G z`.
    fn kkt_holds(
        &self,
        side: &Sides,
        z: &Vector6<f64>,
        lambda: &Vector6<f64>,
        gz: &Vector6<f64>,
    ) -> bool {
        let tol = 1e-12 * (1.0 + z.amax());
        (0..6).all(|i| {
            let dual_ok = match side[i] {
                1 => lambda[i] >= -tol,
                -1 => lambda[i] <= tol,
                _ => true,
            };
            dual_ok
                && lambda[i].is_finite()
                && gz[i] >= self.lo[i] - tol
                && gz[i] <= self.hi[i] + tol
        })
    }

    /// Active-set polish of an interior-point solution (as in OSQP's "polish"): take the
    /// constraints the IPM marks active ([`ipm_sides`]), solve the equality-constrained QP
    /// exactly from its KKT system ([`Qp::kkt_solve`]), and accept the result only if it
    /// verifiably satisfies the KKT conditions ([`Qp::kkt_holds`]). Otherwise the IPM
    /// solution is kept. This turns the IPM's ~tolerance accuracy on active bounds into
    /// machine precision.
    fn polish(&self, side: &Sides) -> Option<Vector6<f64>> {
        let (z, lambda) = self.kkt_solve(side)?;
        self.kkt_holds(side, &z, &lambda, &(self.g * z))
            .then_some(z)
    }
}

/// The sides an interior-point solution marks active: a bound whose dual exceeds its slack,
/// the upper bound first.
fn ipm_sides(dual: &[f64], slack: &[f64]) -> Sides {
    let mut side = [0i8; 6];
    for i in 0..6 {
        if dual[i] > slack[i] {
            side[i] = 1;
        } else if dual[6 + i] > slack[6 + i] {
            side[i] = -1;
        }
    }
    side
}

/// Most steps of the active-set method before clarabel takes the QP.
const MAX_ACTIVE_SET_STEPS: usize = 10;

/// clarabel's duality-gap tolerance (its default `tol_gap_abs` and `tol_gap_rel`, which the
/// limiter keeps): it stops when the complementarity `dual x slack`, summed over the rows, is
/// below about this times `1 + |objective|`.
const CLARABEL_GAP_TOLERANCE: f64 = 1e-8;

/// The strict-complementarity margin of the active-set step's answer, as a multiple of
/// clarabel's stopping complementarity: every active row's multiplier and every free row's
/// distance to its nearer bound (the QP's scaled units) must be at least
/// `sqrt(STRICT_RATIO x CLARABEL_GAP_TOLERANCE x (1 + |objective|))`.
///
/// clarabel's polish marks a bound active where its dual exceeds its slack, the upper bound
/// first ([`ipm_sides`]); on the central path `dual x slack` is at most the stopping
/// complementarity `mu`. So a row whose multiplier `m` (its dual) has `m^2` well above `mu`
/// has a slack `mu / m` below it and is marked active, and a free row whose slack `s` has
/// `s^2` well above `mu` a dual below it and is marked free: the polish takes the active-set
/// step's rows and solves the same system with the same arithmetic ([`Qp::kkt_solve`]), the
/// same `z`, bit for bit. A row held at its lower bound also needs the upper bound's slack,
/// `hi - lo`, that large: otherwise the polish marks the upper bound, fails its check and
/// keeps the interior-point point, which no other method reproduces. Every other QP goes to
/// clarabel. Measured (both solvers on every QP of the default stride, three strides of
/// run-walk and the 12 000 random ticks of `tests/limiter_solvers.rs`): where the polish
/// chose other rows than the step, the squared margin was at most 0.40 times
/// `CLARABEL_GAP_TOLERANCE x (1 + |objective|)`; 10 is 25x that.
const STRICT_RATIO: f64 = 10.0;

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
        qp_solver: QpSolver,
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
            qp_solver,
            warm_sides: [0; 6],
            solves: 0,
            clarabel_solves: 0,
        })
    }

    /// Solves since construction, failed ones included.
    pub fn solves(&self) -> u64 {
        self.solves
    }

    /// clarabel's solves since construction, failed ones included.
    pub fn clarabel_solves(&self) -> u64 {
        self.clarabel_solves
    }

    /// The QP of `q`, `G`, `lo`, `hi` with this solver's `P`.
    fn qp<'a>(
        &'a self,
        q: &'a Vector6<f64>,
        g: &'a Matrix6<f64>,
        lo: &'a Vector6<f64>,
        hi: &'a Vector6<f64>,
    ) -> Qp<'a> {
        Qp {
            p_diag: &self.p_diag,
            q,
            g,
            lo,
            hi,
        }
    }

    /// Which solver answers first from the next solve on.
    pub fn set_qp_solver(&mut self, qp_solver: QpSolver) {
        self.qp_solver = qp_solver;
    }

    /// The warm-started active-set step (primal-dual active set on the KKT system of
    /// [`Qp::kkt_solve`]): from the last answer's sides, each step solves the QP with the rows on
    /// their sides held as equalities, then lets go of every bound whose multiplier has the
    /// wrong sign and holds every free row that went beyond a bound at that bound, until the
    /// sides repeat. (A row is never moved from one bound straight to the other: with the
    /// other rows coupled, such jumps cycled on narrow intervals.) The answer is returned only
    /// when it passes [`Qp::kkt_holds`] with every row at least the strict margin ([`STRICT_RATIO`]) from changing
    /// side; `None` hands the QP to clarabel (also for a row with `lo == hi`, and after
    /// [`MAX_ACTIVE_SET_STEPS`]).
    fn active_set(
        &mut self,
        q: &Vector6<f64>,
        g: &Matrix6<f64>,
        lo: &Vector6<f64>,
        hi: &Vector6<f64>,
    ) -> Option<Vector6<f64>> {
        if (0..6).any(|i| !(lo[i] < hi[i])) {
            return None;
        }
        let p_diag = self.p_diag;
        let qp = Qp {
            p_diag: &p_diag,
            q,
            g,
            lo,
            hi,
        };
        let mut side = self.warm_sides;
        for _ in 0..MAX_ACTIVE_SET_STEPS {
            let (z, lambda) = qp.kkt_solve(&side)?;
            let gz = g * z;
            let mut next = side;
            for i in 0..6 {
                next[i] = match side[i] {
                    // a bound whose multiplier has the wrong sign is let go
                    1 if lambda[i] < 0.0 => 0,
                    -1 if lambda[i] > 0.0 => 0,
                    // a free row beyond a bound is held at it
                    0 if gz[i] > hi[i] => 1,
                    0 if gz[i] < lo[i] => -1,
                    s => s,
                };
            }
            if next != side {
                side = next;
                continue;
            }
            let objective = 0.5 * z.dot(&self.p_diag.component_mul(&z)) + q.dot(&z);
            let margin = (STRICT_RATIO * CLARABEL_GAP_TOLERANCE * (1.0 + objective.abs())).sqrt();
            let strict = (0..6).all(|i| match side[i] {
                0 => (gz[i] - lo[i]).min(hi[i] - gz[i]) >= margin,
                // (the polish tests the upper bound first: its slack `hi - lo` must be large)
                -1 => lambda[i].abs() >= margin && hi[i] - lo[i] >= margin,
                _ => lambda[i].abs() >= margin,
            });
            if strict && qp.kkt_holds(&side, &z, &lambda, &gz) {
                self.warm_sides = side;
                return Some(z);
            }
            return None;
        }
        None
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
        if self.qp_solver == QpSolver::ActiveSetFirst {
            if let Some(z) = self.active_set(q, g, lo, hi) {
                return Ok(QpSolution { z, iterations: 0 });
            }
        }
        self.clarabel_solves += 1;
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
        self.warm_sides = ipm_sides(&sol.z, &sol.s);
        let z = match sol.status {
            SolverStatus::Solved => {
                let z = self
                    .qp(q, g, lo, hi)
                    .polish(&self.warm_sides)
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
        if let Some(z) = self.qp(q, g, lo, hi).polish(&self.warm_sides) {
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
