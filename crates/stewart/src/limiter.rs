//! Workspace limiting as a QP (clarabel).
//!
//! Every tick, from the desired pose and the last command, find the nearest
//! feasible pose for the next `dT`:
//!
//! ```text
//! minimise   1/2 (x - d)^T W (x - d)          x, d: increments from the last command
//! subject to lo_i <= l_i(x) - l_last,i <= hi_i  (i = 1..6), l(x) linearised
//! ```
//!
//! `x = [dp (m); dtheta (rad)]` is the increment from the last commanded pose
//! (see [`crate::Pose::retract`]), `d` the increment to the desired pose, `W =
//! diag(w_t, w_t, w_t, w_r, w_r, w_r)`. The per-leg bounds combine, for the next
//! sample, the **stroke** (with the braking distance at `max_accel`, so the leg
//! can always stop before its end stop), the **speed** `|l_new - l_last| <=
//! v_max dT` and the **acceleration** `|l_new - 2 l_last + l_prev| <= a_max dT^2`.
//! `l(x)` is linearised with the exact Jacobian about the last command,
//! re-linearised once about the first solution if the exact leg lengths there
//! miss the bounds, and the final pose is always checked with the exact inverse
//! kinematics. If the desired pose already satisfies every bound it is passed on
//! unchanged (bit for bit) without a solve.
//!
//! If the solver does not report `Solved` (including `max_iter` / `time_limit`
//! reached), the bounds are inconsistent, or the exact check fails, the last
//! feasible command is held and the output says why ([`HoldReason`]). An
//! infeasible command is never passed on.
//!
//! Solver structure reuse: the clarabel solver is built once in
//! [`WorkspaceLimiter::new`] with presolve and zero dropping disabled; each solve
//! overwrites `q`, `A` and `b` in place with `DefaultSolver::update_q/A/b`
//! (fixed sparsity: `A` is 12x6 dense, `P` constant).

use crate::config::LimiterConfig;
use crate::geometry::{Geometry, LEGS};
use crate::kinematics::Pose;

/// Which limit bounds a leg in the limiter's result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActiveLimit {
    /// No limit active.
    #[default]
    None,
    /// Minimum stroke (including braking distance).
    StrokeMin,
    /// Maximum stroke (including braking distance).
    StrokeMax,
    /// Maximum retracting speed.
    SpeedMin,
    /// Maximum extending speed.
    SpeedMax,
    /// Maximum deceleration / retracting acceleration.
    AccelMin,
    /// Maximum extending acceleration.
    AccelMax,
}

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
    /// Any other non-`Solved` status (including "almost solved").
    Other,
}

/// Why the limiter held the last command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoldReason {
    /// The desired pose is not finite.
    NonFiniteDesired,
    /// The bounds of a leg are inconsistent (lower > upper), e.g. the leg is too
    /// fast to stop before its end stop.
    InconsistentBounds {
        /// Leg index.
        leg: usize,
    },
    /// The solver did not return `Solved`.
    SolverFailed(QpFailure),
    /// The solution, checked with the exact inverse kinematics, violates a limit.
    ExactCheckFailed {
        /// Leg index.
        leg: usize,
    },
}

/// What the limiter did this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimiterStatus {
    /// The desired pose was feasible and is passed on unchanged.
    Unchanged,
    /// The desired pose was projected onto the feasible set.
    Limited {
        /// The constraints were re-linearised once about the first solution.
        relinearised: bool,
        /// Total clarabel iterations.
        iterations: u32,
    },
    /// The last feasible command is held.
    Held(HoldReason),
}

/// Result of one limiter tick: the command to pass on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimiterOutput {
    /// Commanded pose (always feasible).
    pub pose: Pose,
    /// Exact leg lengths at `pose`, m.
    pub leg_lengths_m: [f64; LEGS],
    /// Commanded leg speeds `(l - l_last) / dT`, m/s (velocity feedforward).
    pub leg_speeds_mps: [f64; LEGS],
    /// Commanded leg accelerations (second difference / dT^2), m/s^2.
    pub leg_accels_mps2: [f64; LEGS],
    /// Which limit binds each leg (a leg with several uses the tightest bound).
    pub active: [ActiveLimit; LEGS],
    /// What happened.
    pub status: LimiterStatus,
}

impl LimiterOutput {
    /// True if the command is the held previous one.
    pub fn is_held(&self) -> bool {
        matches!(self.status, LimiterStatus::Held(_))
    }
}

/// Limiter construction/reset error. Names the config key where there is one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimiterError {
    /// A config value is out of range.
    #[error("`limiter.{key}` = {value} is invalid: must be {valid}")]
    InvalidConfig {
        /// Key inside `[limiter]` (or `controller.sample_time_s`).
        key: &'static str,
        /// Offending value.
        value: f64,
        /// What is valid.
        valid: &'static str,
    },
    /// The initial/reset pose is not finite or outside the stroke.
    #[error("initial pose is infeasible: {0}")]
    InfeasibleInitialPose(String),
    /// Clarabel refused the problem at setup.
    #[error("QP setup failed: {0}")]
    Setup(String),
}

/// The QP workspace limiter. Built once, `limit` is the per-tick call.
pub struct WorkspaceLimiter {
    geometry: Geometry,
    sample_time_s: f64,
    last: LimiterOutput,
    prev_lengths_m: [f64; LEGS],
    qp: crate::qp::BoxQp,
}

impl std::fmt::Debug for WorkspaceLimiter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkspaceLimiter")
            .field("sample_time_s", &self.sample_time_s)
            .field("last", &self.last)
            .finish_non_exhaustive()
    }
}

impl WorkspaceLimiter {
    /// Builds the limiter (and the clarabel solver) at rest at `initial_pose`.
    pub fn new(
        geometry: &Geometry,
        config: &LimiterConfig,
        sample_time_s: f64,
        initial_pose: &Pose,
    ) -> Result<Self, LimiterError> {
        todo!("{geometry:?}{config:?}{sample_time_s}{initial_pose:?}")
    }

    /// Restarts at rest at `pose` (zero speed; keeps the solver).
    pub fn reset(&mut self, pose: &Pose) -> Result<(), LimiterError> {
        todo!("{pose:?}")
    }

    /// One tick: the nearest feasible pose to `desired` for the next `dT`.
    pub fn limit(&mut self, desired: &Pose) -> LimiterOutput {
        todo!("{desired:?}")
    }

    /// The last command passed on.
    pub fn last_output(&self) -> &LimiterOutput {
        &self.last
    }

    /// Per-leg bounds `(lower, upper)` on `l_new - l_last` (m) for the next tick,
    /// and the limit each side comes from. Exposed for tests and monitoring.
    pub fn increment_bounds_m(&self) -> [(f64, ActiveLimit, f64, ActiveLimit); LEGS] {
        todo!()
    }

    /// Sets clarabel's `max_iter` (e.g. 1 to force a failing solve in a test).
    pub fn set_max_iterations(&mut self, max_iterations: u32) {
        todo!("{max_iterations}")
    }

    /// The geometry this limiter uses.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }
}
