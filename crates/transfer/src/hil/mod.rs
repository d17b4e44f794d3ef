//! The HiL loop: the signal flow of the paper's Figure 2, written once, over any [`Bench`].
//!
//! One base tick (0.2 ms, `dT_hat`) of a run:
//!
//! ```text
//! model state k --interface command--> foot pose in the bench frame (frames.rs: anchored at
//!   the foot point; swing shaping) --delay compensation--> plate pose (mounting)
//!   --[every control_period_ticks: QP limiter -> IK -> leg loops]--> leg forces --> bench tick
//! bench --sensor frame--> supervisor (NaN, force) --> tare, low-pass, leg frame, contact
//!   --interface wrench--> model step k -> k+1
//! ```
//!
//! Before the model starts, the platform moves from its neutral pose to the model's start
//! pose, rests, and the sensor is tared ([`HilLoop::start`]). After the run, or after a
//! safety stop, the platform lifts the foot and parks at its neutral pose ([`HilLoop::run`]).

use stewart::{FkSettings, StewartConfig, LEGS};
use stewart::{PlatformController, PlatformError, PlatformTick, Pose};
use vpp_model::sim::{RunTracker, StopRule};
use vpp_model::{GaitEvent, Leg, Model, ModelConfig, ModelKind, ParamError, Sample};

use crate::adapt::{Adapted, Biquad, FilterConfig, ForceAdaptation};
use crate::bench::{Bench, BenchError, SensorFrame};
use crate::config::{ForceCorrection, TrackingErrorMeasure, TransferConfig};
use crate::contact::ContactDetector;
use crate::delay::{estimate_delay_ticks, DelayCompensator, DelayConfig};
use crate::frames::{FootGeometry, Mounting, SagittalPose};
use crate::model_port::{ModelFault, NumericalModel};
use crate::path::{FootPath, PathInput};
use crate::phase::PhaseSchedule;
use crate::platform_loop::PlatformLoop;
use crate::supervisor::{StopReason, Supervisor};

mod outcome;

use crate::motion::min_jerk;
use crate::motion::park;
pub(crate) use outcome::RunStats;
pub use outcome::{HilOutcome, HilTick, LimiterCounts};

/// Why a HiL loop could not be built or started.
#[derive(Debug, thiserror::Error)]
pub enum HilError {
    /// A model or transfer value is out of range.
    #[error(transparent)]
    Config(#[from] ParamError),
    /// The platform config was refused.
    #[error("platform: {0}")]
    Platform(#[from] PlatformError),
    /// The bench failed during start-up.
    #[error("bench: {0}")]
    Bench(#[from] BenchError),
    /// The forward kinematics failed while the platform moved to the start pose.
    #[error(
        "forward kinematics of the measured leg lengths failed while moving to the start pose"
    )]
    StartKinematics,
    /// The platform cannot reach the model's start pose: a leg outside its stroke.
    #[error(
        "the platform cannot reach the model's start pose: leg {leg} would be {length_m:.4} m \
         long; valid: [{min_m}, {max_m}] m (`legs.stroke_min_length_m`, \
         `legs.stroke_max_length_m`)"
    )]
    StartUnreachable {
        /// The first leg outside its stroke.
        leg: usize,
        /// Its length at the start pose, m.
        length_m: f64,
        /// The stroke's shortest length, m.
        min_m: f64,
        /// The stroke's longest length, m.
        max_m: f64,
    },
    /// The start pose puts the foot on the ground (or the sensor reads a load at rest).
    #[error(
        "the foot is loaded at the start pose ({load_n:.1} N along the pylon): the model's start \
         state puts the prosthetic foot on the ground; valid is a start in right swing with the \
         foot clear (transfer.swing.min_interface_height_m)"
    )]
    LoadedAtStart {
        /// Axial load read after the tare, N.
        load_n: f64,
    },
}

/// The model, the transfer system and a bench, coupled. The model is the in-process
/// [`Model`] unless another [`NumericalModel`] (a proxy of a model process) is given.
pub struct HilLoop<B: Bench, M: NumericalModel = Model> {
    platform: PlatformLoop<B>,
    model: M,
    mounting: Mounting,
    /// The foot's path: the model's command as a foot pose on the bench.
    path: FootPath,
    foot: FootGeometry,
    config: TransferConfig,
    adapt: ForceAdaptation,
    delay: DelayCompensator,
    supervisor: Supervisor,
    park_pose: Pose,
    last_desired: SagittalPose,
    fk_guess: Pose,
    actual_foot: SagittalPose,
    estimated_delay_s: Option<f64>,
    start_ticks: u64,
    tare_bias: [f64; 6],
    /// The leg bounds by phase (`transfer.phase_limits`), from the run's start on.
    phase: Option<PhaseSchedule>,
    /// With `force_correction.error = "compression"` and a force filter: the filter on the
    /// measured compression, m, and whether it has had its first sample.
    compression_filter: Option<(Biquad, bool)>,
}

