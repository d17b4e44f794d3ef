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
//! `l(x)` is linearised with the exact Jacobian about the last command and
//! re-linearised about the solution if the linearisation error there exceeds a
//! tenth of `margin_m` (so active bounds are met to ~1e-10 m, not just
//! respected); normally once, at most three times when the active set moved
//! far. Each QP solution is polished on its active set (exact 12x12 KKT solve,
//! accepted only if it verifiably meets the KKT conditions), and the final pose is always checked with the exact inverse
//! kinematics. If the desired pose already satisfies every bound in use it is
//! passed on unchanged (bit for bit) without a solve. The bounds in use are the
//! hard ones tightened by the braking-ahead bounds below, so a pose feasible
//! against the hard limits (stroke, speed, acceleration) passes unchanged
//! *unless the legs could not stop at it*: a pose the legs would overshoot
//! (moving too fast toward it to stop there at `a_max`) is limited although it
//! is feasible for this one tick. This is how the issue's "a feasible pose
//! passes unchanged" is met: a pose reachable and stoppable from the last
//! command (e.g. any increment within the acceleration limit from rest, the
//! `feasible_pose_passes_unchanged` test), and any desired trajectory that
//! itself moves within the leg limits and is tracked exactly, passes unchanged.
//!
//! **Braking toward the target.** Choosing the nearest feasible pose one tick
//! at a time never brakes ahead of a target: a step would overshoot (18-19 mm
//! for a 10 mm step) and swing about it. So each leg's increment toward its
//! desired length `l_des` is also bounded such that the leg can still stop
//! there decelerating at `a_max` ([`ActiveLimit::TargetMax`] /
//! [`ActiveLimit::TargetMin`]; about `v <= sqrt(2 a_max d)`, exact for the
//! discrete ticks, planned with 1 % less than `a_max` to keep the bounds apart).
//! The gap is taken relative to the target's own motion (its change since the
//! last tick, used only while it moves like a leg can, i.e. within the speed
//! and acceleration limits; after a jump such as a step the target counts as
//! standing), so a feasible trajectory is still passed on unchanged. As the
//! target may decelerate (within `a_max`) rather than keep its speed, a leg
//! off the target's trajectory must also be able to stop where the target
//! would stop braking at the planned deceleration from now on (so a lagging
//! leg does not overshoot a target that stops). The target counts as standing
//! if no leg's target moves by more than `room` per tick (half the braking
//! reserve: 0.5 % of `a_max dT^2`, at least 20 `margin_m`; 50 nm by default; jitter on the desired pose keeps the straight-line
//! approach), and not in the tick of a jump (it may jump onto a moving
//! trajectory). A standing target
//! inside the stroke is approached along the straight line in leg space: every
//! leg covers the fraction of its gap that the most constrained leg allows
//! (at least 90 % of it, so the QP cannot trade one leg's progress for pose
//! error elsewhere, e.g. cheap tilt for x, which overshoots in pose space).
//! These bounds never cut into the hard ones: a leg that can no longer stop in
//! time brakes at (nearly) the limit. Legs never overshoot a step in leg space.
//! [`WorkspaceLimiter::increment_bounds_toward_m`] returns the bounds in use.
//!
//! If the solver does not report `Solved` (including `max_iter` / `time_limit`
//! reached; `AlmostSolved` counts only if its polished solution verifiably meets
//! the KKT conditions), the bounds are inconsistent, or the exact check fails, the
//! limiter **holds**, and the output says why ([`LimiterStatus::Held`] with a
//! [`HoldReason`]). "Hold" means: brake to a stop at the acceleration limit along
//! the last motion, then hold. Stopping a moving leg within one tick would need
//! an acceleration of `v / dT` (100 m/s^2 at 0.1 m/s for dT = 1 ms), far beyond
//! `max_accel_mps2`, so the held command continues from the last command with the
//! last leg increments scaled by
//!
//! ```text
//! s = max(0, 1 - a_max dT / max_i |v_i|)      v_i = (l_last,i - l_prev,i) / dT
//! ```
//!
//! The fastest leg decelerates at exactly `a_max`, every other leg
//! proportionally less, so all legs stop together after `max_i |v_i| / (a_max
//! dT)` ticks, moving along the last motion (a straight line in leg space). Each
//! braked increment is clamped into that tick's exact bounds (less `margin_m`;
//! the stroke bound includes the braking distance at `a_max`, so a leg that has
//! to brake harder than its share near its end stop is clamped to it, which the
//! acceleration bound always leaves room for), the braked pose is found by
//! forward kinematics from those leg lengths (started at the last pose moved on by
//! `s` times its last increment) and checked with the exact inverse kinematics.
//! Once every leg is at rest (`s = 0`) the last pose is repeated bit for bit.
//! Should the braked pose fail the exact check (forward kinematics not converged,
//! or a residual above the margin), the candidate with the smallest bound violation
//! (braked, pose-space `s`-scaled, or the exact last pose) is passed on and its
//! violation is reported in [`LimiterOutput::limit_violation_m`] (0 for every
//! feasible command, which is every command in practice).
//!
//! Solver structure reuse: the clarabel solver is built once in
//! [`WorkspaceLimiter::new`] with presolve and zero dropping disabled; each solve
//! overwrites `q`, `A` and `b` in place with `DefaultSolver::update_q/A/b`
//! (fixed sparsity: `A` is 12x6 dense, `P` constant).

