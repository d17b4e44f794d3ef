//! The walking model: state, one explicit-Euler step, gait events and energy bookkeeping.
//!
//! # Frames and signs
//! World frame: `x` forward, `y` up, ground at `y = 0`, `z` out of the page (counter-clockwise
//! positive). The trunk pitch `phi` is positive when the trunk rotates forward, i.e. about `-z`
//! (NOTES 5); hence `-J phi'' = tau_z` in Eq. (7) and (15).
//!
//! # Which point is used where (NOTES 1, 3, 6)
//! * The **foot point** `FP` is fixed on the ground at touch-down. The leg axis is the line
//!   hip -> FP: the spring length `l`, its force `F_s`, the leg angle `alpha` (Appendix A and
//!   Eq. 9's input) and the amputee's interface point all use it. At touch-down the leg is at
//!   rest length, so the force starts at zero (no jump).
//! * The **centre of pressure** `CoP` (Eq. 9, when the shift is on; otherwise `CoP = FP`) is
//!   where the ground reaction acts. The GRF points from the CoP to the VPP (NOTES 1): its
//!   component along the leg axis is the spring force, so `GRF = F_s / cos(gamma)` (Eq. 2) with
//!   `gamma` the angle between the leg axis and CoP -> VPP (Appendix A with `x_FP` replaced by
//!   `x_CoP` in the VPP term). The hip torque is the moment of that GRF about the hip, which is
//!   Eq. (1) `F_s tan(gamma) l` when the CoP is on the leg axis.
//!   Eq. (3)-(4) as printed project the GRF along the leg axis; that is only right when
//!   `gamma = 0`, so they are not used.

use crate::params::ModelConfig;
use core::f64::consts::FRAC_PI_2;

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
}

/// The measured interface wrench, the input of the amputee model (Section 3.1.1).
///
/// Components in the leg frame of the right leg: `parallel` along the leg axis pointing from the
/// hip to the foot, `perpendicular` along that axis turned by +90 deg (counter-clockwise, so
/// forward when the leg is vertical). It is the wrench the foot exerts on the interface point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InterfaceWrench {
    /// F_int,par: force along the leg axis (hip -> foot), N. Negative when the foot is loaded.
    pub force_parallel_n: f64,
    /// F_int,perp: force perpendicular to the leg axis, N. It cancels out of Eq. (13)-(15), as
    /// in the paper: the hip controller adds F_tau,R = F_int,perp - F_int,par tan(gamma) (Eq. 12)
    /// so that the total perpendicular force is that of the GRF redirected into the VPP.
    pub force_perpendicular_n: f64,
    /// M_int: moment about z, N m. Logged; like the paper, Eq. (13)-(15) do not use it.
    pub moment_n_m: f64,
    /// Whether the foot is in contact with the ground (from the measured force).
    pub contact: bool,
}

/// What the transfer system needs to move the foot: the interface point and the leg axis.
///
/// In swing the leg is held at alpha_0 from the tick after take-off on (the VPP model's
/// instantaneous repositioning, Section 2.2), so the commanded interface point jumps forward at
/// take-off (about 0.4 m in the default twin) while `velocity_mps` is that of the held leg. The
/// transfer system has to bring the foot there within the platform's limits before touch-down;
/// stewart's workspace limiter rate-limits the jump.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InterfaceCommand {
    /// Interface point (ankle) position, m, world frame.
    pub position_m: [f64; 2],
    /// Interface point velocity, m/s.
    pub velocity_mps: [f64; 2],
    /// Unit vector of the leg axis from the hip towards the foot.
    pub axis_down: [f64; 2],
    /// alpha_R: leg-axis angle from the ground (Appendix A convention), rad.
    pub leg_angle_rad: f64,
    /// d alpha_R / dt, rad/s.
    pub leg_angle_rate_radps: f64,
    /// l_u: hip -> interface point distance, m.
    pub upper_length_m: f64,
    /// Hip -> foot point distance along the leg axis, m (in swing: l_u + h_f).
    pub leg_length_m: f64,
    /// Whether the model has the right leg in stance.
    pub stance: bool,
    /// x_FP,R in stance, m.
    pub foot_point_x_m: f64,
    /// x_CoP,R the model prescribes (Eq. 9), m.
    pub cop_x_m: f64,
}

