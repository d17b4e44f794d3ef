//! What a HiL run did: each tick as the sink sees it ([`HilTick`]), the limiter's counts (per run
//! and per stride) and the loop's outcome.

use stewart::LEGS;
use stewart::{ActiveLimit, LimiterStatus, PlatformTick, Pose};
use vpp_model::sim::RunOutcome;
use vpp_model::{GaitEvent, Sample};

use crate::adapt::Adapted;
use crate::bench::SensorFrame;
use crate::frames::SagittalPose;
use crate::platform_loop::PartTimes;
use crate::supervisor::{Supervisor, SupervisorState};

/// Per-stride count of what the workspace limiter did (the "does the motion fit the platform"
/// report).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LimiterCounts {
    /// Control ticks counted.
    pub control_ticks: u64,
    /// Ticks the desired pose passed unchanged.
    pub unchanged: u64,
    /// Ticks the desired pose was projected onto the feasible set.
    pub limited: u64,
    /// Ticks the limiter held.
    pub held: u64,
    /// Leg-ticks with a stroke limit active.
    pub stroke_leg_ticks: u64,
    /// Leg-ticks with a speed limit active.
    pub speed_leg_ticks: u64,
    /// Leg-ticks with an acceleration limit active.
    pub accel_leg_ticks: u64,
    /// Leg-ticks braking toward the target.
    pub target_leg_ticks: u64,
    /// Largest distance between the desired and the commanded (limited) pose, m.
    pub max_pose_deviation_m: f64,
    /// Largest rotation between the desired and the commanded pose, rad.
    pub max_rotation_deviation_rad: f64,
}

impl LimiterCounts {
    pub(crate) fn add(&mut self, desired: &Pose, tick: &PlatformTick) {
        self.control_ticks += 1;
        match tick.limited.status {
            LimiterStatus::Unchanged => self.unchanged += 1,
            LimiterStatus::Limited { .. } => self.limited += 1,
            LimiterStatus::Held(_) => self.held += 1,
        }
        for a in tick.limited.active {
            match a {
                ActiveLimit::None => {}
                ActiveLimit::StrokeMin | ActiveLimit::StrokeMax => self.stroke_leg_ticks += 1,
                ActiveLimit::SpeedMin | ActiveLimit::SpeedMax => self.speed_leg_ticks += 1,
                ActiveLimit::AccelMin | ActiveLimit::AccelMax => self.accel_leg_ticks += 1,
                ActiveLimit::TargetMin | ActiveLimit::TargetMax => self.target_leg_ticks += 1,
            }
        }
        let (dp, dr) = desired.distance_to(&tick.limited.pose);
        self.max_pose_deviation_m = self.max_pose_deviation_m.max(dp);
        self.max_rotation_deviation_rad = self.max_rotation_deviation_rad.max(dr);
    }
}

/// The running counts of a HiL run.
#[derive(Debug, Default)]
pub(crate) struct RunStats {
    pub(crate) limiter: LimiterCounts,
    pub(crate) stride: LimiterCounts,
    pub(crate) per_stride: Vec<LimiterCounts>,
    pub(crate) max_tracking_error_m: f64,
    pub(crate) max_force_n: f64,
}

impl RunStats {
    pub(crate) fn add_control(
        &mut self,
        desired: &Pose,
        tick: &PlatformTick,
        error_m: &[f64; LEGS],
    ) {
        self.limiter.add(desired, tick);
        self.stride.add(desired, tick);
        self.max_tracking_error_m = error_m
            .iter()
            .fold(self.max_tracking_error_m, |m, e| m.max(e.abs()));
    }

    pub(crate) fn end_stride(&mut self) {
        self.per_stride.push(std::mem::take(&mut self.stride));
    }
}

/// What one model tick of a HiL run saw and did, handed to the run's sink.
#[derive(Debug, Clone, Copy)]
pub struct HilTick<'a> {
    /// The model's sample (state at the tick, the interface wrench it took).
    pub sample: &'a Sample,
    /// Gait events at the tick.
    pub events: &'a [Option<GaitEvent>; 4],
    /// The bench's sensor frame of the tick.
    pub frame: &'a SensorFrame,
    /// Tared, filtered wrench and the interface wrench given to the model.
    pub adapted: &'a Adapted,
    /// The foot pose the model commands (after the swing shaping), bench frame.
    pub foot_command: SagittalPose,
    /// The foot pose sent to the limiter (after delay compensation), bench frame.
    pub foot_desired: SagittalPose,
    /// The foot pose the platform has, from the commanded (limited) plate pose, bench frame.
    pub foot_limited: SagittalPose,
    /// The foot pose measured (forward kinematics of the encoders), bench frame.
    pub foot_actual: SagittalPose,
    /// What the force correction added to `F_int,par`, N.
    pub force_correction_n: f64,
    /// The controller's output, on control ticks.
    pub control: Option<&'a PlatformTick>,
    /// The safety supervisor after this tick's checks (state, hold count, tracking errors).
    pub supervisor: &'a Supervisor,
}

impl HilTick<'_> {
    /// The four foot poses of the tick: commanded, desired, limited, actual (bench frame).
    pub fn foot_poses(&self) -> [SagittalPose; 4] {
        [
            self.foot_command,
            self.foot_desired,
            self.foot_limited,
            self.foot_actual,
        ]
    }
}

/// What a HiL run did.
#[derive(Debug, Clone)]
pub struct HilOutcome {
    /// The model's run: events, gait cycles, fall, completion (model ticks).
    pub model: RunOutcome,
    /// Where the supervisor ended (safe after a normal end, or with the stop's reason).
    pub supervisor: SupervisorState,
    /// The limiter's counts over the whole run.
    pub limiter: LimiterCounts,
    /// The limiter's counts per gait cycle (`model.gait_cycles`), and for the part after the
    /// last complete one.
    pub limiter_per_stride: Vec<LimiterCounts>,
    /// Bench ticks spent before the model started (approach, settle, tare).
    pub start_ticks: u64,
    /// Bench ticks spent parking after the run.
    pub park_ticks: u64,
    /// The tare, `[Fx, Fy, Fz, Tx, Ty, Tz]`, N and N m.
    pub tare_bias: [f64; 6],
    /// Largest leg tracking error over the run, m.
    pub max_tracking_error_m: f64,
    /// Largest tared interface force magnitude over the run, N.
    pub max_interface_force_n: f64,
    /// Wall time per part of the run phase (zero unless the platform loop was profiling).
    pub part_times: PartTimes,
    /// The transfer delay measured during the start (with `delay.kind = "estimated"`), s.
    pub estimated_delay_s: Option<f64>,
}
