//! `hil-cli gait find --bench`: the periodic-gait finder ([`vpp_model::periodic::find_on`]) on
//! the HiL's own return map, the virtual bench in the loop ([`run_hil`]: lockstep, in this
//! process, deterministic) instead of the numerical twin.
//!
//! **The HiL's own cycle.** One evaluation is one HiL run of the run config with the model's
//! start state and parameters set, for `strides` (at least 2) gait cycles; the map is taken
//! between the run's last two left midstances (interpolated to `x = x_FP,L` with
//! [`SectionDetector`]). The first stride is the lead-in: it starts from the bench's start (the
//! approach to the model's start pose, the settle and the tare, the right foot held in the air
//! at the start pose) and its first landing comes from there rather than from a swing; from the
//! first left midstance on, every stride is one of the HiL's own (its right leg took off and
//! swung on the bench). The search's unknowns are the config's start state (the lead-in) and
//! the freed parameters; its residual is the last stride's section state minus the one before,
//! so the config it writes walks on the HiL's cycle from the first left midstance on. The
//! map's Jacobian is the end's over the beginning's (`J_end J_begin^-1`, both fitted on the
//! same runs), its eigenvalues the cycle's stride-to-stride stability.
//!
//! The tick-locked stage of the twin's finder does not apply: the bench's rapier scene, its
//! drives and the sensor noise are not a discrete map whose events stay on their ticks, so the
//! averaged stage's residual is the result (at the level of the HiL's own stride-to-stride
//! jumps).

use transfer::SupervisorState;
use vpp_model::periodic::{
    find_on, section_state, FindError, FinderSettings, FixedPoint, FreeParameter, MapStart,
    MapStride, Progress, ReturnMap, SectionDetector, SectionState, Stride, StrideError,
};
use vpp_model::sim::StopRule;
use vpp_model::{ModelConfig, ModelKind};

use crate::run::{end_text, run_hil};
use crate::run_config::RunConfig;

/// HiL strides per evaluation by default: the lead-in and one of the HiL's own.
pub const DEFAULT_STRIDES: u32 = 2;

/// The finder's settings on the bench. Each evaluation is a HiL run (~1.5 s of wall time for
/// two strides), and the HiL's map scatters by ~1e-3 (Froude units) from run to run (sensor
/// noise, contact debounce and hysteresis, events moving by a tick): the slope fit spans
/// +-1e-2 with two points each side (five with the point itself; a slope error of ~0.06 for
/// that scatter, where +-2e-3 with three points gave ~0.5 and eigenvalues of no meaning),
/// stage 1 stops after 8 iterations, and the stabiliser's gain is chosen from five evenly
/// spaced gains (each a Jacobian of the map) without the golden-section refinement.
pub fn bench_settings() -> FinderSettings {
    FinderSettings {
        max_iterations: 8,
        slope_step: 1e-2,
        slope_points: 2,
        gain_points: 4,
        gain_refinements: 0,
        ..FinderSettings::default()
    }
}

/// What the bench map reports after each batch of HiL runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchProgress {
    /// HiL runs so far.
    pub runs: usize,
    /// Runs in this batch.
    pub batch: usize,
    /// Runs of this batch that walked the strides the map needs.
    pub walked: usize,
}

/// The HiL's return map: [`bench_stride`] of the run config with each model config, `jobs`
/// runs at once (threads; each run is deterministic, so the results do not depend on it).
pub struct BenchMap<'a, F: FnMut(&BenchProgress)> {
    run: &'a RunConfig,
    strides: u32,
    jobs: usize,
    runs: usize,
    progress: F,
}

impl<'a, F: FnMut(&BenchProgress)> BenchMap<'a, F> {
    /// The map of `run` (its platform, bench, foot and transfer; the model is the finder's) over
    /// `strides` HiL strides per run, `jobs` runs at once, `progress` told after each batch.
    pub fn new(run: &'a RunConfig, strides: u32, jobs: usize, progress: F) -> Self {
        BenchMap {
            run,
            strides: strides.max(2),
            jobs: jobs.max(1),
            runs: 0,
            progress,
        }
    }
}

