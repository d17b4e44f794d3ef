//! The one loop over a [`Bench`]: the leg controller (stewart's [`PlatformController`]: QP
//! limiter, inverse kinematics, leg loops) every `ticks_per_control` base ticks, the bench every
//! base tick. Every test, example and run that drives a bench goes through it.

use stewart::{LegMeasurement, PlatformController, PlatformTick, Pose, LEGS};

use crate::bench::{Bench, BenchError, LegCommands, SensorFrame};

/// A bench and its platform controller, scheduled on the base tick.
pub struct PlatformLoop<B: Bench> {
    bench: B,
    controller: PlatformController,
    ticks_per_control: u64,
    tick: u64,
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
        }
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
        let control = if self.is_control_tick() {
            let measured = measured_legs(&self.bench.read_frame());
            let tick = self.controller.tick(&desired(), &measured);
            let force_n = tick.leg_commands.map(|c| c.force_n);
            self.bench.apply_leg_commands(&LegCommands { force_n })?;
            Some(tick)
        } else {
            None
        };
        self.bench.step()?;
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
