//! The hold: what the limiter commands when it cannot project the desired pose
//! (the solver failed, the bounds are inconsistent, a check failed). It brakes
//! to a stop at the acceleration limit along the last motion, then holds:
//! stopping a moving leg within one tick would need `v / dT` (100 m/s^2 at
//! 0.1 m/s for dT = 1 ms), far beyond `max_accel_mps2`.
//!
//! The held command continues from the last command with the last leg
//! increments scaled by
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
//! forward kinematics from those leg lengths (started at the last pose moved on
//! by `s` times its last increment) and checked with the exact inverse
//! kinematics. Once every leg is at rest (`s = 0`) the last pose is repeated bit
//! for bit. Should the braked pose fail the exact check (forward kinematics not
//! converged, or a residual above the margin), the candidate with the smallest
//! bound violation (braked, pose-space `s`-scaled, or the exact last pose) is
//! passed on and its violation is reported in
//! [`crate::LimiterOutput::limit_violation_m`] (0 for every feasible command,
//! which is every command in practice).

use nalgebra::Matrix6;

use super::bounds::{violation_m, BoundRules, Bounds};
use crate::geometry::Geometry;
use crate::kinematics::{FkSettings, LegKinematics, Pose, LEGS};
use crate::qp::QpFailure;

/// Why the limiter holds (brakes to a stop along the last motion, then holds;
/// see [`crate::LimiterStatus::Held`]).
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
    /// The inverse kinematics failed at the pose to be commanded or at a QP
    /// iterate (a non-finite pose or a leg of zero length).
    InverseKinematics,
}

/// The last two commands, borrowed from the limiter: where a hold and the QP
/// start from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Recent<'a> {
    pub last_pose: &'a Pose,
    pub last_lengths_m: &'a [f64; LEGS],
    /// Jacobian at `last_pose`.
    pub last_jacobian: &'a Matrix6<f64>,
    pub prev_pose: &'a Pose,
    pub prev_lengths_m: &'a [f64; LEGS],
}

/// A command: a pose with its exact leg lengths and Jacobian.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Command {
    pub pose: Pose,
    pub lengths_m: [f64; LEGS],
    pub jacobian: Matrix6<f64>,
}

impl Command {
    pub(crate) fn from_ik(pose: Pose, ik: &LegKinematics) -> Self {
        Self {
            pose,
            lengths_m: ik.lengths_m,
            jacobian: ik.jacobian,
        }
    }
}

/// The held command of this tick: brake at `a_max` along the last motion
/// (module docs), inside the hard `bounds` of this tick.
pub(crate) fn brake(
    geometry: &Geometry,
    rules: &BoundRules,
    bounds: &Bounds,
    recent: &Recent,
) -> Command {
    let adt2 = rules.accel_step_m();
    let l_last = *recent.last_lengths_m;
    let step: [f64; LEGS] = std::array::from_fn(|i| l_last[i] - recent.prev_lengths_m[i]);
    let max_step = step.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    // s = max(0, 1 - a_max dT / max|v|) with max|v| = max_step / dT
    let s = if max_step > adt2 {
        1.0 - adt2 / max_step
    } else {
        0.0
    };
    let at_rest = Command {
        pose: *recent.last_pose,
        lengths_m: l_last,
        jacobian: *recent.last_jacobian,
    };
    // At rest after this tick: repeat the last pose bit for bit (zero speed;
    // the deceleration |step| / dT^2 <= a_max).
    let rest_violation = violation_m(bounds, &l_last, &l_last);
    if s == 0.0 && rest_violation == 0.0 {
        return at_rest;
    }
    // Braked leg lengths, clamped into the exact bounds less the margin.
    let mut target = [0.0; LEGS];
    for i in 0..LEGS {
        let b = &bounds[i];
        let (lo, hi) = (b.lo_m + rules.margin_m, b.hi_m - rules.margin_m);
        let d = if lo <= hi {
            (s * step[i]).clamp(lo, hi)
        } else {
            // no room inside the margin (or inconsistent bounds): the
            // midpoint has the smallest violation
            0.5 * (b.lo_m + b.hi_m)
        };
        target[i] = l_last[i] + d;
    }
    // Start FK at the last pose moved on by s times its last increment.
    let x_last = recent.prev_pose.increment_to(recent.last_pose);
    let scaled_pose = recent.last_pose.retract(&(x_last * s));
    let fk_settings = FkSettings {
        max_iterations: 10,
        tolerance_m: 1e-12,
        ..FkSettings::default()
    };
    let candidate = |pose: &Pose| {
        geometry
            .inverse_kinematics(pose)
            .ok()
            .map(|ik| (violation_m(bounds, &l_last, &ik.lengths_m), *pose, ik))
    };
    let braked = geometry
        .forward_kinematics(&target, &scaled_pose, &fk_settings)
        .ok()
        .and_then(|fk| candidate(&fk.pose));
    match braked {
        // no violation at all: the braked pose
        Some((0.0, pose, ik)) => Command::from_ik(pose, &ik),
        _ => {
            // fallback: the candidate with the smallest violation (reported
            // in `limit_violation_m`)
            let mut best = (rest_violation, at_rest);
            for (v, pose, ik) in [braked, candidate(&scaled_pose)].into_iter().flatten() {
                if v < best.0 {
                    best = (v, Command::from_ik(pose, &ik));
                }
            }
            best.1
        }
    }
}