/// Kinetic, potential and elastic energy, and what the damper took, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// Translational + rotational kinetic energy of the trunk and of the interface mass, J.
    pub kinetic_j: f64,
    /// m g y, J.
    pub potential_j: f64,
    /// Energy in the leg springs (intact legs, residual leg), J.
    pub spring_j: f64,
    /// Cumulative energy dissipated in d_u: integral of d_u (dl_u/dt)^2 dt, J.
    pub damper_dissipated_j: f64,
}

impl Energy {
    /// Kinetic + potential + spring energy, J.
    pub fn mechanical_j(&self) -> f64 {
        self.kinetic_j + self.potential_j + self.spring_j
    }
}

/// Per-leg quantities at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegSample {
    /// In stance.
    pub stance: bool,
    /// x_FP (NaN in swing), m.
    pub foot_point_x_m: f64,
    /// x_CoP (NaN in swing), m.
    pub cop_x_m: f64,
    /// Hip -> foot point distance, m (swing: its swing length).
    pub length_m: f64,
    /// Unit vector of the leg axis from the foot point to the hip (swing: the held axis).
    pub axis_up: [f64; 2],
    /// Unit vector from the CoP to the VPP (NaN in swing): the GRF's direction.
    pub cop_to_vpp: [f64; 2],
    /// Axial leg force (compression positive), N: F_s for an intact leg, -F_int,par for the
    /// amputated one.
    pub axial_force_n: f64,
    /// Ground reaction force on the model, N, world frame.
    pub grf_n: [f64; 2],
    /// tau_h: hip torque on the trunk, N m, about +z (the paper's sign).
    pub hip_torque_n_m: f64,
}

impl LegSample {
    /// alpha: leg angle from the ground, rad (Appendix A: `atan(y_h / (x_FP - x_h))`).
    pub fn angle_rad(&self) -> f64 {
        self.axis_up[1].atan2(-self.axis_up[0])
    }

    /// gamma_VPP: angle between the leg axis (hip -> foot point) and CoP -> VPP, rad
    /// (Appendix A, with the CoP in place of the foot point in the VPP term:
    /// `atan(y_VPP / (x_CoP - x_VPP)) - alpha`). The GRF is `F_s / cos(gamma)` along CoP -> VPP
    /// (Eq. 2); the hip torque is its exact moment about the hip, which equals Eq. (1)/(10)
    /// `F tan(gamma) l` only without CoP shift. NaN in swing.
    pub fn gamma_rad(&self) -> f64 {
        self.cop_to_vpp[1].atan2(-self.cop_to_vpp[0]) - self.angle_rad()
    }
}

/// The full output of one step: the state at the step's start and every force acting then.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Integer tick.
    pub tick: u64,
    /// Time, s (= tick * dT_hat).
    pub time_s: f64,
    /// CoM position, m.
    pub com_m: [f64; 2],
    /// CoM velocity, m/s.
    pub com_velocity_mps: [f64; 2],
    /// phi_VPP, rad.
    pub pitch_rad: f64,
    /// dphi_VPP/dt, rad/s.
    pub pitch_rate_radps: f64,
    /// Hip position, m.
    pub hip_m: [f64; 2],
    /// VPP position, m.
    pub vpp_m: [f64; 2],
    /// Left leg.
    pub left: LegSample,
    /// Right leg.
    pub right: LegSample,
    /// Amputee only: l_u, m (NaN for the VPP model).
    pub upper_length_m: f64,
    /// Amputee only: dl_u/dt, m/s.
    pub upper_rate_mps: f64,
    /// Amputee only: the interface wrench used in this step.
    pub interface: InterfaceWrench,
    /// Amputee only: the interface command at this step.
    pub command: InterfaceCommand,
    /// Energies.
    pub energy: Energy,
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

