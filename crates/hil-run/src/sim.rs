//! `hil-cli sim`: the walking model alone (VPP, or the amputee with the analytic foot).

use crate::config::SimConfig;
use crate::cycles::{first_window, Cycles};
use crate::trace;
use serde::Serialize;
use std::io::Write;
use vpp_model::metrics::{GaitMetrics, MetricsError};
use vpp_model::sim::{run, RunOutcome, StopRule};
use vpp_model::{EventKind, GaitEvent, Leg, ModelKind, ParamError, Sample};

/// Upper bound on a simulation's length, s of model time (a safety net, not a stop rule).
pub const MAX_MODEL_TIME_S: f64 = 600.0;

/// Why a run has no gait metrics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsMissing {
    /// The run ended before the next left midstance.
    #[error("no complete gait cycle (the run ended before the next left midstance)")]
    NoCompleteCycle,
    /// The right leg never touched down.
    #[error("no complete gait cycle: the right leg never touched down")]
    NoRightTouchDown,
    /// The samples do not allow the metrics.
    #[error(transparent)]
    Metrics(#[from] MetricsError),
}

/// The metrics of a run's first gait cycle, computed by `metrics_of(start_tick, end_tick)`, or
/// why there are none.
pub fn first_cycle_metrics(
    outcome: &RunOutcome,
    metrics_of: impl FnOnce(u64, u64) -> Result<GaitMetrics, MetricsError>,
) -> Result<GaitMetrics, MetricsMissing> {
    match outcome.gait_cycles.first() {
        None if outcome.events.iter().any(|e| e.leg == Leg::Right) => {
            Err(MetricsMissing::NoCompleteCycle)
        }
        None => Err(MetricsMissing::NoRightTouchDown),
        Some(c) => Ok(metrics_of(c.start_tick, c.end_tick)?),
    }
}

/// The summary JSON of a simulation (`--summary-json`); a HiL run adds `hil`.
#[derive(Debug, Serialize)]
struct SimSummary<'a> {
    model: ModelKind,
    fell: bool,
    diverged: Option<String>,
    completed: bool,
    steps: u32,
    ticks: u64,
    time_step_s: f64,
    duration_s: f64,
    events: Vec<EventSummary>,
    gait_cycles: Vec<CycleSummary>,
    metrics: Option<&'a GaitMetrics>,
    metrics_missing: Option<String>,
    /// One entry per complete gait cycle, in order (null where the metrics cannot be
    /// computed, e.g. no right stance in the cycle).
    metrics_per_stride: &'a [Option<GaitMetrics>],
}

/// A gait event in the summary.
#[derive(Debug, Serialize)]
struct EventSummary {
    t_s: f64,
    tick: u64,
    kind: EventKind,
    leg: Leg,
}

impl EventSummary {
    fn new(e: &GaitEvent, dt: f64) -> Self {
        EventSummary {
            t_s: e.tick as f64 * dt,
            tick: e.tick,
            kind: e.kind,
            leg: e.leg,
        }
    }
}

/// A gait cycle in the summary, s.
#[derive(Debug, Serialize)]
struct CycleSummary {
    start_s: f64,
    end_s: f64,
}

/// Everything a simulation produced (the trace itself goes to the caller's CSV writer).
#[derive(Debug, Clone)]
pub struct SimReport {
    /// Which model ran.
    pub kind: ModelKind,
    /// Events, fall, gait cycles.
    pub outcome: RunOutcome,
    /// Metrics of the first complete gait cycle, or why there are none.
    pub metrics: Result<GaitMetrics, MetricsMissing>,
    /// Metrics of every complete gait cycle, in order (None where they cannot be computed).
    pub per_stride: Vec<Option<GaitMetrics>>,
}