use crate::config::LimiterConfig;
use crate::geometry::{Geometry, LEGS};
use crate::kinematics::{FkSettings, Pose};
use crate::qp::BoxQp;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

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
    /// Lower bound from approaching the desired leg length (module docs,
    /// "Braking toward the target"): braking toward a target below (the leg must
    /// still be able to stop there at `max_accel`), or keeping up with the
    /// straight-line approach of a standing target above.
    TargetMin,
    /// Upper bound from approaching the desired leg length: braking toward a
    /// target above, or keeping up with the approach of a target below.
    TargetMax,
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
    /// Any other non-`Solved` status (including "almost solved" whose polish failed).
    Other,
}

/// Why the limiter holds (brakes to a stop along the last motion, then holds;
/// see the module docs).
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
    /// The limiter holds: the command brakes to a stop at the acceleration limit
    /// along the last motion, then stays there (module docs). The command is
    /// feasible unless [`LimiterOutput::limit_violation_m`] says otherwise.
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
    /// Largest amount by which a leg increment of this command exceeds its exact
    /// bound for this tick, m. 0 for every feasible command; positive only for a
    /// hold whose braked pose failed the exact check (module docs).
    pub limit_violation_m: f64,
}

impl LimiterOutput {
    /// True if the limiter holds (brakes to a stop along the last motion, then
    /// holds); see [`LimiterStatus::Held`].
    pub fn is_held(&self) -> bool {
        matches!(self.status, LimiterStatus::Held(_))
    }

    /// True if the command meets every bound exactly (`limit_violation_m == 0`).
    pub fn is_feasible(&self) -> bool {
        self.limit_violation_m == 0.0
    }
}

/// Limiter construction/reset error. Names the config key where there is one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimiterError {
    /// A config value is out of range.
    #[error("`{key}` = {value} is invalid: must be {valid}")]
    InvalidConfig {
        /// Full config key, e.g. `limiter.margin_m`.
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
    weights: Vector6<f64>,
    margin_m: f64,
    /// Variable scaling of the QP, m: `x = scale_m z` with `scale_m = v_max dT`.
    scale_m: f64,
    last: LimiterOutput,
    last_jacobian: Matrix6<f64>,
    /// Command before `last` (pose and leg lengths).
    prev_pose: Pose,
    prev_lengths_m: [f64; LEGS],
    /// Leg lengths of the last finite desired pose, m.
    prev_desired_lengths_m: [f64; LEGS],
    /// Their change in the tick before, m.
    prev_desired_step_m: [f64; LEGS],
    qp: BoxQp,
    /// clarabel solves since construction.
    solves: u64,
}

impl std::fmt::Debug for WorkspaceLimiter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkspaceLimiter")
            .field("sample_time_s", &self.sample_time_s)
            .field("weights", &self.weights)
            .field("margin_m", &self.margin_m)
            .field("last", &self.last)
            .finish_non_exhaustive()
    }
}

/// Approaching a standing target, a leg may fall behind its share of the
/// straight line in leg space by this fraction of its step per tick...
const SYNC_SLACK: f64 = 0.1;
/// ...or by this much, m, whichever is larger (keeps the two bounds apart).
const SYNC_SLACK_MIN_M: f64 = 1e-7;

/// Most re-linearisations per tick (normally one suffices).
const MAX_RELINEARISATIONS: usize = 3;

type Bounds = [(f64, ActiveLimit, f64, ActiveLimit); LEGS];

fn invalid(key: &'static str, value: f64, valid: &'static str) -> LimiterError {
    LimiterError::InvalidConfig { key, value, valid }
}

/// Left Jacobian of SO(3): `exp(theta + eps) = exp(J_l(theta) eps) exp(theta)` to
/// first order (Barfoot, *State Estimation for Robotics*, 2017, Sec. 7.1.5).
fn so3_left_jacobian(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t = theta.norm();
    let k = theta.cross_matrix();
    let k2 = k * k;
    if t < 1e-6 {
        Matrix3::identity() + k * 0.5 + k2 * (1.0 / 6.0)
    } else {
        Matrix3::identity() + k * ((1.0 - t.cos()) / (t * t)) + k2 * ((t - t.sin()) / (t * t * t))
    }
}

