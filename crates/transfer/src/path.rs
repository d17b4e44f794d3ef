//! The foot's path on the bench: the model's interface command turned into the foot pose the
//! platform is sent (bench frame), with the roll-over mapping, the stance's anchor and the swing
//! shaping (clearance, the blend from the take-off pose, timed by a fixed time or by the
//! platform's limits). [`crate::HilLoop`] drives it every base tick from the measured foot;
//! `hil-cli platform check` drives it from the twin's trajectory with the foot where it was
//! sent (ideal tracking): one mapping for both.

use stewart::{Geometry, LEGS};
use vpp_model::{InterfaceCommand, LegPhase, ModelConfig};

use crate::config::{Rollover, SwingPlan, TouchdownAnchor, TransferConfig};
use crate::frames::{FootGeometry, Mounting, SagittalPose};
use crate::motion::{min_jerk, RestToRest};

/// The swing shaping's memory: where and when the foot left the ground, and the planned
/// blend (`transfer.swing.plan = "platform_limits"`; `None`: minimum jerk over
/// `retract_time_s`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct TakeOff {
    pose: SagittalPose,
    tick: u64,
    plan: Option<RestToRest>,
}

/// What one tick of the path needs besides the command.
#[derive(Debug, Clone, Copy)]
pub struct PathInput<'a> {
    /// The model's interface command of this tick.
    pub command: &'a InterfaceCommand,
    /// The model's left (intact) leg's phase (the touch-down guard looks at it).
    pub left: LegPhase,
    /// The bench tick.
    pub tick: u64,
    /// The measured foot pose (bench frame); the last target for an ideal bench.
    pub actual: SagittalPose,
    /// The platform's geometry (the swing plan's leg travel and limits).
    pub geometry: &'a Geometry,
}

/// The foot's path (module docs). Allocation-free.
#[derive(Debug, Clone)]
pub struct FootPath {
    config: TransferConfig,
    foot: FootGeometry,
    mounting: Mounting,
    base_tick_s: f64,
    model_foot_height_m: f64,
    /// The model's minimum swing in model ticks (`model.leg.min_swing_time_s`).
    min_swing_ticks: u64,
    last_target: SagittalPose,
    last_stance: bool,
    take_off: Option<TakeOff>,
    /// The stance's anchor offset `[x, z]` (m) with `touchdown_anchor = "actual"`.
    anchor_offset_m: [f64; 2],
    /// The bench tick of the model's last prosthetic touch-down.
    touch_down_tick: Option<u64>,
}

impl FootPath {
    /// The path of `transfer` for the model of `model` and a bench `foot` mounted as
    /// `mounting`, stepped every `base_tick_s`.
    pub fn new(
        model: &ModelConfig,
        transfer: &TransferConfig,
        foot: FootGeometry,
        mounting: Mounting,
        base_tick_s: f64,
    ) -> Self {
        Self {
            config: transfer.clone(),
            foot,
            mounting,
            base_tick_s,
            model_foot_height_m: model.amputated_leg.foot_height_m,
            min_swing_ticks: (model.leg.min_swing_time_s / model.integration.time_step_s).round()
                as u64,
            last_target: SagittalPose::default(),
            last_stance: false,
            take_off: None,
            anchor_offset_m: [0.0; 2],
            touch_down_tick: None,
        }
    }

    /// Starts in the model's phase `stance` (no take-off blend, no anchor offset).
    pub fn set_stance(&mut self, stance: bool) {
        self.last_stance = stance;
    }

    /// True in the model's prosthetic stance (as of the last [`FootPath::target`]).
    pub fn in_stance(&self) -> bool {
        self.last_stance
    }

    /// The bench tick of the model's last prosthetic touch-down, if it is in stance since.
    pub fn touch_down_tick(&self) -> Option<u64> {
        self.touch_down_tick
    }

    /// The model's command as a foot pose (bench frame, roll-over mapping), before the stance
    /// anchor and the swing shaping.
    pub fn mapped(&self, cmd: &InterfaceCommand) -> SagittalPose {
        let mut target = SagittalPose::from_command(cmd, self.config.ground_origin_x_m);
        if self.config.rollover == Rollover::MapCompression {
            target.z_m = self.foot.bench_height_m(cmd, self.model_foot_height_m);
        }
        target
    }

    /// The foot pose of this tick (bench frame), and whether the model's phase changed with it.
    pub fn target(&mut self, input: &PathInput) -> (SagittalPose, bool) {
        let cmd = input.command;
        let tick = input.tick;
        let actual = input.actual;
        let mut target = self.mapped(cmd);
        let changed = cmd.stance != self.last_stance;
        if changed {
            self.take_off = (!cmd.stance).then(|| TakeOff {
                pose: self.last_target,
                tick,
                plan: self.swing_plan(input.geometry, &self.last_target, &target),
            });
            self.last_stance = cmd.stance;
            self.touch_down_tick = cmd.stance.then_some(tick);
            // The stance's ground where the foot landed (TouchdownAnchor::Actual).
            self.anchor_offset_m = [0.0; 2];
            if cmd.stance && self.config.touchdown_anchor == TouchdownAnchor::Actual {
                let m = self.config.max_anchor_offset_m;
                self.anchor_offset_m = [
                    (actual.x_m - target.x_m).clamp(-m, m),
                    (actual.z_m - target.z_m).clamp(-m, m),
                ];
            }
        }
        if cmd.stance {
            // The anchor's offset, blended out over `anchor_blend_time_s` (0: held).
            let blend_s = self.config.anchor_blend_time_s;
            let w = match self.touch_down_tick {
                Some(td) if blend_s > 0.0 => {
                    let t_s = (tick - td) as f64 * self.base_tick_s;
                    (1.0 - t_s / blend_s).max(0.0)
                }
                _ => 1.0,
            };
            target.x_m += w * self.anchor_offset_m[0];
            target.z_m += w * self.anchor_offset_m[1];
        } else {
            target = self.swing(input, target);
        }
        self.last_target = target;
        (target, changed)
    }

