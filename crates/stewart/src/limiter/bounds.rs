//! Per-leg bounds on the next leg-length increment `l_new - l_last`: the hard
//! limits of the next `dT`, then tightened toward the desired leg lengths so
//! that every leg can still stop at its target (the nearest feasible pose alone,
//! chosen one tick at a time, never brakes ahead of a target).
//!
//! **Hard bounds.** For the next sample: the **stroke** with the braking
//! distance at `max_accel` (`delta + delta^2 / (2 a dT^2) <= s`, so the leg can
//! always stop before its end stop), the **speed** `|l_new - l_last| <= v_max dT`
//! and the **acceleration** `|l_new - 2 l_last + l_prev| <= a_max dT^2`. The speed and
//! acceleration bounds may be lowered below the platform's limits for a phase of the motion
//! (`MotionBounds`); a leg faster than a lowered speed bound brakes at `a_max` down to it
//! (its speed bound is never below `|l_last - l_prev| - a_max dT^2`).
//!
//! **Braking toward the target.** Without it a step would overshoot (18-19 mm
//! for a 10 mm step) and swing about it. Each leg's increment toward its desired
//! length `l_des` is bounded such that the leg can still stop there
//! decelerating at `a_max` ([`ActiveLimit::TargetMax`] /
//! [`ActiveLimit::TargetMin`]; about `v <= sqrt(2 a_max d)`, exact for the
//! discrete ticks, planned with 1 % less than `a_max` to keep the bounds apart).
//! The gap is taken relative to the target's own motion (its change since the
//! last tick, used only while it moves like a leg can, i.e. within the speed and
//! acceleration limits; after a jump such as a step the target counts as
//! standing), so a feasible trajectory is still passed on unchanged. As the
//! target may decelerate (within `a_max`) rather than keep its speed, a leg off
//! the target's trajectory must also be able to stop where the target would
//! stop braking at the planned deceleration from now on (so a lagging leg does
//! not overshoot a target that stops). The target counts as standing if no
//! leg's target moves by more than `room` per tick (half the braking reserve:
//! 0.5 % of `a_max dT^2`, at least 20 `margin_m`; 50 nm by default; jitter on
//! the desired pose keeps the straight-line approach), and not in the tick of a
//! jump (it may jump onto a moving trajectory). A standing target inside the
//! stroke is approached along the straight line in leg space: every leg covers
//! the fraction of its gap that the most constrained leg allows (at least 90 %
//! of it, so the QP cannot trade one leg's progress for pose error elsewhere,
//! e.g. cheap tilt for x, which overshoots in pose space). These bounds never
//! cut into the hard ones: a leg that can no longer stop in time brakes at
//! (nearly) the limit. Legs never overshoot a step in leg space.

use crate::geometry::LegLimits;
use crate::kinematics::LEGS;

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
    /// Lower bound from approaching the desired leg length (see
    /// [`crate::WorkspaceLimiter::increment_bounds_toward_m`]): braking toward a
    /// target below (the leg must still be able to stop there at `max_accel`),
    /// or keeping up with the straight-line approach of a standing target above.
    TargetMin,
    /// Upper bound from approaching the desired leg length: braking toward a
    /// target above, or keeping up with the approach of a target below.
    TargetMax,
}

/// Bounds on one leg's next length increment `l_new - l_last`, m, and the
/// limit each of them comes from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegBounds {
    /// Lower bound on the increment, m.
    pub lo_m: f64,
    /// The limit the lower bound comes from.
    pub lo_limit: ActiveLimit,
    /// Upper bound on the increment, m.
    pub hi_m: f64,
    /// The limit the upper bound comes from.
    pub hi_limit: ActiveLimit,
}

impl LegBounds {
    /// `lo_m <= hi_m` (false if either is NaN).
    pub(crate) fn is_consistent(&self) -> bool {
        self.lo_m <= self.hi_m
    }

    /// `increment_m` inside `[lo_m, hi_m]` (false for NaN).
    pub(crate) fn contains(&self, increment_m: f64) -> bool {
        increment_m >= self.lo_m && increment_m <= self.hi_m
    }
}

/// The bounds of all six legs.
pub(crate) type Bounds = [LegBounds; LEGS];

/// The first leg whose exact length increment from `last_m` to `lengths_m` is
/// outside its bounds.
pub(crate) fn first_violation(
    bounds: &Bounds,
    last_m: &[f64; LEGS],
    lengths_m: &[f64; LEGS],
) -> Option<usize> {
    (0..LEGS).find(|&i| !bounds[i].contains(lengths_m[i] - last_m[i]))
}