/// Parameters in the form the step uses, SI units, named after the paper's symbols.
#[derive(Debug, Clone, Copy)]
struct P {
    /// m_VPP, kg.
    m: f64,
    /// J_VPP, kg m^2.
    j: f64,
    /// r_VPP, m.
    r_vpp: f64,
    /// r_h, m.
    r_h: f64,
    /// g, m/s^2.
    g: f64,
    /// l_0 of an intact leg, m.
    l0: f64,
    /// k_L, N/m.
    k: f64,
    /// alpha_0, rad, and its sine, cosine and cotangent.
    alpha0: f64,
    sin_alpha0: f64,
    cos_alpha0: f64,
    cot_alpha0: f64,
    /// l_0,u, m.
    l0u: f64,
    /// k_u, N/m.
    ku: f64,
    /// d_u, N s/m.
    du: f64,
    /// m_IFP, kg.
    m_ifp: f64,
    /// h_f, m.
    h_f: f64,
    /// Whether Eq. (9) applies to this model.
    cop_on: bool,
    /// l_h, m.
    l_heel: f64,
    /// l_ff, m.
    l_ff: f64,
    /// alpha_TO, rad.
    alpha_to: f64,
    /// dT_hat, s.
    dt: f64,
    /// Minimum swing, in ticks.
    min_swing_ticks: u64,
    /// Fall criterion: minimum hip height, m.
    min_hip: f64,
    /// Fall criterion: maximum |phi|, rad.
    max_pitch: f64,
}

/// The state vector.
#[derive(Debug, Clone, Copy, PartialEq)]
struct S {
    /// CoM position x, y, m.
    x: f64,
    y: f64,
    /// phi_VPP, rad.
    phi: f64,
    /// CoM velocity, m/s.
    vx: f64,
    vy: f64,
    /// dphi_VPP/dt, rad/s.
    w: f64,
    /// l_u, m, and dl_u/dt, m/s (amputee model).
    lu: f64,
    vu: f64,
}

/// The walking model. Create with [`Model::new`], advance with [`Model::step`].
#[derive(Debug, Clone)]
pub struct Model {
    kind: ModelKind,
    p: P,
    s: S,
    tick: u64,
    left: LegPhase,
    right: LegPhase,
    dissipated_j: f64,
    fallen: bool,
    /// Tick of each leg's last take-off (left, right), for the minimum swing.
    last_take_off: [Option<u64>; 2],
    /// Hip and VPP of the current state (computed once per step).
    kin: Kin,
    /// Interface command of the current state and phases (computed once per step).
    command: InterfaceCommand,
}

/// Hip position, VPP position and hip velocity of a state.
#[derive(Debug, Clone, Copy)]
struct Kin {
    hip: [f64; 2],
    vpp: [f64; 2],
    hip_v: [f64; 2],
}

/// Rotates a vector by +90 degrees.
#[inline]
fn perp(v: [f64; 2]) -> [f64; 2] {
    [-v[1], v[0]]
}
#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
#[inline]
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
#[inline]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
#[inline]
fn norm(a: [f64; 2]) -> f64 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}
#[inline]
fn scale(a: [f64; 2], s: f64) -> [f64; 2] {
    [a[0] * s, a[1] * s]
}

/// Appendix A: angle of the line from a ground point `p` to a point `q` above it, measured from
/// the ground as `atan(q_y / (p_x - q_x))`, so that a foot ahead of the hip gives alpha < 90 deg.
#[inline]
pub fn ground_angle_rad(p_x_m: f64, q_m: [f64; 2]) -> f64 {
    q_m[1].atan2(p_x_m - q_m[0])
}