/// Distance (m) a target moving `step_m` >= 0 per tick covers after this tick
/// while braking by `adt2` per tick: `sum_{k >= 1} max(0, step - k adt2)`.
fn brake_distance_m(step_m: f64, adt2: f64) -> f64 {
    let n = (step_m / adt2).floor().max(0.0);
    n * step_m - 0.5 * adt2 * n * (n + 1.0)
}

/// Rounding allowance of the target-stop bound, m (far below `margin_m`): for a
/// leg exactly on a feasible target trajectory the bound equals its step up to
/// rounding, and such a pose must pass unchanged.
const STOP_ROUNDING_M: f64 = 1e-12;

/// Largest step `r` (m) toward a target `gap_m` > 0 away (relative to the
/// target's motion) after which a leg can still stop exactly at the target
/// decelerating by at most `adt2 = a_max dT^2` per tick: `r + b(r) <= gap` with
/// the discrete braking distance `b(r) = sum_{k >= 1} max(0, r - k adt2)`. With
/// `n` the number of full braking ticks (`adt2 n (n + 1) / 2 <= gap`),
/// `r = (gap + adt2 n (n + 1) / 2) / (n + 1)`; `r = gap` for `gap <= adt2`.
/// About `sqrt(2 a_max gap) dT` for large gaps (the continuous rule `v <= sqrt(2
/// a_max d)`).
fn stop_step_m(gap_m: f64, adt2: f64) -> f64 {
    let tri = |n: f64| 0.5 * adt2 * n * (n + 1.0);
    let mut n = (0.5 * ((1.0 + 8.0 * gap_m / adt2).sqrt() - 1.0))
        .floor()
        .max(0.0);
    // guard the rounding of the closed form
    while n > 0.0 && tri(n) > gap_m {
        n -= 1.0;
    }
    while tri(n + 1.0) <= gap_m {
        n += 1.0;
    }
    (gap_m + tri(n)) / (n + 1.0)
}

impl WorkspaceLimiter {
    /// Builds the limiter (and the clarabel solver) at rest at `initial_pose`.
    ///
    /// `sample_time_s` is the control period dT (normally
    /// `controller.sample_time_s`).
    pub fn new(
        geometry: &Geometry,
        config: &LimiterConfig,
        sample_time_s: f64,
        initial_pose: &Pose,
    ) -> Result<Self, LimiterError> {
        if !(sample_time_s.is_finite() && sample_time_s > 0.0) {
            return Err(invalid(
                "controller.sample_time_s",
                sample_time_s,
                "finite and > 0",
            ));
        }
        let wt = config.translation_weight_per_m2;
        if !(wt.is_finite() && wt > 0.0) {
            return Err(invalid(
                "limiter.translation_weight_per_m2",
                wt,
                "finite and > 0",
            ));
        }
        let wr = config.rotation_weight_per_rad2;
        if !(wr.is_finite() && wr > 0.0) {
            return Err(invalid(
                "limiter.rotation_weight_per_rad2",
                wr,
                "finite and > 0",
            ));
        }
        let scale_m = geometry.limits.max_speed_mps * sample_time_s;
        let margin_m = config.margin_m;
        if !(margin_m.is_finite() && margin_m >= 0.0 && margin_m <= 1e-3 * scale_m) {
            return Err(invalid(
                "limiter.margin_m",
                margin_m,
                ">= 0 and <= 1e-3 x max_speed_mps x sample_time_s",
            ));
        }
        if config.max_iterations == 0 {
            return Err(invalid("limiter.max_iterations", 0.0, ">= 1"));
        }
        let tl = config.time_limit_s;
        if !(tl.is_finite() && tl >= 0.0) {
            return Err(invalid(
                "limiter.time_limit_s",
                tl,
                "finite and >= 0 (0 = off)",
            ));
        }
        let weights = Vector6::new(wt, wt, wt, wr, wr, wr);
        let qp = BoxQp::new(
            &weights,
            config.max_iterations,
            if tl == 0.0 { f64::INFINITY } else { tl },
        )
        .map_err(LimiterError::Setup)?;
        let mut limiter = Self {
            geometry: geometry.clone(),
            sample_time_s,
            weights,
            margin_m,
            scale_m,
            last: LimiterOutput {
                pose: *initial_pose,
                leg_lengths_m: [0.0; LEGS],
                leg_speeds_mps: [0.0; LEGS],
                leg_accels_mps2: [0.0; LEGS],
                active: [ActiveLimit::None; LEGS],
                status: LimiterStatus::Unchanged,
                limit_violation_m: 0.0,
            },
            last_jacobian: Matrix6::zeros(),
            prev_pose: *initial_pose,
            prev_lengths_m: [0.0; LEGS],
            prev_desired_lengths_m: [0.0; LEGS],
            prev_desired_step_m: [0.0; LEGS],
            qp,
            solves: 0,
        };
        limiter.reset(initial_pose)?;
        Ok(limiter)
    }