/// Why a simulation could not run or its trace could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The config cannot be simulated (e.g. explicit Euler unstable with the analytic foot).
    #[error("config: {0}")]
    Config(#[from] ParamError),
    /// Writing the CSV trace failed.
    #[error("cannot write the CSV trace: {0}")]
    Csv(#[from] std::io::Error),
    /// The thread of the gait metrics could not start.
    #[error("cannot start the gait metrics' thread: {0}")]
    Thread(std::io::Error),
}

/// Runs the model of `config` until `stop`. Every sample is written to `csv` as it is
/// produced (nothing but the current gait cycle is kept in memory, for its metrics).
pub fn simulate(
    config: &SimConfig,
    kind: ModelKind,
    stop: StopRule,
    csv: Option<&mut dyn Write>,
) -> Result<SimReport, SimError> {
    simulate_with(config, kind, stop, csv, |_, _| {})
}

/// [`simulate`], with every sample and its events also handed to `tap` (the recorder).
pub fn simulate_with(
    config: &SimConfig,
    kind: ModelKind,
    stop: StopRule,
    mut csv: Option<&mut dyn Write>,
    mut tap: impl FnMut(&Sample, &[Option<GaitEvent>; 4]),
) -> Result<SimReport, SimError> {
    let m = &config.model;
    let max_ticks = (MAX_MODEL_TIME_S / m.integration.time_step_s).ceil() as u64;
    if let Some(w) = csv.as_mut() {
        trace::write_header(w)?;
    }
    let bw = m.body.mass_kg * m.body.gravity_mps2;
    // The samples of the current gait cycle (from its left midstance on), the first cycle's
    // kept for the first-cycle metrics; each cycle's metrics computed on a worker.
    let mut cycles = Cycles::new(m.integration.time_step_s, bw).map_err(SimError::Thread)?;
    let mut write_error: Option<std::io::Error> = None;
    let outcome = run(m, kind, stop, max_ticks, |s, e| {
        tap(s, e);
        cycles.push(s);
        if let (Some(w), None) = (csv.as_mut(), write_error.as_ref()) {
            if let Err(err) = trace::write_row(w, s, e) {
                write_error = Some(err);
            }
        }
    })?;
    let (per_stride, first) = cycles.finish(first_window(&outcome));
    if let Some(err) = write_error {
        return Err(SimError::Csv(err));
    }
    let metrics = first_cycle_metrics(&outcome, |_, _| {
        first.expect("the first gait cycle's metrics")
    });
    Ok(SimReport {
        kind,
        outcome,
        metrics,
        per_stride,
    })
}

impl SimReport {
    /// The summary as JSON.
    pub fn summary_json(&self) -> serde_json::Value {
        let o = &self.outcome;
        let dt = o.time_step_s;
        let summary = SimSummary {
            model: self.kind,
            fell: o.fell,
            diverged: o.diverged.as_ref().map(|e| e.to_string()),
            completed: o.completed,
            steps: o.steps,
            ticks: o.ticks,
            time_step_s: dt,
            duration_s: o.ticks as f64 * dt,
            events: o.events.iter().map(|e| EventSummary::new(e, dt)).collect(),
            gait_cycles: o
                .gait_cycles
                .iter()
                .map(|c| CycleSummary {
                    start_s: c.start_tick as f64 * dt,
                    end_s: c.end_tick as f64 * dt,
                })
                .collect(),
            metrics: self.metrics.as_ref().ok(),
            metrics_missing: self.metrics.as_ref().err().map(|e| e.to_string()),
            metrics_per_stride: &self.per_stride,
        };
        serde_json::to_value(summary).expect("the summary serialises")
    }

    /// A short human summary.
    pub fn human_summary(&self) -> String {
        let o = &self.outcome;
        let dt = o.time_step_s;
        let mut s = format!(
            "{} model: {} steps in {:.3} s, {} gait cycle(s); {}\n",
            match self.kind {
                ModelKind::Vpp => "VPP",
                ModelKind::Amputee => "amputee (analytic foot)",
            },
            o.steps,
            o.ticks as f64 * dt,
            o.gait_cycles.len(),
            if let Some(d) = &o.diverged {
                format!("DIVERGED: {d}")
            } else if o.fell {
                "FELL".to_string()
            } else if o.completed {
                "did not fall".to_string()
            } else {
                "stopped at the time limit".to_string()
            }
        );
        match &self.metrics {
            Err(why) => s.push_str(&format!("no gait metrics: {why}\n")),
            Ok(m) => {
                s.push_str(&format!(
                    "first gait cycle: {:.3} s; stance R {:.1} % L {:.1} %; single support R {:.1} %; double support {:.1} %\n",
                    m.gait_cycle_s, m.stance_right_pct, m.stance_left_pct, m.single_support_right_pct, m.double_support_pct
                ));
                s.push_str(&format!(
                    "CoM oscillation {:.4} m; speed {:.3} -> {:.3} m/s (mean {:.3}); trunk pitch change {:+.4} rad\n",
                    m.com_oscillation_m, m.speed_start_mps, m.speed_end_mps, m.speed_mean_mps, m.trunk_pitch_change_rad
                ));
                let peaks: Vec<String> = m
                    .grf_right_y_peaks_bw
                    .iter()
                    .map(|p| format!("{p:.0} %"))
                    .collect();
                s.push_str(&format!(
                    "right GRF_y peaks [{}] BW, m-shape {}; GRF_x {:.1} .. {:.1} N, sign change {}\n",
                    peaks.join(", "), m.grf_right_y_m_shape, m.grf_right_x_min_n, m.grf_right_x_max_n, m.grf_right_x_sign_change
                ));
                s.push_str(&format!(
                    "right hip torque sign: first half {:+}, second half {:+}; damper energy {:.2} % of the system energy\n",
                    m.hip_torque_right_first_half_sign, m.hip_torque_right_second_half_sign, m.damper_energy_pct
                ));
            }
        }
        if self.per_stride.len() > 1 {
            s.push_str(&per_stride_table(&self.per_stride));
        }
        s
    }
}

/// The gait metrics of every stride, one line each.
pub fn per_stride_table(per_stride: &[Option<GaitMetrics>]) -> String {
    let mut s = String::from(
        "stride  GC [s]  stance R [%]  single R [%]  double [%]  CoM osc [m]  speed start -> end [m/s]  GRF_y peaks [% BW]  GRF_x [N]       damper [%]  pitch change [rad]\n",
    );
    for (k, m) in per_stride.iter().enumerate() {
        let Some(m) = m else {
            s.push_str(&format!(
                "{:>6}  (no metrics: no right stance in the cycle)\n",
                k + 1
            ));
            continue;
        };
        let peaks: Vec<String> = m
            .grf_right_y_peaks_bw
            .iter()
            .map(|p| format!("{p:.0}"))
            .collect();
        s.push_str(&format!(
            "{:>6}  {:>6.3}  {:>12.1}  {:>12.1}  {:>10.1}  {:>11.4}  {:>10.3} -> {:<11.3}  {:<18}  {:>6.1} .. {:<6.1}  {:>10.2}  {:>+18.4}\n",
            k + 1,
            m.gait_cycle_s,
            m.stance_right_pct,
            m.single_support_right_pct,
            m.double_support_pct,
            m.com_oscillation_m,
            m.speed_start_mps,
            m.speed_end_mps,
            peaks.join(", "),
            m.grf_right_x_min_n,
            m.grf_right_x_max_n,
            m.damper_energy_pct,
            m.trunk_pitch_change_rad,
        ));
    }
    s
}