/// Eq. (9): the CoP shift from the heel to the toe as a function of the leg angle alpha.
///
/// `x_CoP = l_h / (pi/2 - alpha_0) * alpha + c_1` for `alpha <= pi/2` and
/// `x_CoP = l_ff / (alpha_TO - pi/2) * alpha + c_2` above, with `c_1, c_2` such that
/// `x_CoP = x_FP` at `alpha = pi/2`. The CoP is held at the heel before alpha_0 and at the toe
/// beyond alpha_TO (the printed equation would extrapolate past the foot).
pub fn cop_shift_x_m(
    foot_point_x_m: f64,
    alpha_rad: f64,
    touchdown_angle_rad: f64,
    takeoff_angle_rad: f64,
    heel_length_m: f64,
    forefoot_length_m: f64,
) -> f64 {
    if alpha_rad <= FRAC_PI_2 {
        let a = alpha_rad.max(touchdown_angle_rad);
        foot_point_x_m + heel_length_m / (FRAC_PI_2 - touchdown_angle_rad) * (a - FRAC_PI_2)
    } else {
        let a = alpha_rad.min(takeoff_angle_rad);
        foot_point_x_m + forefoot_length_m / (takeoff_angle_rad - FRAC_PI_2) * (a - FRAC_PI_2)
    }
}

/// Geometry and forces of one stance leg whose axial force is known.
struct StanceGeom {
    cop_x: f64,
    length: f64,
    e_up: [f64; 2],
    u_hat: [f64; 2],
    grf: [f64; 2],
    hip_torque: f64,
}

impl StanceGeom {
    fn sample(&self, foot_point_x_m: f64, axial_force_n: f64) -> LegSample {
        LegSample {
            stance: true,
            foot_point_x_m,
            cop_x_m: self.cop_x,
            length_m: self.length,
            axis_up: self.e_up,
            cop_to_vpp: self.u_hat,
            axial_force_n,
            grf_n: self.grf,
            hip_torque_n_m: self.hip_torque,
        }
    }
}

impl P {
    fn from_config(c: &ModelConfig, kind: ModelKind) -> P {
        P {
            m: c.body.mass_kg,
            j: c.body.inertia_kg_m2,
            r_vpp: c.body.vpp_distance_m,
            r_h: c.body.hip_distance_m,
            g: c.body.gravity_mps2,
            l0: c.leg.rest_length_m,
            k: c.leg.stiffness_n_per_m,
            alpha0: c.leg.touchdown_angle_deg.to_radians(),
            sin_alpha0: c.leg.touchdown_angle_deg.to_radians().sin(),
            cos_alpha0: c.leg.touchdown_angle_deg.to_radians().cos(),
            cot_alpha0: 1.0 / c.leg.touchdown_angle_deg.to_radians().tan(),
            l0u: c.amputated_leg.upper_rest_length_m,
            ku: c.amputated_leg.upper_stiffness_n_per_m,
            du: c.amputated_leg.upper_damping_n_s_per_m,
            m_ifp: c.amputated_leg.interface_mass_kg,
            h_f: c.amputated_leg.foot_height_m,
            cop_on: match kind {
                ModelKind::Vpp => c.cop_shift.in_vpp_model,
                ModelKind::Amputee => c.cop_shift.in_amputee_model,
            },
            l_heel: c.cop_shift.heel_length_m,
            l_ff: c.cop_shift.forefoot_length_m,
            alpha_to: c.cop_shift.takeoff_angle_deg.to_radians(),
            dt: c.integration.time_step_s,
            min_swing_ticks: (c.leg.min_swing_time_s / c.integration.time_step_s).round() as u64,
            min_hip: c.fall.min_hip_height_m,
            max_pitch: c.fall.max_trunk_pitch_rad,
        }
    }

    /// CoP of a stance leg (Eq. 9, or the foot point when the shift is off).
    fn cop(&self, fp: f64, alpha: f64) -> f64 {
        if self.cop_on {
            cop_shift_x_m(
                fp,
                alpha,
                self.alpha0,
                self.alpha_to,
                self.l_heel,
                self.l_ff,
            )
        } else {
            fp
        }
    }