    /// Restarts at rest at `pose` (zero speed; keeps the solver). The pose must be
    /// finite, inside the stroke and not singular.
    pub fn reset(&mut self, pose: &Pose) -> Result<(), LimiterError> {
        let ik = self
            .geometry
            .inverse_kinematics(pose)
            .map_err(|e| LimiterError::InfeasibleInitialPose(e.to_string()))?;
        if !self.geometry.lengths_within_stroke(&ik.lengths_m) {
            return Err(LimiterError::InfeasibleInitialPose(format!(
                "leg lengths {:?} m outside the stroke",
                ik.lengths_m
            )));
        }
        let cond = crate::kinematics::condition_number(&ik.jacobian);
        if !(cond < crate::kinematics::MAX_CONDITION_NUMBER) {
            return Err(LimiterError::InfeasibleInitialPose(format!(
                "singular pose (condition number {cond:e})"
            )));
        }
        self.last = LimiterOutput {
            pose: *pose,
            leg_lengths_m: ik.lengths_m,
            leg_speeds_mps: [0.0; LEGS],
            leg_accels_mps2: [0.0; LEGS],
            active: [ActiveLimit::None; LEGS],
            status: LimiterStatus::Unchanged,
            limit_violation_m: 0.0,
        };
        self.last_jacobian = ik.jacobian;
        self.prev_pose = *pose;
        self.prev_lengths_m = ik.lengths_m;
        self.prev_desired_lengths_m = ik.lengths_m;
        self.prev_desired_step_m = [0.0; LEGS];
        Ok(())
    }

    /// Number of clarabel solves run since construction (1 per QP-limited tick
    /// plus 1 per re-linearisation, failed solves included; none for an
    /// unchanged tick). For tests and monitoring.
    pub fn solve_count(&self) -> u64 {
        self.solves
    }

    /// The last command passed on.
    pub fn last_output(&self) -> &LimiterOutput {
        &self.last
    }

    /// Jacobian at the last command's pose ([`LimiterOutput::pose`]).
    pub fn last_jacobian(&self) -> &Matrix6<f64> {
        &self.last_jacobian
    }

    /// Per-leg bounds `(lower, source, upper, source)` on `l_new - l_last` (m) for
    /// the next tick: the tightest of stroke (with braking distance at `max_accel`),
    /// speed and acceleration. Exposed for tests and monitoring.
    pub fn increment_bounds_m(&self) -> [(f64, ActiveLimit, f64, ActiveLimit); LEGS] {
        let dt = self.sample_time_s;
        let lim = &self.geometry.limits;
        let adt2 = lim.max_accel_mps2 * dt * dt;
        let vdt = lim.max_speed_mps * dt;
        let mut out = [(0.0, ActiveLimit::None, 0.0, ActiveLimit::None); LEGS];
        for (i, o) in out.iter_mut().enumerate() {
            let l = self.last.leg_lengths_m[i];
            let step = l - self.prev_lengths_m[i];
            // Stroke with braking distance: delta + delta^2 / (2 a dT^2) <= s.
            let s_up = lim.stroke_max_length_m - l;
            let stroke_hi = if s_up > 0.0 {
                adt2 * ((1.0 + 2.0 * s_up / adt2).sqrt() - 1.0)
            } else {
                s_up
            };
            let s_lo = l - lim.stroke_min_length_m;
            let stroke_lo = if s_lo > 0.0 {
                -adt2 * ((1.0 + 2.0 * s_lo / adt2).sqrt() - 1.0)
            } else {
                -s_lo
            };
            let mut hi = (stroke_hi, ActiveLimit::StrokeMax);
            for c in [
                (vdt, ActiveLimit::SpeedMax),
                (step + adt2, ActiveLimit::AccelMax),
            ] {
                if c.0 < hi.0 {
                    hi = c;
                }
            }
            let mut lo = (stroke_lo, ActiveLimit::StrokeMin);
            for c in [
                (-vdt, ActiveLimit::SpeedMin),
                (step - adt2, ActiveLimit::AccelMin),
            ] {
                if c.0 > lo.0 {
                    lo = c;
                }
            }
            *o = (lo.0, lo.1, hi.0, hi.1);
        }
        out
    }