    /// The swing's shaping of `target`: kept clear of the ground until the model may take a
    /// touch-down at the touch-down pitch, and the blend from the take-off pose.
    fn swing(&self, input: &PathInput, mut target: SagittalPose) -> SagittalPose {
        let (tick, actual) = (input.tick, input.actual);
        let s = &self.config.swing;
        // Kept clear while the model may not touch down, and while the platform has not
        // yet turned the foot to its touch-down pitch (a contact would not land it).
        let pitch_ready =
            (actual.pitch_rad - target.pitch_rad).abs() <= s.touchdown_pitch_tolerance_rad;
        // With the planned swing also until the model's minimum swing has passed (the model
        // takes no touch-down before; a foot lowered earlier would press into the ground).
        let in_min_swing = !s.plan.is_fixed()
            && self
                .take_off
                .is_some_and(|t| tick - t.tick < self.min_swing_ticks);
        if !touchdown_allowed(input.command, input.left) || !pitch_ready || in_min_swing {
            let clear = self
                .foot
                .contact_height_m(target.pitch_rad)
                .max(self.foot.contact_height_m(actual.pitch_rad))
                + s.clearance_m;
            target.z_m = target.z_m.max(clear);
        }
        if let Some(t) = self.take_off {
            let elapsed_s = (tick - t.tick) as f64 * self.base_tick_s;
            let (tau, b) = match t.plan {
                None => {
                    let tau = elapsed_s / s.retract_time_s;
                    (tau, min_jerk(tau))
                }
                Some(p) => (elapsed_s / p.duration_s(), p.fraction(elapsed_s)),
            };
            if tau < 1.0 {
                let (from, to) = (t.pose.to_array(), target.to_array());
                let mut p = [0.0; 3];
                for i in 0..3 {
                    p[i] = from[i] + b * (to[i] - from[i]);
                }
                // Clear of the ground at the blended pitch and at the pitch the platform
                // has (it may lag the blend), plus the lift.
                let clear = self
                    .foot
                    .contact_height_m(p[2])
                    .max(self.foot.contact_height_m(actual.pitch_rad))
                    + s.clearance_m;
                p[1] = p[1].max(clear) + s.lift_m * (core::f64::consts::PI * tau).sin();
                target = SagittalPose::from_array(p);
            }
        }
        target
    }

    /// The planned swing blend (`transfer.swing.plan = "platform_limits"`): the time-optimal
    /// rest-to-rest move, slowed by the margin, of the leg that travels farthest from the
    /// take-off pose `from` to the swing pose `to` held clear of the ground (its pitch, the
    /// contact height at that pitch plus the clearance), at the swing's bounds
    /// (`transfer.phase_limits`) or else the platform's limits. `None` for the fixed blend, and
    /// for a plan shorter than `retract_time_s` (the fixed blend is then within the limits too).
    pub fn swing_plan(
        &self,
        geometry: &Geometry,
        from: &SagittalPose,
        to: &SagittalPose,
    ) -> Option<RestToRest> {
        let SwingPlan::PlatformLimits { margin } = self.config.swing.plan else {
            return None;
        };
        let plan = self.swing_move(geometry, from, to).slowed(margin);
        (plan.duration_s() > self.config.swing.retract_time_s).then_some(plan)
    }

    /// The time-optimal rest-to-rest move of the leg that travels farthest from `from` to `to`
    /// held clear of the ground, at the swing's bounds or else the platform's (no margin).
    pub fn swing_move(
        &self,
        geometry: &Geometry,
        from: &SagittalPose,
        to: &SagittalPose,
    ) -> RestToRest {
        let clear = SagittalPose {
            z_m: self.foot.contact_height_m(to.pitch_rad) + self.config.swing.clearance_m,
            ..*to
        };
        let l0 = geometry.leg_lengths_m(&self.mounting.plate_pose(from));
        let l1 = geometry.leg_lengths_m(&self.mounting.plate_pose(&clear));
        let distance_m = (0..LEGS).fold(0.0_f64, |m, i| m.max((l1[i] - l0[i]).abs()));
        // At the swing's bounds (with phase limits), else the platform's.
        let (speed_mps, accel_mps2) = match self.config.phase_limits {
            Some(p) => (p.swing_max_speed_mps, p.swing_max_accel_mps2),
            None => (
                geometry.limits.max_speed_mps,
                geometry.limits.max_accel_mps2,
            ),
        };
        RestToRest {
            distance_m,
            speed_mps,
            accel_mps2,
        }
    }
}

/// The model's touch-down guard (README, "How the paper's gaps are resolved", item 4), seen
/// from outside: the hip descends and the left foot is behind the hip (or in the air). Until
/// then the swing foot is kept clear of the ground, so a contact cannot come before the model
/// may take it.
pub fn touchdown_allowed(cmd: &InterfaceCommand, left: LegPhase) -> bool {
    let hip_x = cmd.position_m[0] - cmd.upper_length_m * cmd.axis_down[0];
    cmd.velocity_mps[1] < 0.0
        && match left {
            LegPhase::Swing => true,
            LegPhase::Stance { foot_point_x_m } => foot_point_x_m < hip_x,
        }
}