    /// Stance geometry for a leg with axial (compressive) force `axial`, redirected to the VPP.
    fn stance(
        &self,
        fp: f64,
        hip: [f64; 2],
        vpp: [f64; 2],
        (d, length): ([f64; 2], f64),
        axial: f64,
        known_cop_x: Option<f64>,
    ) -> StanceGeom {
        let e_up = scale(d, 1.0 / length);
        // Eq. (9) needs alpha (Appendix A); without the shift the CoP is the foot point.
        let cop_x = match known_cop_x {
            Some(x) => x,
            None if self.cop_on => self.cop(fp, ground_angle_rad(fp, hip)),
            None => fp,
        };
        let cop = [cop_x, 0.0];
        let u = sub(vpp, cop);
        let u_hat = scale(u, 1.0 / norm(u));
        // gamma_VPP (Appendix A) is the angle between e_up and u_hat; LegSample::gamma_rad.
        // Eq. (2): |GRF| = F_s sqrt(1 + tan^2 gamma) = F_s / cos gamma, along CoP -> VPP.
        let cos_gamma = dot(e_up, u_hat);
        let grf = scale(u_hat, axial / cos_gamma);
        // Eq. (1) generalised: moment of the GRF (acting at the CoP) about the hip.
        let hip_torque = cross(sub(cop, hip), grf);
        StanceGeom {
            cop_x,
            length,
            e_up,
            u_hat,
            grf,
            hip_torque,
        }
    }
}