    /// The bounds of [`Self::increment_bounds_m`] tightened so that every leg can
    /// still stop at its desired length `l_des` (the leg lengths of `desired`)
    /// at `max_accel` (module docs, "Braking toward the target"). Exposed for
    /// tests and monitoring; [`Self::limit`] uses exactly these.
    pub fn increment_bounds_toward_m(
        &self,
        desired: &Pose,
    ) -> [(f64, ActiveLimit, f64, ActiveLimit); LEGS] {
        let l_des = self.geometry.leg_lengths_m(desired);
        let mut bounds = self.increment_bounds_m();
        self.tighten_toward(&mut bounds, &l_des);
        bounds
    }

    /// Tightens `bounds` toward the desired leg lengths `l_des` (module docs).
    fn tighten_toward(&self, bounds: &mut Bounds, l_des: &[f64; LEGS]) {
        let dt = self.sample_time_s;
        let adt2 = self.geometry.limits.max_accel_mps2 * dt * dt;
        let vdt = self.geometry.limits.max_speed_mps * dt;
        // Braking is planned with a 1 % smaller deceleration, so that a leg
        // braking on plan always keeps `reserve` (>= 40 margins) above its hard
        // acceleration bound: room for the QP's margin and the exact check.
        let reserve = (1e-2 * adt2).max(40.0 * self.margin_m).min(0.5 * adt2);
        let a_plan = adt2 - reserve;
        // A cap never comes closer than `room` to the opposite hard bound: a leg
        // that can no longer stop in time brakes at 99.5 % of the limit (the
        // bounds stay clearly apart, so the QP and its active set are well posed).
        let room = 0.5 * reserve;
        // Per leg: the target's step (its velocity) and the gap the leg still
        // has to close relative to it.
        let mut tau = [0.0; LEGS];
        let mut gap = [0.0; LEGS];
        let mut jumped = false;
        for i in 0..LEGS {
            let t = l_des[i] - self.prev_desired_lengths_m[i];
            // Kept as the target's velocity only if it moves like a leg can
            // (speed and acceleration within the limits); else (a jump, e.g. a
            // step command) the target counts as standing from the next tick.
            let smooth = t.abs() <= vdt * (1.0 + 1e-9)
                && (t - self.prev_desired_step_m[i]).abs() <= adt2 * (1.0 + 1e-9);
            tau[i] = if smooth { t } else { 0.0 };
            jumped |= !smooth && t.abs() > room;
        }
        // A target counts as standing if no leg's target moves by more than
        // `room` (0.5 % of a_max dT^2, at least 20 margins; 50 nm by default)
        // per tick, so jitter on
        // the desired pose does not switch the straight-line approach off; the
        // tick of a jump does not count (the target may jump onto a moving
        // trajectory; a step counts as standing from the tick after).
        let standing = !jumped && tau.iter().all(|t| t.abs() <= room);
        if standing {
            tau = [0.0; LEGS];
        }
        for i in 0..LEGS {
            gap[i] = l_des[i] - self.last.leg_lengths_m[i] - tau[i];
        }
        // A standing target inside the stroke is approached along the straight
        // line in leg space: every leg covers the same fraction `s` of its gap,
        // the fraction the most constrained leg allows.
        let lim = &self.geometry.limits;
        let reachable = l_des
            .iter()
            .all(|l| *l >= lim.stroke_min_length_m && *l <= lim.stroke_max_length_m);
        let mut fraction = f64::INFINITY;
        if standing && reachable {
            for i in 0..LEGS {
                let (lo, _, hi, _) = bounds[i];
                let g = gap[i].abs();
                if !(g > room) {
                    continue;
                }
                let hard = if gap[i] > 0.0 { hi } else { -lo };
                let allowed = stop_step_m(g, a_plan).min(hard);
                if allowed > 0.0 {
                    fraction = fraction.min(allowed / g);
                }
            }
        }
        for i in 0..LEGS {
            let (lo, _, hi, _) = bounds[i];
            if !(lo <= hi) || !l_des[i].is_finite() {
                continue;
            }
            let g = gap[i].abs();
            let step = if fraction.is_finite() {
                (fraction * g).min(stop_step_m(g, a_plan))
            } else {
                stop_step_m(g, a_plan)
            };
            // Never tighter than the hard bounds allow (less `room`).
            if gap[i] > 0.0 {
                let cap = (tau[i] + step).max(lo + room);
                if cap < hi {
                    bounds[i].2 = cap;
                    bounds[i].3 = ActiveLimit::TargetMax;
                }
                // approaching a standing target: every leg at least 90 % of its
                // share of the straight line (the QP may not trade a leg's
                // progress for pose error elsewhere, e.g. cheap tilt for x)
                if fraction.is_finite() && g > room {
                    let back = (tau[i] + step - (SYNC_SLACK * step).max(SYNC_SLACK_MIN_M))
                        .min(bounds[i].2 - room);
                    if back > lo {
                        bounds[i].0 = back;
                        bounds[i].1 = ActiveLimit::TargetMin;
                    }
                }
            } else if gap[i] < 0.0 {
                let cap = (tau[i] - step).min(hi - room);
                if cap > lo {
                    bounds[i].0 = cap;
                    bounds[i].1 = ActiveLimit::TargetMin;
                }
                if fraction.is_finite() && g > room {
                    let back = (tau[i] - step + (SYNC_SLACK * step).max(SYNC_SLACK_MIN_M))
                        .max(bounds[i].0 + room);
                    if back < hi {
                        bounds[i].2 = back;
                        bounds[i].3 = ActiveLimit::TargetMax;
                    }
                }
            }
            // A moving target may decelerate (within a_max) instead of keeping
            // its speed: the leg must also be able to stop where the target
            // would stop braking at `a_plan` from now on. For a leg on the
            // target's trajectory this is its own step (plus rounding), so the
            // bound is only set for a leg off it (by more than `room`).
            if tau[i] != 0.0 && g > room {
                let l_stop = l_des[i] + tau[i].signum() * brake_distance_m(tau[i].abs(), a_plan);
                let g_stop = l_stop - self.last.leg_lengths_m[i];
                let (lo, _, hi, _) = bounds[i];
                if g_stop > 0.0 {
                    let cap = (stop_step_m(g_stop, a_plan) + STOP_ROUNDING_M).max(lo + room);
                    if cap < hi {
                        bounds[i].2 = cap;
                        bounds[i].3 = ActiveLimit::TargetMax;
                    }
                } else if g_stop < 0.0 {
                    let cap = (-stop_step_m(-g_stop, a_plan) - STOP_ROUNDING_M).min(hi - room);
                    if cap > lo {
                        bounds[i].0 = cap;
                        bounds[i].1 = ActiveLimit::TargetMin;
                    }
                }
            }
        }
    }