/// Largest amount by which the exact increment from `last_m` to `lengths_m`
/// exceeds its bound, m (0 if feasible; infinite if not finite).
pub(crate) fn violation_m(bounds: &Bounds, last_m: &[f64; LEGS], lengths_m: &[f64; LEGS]) -> f64 {
    (0..LEGS).fold(0.0f64, |m, i| {
        let d = lengths_m[i] - last_m[i];
        if !d.is_finite() {
            return f64::INFINITY;
        }
        m.max(bounds[i].lo_m - d).max(d - bounds[i].hi_m)
    })
}

/// Approaching a standing target, a leg may fall behind its share of the
/// straight line in leg space by this fraction of its step per tick...
const SYNC_SLACK: f64 = 0.1;
/// ...or by this much, m, whichever is larger (keeps the two bounds apart).
const SYNC_SLACK_MIN_M: f64 = 1e-7;

/// Rounding allowance of the target-stop bound, m (far below `margin_m`): for a
/// leg exactly on a feasible target trajectory the bound equals its step up to
/// rounding, and such a pose must pass unchanged.
const STOP_ROUNDING_M: f64 = 1e-12;

/// Distance (m) a target moving `step_m` >= 0 per tick covers after this tick
/// while braking by `adt2` per tick: `sum_{k >= 1} max(0, step - k adt2)`.
fn brake_distance_m(step_m: f64, adt2: f64) -> f64 {
    let n = (step_m / adt2).floor().max(0.0);
    n * step_m - 0.5 * adt2 * n * (n + 1.0)
}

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

/// What the limiter remembers of the desired leg lengths: the target's motion.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TargetMemory {
    /// Leg lengths of the last finite desired pose, m.
    pub lengths_m: [f64; LEGS],
    /// Their change in the tick before, m.
    pub step_m: [f64; LEGS],
}

impl TargetMemory {
    /// A target standing at `lengths_m`.
    pub(crate) fn at_rest(lengths_m: [f64; LEGS]) -> Self {
        Self {
            lengths_m,
            step_m: [0.0; LEGS],
        }
    }

    /// Remembers this tick's desired leg lengths.
    pub(crate) fn update(&mut self, l_des: &[f64; LEGS]) {
        for i in 0..LEGS {
            self.step_m[i] = l_des[i] - self.lengths_m[i];
        }
        self.lengths_m = *l_des;
    }
}

/// The braking plan of one tick's tightening.
struct Plan {
    /// Planned deceleration per tick, m (`a_max dT^2` less the reserve).
    a_plan: f64,
    /// Closest a cap comes to the opposite hard bound, m.
    room: f64,
}

/// The target's motion as the tightening sees it.
struct TargetMotion {
    /// Each leg's target step (its velocity), m per tick; 0 if standing.
    tau: [f64; LEGS],
    /// No leg's target moves (by more than `room`) and none jumped.
    standing: bool,
}

/// The rules the bounds follow: leg limits, the sample time dT and the QP's
/// margin.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BoundRules {
    /// The limits in force: the platform's, with the speed and acceleration possibly lowered
    /// for a phase (`MotionBounds`).
    pub limits: LegLimits,
    /// The platform's acceleration limit, m/s^2: the stroke's braking distance is planned
    /// with it, and a leg that must brake harder than a lowered bound to stay off its end stop
    /// may (up to it).
    pub capability_accel_mps2: f64,
    pub sample_time_s: f64,
    pub margin_m: f64,
}

impl BoundRules {
    /// `a_max dT^2`, m: the largest change of a leg's increment in one tick.
    pub(crate) fn accel_step_m(&self) -> f64 {
        let dt = self.sample_time_s;
        self.limits.max_accel_mps2 * dt * dt
    }

