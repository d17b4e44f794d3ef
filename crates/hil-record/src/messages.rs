//! The recorded messages: one struct per channel, JSON-encoded (`message_encoding = "json"`,
//! schema encoding `jsonschema`), SI units in the field names.
//!
//! Floats are written by `serde_json` in shortest round-trip form, so a recorded value reads
//! back to the same bits. A non-finite value (the model's swing-leg foot point, the VPP model's
//! residual leg) is written as `null` and reads back as NaN ([`N`]).

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::{json, Value};
use transfer::{Adapted, HilTick, SafetyConfig, SagittalPose, SensorFrame, SupervisorState};
use vpp_model::{EventKind, GaitEvent, InterfaceCommand, InterfaceWrench, Leg, LegSample, Sample};

/// A float that is written as `null` when it is not finite and read back from `null` as NaN.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct N(pub f64);

impl Serialize for N {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() {
            s.serialize_f64(self.0)
        } else {
            s.serialize_none()
        }
    }
}

impl<'de> Deserialize<'de> for N {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(N(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN)))
    }
}

fn n2(a: [f64; 2]) -> [N; 2] {
    [N(a[0]), N(a[1])]
}
fn n3(a: [f64; 3]) -> [N; 3] {
    [N(a[0]), N(a[1]), N(a[2])]
}
fn n6(a: [f64; 6]) -> [N; 6] {
    a.map(N)
}
fn f2(a: [N; 2]) -> [f64; 2] {
    [a[0].0, a[1].0]
}

/// Energies, J.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct EnergyMsg {
    /// Kinetic energy, J.
    pub kinetic_j: N,
    /// Potential energy, J.
    pub potential_j: N,
    /// Spring energy, J.
    pub spring_j: N,
    /// Cumulative damper dissipation, J.
    pub damper_dissipated_j: N,
    /// Kinetic + potential + spring, J.
    pub mechanical_j: N,
}

/// `/model/state`: the trunk (CoM, pitch, hip, VPP), the residual leg, the energies.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct ModelStateMsg {
    /// Model tick (time = tick * time step).
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// CoM position `[x, y]`, m.
    pub com_m: [N; 2],
    /// CoM velocity `[x, y]`, m/s.
    pub com_velocity_mps: [N; 2],
    /// Forward speed (CoM x velocity), m/s.
    pub speed_mps: N,
    /// Trunk pitch phi_VPP, rad (positive forward).
    pub pitch_rad: N,
    /// Trunk pitch rate, rad/s.
    pub pitch_rate_radps: N,
    /// Hip position, m.
    pub hip_m: [N; 2],
    /// VPP position, m.
    pub vpp_m: [N; 2],
    /// Residual leg length l_u, m (amputee only).
    pub upper_length_m: N,
    /// dl_u/dt, m/s.
    pub upper_rate_mps: N,
    /// Energies.
    pub energy: EnergyMsg,
    /// The body weight m g, N (constant: the reference line of the GRF plots).
    pub body_weight_n: N,
}

/// `/model/leg/left`, `/model/leg/right`: one leg of the model.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct LegMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// In stance.
    pub stance: bool,
    /// x_FP (null in swing), m.
    pub foot_point_x_m: N,
    /// x_CoP (null in swing), m.
    pub cop_x_m: N,
    /// Hip -> foot point distance, m.
    pub length_m: N,
    /// Leg axis, foot point -> hip.
    pub axis_up: [N; 2],
    /// CoP -> VPP unit vector (null in swing).
    pub cop_to_vpp: [N; 2],
    /// Axial leg force, compression positive, N.
    pub axial_force_n: N,
    /// Ground reaction force `[x, y]`, N.
    pub grf_n: [N; 2],
    /// GRF in % of the body weight.
    pub grf_pct_bw: [N; 2],
    /// Hip torque on the trunk, N m.
    pub hip_torque_n_m: N,
    /// Hip torque / (m g l_0), dimensionless (Figure 10).
    pub hip_torque_normalised: N,
    /// Leg angle alpha, rad.
    pub angle_rad: N,
    /// gamma_VPP, rad (null in swing).
    pub gamma_rad: N,
}