    /// Sets clarabel's `max_iter` (e.g. 1 to force a failing solve in a test).
    pub fn set_max_iterations(&mut self, max_iterations: u32) {
        self.qp.set_max_iter(max_iterations.max(1));
    }

    /// The geometry this limiter uses.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The first leg whose exact length increment is outside `[lo, hi]`.
    fn violation(&self, lengths_m: &[f64; LEGS], bounds: &Bounds) -> Option<usize> {
        (0..LEGS).find(|&i| {
            let d = lengths_m[i] - self.last.leg_lengths_m[i];
            !(d >= bounds[i].0 && d <= bounds[i].2)
        })
    }

    /// Largest amount by which the exact increment of `lengths_m` from the last
    /// command exceeds its bound, m (0 if feasible; infinite if not finite).
    fn violation_m(&self, lengths_m: &[f64; LEGS], bounds: &Bounds) -> f64 {
        (0..LEGS).fold(0.0f64, |m, i| {
            let d = lengths_m[i] - self.last.leg_lengths_m[i];
            if !d.is_finite() {
                return f64::INFINITY;
            }
            m.max(bounds[i].0 - d).max(d - bounds[i].2)
        })
    }

    /// Makes `pose` (exact leg lengths `lengths_m`, Jacobian `jacobian`) the new
    /// last command: speeds and accelerations as first and second differences,
    /// active limits from `bounds`.
    fn commit(
        &mut self,
        pose: Pose,
        lengths_m: [f64; LEGS],
        jacobian: Matrix6<f64>,
        bounds: &Bounds,
        status: LimiterStatus,
    ) -> LimiterOutput {
        let dt = self.sample_time_s;
        let tol = 10.0 * self.margin_m + 1e-6 * self.scale_m;
        let mut out = LimiterOutput {
            pose,
            leg_lengths_m: lengths_m,
            leg_speeds_mps: [0.0; LEGS],
            leg_accels_mps2: [0.0; LEGS],
            active: [ActiveLimit::None; LEGS],
            status,
            limit_violation_m: self.violation_m(&lengths_m, bounds),
        };
        for i in 0..LEGS {
            let l = lengths_m[i];
            let last = self.last.leg_lengths_m[i];
            let d = l - last;
            out.leg_speeds_mps[i] = d / dt;
            out.leg_accels_mps2[i] = (l - 2.0 * last + self.prev_lengths_m[i]) / (dt * dt);
            if d >= bounds[i].2 - tol {
                out.active[i] = bounds[i].3;
            } else if d <= bounds[i].0 + tol {
                out.active[i] = bounds[i].1;
            }
        }
        self.prev_pose = self.last.pose;
        self.prev_lengths_m = self.last.leg_lengths_m;
        self.last = out;
        self.last_jacobian = jacobian;
        out
    }