impl<F: FnMut(&BenchProgress)> ReturnMap for BenchMap<'_, F> {
    fn strides(&mut self, configs: &[ModelConfig]) -> Vec<Result<MapStride, StrideError>> {
        let (run, n) = (self.run, self.strides);
        let out: Vec<Result<MapStride, StrideError>> = if self.jobs == 1 || configs.len() < 2 {
            configs.iter().map(|c| bench_stride(run, c, n)).collect()
        } else {
            let chunk = configs.len().div_ceil(self.jobs);
            std::thread::scope(|s| {
                let handles: Vec<_> = configs
                    .chunks(chunk)
                    .map(|part| {
                        s.spawn(move || {
                            part.iter()
                                .map(|c| bench_stride(run, c, n))
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                handles
                    .into_iter()
                    .flat_map(|h| h.join().expect("a HiL run of the gait search panicked"))
                    .collect()
            })
        };
        self.runs += configs.len();
        (self.progress)(&BenchProgress {
            runs: self.runs,
            batch: configs.len(),
            walked: out.iter().filter(|r| r.is_ok()).count(),
        });
        out
    }

    fn tick_locked(&self) -> bool {
        false
    }
}

/// A left midstance met in a HiL run.
#[derive(Debug, Clone, Copy)]
struct Midstance {
    section: SectionState,
    tick_state: SectionState,
    offset_m: f64,
    tick: u64,
    upper_leg: (f64, f64),
    /// The forward speed at the right midstance since the previous left midstance.
    right_mid_mps: Option<f64>,
}

/// One evaluation of the HiL's map: `run` with the model `model`, `strides` HiL strides (at
/// least 2); the stride between the last two left midstances and where it began. An error
/// names how far the HiL walked and what ended it.
pub fn bench_stride(
    run: &RunConfig,
    model: &ModelConfig,
    strides: u32,
) -> Result<MapStride, StrideError> {
    let need = strides.max(2) as usize;
    let mut config = run.clone();
    config.model = model.clone();
    config
        .transfer
        .validate_with(&config.platform.legs, model.leg.min_swing_time_s)?;
    let mut left = SectionDetector::default();
    let mut right_prev: Option<(f64, f64)> = None;
    let mut right_mid = None;
    let mut hits: Vec<Midstance> = Vec::new();
    let report = run_hil(&config, StopRule::Strides(need as u32), |t| {
        let s = t.sample;
        let vx = s.com_velocity_mps[0];
        let right = s.right.stance.then(|| s.com_m[0] - s.right.foot_point_x_m);
        if let (Some((prev, prev_vx)), Some(d)) = (right_prev, right) {
            if prev < 0.0 && d >= 0.0 {
                right_mid = Some(prev_vx + (-prev / (d - prev)) * (vx - prev_vx));
            }
        }
        right_prev = right.map(|d| (d, vx));
        if let Some(section) = left.update(s) {
            hits.push(Midstance {
                section,
                tick_state: section_state(s),
                offset_m: s.com_m[0] - s.left.foot_point_x_m,
                tick: s.tick,
                upper_leg: (s.upper_length_m, s.upper_rate_mps),
                right_mid_mps: right_mid.take(),
            });
        }
    })
    .map_err(|e| StrideError::Ended {
        why: format!("the HiL run cannot start: {e}"),
    })?;
    if hits.len() < need {
        let o = &report.sim.outcome;
        let end = if o.fell {
            "the model fell".to_string()
        } else if let Some(e) = &o.diverged {
            format!("the model diverged: {e}")
        } else {
            end_text(&report.hil.supervisor, o.completed)
        };
        return Err(StrideError::Ended {
            why: format!(
                "the HiL walked {} of the {need} strides the map needs (foot {}): {end}",
                hits.len(),
                config.foot.name
            ),
        });
    }
    if !matches!(
        report.hil.supervisor,
        SupervisorState::Safe { reason: None, .. }
    ) {
        return Err(StrideError::Ended {
            why: format!(
                "the HiL run ended {}",
                end_text(&report.hil.supervisor, report.sim.outcome.completed)
            ),
        });
    }
    let (a, b) = (hits[need - 2], hits[need - 1]);
    Ok(MapStride {
        from: Some(MapStart {
            section: a.section,
            upper_leg: a.upper_leg,
        }),
        stride: Stride {
            section: b.section,
            tick_state: b.tick_state,
            tick_offset_m: b.offset_m,
            ticks: b.tick - a.tick,
            right_midstance_speed_mps: b.right_mid_mps,
            upper_leg: b.upper_leg,
        },
    })
}

/// [`vpp_model::periodic::find`] on the HiL's map of `run` (the search starts from its model's
/// start state and parameters; `free` as there): `strides` HiL strides per evaluation, `jobs`
/// runs at once; `progress` as the twin's, `bench` after each batch of runs.
pub fn find_on_bench(
    run: &RunConfig,
    free: &[FreeParameter],
    settings: &FinderSettings,
    strides: u32,
    jobs: usize,
    progress: impl FnMut(&Progress),
    bench: impl FnMut(&BenchProgress),
) -> Result<FixedPoint, FindError> {
    let mut map = BenchMap::new(run, strides, jobs, bench);
    find_on(
        &mut map,
        &run.model,
        ModelKind::Amputee,
        free,
        settings,
        progress,
    )
}