/// `/model/interface_wrench`: the interface wrench the model took at this tick (the replay's
/// input), leg frame.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct InterfaceWrenchMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// F_int,par, N.
    pub force_parallel_n: N,
    /// F_int,perp, N.
    pub force_perpendicular_n: N,
    /// M_int, N m.
    pub moment_n_m: N,
    /// Contact flag.
    pub contact: bool,
}

/// `/model/interface_command`: what the model asks of the transfer system.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct InterfaceCommandMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// Interface point, m.
    pub position_m: [N; 2],
    /// Interface point velocity, m/s.
    pub velocity_mps: [N; 2],
    /// Leg axis, hip -> foot.
    pub axis_down: [N; 2],
    /// alpha_R, rad.
    pub leg_angle_rad: N,
    /// d alpha_R / dt, rad/s.
    pub leg_angle_rate_radps: N,
    /// l_u, m.
    pub upper_length_m: N,
    /// Hip -> foot point, m.
    pub leg_length_m: N,
    /// Right leg in stance.
    pub stance: bool,
    /// x_FP,R, m.
    pub foot_point_x_m: N,
    /// x_CoP,R, m.
    pub cop_x_m: N,
}

/// One gait event.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EventMsg {
    /// `left` or `right`.
    pub leg: String,
    /// `touch_down` or `take_off`.
    pub kind: String,
}

/// `/model/events`: the gait events of a tick (only ticks with events).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct EventsMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// The events, in the model's order.
    pub events: Vec<EventMsg>,
}

/// `/bench/sensor/raw`, `/bench/sensor/adapted`: a sensor-frame wrench.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct WrenchMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// Bench tick of the frame.
    pub bench_tick: u64,
    /// Force `[x, y, z]`, N, sensor frame.
    pub force_n: [N; 3],
    /// Torque `[x, y, z]`, N m, about the sensor origin.
    pub torque_nm: [N; 3],
}

/// `/bench/legs`: the legs as the bench measures them, and the applied drive forces.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct LegsMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// Bench tick.
    pub bench_tick: u64,
    /// Leg lengths (encoders), m.
    pub length_m: [N; 6],
    /// Leg speeds (encoders), m/s.
    pub speed_mps: [N; 6],
    /// Applied drive forces, N.
    pub drive_force_n: [N; 6],
}

/// `/bench/timing`: when the bench stepped the tick under the real-time clock (only in
/// recordings of `--clock realtime` runs).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct TimingMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// Bench tick.
    pub bench_tick: u64,
    /// How late the bench began the step after the start of its 0.2 ms slot, µs.
    pub lateness_us: N,
    /// The bench's time for the step, µs.
    pub step_us: N,
    /// Later than one base tick: the tick missed its deadline.
    pub missed: bool,
    /// The step applied a control tick's commands.
    pub commands_applied: bool,
    /// With `commands_applied`: their latency from the start of that control tick's slot, µs
    /// (0 otherwise).
    pub command_latency_us: N,
}

/// A sagittal foot pose.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct SagittalMsg {
    /// Forward, m.
    pub x_m: N,
    /// Height above the ground plate, m.
    pub z_m: N,
    /// Pitch about y, rad.
    pub pitch_rad: N,
}

impl From<SagittalPose> for SagittalMsg {
    fn from(p: SagittalPose) -> Self {
        Self {
            x_m: N(p.x_m),
            z_m: N(p.z_m),
            pitch_rad: N(p.pitch_rad),
        }
    }
}

/// `/transfer/foot_pose`: the foot pose commanded, desired (delay-compensated), limited and
/// actual, bench frame; the force correction.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct FootPoseMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// Commanded by the model (after the swing shaping).
    pub command: SagittalMsg,
    /// Sent to the limiter (after delay compensation).
    pub desired: SagittalMsg,
    /// From the limited plate pose.
    pub limited: SagittalMsg,
    /// Measured (forward kinematics of the encoders).
    pub actual: SagittalMsg,
    /// What the force correction added to F_int,par, N.
    pub force_correction_n: N,
}