impl S {
    fn is_finite(&self) -> bool {
        [
            self.x, self.y, self.phi, self.vx, self.vy, self.w, self.lu, self.vu,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// What the dynamics need from one evaluation.
struct Eval {
    acc: [f64; 3],
    upper_acc: f64,
}

impl Model {
    /// Builds a model in the initial state of the config (left midstance, left foot under the
    /// CoM, right leg in swing). Validates the config first.
    pub fn new(config: &ModelConfig, kind: ModelKind) -> Result<Model, crate::ParamError> {
        config.validate()?;
        let p = P::from_config(config, kind);
        let i = &config.initial;
        let s = S {
            x: i.x_m,
            y: i.y_m,
            phi: i.pitch_rad,
            vx: i.vx_mps,
            vy: i.vy_mps,
            w: i.pitch_rate_radps,
            lu: p.l0u,
            vu: 0.0,
        };
        let kin = Model::kinematics(&p, &s);
        let mut model = Model {
            kind,
            p,
            s,
            tick: 0,
            // NOTES 7-8: the gait cycle starts at left midstance, foot point under the CoM.
            left: LegPhase::Stance {
                foot_point_x_m: i.x_m,
            },
            right: LegPhase::Swing,
            dissipated_j: 0.0,
            fallen: false,
            last_take_off: [None; 2],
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

    fn hip_vpp(&self) -> ([f64; 2], [f64; 2], [f64; 2]) {
        (self.kin.hip, self.kin.vpp, self.kin.hip_v)
    }

    fn kinematics(p: &P, s: &S) -> Kin {
        let (sp, cp) = s.phi.sin_cos();
        // Appendix A: x_h = x - r_h sin(phi), y_h = y - r_h cos(phi); VPP likewise above the CoM.
        Kin {
            hip: [s.x - p.r_h * sp, s.y - p.r_h * cp],
            vpp: [s.x + p.r_vpp * sp, s.y + p.r_vpp * cp],
            hip_v: [s.vx - p.r_h * cp * s.w, s.vy + p.r_h * sp * s.w],
        }
    }

    /// Swing-leg axis (from the hip to the foot) held at alpha_0.
    fn swing_axis_down(&self) -> [f64; 2] {
        [self.p.cos_alpha0, -self.p.sin_alpha0]
    }

    /// The interface command for the right leg of the amputee model in the current state: the
    /// motion the transfer system gives the foot before the next [`Model::step`].
    pub fn interface_command(&self) -> InterfaceCommand {
        self.command
    }

    fn compute_command(&self) -> InterfaceCommand {
        let (hip, _, hip_v) = self.hip_vpp();
        match self.right {
            LegPhase::Stance { foot_point_x_m: fp } => {
                let d = sub(hip, [fp, 0.0]);
                let l = norm(d);
                let e_up = scale(d, 1.0 / l);
                let e_down = scale(e_up, -1.0);
                // d(e_up)/dt = (v_h - (v_h . e_up) e_up) / l
                let vt = dot(hip_v, perp(e_up));
                let e_up_rate = scale(perp(e_up), vt / l);
                let alpha = ground_angle_rad(fp, hip);
                let pos = [
                    hip[0] + self.s.lu * e_down[0],
                    hip[1] + self.s.lu * e_down[1],
                ];
                let vel = [
                    hip_v[0] + self.s.vu * e_down[0] - self.s.lu * e_up_rate[0],
                    hip_v[1] + self.s.vu * e_down[1] - self.s.lu * e_up_rate[1],
                ];
                // alpha = atan2(y_h, fp - x_h): d alpha/dt from the hip velocity.
                let dx = fp - hip[0];
                let alpha_rate = (dx * hip_v[1] + hip[1] * hip_v[0]) / (dx * dx + hip[1] * hip[1]);
                InterfaceCommand {
                    position_m: pos,
                    velocity_mps: vel,
                    axis_down: e_down,
                    leg_angle_rad: alpha,
                    leg_angle_rate_radps: alpha_rate,
                    upper_length_m: self.s.lu,
                    leg_length_m: l,
                    stance: true,
                    foot_point_x_m: fp,
                    cop_x_m: self.p.cop(fp, alpha),
                }
            }
            LegPhase::Swing => {
                let e_down = self.swing_axis_down();
                let pos = [
                    hip[0] + self.s.lu * e_down[0],
                    hip[1] + self.s.lu * e_down[1],
                ];
                let vel = [
                    hip_v[0] + self.s.vu * e_down[0],
                    hip_v[1] + self.s.vu * e_down[1],
                ];
                let fp = hip[0] + hip[1] * self.p.cot_alpha0;
                InterfaceCommand {
                    position_m: pos,
                    velocity_mps: vel,
                    axis_down: e_down,
                    leg_angle_rad: self.p.alpha0,
                    leg_angle_rate_radps: 0.0,
                    upper_length_m: self.s.lu,
                    leg_length_m: self.s.lu + self.p.h_f,
                    stance: false,
                    foot_point_x_m: fp,
                    cop_x_m: self.p.cop(fp, self.p.alpha0),
                }
            }
        }
    }

    /// NOTES 4: a swing leg may touch down only while the hip descends and the other foot is
    /// behind the hip (or the other leg is in the air too), and not before the minimum swing
    /// time after its take-off (`model.leg.min_swing_time_s`, checked in `update_phases`).
    fn touchdown_allowed(&self, other: LegPhase, hip: [f64; 2], hip_v: [f64; 2]) -> bool {
        hip_v[1] < 0.0
            && match other {
                LegPhase::Swing => true,
                LegPhase::Stance { foot_point_x_m } => foot_point_x_m < hip[0],
            }
    }

    /// Applies touch-down / take-off rules to the current state; returns the events.
    fn update_phases(&mut self, input: &InterfaceWrench, events: &mut [Option<GaitEvent>; 4]) {
        let (hip, _, hip_v) = self.hip_vpp();
        let mut n = 0;
        let mut push = |events: &mut [Option<GaitEvent>; 4], leg, kind, tick| {
            events[n] = Some(GaitEvent { tick, leg, kind });
            n += 1;
        };
        let tick = self.tick;
        // Take-offs first: an intact stance leg leaves the ground when its spring is back at rest
        // length (force <= 0); the prosthetic leg when the measured contact ends.
        for leg in [Leg::Left, Leg::Right] {
            let phase = self.phase(leg);
            if let LegPhase::Stance { foot_point_x_m: fp } = phase {
                let off = if leg == Leg::Right && self.kind == ModelKind::Amputee {
                    !input.contact
                } else {
                    norm(sub(hip, [fp, 0.0])) >= self.p.l0
                };
                if off {
                    self.set_phase(leg, LegPhase::Swing);
                    self.last_take_off[leg as usize] = Some(tick);
                    push(events, leg, EventKind::TakeOff, tick);
                }
            }
        }
        for leg in [Leg::Left, Leg::Right] {
            let other = self.phase(match leg {
                Leg::Left => Leg::Right,
                Leg::Right => Leg::Left,
            });
            // The minimum swing: no touch-down within min_swing_ticks of the leg's take-off.
            let swinging_long_enough =
                self.last_take_off[leg as usize].is_none_or(|t| tick - t >= self.p.min_swing_ticks);
            if self.phase(leg).is_stance()
                || !swinging_long_enough
                || !self.touchdown_allowed(other, hip, hip_v)
            {
                continue;
            }
            let fp = if leg == Leg::Right && self.kind == ModelKind::Amputee {
                // The measured contact decides; the foot point is where the swing axis meets
                // the ground.
                input.contact.then(|| hip[0] + hip[1] * self.p.cot_alpha0)
            } else {
                // The foot reached the ground: y_h <= l_0 sin(alpha_0). The foot point is placed
                // where the leg is exactly at rest length, so the force starts from zero.
                (hip[1] <= self.p.l0 * self.p.sin_alpha0)
                    .then(|| hip[0] + (self.p.l0 * self.p.l0 - hip[1] * hip[1]).max(0.0).sqrt())
            };
            if let Some(fp) = fp {
                self.set_phase(leg, LegPhase::Stance { foot_point_x_m: fp });
                push(events, leg, EventKind::TouchDown, tick);
            }
        }
    }

    fn set_phase(&mut self, leg: Leg, phase: LegPhase) {
        match leg {
            Leg::Left => self.left = phase,
            Leg::Right => self.right = phase,
        }
    }

    /// Forces, accelerations and the sample for the current state and input.
    fn evaluate(&self, input: &InterfaceWrench, out: &mut Sample) -> Eval {
        let p = &self.p;
        let s = &self.s;
        let (hip, vpp, _) = self.hip_vpp();
        let com = [s.x, s.y];
        let mut force = [0.0, -p.m * p.g];
        let mut torque_z = 0.0;
        let mut spring_j = 0.0;
        let nan = f64::NAN;
        let swing_sample = |length: f64| LegSample {
            stance: false,
            foot_point_x_m: nan,
            cop_x_m: nan,
            length_m: length,
            axis_up: [-p.cos_alpha0, p.sin_alpha0],
            cop_to_vpp: [nan, nan],
            axial_force_n: 0.0,
            grf_n: [0.0, 0.0],
            hip_torque_n_m: 0.0,
        };
        let mut legs = [swing_sample(p.l0), swing_sample(p.l0)];
        let mut upper_acc = 0.0;
        let mut command = InterfaceCommand::default();
        for (idx, leg) in [Leg::Left, Leg::Right].into_iter().enumerate() {
            let amputated = leg == Leg::Right && self.kind == ModelKind::Amputee;
            let phase = self.phase(leg);
            if amputated {
                command = self.command;
                // Eq. (8): m_IFP l_u'' = F_int,par - d_u l_u' - k_u (l_u - l_0,u) = F_int,par - F_u
                let f_u = p.du * s.vu + p.ku * (s.lu - p.l0u);
                spring_j += 0.5 * p.ku * (s.lu - p.l0u).powi(2);
                let LegPhase::Stance { foot_point_x_m: fp } = phase else {
                    // In swing the foot is in the air: no interface force acts on the model.
                    upper_acc = -f_u / p.m_ifp;
                    legs[idx] = swing_sample(s.lu + p.h_f);
                    continue;
                };
                upper_acc = (input.force_parallel_n - f_u) / p.m_ifp;
                // The axial load the foot carries, redirected into the VPP by the hip controller.
                let axial = -input.force_parallel_n;
                let d = sub(hip, [fp, 0.0]);
                // The command of this state already holds the leg length and Eq. (9)'s CoP.
                let g = p.stance(
                    fp,
                    hip,
                    vpp,
                    (d, command.leg_length_m),
                    axial,
                    Some(command.cop_x_m),
                );
                let e_perp = perp(g.e_up);
                // Eq. (12): F_tau,R = F_int,perp - F_int,par tan(gamma) in the paper's signs; here
                // with F_perp as the force on the model: the total perpendicular force on the
                // trunk is that of the redirected GRF.
                let perp_total = dot(g.grf, e_perp);
                // Eq. (13)-(14): the trunk carries the residual-leg force F_u along the axis
                // (-F_u e_up: a compressed spring pushes the hip up) and the perpendicular force.
                let f_trunk = [
                    -f_u * g.e_up[0] + perp_total * e_perp[0],
                    -f_u * g.e_up[1] + perp_total * e_perp[1],
                ];
                force[0] += f_trunk[0];
                force[1] += f_trunk[1];
                // Eq. (15): forces at the hip plus the total hip torque tau_h,R (Eq. 10-11).
                torque_z += cross(sub(hip, com), f_trunk) + g.hip_torque;
                legs[idx] = g.sample(fp, axial);
            } else if let LegPhase::Stance { foot_point_x_m: fp } = phase {
                let d = sub(hip, [fp, 0.0]);
                let l = norm(d);
                // Eq. (1): F_s = k (l_0 - l).
                let f_s = p.k * (p.l0 - l);
                spring_j += 0.5 * p.k * (p.l0 - l).powi(2);
                let g = p.stance(fp, hip, vpp, (d, l), f_s, None);
                force[0] += g.grf[0];
                force[1] += g.grf[1];
                // Eq. (7): the GRF passes through the VPP, so its moment about the CoM is
                // r_VPP (sin(phi) GRF_y - cos(phi) GRF_x); computed at the CoP, same line.
                torque_z += cross(sub([g.cop_x, 0.0], com), g.grf);
                legs[idx] = g.sample(fp, f_s);
            }
        }
        let amputee = self.kind == ModelKind::Amputee;
        let kinetic_j = 0.5 * p.m * (s.vx * s.vx + s.vy * s.vy)
            + 0.5 * p.j * s.w * s.w
            + if amputee {
                0.5 * p.m_ifp * s.vu * s.vu
            } else {
                0.0
            };
        *out = Sample {
            tick: self.tick,
            time_s: self.time_s(),
            com_m: com,
            com_velocity_mps: [s.vx, s.vy],
            pitch_rad: s.phi,
            pitch_rate_radps: s.w,
            hip_m: hip,
            vpp_m: vpp,
            left: legs[0],
            right: legs[1],
            upper_length_m: if amputee { s.lu } else { nan },
            upper_rate_mps: if amputee { s.vu } else { nan },
            interface: if amputee {
                *input
            } else {
                InterfaceWrench::default()
            },
            command,
            energy: Energy {
                kinetic_j,
                potential_j: p.m * p.g * s.y,
                spring_j,
                damper_dissipated_j: self.dissipated_j,
            },
        };
        // Eq. (5)-(7) / (13)-(15): m x'' = sum F_x, m y'' = sum F_y - m g, -J phi'' = tau_z.
        Eval {
            acc: [force[0] / p.m, force[1] / p.m, -torque_z / p.j],
            upper_acc,
        }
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
    pub fn step_into(
        &mut self,
        input: &InterfaceWrench,
        out: &mut Sample,
    ) -> Result<[Option<GaitEvent>; 4], StepError> {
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
        let mut events = [None; 4];
        let right_before = self.right;
        self.update_phases(input, &mut events);
        if self.kind == ModelKind::Amputee && self.right != right_before {
            self.command = self.compute_command();
        }
        let e = self.evaluate(input, out);
        let dt = self.p.dt;
        let s = self.s;
        // Explicit Euler: positions with the old velocities, velocities with the old forces.
        self.s = S {
            x: s.x + dt * s.vx,
            y: s.y + dt * s.vy,
            phi: s.phi + dt * s.w,
            vx: s.vx + dt * e.acc[0],
            vy: s.vy + dt * e.acc[1],
            w: s.w + dt * e.acc[2],
            lu: s.lu + dt * s.vu,
            vu: s.vu + dt * e.upper_acc,
        };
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
        self.kin = Model::kinematics(&self.p, &self.s);
        if self.kind == ModelKind::Amputee {
            self.command = self.compute_command();
        }
        let hip = self.kin.hip;
        // Fallen: hip too low, trunk pitched too far, not walking forward, or thrown into the air
        // (hip above twice the leg length).
        if hip[1] < self.p.min_hip
            || hip[1] > 2.0 * self.p.l0
            || self.s.phi.abs() > self.p.max_pitch
            || self.s.vx <= 0.0
        {
            self.fallen = true;
        }
        Ok(events)
    }
}