/// The filter for the measured compression (`force_correction.error = "compression"` with a
/// force filter), not yet primed.
fn compression_filter(transfer: &TransferConfig, dt_s: f64) -> Option<(Biquad, bool)> {
    match (transfer.force_correction, transfer.filter) {
        (
            ForceCorrection::TrackingError {
                error: TrackingErrorMeasure::Compression,
                ..
            },
            FilterConfig::Butterworth2 { cutoff_hz },
        ) => Some((Biquad::butterworth_low_pass(cutoff_hz, dt_s), false)),
        _ => None,
    }
}

/// The stop reason of a bench error: a lost bench process is a lost peer, anything else a
/// bench fault.
fn bench_stop(e: &BenchError) -> StopReason {
    match e {
        BenchError::Lost(_) => StopReason::PeerLost {
            process: crate::supervisor::BENCH_PROCESS,
        },
        _ => StopReason::BenchFault,
    }
}

/// What a HiL loop is built from: the configs of the model, the transfer system and the
/// platform, and how the bench holds the foot.
#[derive(Debug, Clone, Copy)]
pub struct HilSetup<'a> {
    /// The amputee model (Section 3.1): its parameters and start state.
    pub model: &'a ModelConfig,
    /// The transfer system: control period, filter, contact, delay, safety, swing.
    pub transfer: &'a TransferConfig,
    /// The Stewart platform: geometry, legs, controller, limiter.
    pub platform: &'a StewartConfig,
    /// The bench's frames: base in the world, sensor on the plate.
    pub mounting: Mounting,
    /// The sole geometry of the foot on the bench.
    pub foot: FootGeometry,
}

impl<B: Bench> HilLoop<B> {
    /// Couples the amputee model of `setup.model` with `bench` through the platform of
    /// `setup.platform` mounted as `setup.mounting`. The bench must be at rest at the
    /// platform's neutral pose.
    pub fn new(setup: &HilSetup, bench: B) -> Result<Self, HilError> {
        setup.model.validate()?;
        let model = Model::new(setup.model, ModelKind::Amputee)?;
        HilLoop::with_model(setup, model, bench)
    }
}