    /// The hard bounds (stroke with braking distance at `max_accel`, speed,
    /// acceleration) on `l_new - l_last` for the last command's leg lengths
    /// `last_m` and the ones before, `prev_m` (module docs).
    pub(crate) fn hard(&self, last_m: &[f64; LEGS], prev_m: &[f64; LEGS]) -> Bounds {
        let lim = &self.limits;
        let adt2 = self.accel_step_m();
        let dt = self.sample_time_s;
        // The stroke's braking distance at the platform's capability (= adt2 unless lowered).
        let cap_adt2 = (self.capability_accel_mps2 * dt * dt).max(adt2);
        let vdt = lim.max_speed_mps * self.sample_time_s;
        let mut out = [LegBounds::default(); LEGS];
        for (i, o) in out.iter_mut().enumerate() {
            let l = last_m[i];
            let step = l - prev_m[i];
            // Stroke with braking distance: delta + delta^2 / (2 a dT^2) <= s.
            let s_up = lim.stroke_max_length_m - l;
            let stroke_hi = if s_up > 0.0 {
                cap_adt2 * ((1.0 + 2.0 * s_up / cap_adt2).sqrt() - 1.0)
            } else {
                s_up
            };
            let s_lo = l - lim.stroke_min_length_m;
            let stroke_lo = if s_lo > 0.0 {
                -cap_adt2 * ((1.0 + 2.0 * s_lo / cap_adt2).sqrt() - 1.0)
            } else {
                -s_lo
            };
            // A speed bound lowered below the leg's speed (MotionBounds) is met by braking at
            // (nearly) the acceleration bound, not within one tick: the bounds stay consistent,
            // with room for the QP's margin. With bounds that never change, |step| <= vdt and
            // this is vdt.
            let vdt = vdt.max(step.abs() - adt2 + 2.0 * self.reserve_m());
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
            // Near an end stop under a lowered acceleration bound: brake harder, up to the
            // platform's capability, rather than hold (never with unchanged bounds).
            if lo.0 > hi.0 && cap_adt2 > adt2 {
                if hi.1 == ActiveLimit::StrokeMax && lo.1 == ActiveLimit::AccelMin {
                    lo.0 = (step - cap_adt2).min(hi.0);
                } else if lo.1 == ActiveLimit::StrokeMin && hi.1 == ActiveLimit::AccelMax {
                    hi.0 = (step + cap_adt2).max(lo.0);
                }
            }
            *o = LegBounds {
                lo_m: lo.0,
                lo_limit: lo.1,
                hi_m: hi.0,
                hi_limit: hi.1,
            };
        }
        out
    }

    /// Tightens `bounds` toward the desired leg lengths `l_des` (module docs),
    /// for legs now at `last_m` and a target that moved as `target` remembers.
    pub(crate) fn tighten_toward(
        &self,
        bounds: &mut Bounds,
        l_des: &[f64; LEGS],
        last_m: &[f64; LEGS],
        target: &TargetMemory,
    ) {
        let plan = self.plan();
        let motion = self.target_motion(l_des, target, &plan);
        let tau = motion.tau;
        // Per leg: the gap the leg still has to close relative to the target.
        let mut gap = [0.0; LEGS];
        for i in 0..LEGS {
            gap[i] = l_des[i] - last_m[i] - tau[i];
        }
        let fraction = self.straight_line_fraction(bounds, l_des, &gap, motion.standing, &plan);
        for i in 0..LEGS {
            if !bounds[i].is_consistent() || !l_des[i].is_finite() {
                continue;
            }
            approach(&mut bounds[i], tau[i], gap[i], fraction, &plan);
            if tau[i] != 0.0 && gap[i].abs() > plan.room {
                stop_with_target(&mut bounds[i], l_des[i], tau[i], last_m[i], &plan);
            }
        }
    }

    /// The braking reserve, m: 1 % of `a_max dT^2`, at least 40 margins, at most half of it.
    fn reserve_m(&self) -> f64 {
        let adt2 = self.accel_step_m();
        (1e-2 * adt2).max(40.0 * self.margin_m).min(0.5 * adt2)
    }

    fn plan(&self) -> Plan {
        let adt2 = self.accel_step_m();
        // Braking is planned with a 1 % smaller deceleration, so that a leg
        // braking on plan always keeps `reserve` (>= 40 margins) above its hard
        // acceleration bound: room for the QP's margin and the exact check.
        let reserve = self.reserve_m();
        // A cap never comes closer than `room` to the opposite hard bound: a leg
        // that can no longer stop in time brakes at 99.5 % of the limit (the
        // bounds stay clearly apart, so the QP and its active set are well posed).
        Plan {
            a_plan: adt2 - reserve,
            room: 0.5 * reserve,
        }
    }

    /// Each leg's target step, kept as the target's velocity only if it moves
    /// like a leg can (speed and acceleration within the limits); else (a jump,
    /// e.g. a step command) the target counts as standing from the next tick.
    fn target_motion(
        &self,
        l_des: &[f64; LEGS],
        target: &TargetMemory,
        plan: &Plan,
    ) -> TargetMotion {
        let adt2 = self.accel_step_m();
        let vdt = self.limits.max_speed_mps * self.sample_time_s;
        let mut tau = [0.0; LEGS];
        let mut jumped = false;
        for i in 0..LEGS {
            let t = l_des[i] - target.lengths_m[i];
            let smooth = t.abs() <= vdt * (1.0 + 1e-9)
                && (t - target.step_m[i]).abs() <= adt2 * (1.0 + 1e-9);
            tau[i] = if smooth { t } else { 0.0 };
            jumped |= !smooth && t.abs() > plan.room;
        }
        // A target counts as standing if no leg's target moves by more than
        // `room` (0.5 % of a_max dT^2, at least 20 margins; 50 nm by default)
        // per tick, so jitter on the desired pose does not switch the
        // straight-line approach off; the tick of a jump does not count (the
        // target may jump onto a moving trajectory; a step counts as standing
        // from the tick after).
        let standing = !jumped && tau.iter().all(|t| t.abs() <= plan.room);
        if standing {
            tau = [0.0; LEGS];
        }
        TargetMotion { tau, standing }
    }

