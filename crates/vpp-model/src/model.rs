//! The walking model: its state, one explicit-Euler step, gait events and energy bookkeeping.
//!
//! A step ([`Model::step_into`]) applies the touch-down / take-off rules (`phases`), evaluates
//! the forces of the current state (`forces`), advances the state by explicit Euler (`state`),
//! and computes the kinematics and interface command of the new state once (`kinematics`).
//! `params` holds the parameters in the form the step uses, `interface` and `sample` what a
//! step takes and gives, `vec2` the 2-D vector arithmetic.
//!
//! # Frames and signs
//! World frame: `x` forward, `y` up, ground at `y = 0`, `z` out of the page (counter-clockwise
//! positive). The trunk pitch `phi` is positive when the trunk rotates forward, i.e. about `-z`
//! (README, "How the paper's gaps are resolved", item 5); hence `-J phi'' = tau_z` in Eq. (7)
//! and Eq. (15).
//!
//! # Which point is used where (README, "How the paper's gaps are resolved", items 1, 3, 6)
//! * The **foot point** `FP` is fixed on the ground at touch-down. The leg axis is the line
//!   hip -> FP: the spring length `l`, its force `F_s`, the leg angle `alpha` (Appendix A and
//!   the input of Eq. (9)) and the amputee's interface point all use it. At touch-down the leg
//!   is at rest length, so the force starts at zero (no jump).
//! * The **centre of pressure** `CoP` (Eq. (9), when the shift is on; otherwise `CoP = FP`) is
//!   where the ground reaction acts. The GRF points from the CoP to the VPP (item 1): its
//!   component along the leg axis is the spring force, so `GRF = F_s / cos(gamma)` (Eq. (2))
//!   with `gamma` the angle between the leg axis and CoP -> VPP (Appendix A with `x_FP` replaced
//!   by `x_CoP` in the VPP term). The hip torque is the moment of that GRF about the hip, which
//!   is Eq. (1) `F_s tan(gamma) l` when the CoP is on the leg axis.
//!   Eq. (3) and Eq. (4) as printed project the GRF along the leg axis; that is only right when
//!   `gamma = 0`, so they are not used.

mod forces;
mod interface;
mod kinematics;
mod phases;
mod sample;
mod stabiliser;
mod state;
mod step_params;
mod vec2;

pub use forces::cop_shift_x_m;
pub use interface::{InterfaceCommand, InterfaceWrench};
pub use kinematics::ground_angle_rad;
pub use sample::{Energy, LegSample, Sample};

use crate::params::ModelConfig;
use kinematics::Kinematics;
use stabiliser::{MidstanceMemory, SwingAngle};
use state::State;
use step_params::StepParams;

/// Which model runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The original VPP biped (Maus et al. 2010): two massless spring legs.
    Vpp,
    /// The amputee model of Section 3.1: right leg cut at the ankle, interface point, foot input.
    Amputee,
}

/// A leg of the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Leg {
    /// Left, intact leg.
    Left,
    /// Right leg (amputated in the amputee model).
    Right,
}

/// A gait event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The leg's foot reached the ground.
    TouchDown,
    /// The leg left the ground.
    TakeOff,
}

/// A gait event at a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GaitEvent {
    /// Integer tick of the model clock (time = tick * dT_hat).
    pub tick: u64,
    /// Which leg.
    pub leg: Leg,
    /// What happened.
    pub kind: EventKind,
}

/// Phase of one leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LegPhase {
    /// In the air, held at the touch-down angle alpha_0.
    Swing,
    /// On the ground at the foot point.
    Stance {
        /// x_FP: where the leg axis meets the ground, m.
        foot_point_x_m: f64,
    },
}

impl LegPhase {
    /// True in stance.
    pub fn is_stance(&self) -> bool {
        matches!(self, LegPhase::Stance { .. })
    }

    /// x_FP in stance, None in swing, m.
    pub fn foot_point_x_m(&self) -> Option<f64> {
        match *self {
            LegPhase::Stance { foot_point_x_m } => Some(foot_point_x_m),
            LegPhase::Swing => None,
        }
    }
}