/// `/platform/control`: the limiter's result, the active limits, the leg setpoints and
/// commands (control ticks only).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct ControlMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// `unchanged`, `limited` or `held`.
    pub status: String,
    /// 0 unchanged, 1 limited, 2 held (for plots).
    pub status_code: u8,
    /// Why it holds (empty unless held).
    pub hold_reason: String,
    /// Re-linearised once (limited only).
    pub relinearised: bool,
    /// Solver iterations (limited only).
    pub iterations: u32,
    /// Active limit per leg (`none`, `stroke_min`, ... `target_max`).
    pub active: Vec<String>,
    /// Active limit per leg as a code (0 none, 1-8 in the order of `stewart::ActiveLimit`).
    pub active_code: [u8; 6],
    /// Exact-bound violation, m (0 for a feasible command).
    pub limit_violation_m: N,
    /// Limited plate position in the base frame, m.
    pub pose_translation_m: [N; 3],
    /// Limited plate orientation `[x, y, z, w]`.
    pub pose_rotation_xyzw: [N; 4],
    /// Limited leg lengths, m.
    pub leg_length_m: [N; 6],
    /// Limited leg speeds, m/s.
    pub leg_speed_mps: [N; 6],
    /// Limited leg accelerations, m/s^2.
    pub leg_accel_mps2: [N; 6],
    /// Setpoint lengths, m.
    pub setpoint_position_m: [N; 6],
    /// Setpoint speeds, m/s.
    pub setpoint_velocity_mps: [N; 6],
    /// Setpoint accelerations, m/s^2.
    pub setpoint_acceleration_mps2: [N; 6],
    /// Leg force commands, N.
    pub leg_force_command_n: [N; 6],
    /// Saturated force commands.
    pub leg_saturated: [bool; 6],
    /// The legs ran decentralised (no mass matrix).
    pub decentralised_fallback: bool,
}

/// `/supervisor`: the safety supervisor's state at every control tick (what it checked: the
/// interface force, the tracking errors, the limiter's holds, against their limits), and at the
/// start (running) and the end (the end state, with the stop reason). The start and end
/// messages are not checks: their check fields are `null` (0 for the counts).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct SupervisorMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: N,
    /// `running`, `stopping`, `safe`, `park_failed`.
    pub state: String,
    /// 0 running, 1 stopping, 2 safe, 3 park failed.
    pub state_code: u8,
    /// Why the run stopped (`""`: not stopped or a normal end; else the kind, e.g. `force_limit`).
    pub reason: String,
    /// The stop reason, human-readable.
    pub reason_text: String,
    /// Bench tick of the stop (0 while running).
    pub stop_bench_tick: u64,
    /// Bench tick parked (0 unless safe).
    pub parked_bench_tick: u64,
    /// Bench tick of the checked sensor frame (0: not a check).
    pub bench_tick: u64,
    /// The measured (tared, filtered) interface force magnitude, in body weights.
    pub force_bw: N,
    /// Its limit, `safety.max_force_bw`, body weights.
    pub force_limit_bw: N,
    /// Tracking error per leg, commanded (limited) minus measured length, m.
    pub tracking_error_m: [N; 6],
    /// The largest of the six, absolute, m.
    pub max_tracking_error_m: N,
    /// Its limit, `safety.max_tracking_error_m`, m.
    pub tracking_error_limit_m: N,
    /// Consecutive control ticks the limiter has held.
    pub held_control_ticks: u32,
    /// Its limit, `safety.max_hold_control_ticks` (the stop comes above it).
    pub hold_limit_control_ticks: u32,
}

/// What the supervisor checked at one control tick (a copy, for the recorder's queue).
#[derive(Debug, Clone, Copy)]
pub struct SupervisorCheck {
    /// The state after the checks.
    pub state: SupervisorState,
    /// Bench tick of the checked frame.
    pub bench_tick: u64,
    /// Measured (tared, filtered) interface force magnitude, N.
    pub force_n: f64,
    /// The supervisor's limits.
    pub limits: SafetyConfig,
    /// Tracking error per leg, m.
    pub tracking_error_m: [f64; 6],
    /// Consecutive held control ticks.
    pub held_control_ticks: u32,
}

