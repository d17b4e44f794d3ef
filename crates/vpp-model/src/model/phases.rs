//! Touch-down and take-off, which the paper does not spell out (README, "How the paper's gaps
//! are resolved", item 4). They act on the state at a step's start, take-offs first:
//!
//! * **Take-off.** An intact stance leg leaves the ground when its spring is back at rest length
//!   (`F_s <= 0`); the prosthetic leg when the measured contact ends.
//! * **Touch-down.** A swing leg is held at its angle of attack (alpha_0, or the stabiliser's
//!   alpha_td, `stabiliser.rs`). It may touch down only while the hip descends and the
//!   other foot is behind the hip (or the other leg is in the air too), and, the **minimum
//!   swing**, not before `model.leg.min_swing_time_s` after its own take-off. An
//!   intact leg touches down when its foot reaches the ground, `y_h <= l_0 sin(alpha_td)`, on the
//!   foot point where the leg is at rest length (the force starts from zero); the prosthetic leg
//!   when the measured contact begins, on the foot point where the swing axis meets the ground.
//!
//! Without the minimum swing, an intact leg whose spring is back at rest length while the hip is
//! low enough and descending takes off and is planted again ahead of the hip in the same tick
//! (`tests/min_swing.rs`), and a prosthetic foot whose measured contact flickers would land again
//! the tick after it left.

use super::vec2::{norm, sub};
use super::{EventKind, GaitEvent, InterfaceWrench, Leg, LegPhase, Model, ModelKind};

/// The other leg.
fn other(leg: Leg) -> Leg {
    match leg {
        Leg::Left => Leg::Right,
        Leg::Right => Leg::Left,
    }
}

/// Puts `event` into the first free slot of `events` (a tick has at most one take-off and one
/// touch-down per leg).
fn record(events: &mut [Option<GaitEvent>; 4], event: GaitEvent) {
    if let Some(slot) = events.iter_mut().find(|e| e.is_none()) {
        *slot = Some(event);
    }
}

impl Model {
    /// Applies the take-off, then the touch-down rules to the current state; writes the events.
    pub(super) fn update_phases(
        &mut self,
        input: &InterfaceWrench,
        events: &mut [Option<GaitEvent>; 4],
    ) {
        for leg in [Leg::Left, Leg::Right] {
            if self.takes_off(leg, input) {
                self.set_phase(leg, LegPhase::Swing);
                self.last_take_off[leg as usize] = Some(self.tick);
                record(events, self.event(leg, EventKind::TakeOff));
            }
        }
        for leg in [Leg::Left, Leg::Right] {
            if let Some(fp) = self.touch_down_point(leg, input) {
                self.set_phase(leg, LegPhase::Stance { foot_point_x_m: fp });
                record(events, self.event(leg, EventKind::TouchDown));
            }
        }
    }

    fn event(&self, leg: Leg, kind: EventKind) -> GaitEvent {
        GaitEvent {
            tick: self.tick,
            leg,
            kind,
        }
    }

    fn is_prosthetic(&self, leg: Leg) -> bool {
        leg == Leg::Right && self.kind == ModelKind::Amputee
    }

    /// Take-off: a stance leg leaves the ground when its spring is back at rest length
    /// (force <= 0); the prosthetic leg when the measured contact ends.
    fn takes_off(&self, leg: Leg, input: &InterfaceWrench) -> bool {
        let LegPhase::Stance { foot_point_x_m: fp } = self.phase(leg) else {
            return false;
        };
        if self.is_prosthetic(leg) {
            !input.contact
        } else {
            norm(sub(self.kin.hip, [fp, 0.0])) >= self.p.l0
        }
    }

    /// Touch-down: the foot point if the swing leg `leg` lands in the current state.
    fn touch_down_point(&self, leg: Leg, input: &InterfaceWrench) -> Option<f64> {
        let hip = self.kin.hip;
        // The minimum swing: no touch-down within min_swing_ticks of the leg's take-off.
        let swinging_long_enough = self.last_take_off[leg as usize]
            .is_none_or(|t| self.tick - t >= self.p.min_swing_ticks);
        if self.phase(leg).is_stance() || !swinging_long_enough || !self.touchdown_allowed(leg) {
            return None;
        }
        if self.is_prosthetic(leg) {
            // The measured contact decides; the foot point is where the swing axis meets
            // the ground.
            input
                .contact
                .then(|| hip[0] + hip[1] * self.swing_angle[leg as usize].cot)
        } else {
            // The foot reached the ground: y_h <= l_0 sin(alpha_0). The foot point is placed
            // where the leg is exactly at rest length, so the force starts from zero.
            (hip[1] <= self.p.l0 * self.swing_angle[leg as usize].sin)
                .then(|| hip[0] + (self.p.l0 * self.p.l0 - hip[1] * hip[1]).max(0.0).sqrt())
        }
    }

    /// The touch-down guard: the hip descends and the other foot is behind the hip (or the
    /// other leg is in the air too).
    fn touchdown_allowed(&self, leg: Leg) -> bool {
        let hip = self.kin.hip;
        self.kin.hip_v[1] < 0.0
            && match self.phase(other(leg)) {
                LegPhase::Swing => true,
                LegPhase::Stance { foot_point_x_m } => foot_point_x_m < hip[0],
            }
    }

    fn set_phase(&mut self, leg: Leg, phase: LegPhase) {
        match leg {
            Leg::Left => self.left = phase,
            Leg::Right => self.right = phase,
        }
    }
}
