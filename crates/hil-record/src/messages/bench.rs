//! The bench's channels: the sensor wrench (raw and adapted), the legs, the tick's timing, the
//! foot poses, the platform control and the supervisor.

use super::{n3, n6, FiniteOrNull};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use transfer::{Adapted, HilTick, SafetyConfig, SagittalPose, SensorFrame, SupervisorState};

/// `/bench/sensor/raw`, `/bench/sensor/adapted`: a sensor-frame wrench.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct WrenchMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
    /// Bench tick of the frame.
    pub bench_tick: u64,
    /// Force `[x, y, z]`, N, sensor frame.
    pub force_n: [FiniteOrNull; 3],
    /// Torque `[x, y, z]`, N m, about the sensor origin.
    pub torque_nm: [FiniteOrNull; 3],
}

/// `/bench/legs`: the legs as the bench measures them, and the applied drive forces.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct LegsMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
    /// Bench tick.
    pub bench_tick: u64,
    /// Leg lengths (encoders), m.
    pub length_m: [FiniteOrNull; 6],
    /// Leg speeds (encoders), m/s.
    pub speed_mps: [FiniteOrNull; 6],
    /// Applied drive forces, N.
    pub drive_force_n: [FiniteOrNull; 6],
}

/// `/bench/timing`: when the bench stepped the tick under the real-time clock (only in
/// recordings of `--clock realtime` runs).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct TimingMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
    /// Bench tick.
    pub bench_tick: u64,
    /// How late the bench began the step after the start of its 0.2 ms slot, µs.
    pub lateness_us: FiniteOrNull,
    /// The bench's time for the step, µs.
    pub step_us: FiniteOrNull,
    /// Later than one base tick: the tick missed its deadline.
    pub missed: bool,
    /// The step applied a control tick's commands.
    pub commands_applied: bool,
    /// With `commands_applied`: their latency from the start of that control tick's slot, µs
    /// (0 otherwise).
    pub command_latency_us: FiniteOrNull,
    /// Control ticks that missed their deadline so far in the run, the bench's running count
    /// (start-up included): the tick where it rises is where a control tick's commands came
    /// more than 1 ms late, or never. (Absent in recordings made before it: read as 0.)
    #[serde(default)]
    pub missed_control_ticks: u64,
}

/// A sagittal foot pose.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct SagittalMsg {
    /// Forward, m.
    pub x_m: FiniteOrNull,
    /// Height above the ground plate, m.
    pub z_m: FiniteOrNull,
    /// Pitch about y, rad.
    pub pitch_rad: FiniteOrNull,
}