impl SupervisorCheck {
    /// The check of a HiL tick.
    pub fn of(t: &HilTick) -> Self {
        let f = t.adapted.wrench.force_n;
        Self {
            state: t.supervisor.state(),
            bench_tick: t.frame.tick,
            force_n: (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
            limits: *t.supervisor.config(),
            tracking_error_m: t.supervisor.tracking_error_m(),
            held_control_ticks: t.supervisor.held_control_ticks(),
        }
    }
}

impl SupervisorMsg {
    /// The message for a supervisor state (the start or the end: no check).
    pub fn from_state(tick: u64, time_s: f64, s: &SupervisorState) -> Self {
        let (state, code, reason, stop, parked) = match *s {
            SupervisorState::Running => ("running", 0, None, 0, 0),
            SupervisorState::Stopping { reason, tick } => ("stopping", 1, reason, tick, 0),
            SupervisorState::Safe {
                reason,
                tick,
                parked_tick,
            } => ("safe", 2, reason, tick, parked_tick),
            SupervisorState::ParkFailed { reason, tick } => ("park_failed", 3, reason, tick, 0),
        };
        let kind = reason
            .and_then(|r| serde_json::to_value(r).ok())
            .and_then(|v| v.get("kind").and_then(Value::as_str).map(str::to_string))
            .unwrap_or_default();
        let null = N(f64::NAN);
        Self {
            tick,
            time_s: N(time_s),
            state: state.to_string(),
            state_code: code,
            reason: kind,
            reason_text: reason.map(|r| r.to_string()).unwrap_or_default(),
            stop_bench_tick: stop,
            parked_bench_tick: parked,
            bench_tick: 0,
            force_bw: null,
            force_limit_bw: null,
            tracking_error_m: [null; 6],
            max_tracking_error_m: null,
            tracking_error_limit_m: null,
            held_control_ticks: 0,
            hold_limit_control_ticks: 0,
        }
    }

    /// The message for a control tick's check; `body_weight_n` (m g, N) scales the force.
    pub fn from_check(tick: u64, time_s: f64, c: &SupervisorCheck, body_weight_n: f64) -> Self {
        let e = c.tracking_error_m;
        Self {
            bench_tick: c.bench_tick,
            force_bw: N(c.force_n / body_weight_n),
            force_limit_bw: N(c.limits.max_force_bw),
            tracking_error_m: n6(e),
            max_tracking_error_m: N(e.iter().fold(0.0, |m: f64, x| m.max(x.abs()))),
            tracking_error_limit_m: N(c.limits.max_tracking_error_m),
            held_control_ticks: c.held_control_ticks,
            hold_limit_control_ticks: c.limits.max_hold_control_ticks,
            ..Self::from_state(tick, time_s, &c.state)
        }
    }
}

/// Constants for the derived values.
#[derive(Debug, Clone, Copy)]
pub struct Scales {
    /// m g, N.
    pub body_weight_n: f64,
    /// m g l_0, N m (hip torque normalisation).
    pub torque_scale_n_m: f64,
}

/// The model channels of one sample.
pub fn model_state(s: &Sample, k: &Scales) -> ModelStateMsg {
    ModelStateMsg {
        tick: s.tick,
        time_s: N(s.time_s),
        com_m: n2(s.com_m),
        com_velocity_mps: n2(s.com_velocity_mps),
        speed_mps: N(s.com_velocity_mps[0]),
        pitch_rad: N(s.pitch_rad),
        pitch_rate_radps: N(s.pitch_rate_radps),
        hip_m: n2(s.hip_m),
        vpp_m: n2(s.vpp_m),
        upper_length_m: N(s.upper_length_m),
        upper_rate_mps: N(s.upper_rate_mps),
        energy: EnergyMsg {
            kinetic_j: N(s.energy.kinetic_j),
            potential_j: N(s.energy.potential_j),
            spring_j: N(s.energy.spring_j),
            damper_dissipated_j: N(s.energy.damper_dissipated_j),
            mechanical_j: N(s.energy.mechanical_j()),
        },
        body_weight_n: N(k.body_weight_n),
    }
}

/// A leg's channel.
pub fn leg(s: &Sample, l: &LegSample, k: &Scales) -> LegMsg {
    LegMsg {
        tick: s.tick,
        time_s: N(s.time_s),
        stance: l.stance,
        foot_point_x_m: N(l.foot_point_x_m),
        cop_x_m: N(l.cop_x_m),
        length_m: N(l.length_m),
        axis_up: n2(l.axis_up),
        cop_to_vpp: n2(l.cop_to_vpp),
        axial_force_n: N(l.axial_force_n),
        grf_n: n2(l.grf_n),
        grf_pct_bw: n2(l.grf_n.map(|f| 100.0 * f / k.body_weight_n)),
        hip_torque_n_m: N(l.hip_torque_n_m),
        hip_torque_normalised: N(l.hip_torque_n_m / k.torque_scale_n_m),
        angle_rad: N(l.angle_rad()),
        gamma_rad: N(l.gamma_rad()),
    }
}

/// The interface wrench's channel.
pub fn interface_wrench(s: &Sample) -> InterfaceWrenchMsg {
    let w = &s.interface;
    InterfaceWrenchMsg {
        tick: s.tick,
        time_s: N(s.time_s),
        force_parallel_n: N(w.force_parallel_n),
        force_perpendicular_n: N(w.force_perpendicular_n),
        moment_n_m: N(w.moment_n_m),
        contact: w.contact,
    }
}

/// The interface command's channel.
pub fn interface_command(s: &Sample) -> InterfaceCommandMsg {
    let c = &s.command;
    InterfaceCommandMsg {
        tick: s.tick,
        time_s: N(s.time_s),
        position_m: n2(c.position_m),
        velocity_mps: n2(c.velocity_mps),
        axis_down: n2(c.axis_down),
        leg_angle_rad: N(c.leg_angle_rad),
        leg_angle_rate_radps: N(c.leg_angle_rate_radps),
        upper_length_m: N(c.upper_length_m),
        leg_length_m: N(c.leg_length_m),
        stance: c.stance,
        foot_point_x_m: N(c.foot_point_x_m),
        cop_x_m: N(c.cop_x_m),
    }
}

/// The events' channel, `None` without events.
pub fn events(s: &Sample, e: &[Option<GaitEvent>; 4]) -> Option<EventsMsg> {
    if e.iter().all(Option::is_none) {
        return None;
    }
    Some(EventsMsg {
        tick: s.tick,
        time_s: N(s.time_s),
        events: e
            .iter()
            .flatten()
            .map(|e| EventMsg {
                leg: leg_name(e.leg).to_string(),
                kind: match e.kind {
                    EventKind::TouchDown => "touch_down",
                    EventKind::TakeOff => "take_off",
                }
                .to_string(),
            })
            .collect(),
    })
}

/// `left` or `right`.
pub fn leg_name(l: Leg) -> &'static str {
    match l {
        Leg::Left => "left",
        Leg::Right => "right",
    }
}

