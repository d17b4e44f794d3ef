//! The one loop over a [`Bench`]: the leg controller (stewart's [`PlatformController`]: QP
//! limiter, inverse kinematics, leg loops) every `ticks_per_control` base ticks, the bench every
//! base tick. Every test, example and run that drives a bench goes through it.

use std::time::Instant;
use stewart::{LegMeasurement, PlatformController, PlatformTick, Pose, LEGS};

use crate::bench::{Bench, BenchError, LegCommands, SensorFrame};

/// Wall time per part of the loop, accumulated while profiling is on (benchmarks only: it never
/// enters the physics, and a loop that is not profiled reads no clock).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PartTimes {
    /// Controller: limiter (QP), inverse kinematics, leg loops, s.
    pub control_s: f64,
    /// Bench: one base tick of the (virtual) bench, s.
    pub bench_s: f64,
    /// Walking model steps, s.
    pub model_s: f64,
    /// The whole loop, s (the rest is force adaptation, frames, supervisor, bookkeeping).
    pub total_s: f64,
}

/// A bench and its platform controller, scheduled on the base tick.
pub struct PlatformLoop<B: Bench> {
    bench: B,
    controller: PlatformController,
    ticks_per_control: u64,
    tick: u64,
    profile: Option<PartTimes>,
}

impl<B: Bench> PlatformLoop<B> {
    /// Couples `bench` and `controller`; the controller runs every `ticks_per_control` base
    /// ticks (5: the paper's 1 ms), first at tick 0.
    pub fn new(bench: B, controller: PlatformController, ticks_per_control: u64) -> Self {
        Self {
            bench,
            controller,
            ticks_per_control: ticks_per_control.max(1),
            tick: 0,
            profile: None,
        }
    }

    /// Starts (or stops) accumulating [`PartTimes`].
    pub fn set_profiling(&mut self, on: bool) {
        self.profile = on.then(PartTimes::default);
    }

    /// The accumulated part times (zero when profiling is off).
    pub fn part_times(&self) -> PartTimes {
        self.profile.unwrap_or_default()
    }

    /// Adds to the model and total times (the HiL loop measures those).
    pub(crate) fn add_times(&mut self, model_s: f64, total_s: f64) {
        if let Some(p) = self.profile.as_mut() {
            p.model_s += model_s;
            p.total_s += total_s;
        }
    }

    /// True while profiling.
    pub fn is_profiling(&self) -> bool {
        self.profile.is_some()
    }

    /// Base ticks stepped so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// True when the next [`PlatformLoop::step`] runs the controller.
    pub fn is_control_tick(&self) -> bool {
        self.tick % self.ticks_per_control == 0
    }

    /// The control period, s.
    pub fn control_period_s(&self) -> f64 {
        self.ticks_per_control as f64 * self.bench.base_tick_s()
    }

    /// One base tick. On a control tick the controller runs toward `desired()` (evaluated only
    /// then) against the legs of the latest frame and its forces are applied; then the bench
    /// advances. Returns the controller's output on a control tick.
    pub fn step(
        &mut self,
        desired: impl FnOnce() -> Pose,
    ) -> Result<Option<PlatformTick>, BenchError> {
        self.step_with(desired, |tick, _| tick.leg_commands.map(|c| c.force_n))
    }

    /// [`PlatformLoop::step`] with the leg forces of a control tick chosen by `forces` from the
    /// controller's output and the legs it measured (e.g. to try another force law behind the
    /// same limiter in an example); [`PlatformLoop::step`] is this with the controller's forces.
    pub fn step_with(
        &mut self,
        desired: impl FnOnce() -> Pose,
        forces: impl FnOnce(&PlatformTick, &[LegMeasurement; LEGS]) -> [f64; LEGS],
    ) -> Result<Option<PlatformTick>, BenchError> {
        let t0 = self.profile.map(|_| Instant::now());
        let control = if self.is_control_tick() {
            let measured = measured_legs(&self.bench.read_frame());
            let tick = self.controller.tick(&desired(), &measured);
            let force_n = forces(&tick, &measured);
            self.bench.apply_leg_commands(&LegCommands { force_n })?;
            Some(tick)
        } else {
            None
        };
        let t1 = self.profile.map(|_| Instant::now());
        let stepped = self.bench.step();
        if let (Some(p), Some(t0), Some(t1)) = (self.profile.as_mut(), t0, t1) {
            p.control_s += (t1 - t0).as_secs_f64();
            p.bench_s += t1.elapsed().as_secs_f64();
        }
        stepped?;
        self.tick += 1;
        Ok(control)
    }

    /// The latest sensor frame.
    pub fn frame(&self) -> SensorFrame {
        self.bench.read_frame()
    }

    /// The bench.
    pub fn bench(&self) -> &B {
        &self.bench
    }

    /// The bench, mutable (e.g. to add a payload in a test).
    pub fn bench_mut(&mut self) -> &mut B {
        &mut self.bench
    }

    /// The controller.
    pub fn controller(&self) -> &PlatformController {
        &self.controller
    }

    /// The controller, mutable (e.g. to force a failing solve in a test).
    pub fn controller_mut(&mut self) -> &mut PlatformController {
        &mut self.controller
    }

    /// The bench and the controller, taken apart.
    pub fn into_parts(self) -> (B, PlatformController) {
        (self.bench, self.controller)
    }
}

/// The encoder part of a frame as the leg controllers take it.
pub fn measured_legs(frame: &SensorFrame) -> [LegMeasurement; LEGS] {
    std::array::from_fn(|i| LegMeasurement {
        position_m: frame.leg_length_m[i],
        velocity_mps: frame.leg_speed_mps[i],
    })
}