    fn accept(&mut self, pose: Pose, bounds: &Bounds, status: LimiterStatus) -> LimiterOutput {
        let Ok(ik) = self.geometry.inverse_kinematics(&pose) else {
            return self.hold(HoldReason::NonFiniteDesired);
        };
        self.commit(pose, ik.lengths_m, ik.jacobian, bounds, status)
    }

    /// The hold: brake to a stop at `a_max` along the last motion (module docs).
    fn hold(&mut self, reason: HoldReason) -> LimiterOutput {
        let status = LimiterStatus::Held(reason);
        let bounds = self.increment_bounds_m();
        let dt = self.sample_time_s;
        let adt2 = self.geometry.limits.max_accel_mps2 * dt * dt;
        let l_last = self.last.leg_lengths_m;
        let step: [f64; LEGS] = std::array::from_fn(|i| l_last[i] - self.prev_lengths_m[i]);
        let max_step = step.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        // s = max(0, 1 - a_max dT / max|v|) with max|v| = max_step / dT
        let s = if max_step > adt2 {
            1.0 - adt2 / max_step
        } else {
            0.0
        };
        let last_pose = self.last.pose;
        let last_jacobian = self.last_jacobian;
        // At rest after this tick: repeat the last pose bit for bit (zero speed;
        // the deceleration |step| / dT^2 <= a_max).
        let rest_violation = self.violation_m(&l_last, &bounds);
        if s == 0.0 && rest_violation == 0.0 {
            return self.commit(last_pose, l_last, last_jacobian, &bounds, status);
        }
        // Braked leg lengths, clamped into the exact bounds less the margin.
        let mut target = [0.0; LEGS];
        for i in 0..LEGS {
            let (lo, hi) = (bounds[i].0 + self.margin_m, bounds[i].2 - self.margin_m);
            let d = if lo <= hi {
                (s * step[i]).clamp(lo, hi)
            } else {
                // no room inside the margin (or inconsistent bounds): the
                // midpoint has the smallest violation
                0.5 * (bounds[i].0 + bounds[i].2)
            };
            target[i] = l_last[i] + d;
        }
        // Start FK at the last pose moved on by s times its last increment.
        let x_last = self.prev_pose.increment_to(&last_pose);
        let scaled_pose = last_pose.retract(&(x_last * s));
        let fk_settings = FkSettings {
            max_iterations: 10,
            tolerance_m: 1e-12,
            ..FkSettings::default()
        };
        let candidate = |pose: &Pose| {
            self.geometry
                .inverse_kinematics(pose)
                .ok()
                .map(|ik| (self.violation_m(&ik.lengths_m, &bounds), *pose, ik))
        };
        let braked = self
            .geometry
            .forward_kinematics(&target, &scaled_pose, &fk_settings)
            .ok()
            .and_then(|fk| candidate(&fk.pose));
        let (pose, lengths_m, jacobian) = match braked {
            // no violation at all: the braked pose
            Some((0.0, pose, ik)) => (pose, ik.lengths_m, ik.jacobian),
            _ => {
                // fallback: the candidate with the smallest violation (reported
                // in `limit_violation_m`)
                let mut best = (rest_violation, last_pose, l_last, last_jacobian);
                for (v, pose, ik) in [braked, candidate(&scaled_pose)].into_iter().flatten() {
                    if v < best.0 {
                        best = (v, pose, ik.lengths_m, ik.jacobian);
                    }
                }
                (best.1, best.2, best.3)
            }
        };
        self.commit(pose, lengths_m, jacobian, &bounds, status)
    }

