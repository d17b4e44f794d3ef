//! Running the model for a number of strides or steps, with the analytic foot for the amputee.
//!
//! Allocation happens here (the event list), never inside [`Model::step`].

use crate::foot::AnalyticFoot;
use crate::model::{EventKind, GaitEvent, InterfaceWrench, Model, ModelKind, Sample, StepError};
use crate::params::{ModelConfig, ParamError};

/// When a run stops (besides a fall).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopRule {
    /// After this many gait cycles, each from left midstance to the next left midstance.
    Strides(u32),
    /// After this many touch-downs (either leg).
    Steps(u32),
    /// After this many ticks.
    Ticks(u64),
}

/// One gait cycle: from a left midstance to the next (README, "How the paper's gaps are
/// resolved", item 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GaitCycle {
    /// Tick of the starting left midstance.
    pub start_tick: u64,
    /// Tick of the next left midstance.
    pub end_tick: u64,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// The fall criteria were met (the run stopped there).
    pub fell: bool,
    /// The state became non-finite (the run stopped there).
    pub diverged: Option<StepError>,
    /// Touch-downs walked.
    pub steps: u32,
    /// Every touch-down and take-off.
    pub events: Vec<GaitEvent>,
    /// Completed gait cycles.
    pub gait_cycles: Vec<GaitCycle>,
    /// Ticks stepped.
    pub ticks: u64,
    /// The model's time step, s.
    pub time_step_s: f64,
    /// Whether the stop rule was reached.
    pub completed: bool,
}

/// Detects left midstance: the CoM passes over the left foot point during left stance.
#[derive(Debug, Clone, Copy, Default)]
pub struct MidstanceDetector {
    last_x_minus_fp: Option<f64>,
}

impl MidstanceDetector {
    /// Feeds one sample; true when this sample is a left midstance (tick 0 of a run counts).
    pub fn update(&mut self, sample: &Sample) -> bool {
        if !sample.left.stance {
            self.last_x_minus_fp = None;
            return false;
        }
        let d = sample.com_m[0] - sample.left.foot_point_x_m;
        let hit = match self.last_x_minus_fp {
            None => d == 0.0 && sample.tick == 0,
            Some(prev) => prev < 0.0 && d >= 0.0,
        };
        self.last_x_minus_fp = Some(d);
        hit
    }
}

/// The bookkeeping of a run, shared by [`run`] and the HiL loop: events, steps, gait cycles
/// (left midstance to left midstance) and the stop rule.
#[derive(Debug, Clone)]
pub struct RunTracker {
    out: RunOutcome,
    stop: StopRule,
    midstance: MidstanceDetector,
    last_midstance: Option<u64>,
}

impl RunTracker {
    /// A tracker for a model stepping every `time_step_s`, until `stop`.
    pub fn new(stop: StopRule, time_step_s: f64) -> Self {
        Self {
            out: RunOutcome {
                fell: false,
                diverged: None,
                steps: 0,
                events: Vec::new(),
                gait_cycles: Vec::new(),
                ticks: 0,
                time_step_s,
                completed: false,
            },
            stop,
            midstance: MidstanceDetector::default(),
            last_midstance: None,
        }
    }

    /// Records one step (its sample, its events, and the model's tick after it); returns true
    /// when the stop rule is reached (the run is then `completed`).
    pub fn observe(
        &mut self,
        sample: &Sample,
        events: &[Option<GaitEvent>; 4],
        model_tick: u64,
    ) -> bool {
        let out = &mut self.out;
        for e in events.iter().flatten() {
            out.events.push(*e);
            if e.kind == EventKind::TouchDown {
                out.steps += 1;
            }
        }
        out.ticks = model_tick;
        if self.midstance.update(sample) {
            if let Some(start) = self.last_midstance {
                out.gait_cycles.push(GaitCycle {
                    start_tick: start,
                    end_tick: sample.tick,
                });
            }
            self.last_midstance = Some(sample.tick);
        }
        let done = match self.stop {
            StopRule::Strides(n) => out.gait_cycles.len() >= n as usize,
            StopRule::Steps(n) => out.steps >= n,
            StopRule::Ticks(n) => model_tick >= n,
        };
        if done {
            out.completed = true;
        }
        done
    }

    /// Marks the run as fallen.
    pub fn fell(&mut self) {
        self.out.fell = true;
    }

    /// Marks the run as diverged.
    pub fn diverged(&mut self, error: StepError) {
        self.out.diverged = Some(error);
    }

    /// What the run did so far.
    pub fn outcome(&self) -> &RunOutcome {
        &self.out
    }

    /// What the run did.
    pub fn finish(self) -> RunOutcome {
        self.out
    }
}

/// Runs a model (with the analytic foot for the amputee) until `stop`, a fall, divergence or
/// `max_ticks`. Every sample goes to `sink`. Refuses an amputee config for which explicit Euler
/// is unstable with the analytic foot ([`ModelConfig::check_analytic_foot_stability`]).
pub fn run(
    config: &ModelConfig,
    kind: ModelKind,
    stop: StopRule,
    max_ticks: u64,
    mut sink: impl FnMut(&Sample, &[Option<GaitEvent>; 4]),
) -> Result<RunOutcome, ParamError> {
    if kind == ModelKind::Amputee {
        config.check_analytic_foot_stability()?;
    }
    let mut model = Model::new(config, kind)?;
    let foot = AnalyticFoot::from_config(config);
    let mut tracker = RunTracker::new(stop, model.time_step_s());
    let mut sample = Sample::default();
    while model.tick() < max_ticks {
        let input = match kind {
            ModelKind::Vpp => InterfaceWrench::default(),
            ModelKind::Amputee => foot.wrench(&model.interface_command()),
        };
        let events = match model.step_into(&input, &mut sample) {
            Ok(r) => r,
            Err(e) => {
                tracker.diverged(e);
                break;
            }
        };
        sink(&sample, &events);
        if tracker.observe(&sample, &events, model.tick()) {
            break;
        }
        if model.has_fallen() {
            tracker.fell();
            break;
        }
    }
    Ok(tracker.finish())
}