/// The gait events of an events message.
pub fn parse_events(m: &EventsMsg) -> Option<[Option<GaitEvent>; 4]> {
    let mut out = [None; 4];
    if m.events.len() > 4 {
        return None;
    }
    for (o, e) in out.iter_mut().zip(&m.events) {
        let leg = match e.leg.as_str() {
            "left" => Leg::Left,
            "right" => Leg::Right,
            _ => return None,
        };
        let kind = match e.kind.as_str() {
            "touch_down" => EventKind::TouchDown,
            "take_off" => EventKind::TakeOff,
            _ => return None,
        };
        *o = Some(GaitEvent {
            tick: m.tick,
            leg,
            kind,
        });
    }
    Some(out)
}

fn leg_sample(m: &LegMsg) -> LegSample {
    LegSample {
        stance: m.stance,
        foot_point_x_m: m.foot_point_x_m.0,
        cop_x_m: m.cop_x_m.0,
        length_m: m.length_m.0,
        axis_up: f2(m.axis_up),
        cop_to_vpp: f2(m.cop_to_vpp),
        axial_force_n: m.axial_force_n.0,
        grf_n: f2(m.grf_n),
        hip_torque_n_m: m.hip_torque_n_m.0,
    }
}

/// The model sample back from its five channels (the derived fields are not read).
pub fn sample_from(
    st: &ModelStateMsg,
    left: &LegMsg,
    right: &LegMsg,
    w: &InterfaceWrenchMsg,
    c: &InterfaceCommandMsg,
) -> Sample {
    Sample {
        tick: st.tick,
        time_s: st.time_s.0,
        com_m: f2(st.com_m),
        com_velocity_mps: f2(st.com_velocity_mps),
        pitch_rad: st.pitch_rad.0,
        pitch_rate_radps: st.pitch_rate_radps.0,
        hip_m: f2(st.hip_m),
        vpp_m: f2(st.vpp_m),
        left: leg_sample(left),
        right: leg_sample(right),
        upper_length_m: st.upper_length_m.0,
        upper_rate_mps: st.upper_rate_mps.0,
        interface: interface_wrench_from(w),
        command: InterfaceCommand {
            position_m: f2(c.position_m),
            velocity_mps: f2(c.velocity_mps),
            axis_down: f2(c.axis_down),
            leg_angle_rad: c.leg_angle_rad.0,
            leg_angle_rate_radps: c.leg_angle_rate_radps.0,
            upper_length_m: c.upper_length_m.0,
            leg_length_m: c.leg_length_m.0,
            stance: c.stance,
            foot_point_x_m: c.foot_point_x_m.0,
            cop_x_m: c.cop_x_m.0,
        },
        energy: vpp_model::Energy {
            kinetic_j: st.energy.kinetic_j.0,
            potential_j: st.energy.potential_j.0,
            spring_j: st.energy.spring_j.0,
            damper_dissipated_j: st.energy.damper_dissipated_j.0,
        },
    }
}

