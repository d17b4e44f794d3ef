//! Workspace limiting: every tick, the nearest pose to the desired one that the
//! legs can reach within the next `dT` and still stop from, so the leg
//! controllers only ever get commands the platform can follow.
//!
//! One tick ([`WorkspaceLimiter::limit`]):
//! 1. per-leg bounds on the next leg-length increment: stroke (with the braking
//!    distance at `max_accel`), speed and acceleration, tightened so that each
//!    leg can still stop at its desired length
//!    ([`WorkspaceLimiter::increment_bounds_toward_m`]);
//! 2. a desired pose that meets them is passed on unchanged, bit for bit,
//!    without a solve;
//! 3. else the nearest pose within them, as a QP in the increment from
//!    the last command, `min 1/2 (x - d)^T W (x - d)` with the leg lengths
//!    linearised (exact Jacobian) and re-linearised while that is too coarse;
//!    each solution polished on its active set and checked with the exact
//!    inverse kinematics. Each QP is solved by a warm-started active-set step where that
//!    gives clarabel's answer bit for bit, else by clarabel ([`QpSolver`]), built once and
//!    updated in place (`DefaultSolver::update_q/A/b`, fixed sparsity);
//! 4. if that fails, the limiter **holds**: it brakes to a stop at the
//!    acceleration limit along the last motion, then holds, and says why
//!    ([`LimiterStatus::Held`] with a [`HoldReason`]).
//!
//! So a pose feasible against the hard limits passes unchanged *unless the legs
//! could not stop at it* (moving too fast toward it to stop there at `a_max`):
//! a pose reachable and stoppable from the last command, and any desired
//! trajectory that itself moves within the leg limits and is tracked exactly,
//! passes unchanged.
//!
//! The parts: `bounds` (the bounds and their tightening toward the target),
//! `projection` (the QP adapter, over the clarabel wrapper `qp`) and `hold`
//! (the braking).

mod bounds;
mod hold;
mod projection;

pub use self::bounds::{ActiveLimit, LegBounds};
pub use self::hold::HoldReason;
pub use crate::qp::{QpFailure, QpSetupError, QpSolver};

use self::bounds::{first_violation, violation_m, BoundRules, Bounds, TargetMemory};
use self::hold::{Command, Recent};
use self::projection::{Projected, Projector};
use crate::config::LimiterConfig;
use crate::geometry::Geometry;
use crate::kinematics::{
    condition_number, InverseKinematicsError, Pose, LEGS, MAX_CONDITION_NUMBER,
};
use nalgebra::{Matrix6, Vector6};
use vpp_model::params::{self, ParamError, Range};

/// The leg speed and acceleration bounds the limiter enforces (and the leg loops' speed
/// clamp), at most the platform's capability (`legs.max_speed_mps`, `legs.max_accel_mps2`):
/// a caller may lower them for a phase of the motion, e.g. gentle bounds while the foot is
/// loaded and the platform's full capability in swing
/// ([`WorkspaceLimiter::set_motion_bounds`]). Absent a call, the capability.
///
/// A speed bound lowered below a leg's present speed does not stop the leg within one tick:
/// it brakes at the acceleration bound until it is within the speed bound (the hard speed
/// bound of a leg is never below its last speed less one tick's deceleration), so lowering
/// the bounds never makes them inconsistent.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MotionBounds {
    /// Largest leg speed, m/s (> 0).
    pub max_speed_mps: f64,
    /// Largest leg acceleration, m/s^2 (> 0).
    pub max_accel_mps2: f64,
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
        /// Total clarabel iterations (0 where the active-set step answered every QP).
        iterations: u32,
    },
    /// The limiter holds: the command brakes to a stop at the acceleration limit
    /// along the last motion (the fastest leg at exactly `a_max`, the others
    /// proportionally less, so all stop together), then stays there bit for bit.
    /// The command is feasible unless [`LimiterOutput::limit_violation_m`] says
    /// otherwise.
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
    /// hold whose braked pose failed the exact check (then the least violating
    /// candidate is passed on; not seen in practice).
    pub limit_violation_m: f64,
}

impl LimiterOutput {
    /// True if the limiter holds (brakes to a stop along the last motion, then
    /// holds); see [`LimiterStatus::Held`].
    pub fn is_held(&self) -> bool {
        matches!(self.status, LimiterStatus::Held(_))
    }