/// Why the model could not step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The state became NaN or infinite.
    #[error("the model state became non-finite at tick {tick} (t = {time_s} s); the run diverged")]
    Diverged {
        /// Tick.
        tick: u64,
        /// Time, s.
        time_s: f64,
    },
    /// An input value was not finite.
    #[error("interface wrench at tick {tick} is not finite: {what} = {value}")]
    BadInput {
        /// Tick.
        tick: u64,
        /// Which component.
        what: &'static str,
        /// The value.
        value: f64,
    },
}

/// The walking model. Create with [`Model::new`], advance with [`Model::step`].
#[derive(Debug, Clone)]
pub struct Model {
    kind: ModelKind,
    /// Parameters.
    p: StepParams,
    /// State.
    s: State,
    tick: u64,
    left: LegPhase,
    right: LegPhase,
    dissipated_j: f64,
    fallen: bool,
    /// Tick of each leg's last take-off (left, right), for the minimum swing.
    last_take_off: [Option<u64>; 2],
    /// Each leg's angle of attack in swing (left, right): alpha_0, or the stabiliser's.
    swing_angle: [SwingAngle; 2],
    /// The stabiliser's midstance detection (unused without it).
    midstance: MidstanceMemory,
    /// Hip and VPP of the current state (computed once per step).
    kin: Kinematics,
    /// Interface command of the current state and phases (computed once per step).
    command: InterfaceCommand,
}

impl Model {
    /// Builds a model in the initial state of the config (left midstance, left foot under the
    /// CoM, right leg in swing). Validates the config first.
    pub fn new(config: &ModelConfig, kind: ModelKind) -> Result<Model, crate::ParamError> {
        config.validate()?;
        let p = StepParams::from_config(config, kind);
        let i = &config.initial;
        let s = State {
            x: i.x_m,
            y: i.y_m,
            phi: i.pitch_rad,
            vx: i.vx_mps,
            vy: i.vy_mps,
            w: i.pitch_rate_radps,
            lu: i.upper_length_m.unwrap_or(p.l0u),
            vu: i.upper_rate_mps.unwrap_or(0.0),
        };
        let kin = Kinematics::of(&p, &s);
        let mut swing_angle = [p.touchdown; 2];
        if let Some(law) = p.stabiliser {
            // The run starts at left midstance: the right leg's angle from the start speed.
            swing_angle[Leg::Right as usize] = law.angle(Leg::Left as usize, s.vx);
        }
        let mut model = Model {
            kind,
            p,
            s,
            tick: 0,
            // README, "How the paper's gaps are resolved", items 7 and 8: the gait cycle starts
            // at left midstance, foot point under the CoM.
            left: LegPhase::Stance {
                foot_point_x_m: i.x_m,
            },
            right: LegPhase::Swing,
            dissipated_j: 0.0,
            fallen: false,
            last_take_off: [None; 2],
            swing_angle,
            midstance: MidstanceMemory::default(),
            kin,
            command: InterfaceCommand::default(),
        };
        model.command = model.compute_command();
        Ok(model)
    }

    /// Which model this is.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// Current tick.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Explicit Euler time step dT_hat, s.
    pub fn time_step_s(&self) -> f64 {
        self.p.dt
    }