/// The model's input back from its channel.
pub fn interface_wrench_from(w: &InterfaceWrenchMsg) -> InterfaceWrench {
    InterfaceWrench {
        force_parallel_n: w.force_parallel_n.0,
        force_perpendicular_n: w.force_perpendicular_n.0,
        moment_n_m: w.moment_n_m.0,
        contact: w.contact,
    }
}

/// A sensor frame's raw wrench.
pub fn raw_wrench(tick: u64, time_s: f64, f: &SensorFrame) -> WrenchMsg {
    WrenchMsg {
        tick,
        time_s: N(time_s),
        bench_tick: f.tick,
        force_n: n3(f.wrench.force_n),
        torque_nm: n3(f.wrench.torque_nm),
    }
}

/// The adapted (tared, filtered) wrench.
pub fn adapted_wrench(tick: u64, time_s: f64, f: &SensorFrame, a: &Adapted) -> WrenchMsg {
    WrenchMsg {
        tick,
        time_s: N(time_s),
        bench_tick: f.tick,
        force_n: n3(a.wrench.force_n),
        torque_nm: n3(a.wrench.torque_nm),
    }
}

/// The legs' measured state.
pub fn legs(tick: u64, time_s: f64, f: &SensorFrame) -> LegsMsg {
    LegsMsg {
        tick,
        time_s: N(time_s),
        bench_tick: f.tick,
        length_m: n6(f.leg_length_m),
        speed_mps: n6(f.leg_speed_mps),
        drive_force_n: n6(f.drive_force_n),
    }
}

/// The bench's timing of a tick; `base_tick_s` is the deadline.
pub fn timing(
    tick: u64,
    time_s: f64,
    f: &SensorFrame,
    t: &crate::timing::TickTiming,
    base_tick_s: f64,
) -> TimingMsg {
    TimingMsg {
        tick,
        time_s: N(time_s),
        bench_tick: f.tick,
        lateness_us: N(t.lateness_s * 1e6),
        step_us: N(t.step_s * 1e6),
        missed: t.lateness_s > base_tick_s,
        commands_applied: t.commands_applied == 1,
        command_latency_us: N(t.command_latency_s * 1e6),
    }
}