    /// A standing target inside the stroke is approached along the straight
    /// line in leg space: every leg covers the same fraction of its gap, the
    /// fraction the most constrained leg allows. Infinite if there is none.
    fn straight_line_fraction(
        &self,
        bounds: &Bounds,
        l_des: &[f64; LEGS],
        gap: &[f64; LEGS],
        standing: bool,
        plan: &Plan,
    ) -> f64 {
        let lim = &self.limits;
        let reachable = l_des
            .iter()
            .all(|l| *l >= lim.stroke_min_length_m && *l <= lim.stroke_max_length_m);
        let mut fraction = f64::INFINITY;
        if standing && reachable {
            for i in 0..LEGS {
                let g = gap[i].abs();
                if !(g > plan.room) {
                    continue;
                }
                let hard = if gap[i] > 0.0 {
                    bounds[i].hi_m
                } else {
                    -bounds[i].lo_m
                };
                let allowed = stop_step_m(g, plan.a_plan).min(hard);
                if allowed > 0.0 {
                    fraction = fraction.min(allowed / g);
                }
            }
        }
        fraction
    }
}

/// One leg's bounds toward its target `gap` away (beyond the target's step
/// `tau`): it must be able to stop there, and approaching a standing target
/// (`fraction` finite) keep up with its share of the straight line. Never
/// tighter than the hard bounds allow (less `room`).
fn approach(b: &mut LegBounds, tau: f64, gap: f64, fraction: f64, plan: &Plan) {
    let (lo, hi) = (b.lo_m, b.hi_m);
    let room = plan.room;
    let g = gap.abs();
    let step = if fraction.is_finite() {
        (fraction * g).min(stop_step_m(g, plan.a_plan))
    } else {
        stop_step_m(g, plan.a_plan)
    };
    // approaching a standing target: every leg at least 90 % of its share of
    // the straight line (the QP may not trade a leg's progress for pose error
    // elsewhere, e.g. cheap tilt for x)
    let keep_up = fraction.is_finite() && g > room;
    let slack = (SYNC_SLACK * step).max(SYNC_SLACK_MIN_M);
    if gap > 0.0 {
        let cap = (tau + step).max(lo + room);
        if cap < hi {
            b.hi_m = cap;
            b.hi_limit = ActiveLimit::TargetMax;
        }
        if keep_up {
            let back = (tau + step - slack).min(b.hi_m - room);
            if back > lo {
                b.lo_m = back;
                b.lo_limit = ActiveLimit::TargetMin;
            }
        }
    } else if gap < 0.0 {
        let cap = (tau - step).min(hi - room);
        if cap > lo {
            b.lo_m = cap;
            b.lo_limit = ActiveLimit::TargetMin;
        }
        if keep_up {
            let back = (tau - step + slack).max(b.lo_m + room);
            if back < hi {
                b.hi_m = back;
                b.hi_limit = ActiveLimit::TargetMax;
            }
        }
    }
}

/// A moving target (step `tau` != 0) may decelerate (within a_max) instead of
/// keeping its speed: the leg, now at `last`, must also be able to stop where
/// the target would stop braking at `a_plan` from now on. For a leg on the
/// target's trajectory this is its own step (plus rounding), so the bound is
/// only set for a leg off it (by more than `room`).
fn stop_with_target(b: &mut LegBounds, l_des: f64, tau: f64, last: f64, plan: &Plan) {
    let (a_plan, room) = (plan.a_plan, plan.room);
    let l_stop = l_des + tau.signum() * brake_distance_m(tau.abs(), a_plan);
    let g_stop = l_stop - last;
    let (lo, hi) = (b.lo_m, b.hi_m);
    if g_stop > 0.0 {
        let cap = (stop_step_m(g_stop, a_plan) + STOP_ROUNDING_M).max(lo + room);
        if cap < hi {
            b.hi_m = cap;
            b.hi_limit = ActiveLimit::TargetMax;
        }
    } else if g_stop < 0.0 {
        let cap = (-stop_step_m(-g_stop, a_plan) - STOP_ROUNDING_M).min(hi - room);
        if cap > lo {
            b.lo_m = cap;
            b.lo_limit = ActiveLimit::TargetMin;
        }
    }
}