    /// Current time, s.
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.p.dt
    }

    /// Phase of a leg.
    pub fn phase(&self, leg: Leg) -> LegPhase {
        match leg {
            Leg::Left => self.left,
            Leg::Right => self.right,
        }
    }

    /// CoM position, m.
    pub fn com_m(&self) -> [f64; 2] {
        [self.s.x, self.s.y]
    }

    /// The angle of attack `leg` is held at in swing and lands with, rad: alpha_0, or the
    /// stabiliser's alpha_td.
    pub fn swing_angle_rad(&self, leg: Leg) -> f64 {
        self.swing_angle[leg as usize].rad
    }

    /// Whether the fall criteria of the config were met (the model keeps stepping if asked).
    pub fn has_fallen(&self) -> bool {
        self.fallen
    }

    /// Body mass m_VPP, kg.
    pub fn mass_kg(&self) -> f64 {
        self.p.m
    }

    /// Gravity, m/s^2.
    pub fn gravity_mps2(&self) -> f64 {
        self.p.g
    }

    /// The interface command for the right leg of the amputee model in the current state: the
    /// motion the transfer system gives the foot before the next [`Model::step`].
    pub fn interface_command(&self) -> InterfaceCommand {
        self.command
    }

    /// One explicit Euler step of dT_hat.
    ///
    /// Applies the touch-down / take-off rules to the current state (with the measured contact
    /// of `input` for the prosthetic leg), evaluates all forces, and advances the state. Returns
    /// the sample at the step's start (state, forces and energies at `tick`) and the events that
    /// occurred at that tick. The VPP model ignores `input`. [`Model::step_into`] does the same
    /// without returning the ~500-byte sample by value.
    pub fn step(
        &mut self,
        input: &InterfaceWrench,
    ) -> Result<(Sample, [Option<GaitEvent>; 4]), StepError> {
        let mut sample = Sample::default();
        let events = self.step_into(input, &mut sample)?;
        Ok((sample, events))
    }

    /// [`Model::step`], writing the sample into `out` (no copy of it, no allocation).
    ///
    /// 1. Touch-down / take-off rules on the current state (prosthetic leg: the measured
    ///    contact).
    /// 2. Forces and accelerations of the current state; the sample.
    /// 3. Explicit Euler: positions with the old velocities, velocities with the old
    ///    accelerations.
    /// 4. Kinematics and interface command of the new state, computed once; the fall criteria.
    pub fn step_into(
        &mut self,
        input: &InterfaceWrench,
        out: &mut Sample,
    ) -> Result<[Option<GaitEvent>; 4], StepError> {
        self.check_input(input)?;
        let mut events = [None; 4];
        let right_before = self.right;
        self.update_phases(input, &mut events);
        if let Some(law) = self.p.stabiliser {
            let feet = [self.left.foot_point_x_m(), self.right.foot_point_x_m()];
            let hits = self.midstance.update(&self.s, feet);
            for (leg, v_mid) in hits.iter().enumerate() {
                if let Some(v_mid) = *v_mid {
                    self.swing_angle[1 - leg] = law.angle(leg, v_mid);
                }
            }
        }
        if self.kind == ModelKind::Amputee && self.right != right_before {
            self.command = self.compute_command();
        }
        let acc = self.evaluate(input, out);
        let dt = self.p.dt;
        let s = self.s;
        self.s = s.euler(&acc, dt);
        if self.kind == ModelKind::Amputee {
            // Power of d_u at the step's start, integrated with the same explicit rule.
            self.dissipated_j += dt * self.p.du * s.vu * s.vu;
        }
        self.tick += 1;
        if !self.s.is_finite() {
            return Err(StepError::Diverged {
                tick: self.tick,
                time_s: self.time_s(),
            });
        }
        self.kin = Kinematics::of(&self.p, &self.s);
        if self.kind == ModelKind::Amputee {
            self.command = self.compute_command();
        }
        if self.fall_criteria_met() {
            self.fallen = true;
        }
        Ok(events)
    }

    /// The amputee model refuses a non-finite interface wrench (the VPP model ignores it).
    fn check_input(&self, input: &InterfaceWrench) -> Result<(), StepError> {
        if self.kind == ModelKind::Amputee {
            for (what, value) in [
                ("force_parallel_n", input.force_parallel_n),
                ("force_perpendicular_n", input.force_perpendicular_n),
                ("moment_n_m", input.moment_n_m),
            ] {
                if !value.is_finite() {
                    return Err(StepError::BadInput {
                        tick: self.tick,
                        what,
                        value,
                    });
                }
            }
        }
        Ok(())
    }

    /// Fallen: hip too low, trunk pitched too far, not walking forward, or thrown into the air
    /// (hip above twice the leg length).
    fn fall_criteria_met(&self) -> bool {
        let hip = self.kin.hip;
        hip[1] < self.p.min_hip
            || hip[1] > 2.0 * self.p.l0
            || self.s.phi.abs() > self.p.max_pitch
            || self.s.vx <= 0.0
    }
}