    /// One tick: the nearest feasible pose to `desired` for the next `dT`.
    ///
    /// Never panics. Every command meets the exact bounds, except a hold whose
    /// braked pose fails the exact check (not seen in practice): that one is the
    /// least violating candidate and says so in
    /// [`LimiterOutput::limit_violation_m`]. See the module docs.
    pub fn limit(&mut self, desired: &Pose) -> LimiterOutput {
        if !desired.is_finite() {
            return self.hold(HoldReason::NonFiniteDesired);
        }
        let mut bounds = self.increment_bounds_m();
        if let Some(leg) = (0..LEGS).find(|&i| !(bounds[i].0 <= bounds[i].2)) {
            return self.hold(HoldReason::InconsistentBounds { leg });
        }
        // Brake toward the target: every leg must be able to stop at its desired
        // length (never tighter than the hard bounds allow).
        let l_des = self.geometry.leg_lengths_m(desired);
        self.tighten_toward(&mut bounds, &l_des);
        for i in 0..LEGS {
            self.prev_desired_step_m[i] = l_des[i] - self.prev_desired_lengths_m[i];
        }
        self.prev_desired_lengths_m = l_des;
        // 1. Feasible as it is: pass on unchanged.
        if self.violation(&l_des, &bounds).is_none() {
            return self.accept(*desired, &bounds, LimiterStatus::Unchanged);
        }
        // 2. QP in scaled variables z = x / scale_m, rows scaled by 1 / scale_m.
        let c = self.scale_m;
        let d = self.last.pose.increment_to(desired);
        let q = -self.weights.component_mul(&d) / c;
        let mut lo = Vector6::zeros();
        let mut hi = Vector6::zeros();
        for i in 0..LEGS {
            let (mut a, mut b) = (bounds[i].0 + self.margin_m, bounds[i].2 - self.margin_m);
            if a > b {
                let mid = 0.5 * (bounds[i].0 + bounds[i].2);
                a = mid;
                b = mid;
            }
            lo[i] = a;
            hi[i] = b;
        }
        let g0 = self.last_jacobian;
        self.solves += 1;
        let sol = match self.qp.solve(&q, &g0, &(lo / c), &(hi / c)) {
            Ok(s) => s,
            Err(f) => return self.hold(HoldReason::SolverFailed(f)),
        };
        let x1 = sol.z * c;
        let pose1 = self.last.pose.retract(&x1);
        let l1 = self.geometry.leg_lengths_m(&pose1);
        // Linearisation error of the first solve: the exact increments minus J0 x1.
        // It is second order in the step (~|x|^2 / l, up to ~1e-7 m at full leg
        // speed), so an active bound could be missed by that much; re-linearise
        // unless it is below a tenth of the margin.
        let g0x1 = g0 * x1;
        let lin_err = (0..LEGS).fold(0.0f64, |m, i| {
            m.max((l1[i] - self.last.leg_lengths_m[i] - g0x1[i]).abs())
        });
        if lin_err <= 0.1 * self.margin_m && self.violation(&l1, &bounds).is_none() {
            return self.accept(
                pose1,
                &bounds,
                LimiterStatus::Limited {
                    relinearised: false,
                    iterations: sol.iterations,
                },
            );
        }
        // 3. Re-linearise about the latest solution (normally once; up to
        //    MAX_RELINEARISATIONS times if the active set moved far).
        let mut x = x1;
        let mut pose_k = pose1;
        let mut l_k = l1;
        let mut iterations = sol.iterations;
        for _ in 0..MAX_RELINEARISATIONS {
            let Ok(ik) = self.geometry.inverse_kinematics(&pose_k) else {
                return self.hold(HoldReason::ExactCheckFailed { leg: 0 });
            };
            let jl = so3_left_jacobian(&Vector3::new(x[3], x[4], x[5]));
            let mut gk = ik.jacobian;
            let rot = ik.jacobian.fixed_view::<6, 3>(0, 3) * jl;
            gk.fixed_view_mut::<6, 3>(0, 3).copy_from(&rot);
            let gkx = gk * x;
            let mut lo_k = Vector6::zeros();
            let mut hi_k = Vector6::zeros();
            for i in 0..LEGS {
                let off = l_k[i] - self.last.leg_lengths_m[i] - gkx[i];
                lo_k[i] = (lo[i] - off) / c;
                hi_k[i] = (hi[i] - off) / c;
            }
            self.solves += 1;
            let sol_k = match self.qp.solve(&q, &gk, &lo_k, &hi_k) {
                Ok(s) => s,
                Err(f) => return self.hold(HoldReason::SolverFailed(f)),
            };
            iterations += sol_k.iterations;
            let x_new = sol_k.z * c;
            let pose_new = self.last.pose.retract(&x_new);
            let l_new = self.geometry.leg_lengths_m(&pose_new);
            let gx_new = gk * x_new;
            let lin_err = (0..LEGS).fold(0.0f64, |m, i| {
                let predicted = l_k[i] - self.last.leg_lengths_m[i] + gx_new[i] - gkx[i];
                m.max((l_new[i] - self.last.leg_lengths_m[i] - predicted).abs())
            });
            x = x_new;
            pose_k = pose_new;
            l_k = l_new;
            if lin_err <= 0.1 * self.margin_m && self.violation(&l_k, &bounds).is_none() {
                break;
            }
        }
        if let Some(leg) = self.violation(&l_k, &bounds) {
            return self.hold(HoldReason::ExactCheckFailed { leg });
        }
        self.accept(
            pose_k,
            &bounds,
            LimiterStatus::Limited {
                relinearised: true,
                iterations,
            },
        )
    }
}