/// The controller's output.
pub fn control(tick: u64, time_s: f64, t: &stewart::PlatformTick) -> ControlMsg {
    use stewart::{ActiveLimit as A, HoldReason, LimiterStatus as L};
    let (status, code, hold, relin, iters) = match t.limited.status {
        L::Unchanged => ("unchanged", 0, String::new(), false, 0),
        L::Limited {
            relinearised,
            iterations,
        } => ("limited", 1, String::new(), relinearised, iterations),
        L::Held(r) => (
            "held",
            2,
            match r {
                HoldReason::NonFiniteDesired => "non_finite_desired".to_string(),
                HoldReason::InconsistentBounds { leg } => format!("inconsistent_bounds leg {leg}"),
                HoldReason::SolverFailed(q) => format!("solver_failed {q:?}"),
                HoldReason::ExactCheckFailed { leg } => format!("exact_check_failed leg {leg}"),
                HoldReason::InverseKinematics => "inverse_kinematics".to_string(),
            },
            false,
            0,
        ),
    };
    let name = |a: A| match a {
        A::None => ("none", 0),
        A::StrokeMin => ("stroke_min", 1),
        A::StrokeMax => ("stroke_max", 2),
        A::SpeedMin => ("speed_min", 3),
        A::SpeedMax => ("speed_max", 4),
        A::AccelMin => ("accel_min", 5),
        A::AccelMax => ("accel_max", 6),
        A::TargetMin => ("target_min", 7),
        A::TargetMax => ("target_max", 8),
    };
    let p = &t.limited.pose;
    let q = p.rotation.quaternion();
    ControlMsg {
        tick,
        time_s: N(time_s),
        status: status.to_string(),
        status_code: code,
        hold_reason: hold,
        relinearised: relin,
        iterations: iters,
        active: t
            .limited
            .active
            .iter()
            .map(|a| name(*a).0.to_string())
            .collect(),
        active_code: t.limited.active.map(|a| name(a).1),
        limit_violation_m: N(t.limited.limit_violation_m),
        pose_translation_m: n3([p.translation_m.x, p.translation_m.y, p.translation_m.z]),
        pose_rotation_xyzw: [N(q.i), N(q.j), N(q.k), N(q.w)],
        leg_length_m: n6(t.limited.leg_lengths_m),
        leg_speed_mps: n6(t.limited.leg_speeds_mps),
        leg_accel_mps2: n6(t.limited.leg_accels_mps2),
        setpoint_position_m: n6(t.leg_setpoints.map(|s| s.position_m)),
        setpoint_velocity_mps: n6(t.leg_setpoints.map(|s| s.velocity_mps)),
        setpoint_acceleration_mps2: n6(t.leg_setpoints.map(|s| s.acceleration_mps2)),
        leg_force_command_n: n6(t.leg_commands.map(|c| c.force_n)),
        leg_saturated: t.leg_commands.map(|c| c.saturated),
        decentralised_fallback: t.decentralised_fallback,
    }
}

/// A JSON schema (draft 2020-12) for the shape of `example`: numbers may be `null` (a
/// non-finite value), integers are integers.
pub fn json_schema_of(title: &str, example: &Value) -> Value {
    fn of(v: &Value) -> Value {
        match v {
            Value::Null => json!({"type": ["number", "null"]}),
            Value::Bool(_) => json!({"type": "boolean"}),
            Value::Number(n) if n.is_u64() || n.is_i64() => json!({"type": "integer"}),
            Value::Number(_) => json!({"type": ["number", "null"]}),
            Value::String(_) => json!({"type": "string"}),
            Value::Array(a) => match a.first() {
                Some(first) => json!({"type": "array", "items": of(first)}),
                None => json!({"type": "array"}),
            },
            Value::Object(o) => {
                let props: serde_json::Map<String, Value> =
                    o.iter().map(|(k, v)| (k.clone(), of(v))).collect();
                let required: Vec<&String> = o.keys().collect();
                json!({"type": "object", "properties": props, "required": required})
            }
        }
    }
    let mut s = of(example);
    s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    s["title"] = json!(title);
    s
}

/// Example values of every JSON channel's message (for the schemas): floats as `0.5` so that
/// they are typed as numbers, not integers.
pub fn example_value<T: Serialize>(m: &T) -> Value {
    fn floatify(v: &mut Value, path_is_int: bool) {
        match v {
            Value::Array(a) => a.iter_mut().for_each(|x| floatify(x, path_is_int)),
            Value::Object(o) => o.iter_mut().for_each(|(k, x)| {
                let int = matches!(
                    k.as_str(),
                    "tick"
                        | "bench_tick"
                        | "status_code"
                        | "iterations"
                        | "active_code"
                        | "state_code"
                        | "stop_bench_tick"
                        | "parked_bench_tick"
                        | "held_control_ticks"
                        | "hold_limit_control_ticks"
                );
                floatify(x, int)
            }),
            Value::Number(_) if !path_is_int => *v = json!(0.5),
            _ => {}
        }
    }
    let mut v = serde_json::to_value(m).expect("messages serialise");
    floatify(&mut v, false);
    v
}