    /// True if `other` is the same command: equal pose, leg lengths, speeds, accelerations
    /// (`==` on each f64: equal values, so `0.0` and `-0.0` count as one), active limits,
    /// violation (bit for bit) and status, whichever solver found it (the
    /// clarabel iteration count of [`LimiterStatus::Limited`] is not compared: it is 0 where
    /// the active-set step answered, [`QpSolver`]).
    pub fn same_command(&self, other: &Self) -> bool {
        let status = match (self.status, other.status) {
            (
                LimiterStatus::Limited {
                    relinearised: a, ..
                },
                LimiterStatus::Limited {
                    relinearised: b, ..
                },
            ) => a == b,
            (a, b) => a == b,
        };
        status
            && self.pose == other.pose
            && self.leg_lengths_m == other.leg_lengths_m
            && self.leg_speeds_mps == other.leg_speeds_mps
            && self.leg_accels_mps2 == other.leg_accels_mps2
            && self.active == other.active
            && self.limit_violation_m.to_bits() == other.limit_violation_m.to_bits()
    }

    /// True if the command meets every bound exactly (`limit_violation_m == 0`).
    pub fn is_feasible(&self) -> bool {
        self.limit_violation_m == 0.0
    }

    /// At rest at `pose` with leg lengths `leg_lengths_m`.
    fn at_rest(pose: Pose, leg_lengths_m: [f64; LEGS]) -> Self {
        Self {
            pose,
            leg_lengths_m,
            leg_speeds_mps: [0.0; LEGS],
            leg_accels_mps2: [0.0; LEGS],
            active: [ActiveLimit::None; LEGS],
            status: LimiterStatus::Unchanged,
            limit_violation_m: 0.0,
        }
    }
}

/// Limiter construction/reset error. Names the config key where there is one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimiterError {
    /// A config value is not finite or out of range (the full key, e.g. `limiter.margin_m`,
    /// the value and the valid range, in the workspace's one message form).
    #[error(transparent)]
    InvalidConfig(ParamError),
    /// The initial/reset pose has no inverse kinematics (not finite, or a leg of zero length).
    #[error("initial pose is infeasible: {0}")]
    InitialPoseKinematics(#[from] InverseKinematicsError),
    /// A leg of the initial/reset pose is outside the stroke.
    #[error("initial pose is infeasible: leg lengths {leg_lengths_m:?} m outside the stroke")]
    InitialPoseOutsideStroke {
        /// The pose's leg lengths, m.
        leg_lengths_m: [f64; LEGS],
    },
    /// The initial/reset pose is singular.
    #[error("initial pose is infeasible: singular pose (condition number {condition_number:e})")]
    InitialPoseSingular {
        /// Condition number of its Jacobian.
        condition_number: f64,
    },
    /// Motion bounds not finite, not positive or beyond the platform's capability
    /// ([`WorkspaceLimiter::set_motion_bounds`]).
    #[error(
        "motion bounds {max_speed_mps} m/s, {max_accel_mps2} m/s^2 are out of range; valid: \
         (0, {capability_speed_mps}] m/s and (0, {capability_accel_mps2}] m/s^2 (the \
         platform's `legs.max_speed_mps`, `legs.max_accel_mps2`)"
    )]
    MotionBeyondCapability {
        /// The speed bound asked for, m/s.
        max_speed_mps: f64,
        /// The acceleration bound asked for, m/s^2.
        max_accel_mps2: f64,
        /// The platform's leg speed limit, m/s.
        capability_speed_mps: f64,
        /// The platform's leg acceleration limit, m/s^2.
        capability_accel_mps2: f64,
    },
    /// Clarabel refused the problem at setup.
    #[error("QP setup failed: {0}")]
    Setup(#[from] QpSetupError),
}

/// The last two commands the limiter passed on.
#[derive(Debug, Clone, Copy)]
struct History {
    last: LimiterOutput,
    /// Jacobian at `last.pose`.
    last_jacobian: Matrix6<f64>,
    /// Command before `last` (pose and leg lengths).
    prev_pose: Pose,
    prev_lengths_m: [f64; LEGS],
}

impl History {
    fn recent(&self) -> Recent<'_> {
        Recent {
            last_pose: &self.last.pose,
            last_lengths_m: &self.last.leg_lengths_m,
            last_jacobian: &self.last_jacobian,
            prev_pose: &self.prev_pose,
            prev_lengths_m: &self.prev_lengths_m,
        }
    }
}