impl From<SagittalPose> for SagittalMsg {
    fn from(p: SagittalPose) -> Self {
        Self {
            x_m: FiniteOrNull(p.x_m),
            z_m: FiniteOrNull(p.z_m),
            pitch_rad: FiniteOrNull(p.pitch_rad),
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
    pub time_s: FiniteOrNull,
    /// Commanded by the model (after the swing shaping).
    pub command: SagittalMsg,
    /// Sent to the limiter (after delay compensation).
    pub desired: SagittalMsg,
    /// From the limited plate pose.
    pub limited: SagittalMsg,
    /// Measured (forward kinematics of the encoders).
    pub actual: SagittalMsg,
    /// What the force correction added to F_int,par, N.
    pub force_correction_n: FiniteOrNull,
}

/// `/platform/control`: the limiter's result, the active limits, the leg setpoints and
/// commands (control ticks only).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct ControlMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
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
    pub limit_violation_m: FiniteOrNull,
    /// Limited plate position in the base frame, m.
    pub pose_translation_m: [FiniteOrNull; 3],
    /// Limited plate orientation `[x, y, z, w]`.
    pub pose_rotation_xyzw: [FiniteOrNull; 4],
    /// Limited leg lengths, m.
    pub leg_length_m: [FiniteOrNull; 6],
    /// Limited leg speeds, m/s.
    pub leg_speed_mps: [FiniteOrNull; 6],
    /// Limited leg accelerations, m/s^2.
    pub leg_accel_mps2: [FiniteOrNull; 6],
    /// Setpoint lengths, m.
    pub setpoint_position_m: [FiniteOrNull; 6],
    /// Setpoint speeds, m/s.
    pub setpoint_velocity_mps: [FiniteOrNull; 6],
    /// Setpoint accelerations, m/s^2.
    pub setpoint_acceleration_mps2: [FiniteOrNull; 6],
    /// Leg force commands, N.
    pub leg_force_command_n: [FiniteOrNull; 6],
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
    pub time_s: FiniteOrNull,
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
    pub force_bw: FiniteOrNull,
    /// Its limit, `safety.max_force_bw`, body weights.
    pub force_limit_bw: FiniteOrNull,
    /// Tracking error per leg, commanded (limited) minus measured length, m.
    pub tracking_error_m: [FiniteOrNull; 6],
    /// The largest of the six, absolute, m.
    pub max_tracking_error_m: FiniteOrNull,
    /// Its limit, `safety.max_tracking_error_m`, m.
    pub tracking_error_limit_m: FiniteOrNull,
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
        let null = FiniteOrNull(f64::NAN);
        Self {
            tick,
            time_s: FiniteOrNull(time_s),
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
            force_bw: FiniteOrNull(c.force_n / body_weight_n),
            force_limit_bw: FiniteOrNull(c.limits.max_force_bw),
            tracking_error_m: n6(e),
            max_tracking_error_m: FiniteOrNull(e.iter().fold(0.0, |m: f64, x| m.max(x.abs()))),
            tracking_error_limit_m: FiniteOrNull(c.limits.max_tracking_error_m),
            held_control_ticks: c.held_control_ticks,
            hold_limit_control_ticks: c.limits.max_hold_control_ticks,
            ..Self::from_state(tick, time_s, &c.state)
        }
    }
}

/// A sensor frame's raw wrench.
pub fn raw_wrench(tick: u64, time_s: f64, f: &SensorFrame) -> WrenchMsg {
    WrenchMsg {
        tick,
        time_s: FiniteOrNull(time_s),
        bench_tick: f.tick,
        force_n: n3(f.wrench.force_n),
        torque_nm: n3(f.wrench.torque_nm),
    }
}

/// The adapted (tared, filtered) wrench.
pub fn adapted_wrench(tick: u64, time_s: f64, f: &SensorFrame, a: &Adapted) -> WrenchMsg {
    WrenchMsg {
        tick,
        time_s: FiniteOrNull(time_s),
        bench_tick: f.tick,
        force_n: n3(a.wrench.force_n),
        torque_nm: n3(a.wrench.torque_nm),
    }
}

/// The legs' measured state.
pub fn legs(tick: u64, time_s: f64, f: &SensorFrame) -> LegsMsg {
    LegsMsg {
        tick,
        time_s: FiniteOrNull(time_s),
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
        time_s: FiniteOrNull(time_s),
        bench_tick: f.tick,
        lateness_us: FiniteOrNull(t.lateness_s * 1e6),
        step_us: FiniteOrNull(t.step_s * 1e6),
        missed: t.lateness_s > base_tick_s,
        commands_applied: t.commands_applied == 1,
        command_latency_us: FiniteOrNull(t.command_latency_s * 1e6),
        missed_control_ticks: t.missed_control_ticks,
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
        time_s: FiniteOrNull(time_s),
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
        limit_violation_m: FiniteOrNull(t.limited.limit_violation_m),
        pose_translation_m: n3([p.translation_m.x, p.translation_m.y, p.translation_m.z]),
        pose_rotation_xyzw: [
            FiniteOrNull(q.i),
            FiniteOrNull(q.j),
            FiniteOrNull(q.k),
            FiniteOrNull(q.w),
        ],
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