impl<B: Bench, M: NumericalModel> HilLoop<B, M> {
    /// [`HilLoop::new`] with `model` as the numerical part (at its start state, built from
    /// `setup.model`, e.g. a proxy of a model process).
    pub fn with_model(setup: &HilSetup, model: M, bench: B) -> Result<Self, HilError> {
        let HilSetup {
            model: model_config,
            transfer,
            platform: stewart,
            mounting,
            foot,
        } = *setup;
        model_config.validate()?;
        transfer.validate_with(&stewart.legs, model_config.leg.min_swing_time_s)?;
        let geometry = stewart::Geometry::new(&stewart.geometry, &stewart.legs)
            .map_err(PlatformError::from)?;
        let park_pose = geometry.neutral_pose();
        let controller = PlatformController::new(stewart, &park_pose)?;
        let platform =
            PlatformLoop::new(bench, controller, u64::from(transfer.control_period_ticks));
        let dt = platform.bench().base_tick_s();
        let body_weight_n = model.body_weight_n();
        Ok(Self {
            adapt: ForceAdaptation::new(
                &transfer.filter,
                dt,
                ContactDetector::new(&transfer.contact),
            ),
            delay: DelayCompensator::new(&transfer.delay, platform.control_period_s()),
            supervisor: Supervisor::new(&transfer.safety, body_weight_n),
            park_pose,
            last_desired: mounting.foot_pose(&park_pose),
            path: FootPath::new(model_config, transfer, foot, mounting, dt),
            fk_guess: park_pose,
            estimated_delay_s: None,
            actual_foot: mounting.foot_pose(&park_pose),
            start_ticks: 0,
            tare_bias: [0.0; 6],
            phase: None,
            compression_filter: compression_filter(transfer, dt),
            platform,
            model,
            mounting,
            foot,
            config: transfer.clone(),
        })
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The platform loop (bench and controller).
    pub fn platform(&self) -> &PlatformLoop<B> {
        &self.platform
    }

    /// The platform loop, mutable (tests inject faults through it).
    pub fn platform_mut(&mut self) -> &mut PlatformLoop<B> {
        &mut self.platform
    }

    /// The supervisor.
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// The mounting.
    pub fn mounting(&self) -> &Mounting {
        &self.mounting
    }

    /// The foot pose the model commands now, after the swing shaping (bench frame; the foot's
    /// path, [`FootPath`]); a change of the model's phase resets the delay compensation.
    fn foot_target(&mut self) -> SagittalPose {
        let cmd = self.model.interface_command();
        let (target, changed) = self.path.target(&PathInput {
            command: &cmd,
            left: self.model.phase(Leg::Left),
            tick: self.platform.tick(),
            actual: self.actual_foot,
            geometry: self.platform.controller().geometry(),
        });
        if changed {
            self.delay.reset();
        }
        target
    }

    /// The measured foot pose (always) and the force correction for the tracking error
    /// ([`ForceCorrection`]): `-k_hat ((p_actual - p_target) . e_up)` (or, with
    /// `error = "compression"`, `-k_hat (c(p_target) - filter(c(p_actual)))`, the foot's
    /// compression along the pylon, [`FootGeometry::axial_compression_m`], the measured one
    /// through the force's filter), applied in contact, never turning the foot's push into a
    /// pull. Err if the forward kinematics fail.
    fn force_correction(
        &mut self,
        frame: &SensorFrame,
        target: &SagittalPose,
        adapted: &Adapted,
    ) -> Result<(SagittalPose, f64), ()> {
        // (`adapted` carries the measured force; the contact is the detector's last decision.)
        let (stiffness_n_per_m, error) = match self.config.force_correction {
            ForceCorrection::None => (None, TrackingErrorMeasure::AlongPylon),
            ForceCorrection::TrackingError {
                stiffness_n_per_m,
                error,
            } => (
                stiffness_n_per_m.or(self.foot.axial_stiffness_n_per_m),
                error,
            ),
        };
        // The measured pose is needed without the correction too (the swing's pitch rules).
        let fk = self
            .platform
            .controller()
            .geometry()
            .forward_kinematics(&frame.leg_length_m, &self.fk_guess, &FkSettings::default())
            .map_err(|_| ())?;
        self.fk_guess = fk.pose;
        let actual = self.mounting.foot_pose(&fk.pose);
        self.actual_foot = actual;
        let Some(stiffness_n_per_m) = stiffness_n_per_m else {
            return Ok((actual, 0.0));
        };
        // How far the measured foot is from the target, m, along the pylon (positive: less
        // pressed than the model's command).
        let along_up = match error {
            TrackingErrorMeasure::AlongPylon => {
                let (s, c) = target.pitch_rad.sin_cos();
                (actual.x_m - target.x_m) * s + (actual.z_m - target.z_m) * c
            }
            TrackingErrorMeasure::Compression => {
                // Through the force's filter (every tick, primed on the first): the filtered
                // force is compared with the compression it answers to, filtered alike.
                let mut measured = self.foot.axial_compression_m(&actual);
                if let Some((filter, primed)) = self.compression_filter.as_mut() {
                    if !*primed {
                        filter.reset_to(measured);
                        *primed = true;
                    }
                    measured = filter.filter(measured);
                }
                self.foot.axial_compression_m(target) - measured
            }
        };
        // Only where the model takes the force: in its stance, with the foot in contact.
        if !self.adapt.in_contact() || !self.model.interface_command().stance {
            return Ok((actual, 0.0));
        }
        let f = adapted.interface.force_parallel_n;
        let corrected = (f - stiffness_n_per_m * along_up).min(0.0);
        Ok((actual, corrected - f))
    }

    /// Moves the platform from its neutral pose to the model's start pose (minimum jerk), lets
    /// it rest and tares the sensor over the end of the rest. Refuses a start with the foot
    /// loaded.
    pub fn start(&mut self) -> Result<(), HilError> {
        self.set_stance_bounds();
        let dt = self.platform.bench().base_tick_s();
        let st = self.config.start;
        let from = self.mounting.foot_pose(&self.park_pose);
        self.path.set_stance(self.model.interface_command().stance);
        let to = self.foot_target();
        start_reachable(
            self.platform.controller().geometry(),
            &self.mounting.plate_pose(&to),
        )?;
        let approach = (st.approach_time_s / dt).round() as u64;
        let settle = (st.settle_time_s / dt).round() as u64;
        let tare = (st.tare_time_s / dt).round() as u64;
        let estimate = matches!(self.config.delay, DelayConfig::Estimated { .. });
        let mut commanded = Vec::new();
        let mut measured = Vec::new();
        for k in 0..approach + settle {
            let b = min_jerk(k as f64 / approach as f64);
            let (f, t) = (from.to_array(), to.to_array());
            let p = SagittalPose::from_array(std::array::from_fn(|i| f[i] + b * (t[i] - f[i])));
            let pose = self.mounting.plate_pose(&p);
            self.platform.step(|| pose)?;
            if k >= approach + settle - tare {
                self.adapt.accumulate_tare(&self.platform.frame().wrench);
            }
            if estimate && k < approach {
                let legs = self.platform.frame().leg_length_m;
                let fk = self
                    .platform
                    .controller()
                    .geometry()
                    .forward_kinematics(&legs, &self.fk_guess, &FkSettings::default())
                    .map_err(|_| HilError::StartKinematics)?;
                self.fk_guess = fk.pose;
                let a = self.mounting.foot_pose(&fk.pose);
                commanded.push([p.x_m, p.z_m]);
                measured.push([a.x_m, a.z_m]);
            }
        }
        if let DelayConfig::Estimated { order } = self.config.delay {
            // Up to 50 ms of lag, sampled every base tick.
            let lag = estimate_delay_ticks(&commanded, &measured, 250);
            let delay_s = lag as f64 * dt;
            self.estimated_delay_s = Some(delay_s);
            self.delay = DelayCompensator::new(
                &DelayConfig::Polynomial { order, delay_s },
                self.platform.control_period_s(),
            );
        }
        self.tare_bias = self.adapt.finish_tare();
        self.start_ticks = self.platform.tick();
        self.last_desired = to;
        let load_n = -self
            .adapt
            .adapt(&self.platform.frame().wrench)
            .interface
            .force_parallel_n;
        if load_n.abs() > self.config.contact.on_threshold_n {
            return Err(HilError::LoadedAtStart { load_n });
        }
        Ok(())
    }

    /// Runs the coupled loop until `stop` (or a fall, a safety stop, `max_model_ticks`), then
    /// parks the platform. Every model tick goes to `sink`.
    pub fn run(
        &mut self,
        stop: StopRule,
        max_model_ticks: u64,
        sink: impl FnMut(&HilTick),
    ) -> HilOutcome {
        self.run_with(stop, max_model_ticks, sink, |_| None)
    }

    /// [`HilLoop::run`] with an interlock asked once per base tick (with the bench tick): a
    /// reason from it stops the run like the supervisor's own (a lost peer process, Ctrl-C).
    pub fn run_with(
        &mut self,
        stop: StopRule,
        max_model_ticks: u64,
        mut sink: impl FnMut(&HilTick),
        mut interlock: impl FnMut(u64) -> Option<StopReason>,
    ) -> HilOutcome {
        let mut tracker = RunTracker::new(stop, self.model.time_step_s());
        let mut stats = RunStats::default();
        self.phase = self
            .config
            .phase_limits
            .map(|p| PhaseSchedule::new(&p, self.path.in_stance()));
        let mut sample = Sample::default();
        let mut limited_foot = self.last_desired;
        while self.model.tick() < max_model_ticks && self.supervisor.is_running() {
            if let Some(reason) = interlock(self.platform.tick()) {
                self.supervisor.stop(Some(reason), self.platform.tick());
                break;
            }
            let loop_start = self.platform.is_profiling().then(std::time::Instant::now);
            let target = self.foot_target();
            let (desired, control) = match self.drive(&target, &mut stats) {
                Ok(d) => d,
                Err(reason) => {
                    self.supervisor.stop(Some(reason), self.platform.tick());
                    break;
                }
            };
            if let Some(t) = &control {
                limited_foot = self.mounting.foot_pose(&t.limited.pose);
            }
            let frame = self.platform.frame();
            let (adapted, actual, correction) = match self.sense(&frame, &target) {
                Ok(s) => s,
                Err(reason) => {
                    self.supervisor.stop(reason, self.platform.tick());
                    break;
                }
            };
            let f = adapted.wrench.force_n;
            stats.max_force_n = stats
                .max_force_n
                .max((f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt());
            let Some(events) = self.step_model(&adapted, &mut sample, &mut tracker, loop_start)
            else {
                break;
            };
            sink(&HilTick {
                sample: &sample,
                events: &events,
                frame: &frame,
                adapted: &adapted,
                foot_command: target,
                foot_desired: desired,
                foot_limited: limited_foot,
                foot_actual: actual,
                force_correction_n: correction,
                control: control.as_ref(),
                supervisor: &self.supervisor,
            });
            if self.end_of_tick(&mut tracker, &mut stats, &sample, &events) {
                break;
            }
        }
        self.finish_run(tracker, stats)
    }

    /// The model's step with the `adapted` interface wrench into `sample`, timed when the
    /// platform loop is profiling (the tick began at `loop_start`). Returns the tick's events;
    /// `None` after a fault, which stops the supervisor (a divergence is also noted in
    /// `tracker`).
    fn step_model(
        &mut self,
        adapted: &Adapted,
        sample: &mut Sample,
        tracker: &mut RunTracker,
        loop_start: Option<std::time::Instant>,
    ) -> Option<[Option<GaitEvent>; 4]> {
        let model_start = loop_start.map(|_| std::time::Instant::now());
        let stepped = self.model.step_into(&adapted.interface, sample);
        if let (Some(l), Some(m)) = (loop_start, model_start) {
            self.platform
                .add_times(m.elapsed().as_secs_f64(), l.elapsed().as_secs_f64());
        }
        let reason = match stepped {
            Ok(e) => return Some(e),
            Err(ModelFault::Step(e)) => {
                tracker.diverged(e);
                StopReason::ModelDiverged
            }
            Err(ModelFault::Lost(process)) => StopReason::PeerLost { process },
        };
        self.supervisor.stop(Some(reason), self.platform.tick());
        None
    }

    /// The end of a model tick: `tracker` observes `sample` and its `events` (a completed
    /// gait cycle closes the stride's counts in `stats`); a fall stops the supervisor.
    /// Returns whether the run ends here (the stop rule met, or the model fell).
    fn end_of_tick(
        &mut self,
        tracker: &mut RunTracker,
        stats: &mut RunStats,
        sample: &Sample,
        events: &[Option<GaitEvent>; 4],
    ) -> bool {
        let cycles = tracker.outcome().gait_cycles.len();
        let done = tracker.observe(sample, events, self.model.tick());
        if tracker.outcome().gait_cycles.len() > cycles {
            stats.end_stride();
        }
        if done {
            return true;
        }
        if self.model.has_fallen() {
            tracker.fell();
            self.supervisor
                .stop(Some(StopReason::ModelFell), self.platform.tick());
            return true;
        }
        false
    }

    /// After the loop: closes the last stride's counts, stops the supervisor (without a
    /// reason if it still runs), parks the platform and gathers the outcome.
    fn finish_run(&mut self, tracker: RunTracker, mut stats: RunStats) -> HilOutcome {
        if stats.stride.control_ticks > 0 {
            stats.end_stride();
        }
        self.supervisor.stop(None, self.platform.tick());
        let part_times = self.platform.part_times();
        let park_start = self.platform.tick();
        self.park();
        HilOutcome {
            model: tracker.finish(),
            supervisor: self.supervisor.state(),
            limiter: stats.limiter,
            limiter_per_stride: stats.per_stride,
            start_ticks: self.start_ticks,
            park_ticks: self.platform.tick() - park_start,
            tare_bias: self.tare_bias,
            max_tracking_error_m: stats.max_tracking_error_m,
            max_interface_force_n: stats.max_force_n,
            part_times,
            estimated_delay_s: self.estimated_delay_s,
        }
    }

    /// One base tick of the platform: on a control tick the foot target is delay-compensated
    /// and sent through the limiter and the leg loops (the supervisor checks the tracking error
    /// and holds), then the bench advances. Returns the desired foot pose in force and the
    /// controller's output.
    fn drive(
        &mut self,
        target: &SagittalPose,
        stats: &mut RunStats,
    ) -> Result<(SagittalPose, Option<PlatformTick>), StopReason> {
        if !self.platform.is_control_tick() {
            let desired = self.last_desired;
            let mounting = &self.mounting;
            self.platform
                .step(|| mounting.plate_pose(&desired))
                .map_err(|e| bench_stop(&e))?;
            return Ok((desired, None));
        }
        if let Some(phase) = self.phase.as_mut() {
            // The model's prosthetic stance: it begins and ends with the measured contact (its
            // hysteresis, debounce and the touch-down rules); in the model's swing the command
            // does not depend on the measured force, so the swing's bounds hold even while the
            // toe still drags.
            let bounds = phase.update(self.path.in_stance(), self.platform.control_period_s());
            // Within the platform's capability: checked with the config (validate_with).
            let set = self.platform.controller_mut().set_motion_bounds(bounds);
            debug_assert!(set.is_ok(), "{set:?}");
        }
        let desired = self.delay.compensate(target);
        self.last_desired = desired;
        let pose = self.mounting.plate_pose(&desired);
        let measured = self.platform.frame().leg_length_m;
        let control = self.platform.step(|| pose).map_err(|e| bench_stop(&e))?;
        if let Some(t) = &control {
            let err: [f64; LEGS] =
                std::array::from_fn(|i| t.limited.leg_lengths_m[i] - measured[i]);
            stats.add_control(&pose, t, &err);
            self.supervisor
                .check_control(self.platform.tick(), &err, t.limited.is_held());
        }
        Ok((desired, control))
    }

    /// The sensing half of a tick: the supervisor checks the frame; tare, filter, leg frame;
    /// the force correction; the contact decision (measured load in swing, corrected load in
    /// stance: take-off when the commanded pose unloads the foot; a touch-down needs the foot
    /// at its touch-down pitch). Returns the adapted wrench, the measured foot pose and the
    /// correction; `Err` with the reason to stop (`None` if the supervisor already stopped).
    fn sense(
        &mut self,
        frame: &SensorFrame,
        target: &SagittalPose,
    ) -> Result<(Adapted, SagittalPose, f64), Option<StopReason>> {
        let mut adapted = self.adapt.filter(&frame.wrench);
        self.supervisor.check_frame(frame, &adapted.wrench.force_n);
        if !self.supervisor.is_running() {
            return Err(None);
        }
        let (actual, correction) = self
            .force_correction(frame, target, &adapted)
            .map_err(|()| Some(StopReason::ForwardKinematics))?;
        adapted.interface.force_parallel_n += correction;
        adapted.interface.contact = self.adapt.detect(-adapted.interface.force_parallel_n);
        if !self.model.interface_command().stance {
            let off = (actual.pitch_rad - target.pitch_rad).abs();
            adapted.interface.contact &= off <= self.config.swing.touchdown_pitch_tolerance_rad;
        } else if let Some(td) = self.path.touch_down_tick() {
            // The model's minimum stance (`contact.min_stance_time_s`): no take-off yet.
            let dt = self.platform.bench().base_tick_s();
            let min_ticks = (self.config.contact.min_stance_time_s / dt).round() as u64;
            adapted.interface.contact |= self.platform.tick() < td + min_ticks;
        }
        Ok((adapted, actual, correction))
    }

    /// With `transfer.phase_limits`: the stance bounds (the start's approach and the park move
    /// the platform with them; the foot may be loaded).
    fn set_stance_bounds(&mut self) {
        if let Some(p) = self.config.phase_limits {
            let set = self.platform.controller_mut().set_motion_bounds(p.stance());
            debug_assert!(set.is_ok(), "{set:?}");
        }
    }

    /// The phase schedule of the run (`transfer.phase_limits`; `None` without, and before the
    /// run's start).
    pub fn phase(&self) -> Option<&PhaseSchedule> {
        self.phase.as_ref()
    }

    /// Parks the platform ([`park`]), the foot's load judged by the tared force adaptation.
    fn park(&mut self) {
        self.platform.bench_mut().parking();
        self.set_stance_bounds();
        let safety = *self.supervisor.config();
        let adapt = &mut self.adapt;
        match park(&mut self.platform, &self.park_pose, &safety, |frame| {
            !adapt.adapt(&frame.wrench).interface.contact
        }) {
            Some(tick) => self.supervisor.parked(tick),
            None => self.supervisor.park_failed(),
        }
    }
}

/// The platform reaches `pose` (the model's start pose) with every leg inside its stroke; else
/// [`HilError::StartUnreachable`] naming the leg, its length and the stroke.
pub fn start_reachable(geometry: &stewart::Geometry, pose: &Pose) -> Result<(), HilError> {
    let l = geometry.leg_lengths_m(pose);
    let (min_m, max_m) = (
        geometry.limits.stroke_min_length_m,
        geometry.limits.stroke_max_length_m,
    );
    match (0..LEGS).find(|&i| !(l[i] >= min_m && l[i] <= max_m)) {
        Some(leg) => Err(HilError::StartUnreachable {
            leg,
            length_m: l[leg],
            min_m,
            max_m,
        }),
        None => Ok(()),
    }
}