/// The QP workspace limiter. Built once, `limit` is the per-tick call.
pub struct WorkspaceLimiter {
    geometry: Geometry,
    rules: BoundRules,
    /// Within this of a bound, m, a leg counts as bound by it.
    active_tolerance_m: f64,
    history: History,
    target: TargetMemory,
    projector: Projector,
}

impl std::fmt::Debug for WorkspaceLimiter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkspaceLimiter")
            .field("sample_time_s", &self.rules.sample_time_s)
            .field("weights", self.projector.weights())
            .field("margin_m", &self.rules.margin_m)
            .field("last", &self.history.last)
            .finish_non_exhaustive()
    }
}

/// [`LimiterConfig`] checked.
struct Settings {
    weights: Vector6<f64>,
    margin_m: f64,
    /// Variable scaling of the QP, m: `v_max dT`.
    scale_m: f64,
    /// clarabel's `time_limit`, s; infinite for none.
    time_limit_s: f64,
}

impl Settings {
    /// Checks every value; the error names the key, the value and the valid range.
    fn new(
        geometry: &Geometry,
        config: &LimiterConfig,
        sample_time_s: f64,
    ) -> Result<Self, LimiterError> {
        let check = |key: &'static str, value: f64, range: Range| {
            params::check(key, value, range)
                .map(|()| value)
                .map_err(LimiterError::InvalidConfig)
        };
        let (dt, wt, wr) = (
            sample_time_s,
            config.translation_weight_per_m2,
            config.rotation_weight_per_rad2,
        );
        for (key, value, unit) in [
            ("controller.sample_time_s", dt, "s"),
            ("limiter.translation_weight_per_m2", wt, "1/m^2"),
            ("limiter.rotation_weight_per_rad2", wr, "1/rad^2"),
        ] {
            check(key, value, Range::greater_than(0.0, unit))?;
        }
        let scale_m = geometry.limits.max_speed_mps * dt;
        let margin_range = Range::closed(0.0, 1e-3 * scale_m, "m")
            .note("1e-3 x `legs.max_speed_mps` x `controller.sample_time_s`");
        let margin_m = check("limiter.margin_m", config.margin_m, margin_range)?;
        if config.max_iterations == 0 {
            return Err(LimiterError::InvalidConfig(ParamError::OutOfRange {
                key: "limiter.max_iterations".into(),
                value: 0.0,
                valid: "an integer >= 1".to_string(),
            }));
        }
        let tl = check(
            "limiter.time_limit_s",
            config.time_limit_s,
            Range::at_least(0.0, "s").note("0 = no limit"),
        )?;
        Ok(Self {
            weights: Vector6::new(wt, wt, wt, wr, wr, wr),
            margin_m,
            scale_m,
            time_limit_s: if tl == 0.0 { f64::INFINITY } else { tl },
        })
    }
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
        let settings = Settings::new(geometry, config, sample_time_s)?;
        let projector = Projector::new(
            settings.weights,
            settings.margin_m,
            settings.scale_m,
            config.max_iterations,
            settings.time_limit_s,
            config.qp_solver,
        )
        .map_err(LimiterError::Setup)?;
        let mut limiter = Self {
            geometry: geometry.clone(),
            rules: BoundRules {
                limits: geometry.limits,
                capability_accel_mps2: geometry.limits.max_accel_mps2,
                sample_time_s,
                margin_m: settings.margin_m,
            },
            active_tolerance_m: 10.0 * settings.margin_m + 1e-6 * settings.scale_m,
            history: History {
                last: LimiterOutput::at_rest(*initial_pose, [0.0; LEGS]),
                last_jacobian: Matrix6::zeros(),
                prev_pose: *initial_pose,
                prev_lengths_m: [0.0; LEGS],
            },
            target: TargetMemory::at_rest([0.0; LEGS]),
            projector,
        };
        limiter.reset(initial_pose)?;
        Ok(limiter)
    }

    /// Restarts at rest at `pose` (zero speed; keeps the solver). The pose must be
    /// finite, inside the stroke and not singular.
    pub fn reset(&mut self, pose: &Pose) -> Result<(), LimiterError> {
        let ik = self.geometry.inverse_kinematics(pose)?;
        if !self.geometry.lengths_within_stroke(&ik.lengths_m) {
            return Err(LimiterError::InitialPoseOutsideStroke {
                leg_lengths_m: ik.lengths_m,
            });
        }
        let cond = condition_number(&ik.jacobian);
        if !(cond < MAX_CONDITION_NUMBER) {
            return Err(LimiterError::InitialPoseSingular {
                condition_number: cond,
            });
        }
        self.history = History {
            last: LimiterOutput::at_rest(*pose, ik.lengths_m),
            last_jacobian: ik.jacobian,
            prev_pose: *pose,
            prev_lengths_m: ik.lengths_m,
        };
        self.target = TargetMemory::at_rest(ik.lengths_m);
        Ok(())
    }

    /// Number of QP solves run since construction (1 per QP-limited tick
    /// plus 1 per re-linearisation, failed solves included; none for an
    /// unchanged tick), by either solver ([`QpSolver`]). For tests and monitoring.
    pub fn solve_count(&self) -> u64 {
        self.projector.solves()
    }

    /// Of [`Self::solve_count`], the solves clarabel ran (all of them with
    /// [`QpSolver::Clarabel`]; with [`QpSolver::ActiveSetFirst`] the ones the active-set step
    /// handed on).
    pub fn clarabel_solve_count(&self) -> u64 {
        self.projector.clarabel_solves()
    }

    /// Which solver answers the QP first from the next tick on ([`QpSolver`]; e.g.
    /// clarabel alone in a test that forces clarabel to fail). Allocation-free.
    pub fn set_qp_solver(&mut self, qp_solver: QpSolver) {
        self.projector.set_qp_solver(qp_solver);
    }

    /// The last command passed on.
    pub fn last_output(&self) -> &LimiterOutput {
        &self.history.last
    }

    /// Jacobian at the last command's pose ([`LimiterOutput::pose`]).
    pub fn last_jacobian(&self) -> &Matrix6<f64> {
        &self.history.last_jacobian
    }

    /// Per-leg bounds on `l_new - l_last` (m) for the next tick, each with the
    /// limit it comes from: the tightest of stroke (with braking distance at
    /// `max_accel`), speed and acceleration. Exposed for tests and monitoring.
    pub fn increment_bounds_m(&self) -> [LegBounds; LEGS] {
        let h = &self.history;
        self.rules.hard(&h.last.leg_lengths_m, &h.prev_lengths_m)
    }

    /// The bounds of [`Self::increment_bounds_m`] tightened so that every leg can
    /// still stop at its desired length `l_des` (the leg lengths of `desired`)
    /// at `max_accel` (planned with 1 % less), relative to the target's own
    /// motion while it moves like a leg can; a standing target is approached
    /// along the straight line in leg space. Never tighter than the hard bounds
    /// allow: legs never overshoot a step. Exposed for tests and monitoring;
    /// [`Self::limit`] uses exactly these.
    pub fn increment_bounds_toward_m(&self, desired: &Pose) -> [LegBounds; LEGS] {
        let l_des = self.geometry.leg_lengths_m(desired);
        let mut bounds = self.increment_bounds_m();
        let last_m = &self.history.last.leg_lengths_m;
        self.rules
            .tighten_toward(&mut bounds, &l_des, last_m, &self.target);
        bounds
    }

    /// Sets the speed and acceleration bounds of the next ticks ([`MotionBounds`]). Refuses
    /// (and keeps the present ones) bounds that are not finite, not positive or beyond the
    /// platform's capability. Allocation-free.
    pub fn set_motion_bounds(&mut self, bounds: MotionBounds) -> Result<(), LimiterError> {
        let cap = &self.geometry.limits;
        let ok = |v: f64, max: f64| v > 0.0 && v <= max;
        if !(ok(bounds.max_speed_mps, cap.max_speed_mps)
            && ok(bounds.max_accel_mps2, cap.max_accel_mps2))
        {
            return Err(LimiterError::MotionBeyondCapability {
                max_speed_mps: bounds.max_speed_mps,
                max_accel_mps2: bounds.max_accel_mps2,
                capability_speed_mps: cap.max_speed_mps,
                capability_accel_mps2: cap.max_accel_mps2,
            });
        }
        self.rules.limits.max_speed_mps = bounds.max_speed_mps;
        self.rules.limits.max_accel_mps2 = bounds.max_accel_mps2;
        Ok(())
    }

    /// The speed and acceleration bounds in force ([`MotionBounds`]).
    pub fn motion_bounds(&self) -> MotionBounds {
        MotionBounds {
            max_speed_mps: self.rules.limits.max_speed_mps,
            max_accel_mps2: self.rules.limits.max_accel_mps2,
        }
    }

    /// Sets clarabel's `max_iter` (e.g. 1 to force a failing solve in a test).
    pub fn set_max_iterations(&mut self, max_iterations: u32) {
        self.projector.set_max_iterations(max_iterations);
    }

    /// The geometry this limiter uses.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Makes `command` the new last command: speeds and accelerations as first
    /// and second differences, active limits from `bounds`.
    fn commit(
        &mut self,
        command: Command,
        bounds: &Bounds,
        status: LimiterStatus,
    ) -> LimiterOutput {
        let dt = self.rules.sample_time_s;
        let tol = self.active_tolerance_m;
        let h = &mut self.history;
        let lengths_m = command.lengths_m;
        let mut out = LimiterOutput {
            status,
            limit_violation_m: violation_m(bounds, &h.last.leg_lengths_m, &lengths_m),
            ..LimiterOutput::at_rest(command.pose, lengths_m)
        };
        for i in 0..LEGS {
            let l = lengths_m[i];
            let last = h.last.leg_lengths_m[i];
            let d = l - last;
            out.leg_speeds_mps[i] = d / dt;
            out.leg_accels_mps2[i] = (l - 2.0 * last + h.prev_lengths_m[i]) / (dt * dt);
            if d >= bounds[i].hi_m - tol {
                out.active[i] = bounds[i].hi_limit;
            } else if d <= bounds[i].lo_m + tol {
                out.active[i] = bounds[i].lo_limit;
            }
        }
        h.prev_pose = h.last.pose;
        h.prev_lengths_m = h.last.leg_lengths_m;
        h.last = out;
        h.last_jacobian = command.jacobian;
        out
    }

    /// Commands `pose` with its exact leg lengths (holds if the inverse
    /// kinematics fails there).
    fn accept(&mut self, pose: Pose, bounds: &Bounds, status: LimiterStatus) -> LimiterOutput {
        let Ok(ik) = self.geometry.inverse_kinematics(&pose) else {
            return self.hold(HoldReason::InverseKinematics);
        };
        self.commit(Command::from_ik(pose, &ik), bounds, status)
    }

    /// The hold: brake to a stop at `a_max` along the last motion.
    fn hold(&mut self, reason: HoldReason) -> LimiterOutput {
        let bounds = self.increment_bounds_m();
        let command = hold::brake(&self.geometry, &self.rules, &bounds, &self.history.recent());
        self.commit(command, &bounds, LimiterStatus::Held(reason))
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
        if let Some(leg) = (0..LEGS).find(|&i| !bounds[i].is_consistent()) {
            return self.hold(HoldReason::InconsistentBounds { leg });
        }
        // Brake toward the target: every leg must be able to stop at its desired
        // length (never tighter than the hard bounds allow).
        let l_des = self.geometry.leg_lengths_m(desired);
        let last_m = &self.history.last.leg_lengths_m;
        self.rules
            .tighten_toward(&mut bounds, &l_des, last_m, &self.target);
        self.target.update(&l_des);
        // Feasible as it is: pass on unchanged.
        if first_violation(&bounds, &self.history.last.leg_lengths_m, &l_des).is_none() {
            return self.accept(*desired, &bounds, LimiterStatus::Unchanged);
        }
        let projected =
            self.projector
                .project(&self.geometry, &self.history.recent(), desired, &bounds);
        match projected {
            Ok(Projected {
                pose,
                relinearised,
                iterations,
            }) => self.accept(
                pose,
                &bounds,
                LimiterStatus::Limited {
                    relinearised,
                    iterations,
                },
            ),
            Err(reason) => self.hold(reason),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::StewartConfig;
    use nalgebra::Vector3;

    /// A pose whose inverse kinematics fails is held for that reason (not as a
    /// non-finite desired pose nor as a failed check of leg 0).
    #[test]
    fn inverse_kinematics_failure_is_reported_as_such() {
        let c = StewartConfig::default();
        let g = Geometry::new(&c.geometry, &c.legs).unwrap();
        let home = g.neutral_pose();
        let mut lim = WorkspaceLimiter::new(&g, &c.limiter, 1e-3, &home).unwrap();
        let bounds = lim.increment_bounds_m();
        let bad = Pose::from_translation_m(Vector3::new(f64::NAN, 0.0, 0.7));
        let out = lim.accept(bad, &bounds, LimiterStatus::Unchanged);
        assert_eq!(
            out.status,
            LimiterStatus::Held(HoldReason::InverseKinematics)
        );
        assert_eq!(out.pose, home);
        assert!(out.is_feasible());
    }
}
