//! `hil-cli run`: the paper's HiL test, the amputee model coupled with the virtual bench
//! through the transfer system ([`transfer::HilLoop`]).

use serde::Serialize;
use std::fmt::Write as _;
use transfer::{
    FootGeometry, HilError, HilLoop, HilOutcome, HilSetup, HilTick, LimiterCounts, PartTimes,
    SupervisorState,
};
use virtual_bench::VirtualBench;
use vpp_model::metrics::GaitMetrics;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

use crate::cycles::{first_window, Cycles};
use crate::run_config::RunConfig;
use crate::sim::{SimReport, MAX_MODEL_TIME_S};

/// Why a run could not happen.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The bench config was refused.
    #[error("bench: {0}")]
    Bench(#[from] virtual_bench::ConfigError),
    /// The loop could not be built or started.
    #[error(transparent)]
    Hil(#[from] HilError),
    /// Writing the CSV trace failed.
    #[error("cannot write the CSV trace: {0}")]
    Csv(#[from] std::io::Error),
    /// The thread of the gait metrics could not start.
    #[error("cannot start the gait metrics' thread: {0}")]
    Thread(std::io::Error),
}

/// Everything a HiL run produced.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The model side, in the `sim` report's shape (events, gait cycles, metrics).
    pub sim: SimReport,
    /// Metrics of every complete gait cycle.
    pub per_stride: Vec<GaitMetrics>,
    /// The loop's outcome: supervisor, limiter counts, start and park.
    pub hil: HilOutcome,
    /// The foot's name.
    pub foot: String,
    /// The model's body weight, N.
    pub body_weight_n: f64,
}

/// The summary of a HiL run beyond the `sim` schema.
#[derive(Debug, Serialize)]
struct HilSummary<'a> {
    foot: &'a str,
    supervisor: SupervisorState,
    safety_stop: bool,
    limiter: LimiterCounts,
    limiter_per_stride: &'a [LimiterCounts],
    metrics_per_stride: &'a [GaitMetrics],
    start_ticks: u64,
    park_ticks: u64,
    tare_bias: [f64; 6],
    max_tracking_error_m: f64,
    max_interface_force_n: f64,
    estimated_delay_s: Option<f64>,
}

impl RunReport {
    /// True if the supervisor stopped the run for a safety reason (not a normal end or a fall),
    /// or could not park.
    pub fn safety_stop(&self) -> bool {
        match self.hil.supervisor {
            SupervisorState::Safe { reason, .. } => {
                !matches!(reason, None | Some(transfer::StopReason::ModelFell))
            }
            _ => true,
        }
    }

    /// The summary JSON: the `sim` schema plus `hil`.
    pub fn summary_json(&self) -> serde_json::Value {
        let mut v = self.sim.summary_json();
        v["hil"] = serde_json::to_value(HilSummary {
            foot: &self.foot,
            supervisor: self.hil.supervisor,
            safety_stop: self.safety_stop(),
            limiter: self.hil.limiter,
            limiter_per_stride: &self.hil.limiter_per_stride,
            metrics_per_stride: &self.per_stride,
            start_ticks: self.hil.start_ticks,
            park_ticks: self.hil.park_ticks,
            tare_bias: self.hil.tare_bias,
            max_tracking_error_m: self.hil.max_tracking_error_m,
            max_interface_force_n: self.hil.max_interface_force_n,
            estimated_delay_s: self.hil.estimated_delay_s,
        })
        .expect("the summary serialises");
        v
    }
}

/// The sole geometry and stiffness of a bench foot, as the transfer system knows it.
pub fn foot_geometry(foot: &virtual_bench::FootConfig) -> FootGeometry {
    let [heel_length_m, forefoot_length_m] = foot.sole_lengths_m();
    let sprung = foot.springs().is_some() || foot.axial.is_some();
    FootGeometry {
        heel_length_m,
        forefoot_length_m,
        height_m: foot.height_m,
        axial_stiffness_n_per_m: sprung.then(|| foot.flat_stiffness_n_per_m()),
    }
}

/// The HiL loop of `config` on a virtual bench, which `wrap` may wrap (e.g. a test's fault
/// injector), not yet started.
pub fn hil_loop<B: transfer::Bench>(
    config: &RunConfig,
    wrap: impl FnOnce(VirtualBench) -> B,
) -> Result<HilLoop<B>, RunError> {
    let bench = VirtualBench::new(&config.platform, &config.bench, &config.foot)?;
    Ok(HilLoop::new(&hil_setup(config)?, wrap(bench))?)
}

/// What the HiL loop of `config` is built from: its configs, the virtual bench's mounting and
/// the foot's sole.
pub fn hil_setup(config: &RunConfig) -> Result<HilSetup<'_>, RunError> {
    Ok(HilSetup {
        model: &config.model,
        transfer: &config.transfer,
        platform: &config.platform,
        mounting: virtual_bench::mounting(&config.platform, &config.bench, &config.foot)?,
        foot: foot_geometry(&config.foot),
    })
}

/// Runs the HiL test of `config` until `stop`; every model tick goes to `sink`.
pub fn run_hil(
    config: &RunConfig,
    stop: StopRule,
    sink: impl FnMut(&HilTick),
) -> Result<RunReport, RunError> {
    run_hil_profiled(config, stop, false, sink).map(|(r, _)| r)
}

/// [`run_hil`], with the wall time of the run phase's loop (not the start, the park or the
/// sink) measured per part when `profile` is set.
pub fn run_hil_profiled(
    config: &RunConfig,
    stop: StopRule,
    profile: bool,
    sink: impl FnMut(&HilTick),
) -> Result<(RunReport, PartTimes), RunError> {
    let hil = hil_loop(config, |b| b)?;
    run_hil_on(config, hil, stop, profile, sink, |_| None)
}

/// Starts `hil` (any bench, any numerical model: in this process or proxies of others) and
/// runs it until `stop`; every model tick goes to `sink`, `interlock` is asked every base tick
/// ([`HilLoop::run_with`]).
pub fn run_hil_on<B: transfer::Bench, M: transfer::NumericalModel>(
    config: &RunConfig,
    mut hil: HilLoop<B, M>,
    stop: StopRule,
    profile: bool,
    mut sink: impl FnMut(&HilTick),
    interlock: impl FnMut(u64) -> Option<transfer::StopReason>,
) -> Result<(RunReport, PartTimes), RunError> {
    let max_ticks = (MAX_MODEL_TIME_S / config.model.integration.time_step_s).ceil() as u64;
    let bw = config.model.body.mass_kg * config.model.body.gravity_mps2;
    // Memory bounded on long runs: only the current gait cycle's samples (from its left
    // midstance on) are kept, and the first cycle's for the first-cycle metrics; each cycle's
    // metrics are computed when it ends, on a worker (the same left-midstance detection as the
    // run's). Its buffers are allocated here, before the start: none on the loop.
    let mut cycles =
        Cycles::new(config.model.integration.time_step_s, bw).map_err(RunError::Thread)?;
    hil.start()?;
    hil.platform_mut().set_profiling(profile);
    let outcome = hil.run_with(
        stop,
        max_ticks,
        |t| {
            cycles.push(t.sample);
            sink(t);
        },
        interlock,
    );
    let times = outcome.part_times;
    let (mut all_strides, first) = cycles.finish(first_window(&outcome.model));
    // The run's own gait cycles are the ones counted (a stop rule met mid-tick ends the run).
    all_strides.truncate(outcome.model.gait_cycles.len());
    let per_stride: Vec<GaitMetrics> = all_strides.iter().flatten().cloned().collect();
    let metrics = crate::sim::first_cycle_metrics(&outcome.model, |_, _| {
        first.expect("the first gait cycle's metrics")
    });
    Ok((
        RunReport {
            sim: SimReport {
                kind: ModelKind::Amputee,
                outcome: outcome.model.clone(),
                metrics,
                per_stride: all_strides,
            },
            per_stride,
            hil: outcome,
            foot: config.foot.name.clone(),
            body_weight_n: bw,
        },
        times,
    ))
}

/// The paper's values (Section 4), for the comparison table; `None` where it gives none.
fn paper_row(key: &str) -> &'static str {
    match key {
        "gait cycle [s]" => "0.67",
        "stance R [%]" => "85",
        "single support R [%]" => "17",
        "CoM oscillation [m]" => "0.04",
        "speed start [m/s]" => "0.98",
        "speed end [m/s]" => "0.78",
        "GRF_y peaks [% BW]" => "~110, ~110",
        "GRF_x min [N]" => "< 0",
        "GRF_x max [N]" => "~50 (abs max)",
        "hip torque R 1st/2nd half" => "+ / -",
        "damper energy [%]" => "~5",
        "trunk pitch change [rad]" => "< 0 (backwards)",
        _ => "",
    }
}

/// The rows of the metrics table: label with unit, formatted value.
pub fn metric_rows(m: &GaitMetrics) -> Vec<(&'static str, String)> {
    let peaks: Vec<String> = m
        .grf_right_y_peaks_bw
        .iter()
        .map(|p| format!("{p:.0}"))
        .collect();
    vec![
        ("gait cycle [s]", format!("{:.3}", m.gait_cycle_s)),
        ("stance R [%]", format!("{:.1}", m.stance_right_pct)),
        ("stance L [%]", format!("{:.1}", m.stance_left_pct)),
        (
            "single support R [%]",
            format!("{:.1}", m.single_support_right_pct),
        ),
        ("double support [%]", format!("{:.1}", m.double_support_pct)),
        ("CoM oscillation [m]", format!("{:.4}", m.com_oscillation_m)),
        ("speed start [m/s]", format!("{:.3}", m.speed_start_mps)),
        ("speed end [m/s]", format!("{:.3}", m.speed_end_mps)),
        ("GRF_y peaks [% BW]", peaks.join(", ")),
        ("GRF_y m-shape", m.grf_right_y_m_shape.to_string()),
        ("GRF_x min [N]", format!("{:.1}", m.grf_right_x_min_n)),
        ("GRF_x max [N]", format!("{:.1}", m.grf_right_x_max_n)),
        (
            "hip torque R 1st/2nd half",
            format!(
                "{:+} / {:+}",
                m.hip_torque_right_first_half_sign, m.hip_torque_right_second_half_sign
            ),
        ),
        ("damper energy [%]", format!("{:.2}", m.damper_energy_pct)),
        (
            "trunk pitch change [rad]",
            format!("{:+.4}", m.trunk_pitch_change_rad),
        ),
    ]
}

/// The closing table: each gait metric of the HiL run, of the numerical twin and the paper's.
pub fn comparison_table(hil: &RunReport, twin: &SimReport) -> String {
    let mut s = String::new();
    let h = hil.sim.metrics.as_ref().ok().map(metric_rows);
    let t = twin.metrics.as_ref().ok().map(metric_rows);
    let keys: Vec<&str> = h
        .as_ref()
        .or(t.as_ref())
        .map(|r| r.iter().map(|(k, _)| *k).collect())
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "{:<27} {:>14} {:>14} {:>16}",
        "first gait cycle",
        format!("HiL ({})", hil.foot),
        "twin (sim)",
        "paper (HiL)"
    );
    for (i, k) in keys.iter().enumerate() {
        let cell = |r: &Option<Vec<(&str, String)>>| {
            r.as_ref().map_or("-".to_string(), |r| r[i].1.clone())
        };
        let _ = writeln!(
            s,
            "{:<27} {:>14} {:>14} {:>16}",
            k,
            cell(&h),
            cell(&t),
            paper_row(k)
        );
    }
    s
}

/// How the run ended, as the summary prints it (`completed`: the stop rule was met).
pub fn end_text(supervisor: &SupervisorState, completed: bool) -> String {
    match *supervisor {
        SupervisorState::Safe { reason: None, .. } if completed => "completed, parked".to_string(),
        SupervisorState::Safe { reason: None, .. } => {
            "stopped at the time limit, parked".to_string()
        }
        SupervisorState::Safe {
            reason: Some(why),
            tick,
            ..
        } => format!("STOPPED at bench tick {tick}: {why}; parked"),
        SupervisorState::ParkFailed { reason, tick } => format!(
            "STOPPED at bench tick {tick}: {}; PARK FAILED",
            reason.map_or("end of run".to_string(), |r| r.to_string())
        ),
        other => format!("{other:?}"),
    }
}

/// A short human summary of the run (before the table).
pub fn human_summary(r: &RunReport) -> String {
    let o = &r.sim.outcome;
    let dt = o.time_step_s;
    let mut s = format!(
        "HiL run, foot {}: {} steps in {:.3} s of model time, {} gait cycle(s); {}\n",
        r.foot,
        o.steps,
        o.ticks as f64 * dt,
        o.gait_cycles.len(),
        end_text(&r.hil.supervisor, o.completed)
    );
    let l = &r.hil.limiter;
    let _ = writeln!(
        s,
        "limiter: {} control ticks, {} unchanged, {} limited, {} held; active leg-ticks: stroke {}, speed {}, accel {}, braking {}; max deviation {:.2} mm / {:.4} rad",
        l.control_ticks, l.unchanged, l.limited, l.held, l.stroke_leg_ticks, l.speed_leg_ticks,
        l.accel_leg_ticks, l.target_leg_ticks, l.max_pose_deviation_m * 1e3, l.max_rotation_deviation_rad
    );
    let _ = writeln!(
        s,
        "max tracking error {:.3} mm; max interface force {:.1} N ({:.0} % BW)",
        r.hil.max_tracking_error_m * 1e3,
        r.hil.max_interface_force_n,
        100.0 * r.hil.max_interface_force_n / r.body_weight_n,
    );
    if r.sim.per_stride.len() > 1 {
        s.push_str(&crate::sim::per_stride_table(&r.sim.per_stride));
        s.push_str(&variability_text(&r.per_stride));
    }
    s
}

/// Mean and sample standard deviation of `v` (`None` for fewer than two values).
pub fn mean_sd(v: &[f64]) -> Option<(f64, f64)> {
    if v.len() < 2 {
        return None;
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    Some((m, var.sqrt()))
}

/// The strides walked and the stride-to-stride variability over the strides after the first
/// two (mean +- sd): gait cycle, right stance, CoM oscillation, each GRF_y peak, trunk pitch
/// change per stride.
pub fn variability_text(per_stride: &[GaitMetrics]) -> String {
    let mut s = format!("strides walked: {}", per_stride.len());
    let rest = per_stride.get(2..).unwrap_or(&[]);
    let stat = |f: &dyn Fn(&GaitMetrics) -> Option<f64>| {
        mean_sd(&rest.iter().filter_map(f).collect::<Vec<_>>())
    };
    let Some((gc, gc_sd)) = stat(&|m| Some(m.gait_cycle_s)) else {
        s.push('\n');
        return s;
    };
    let _ = write!(
        s,
        "; after the first two ({} strides, mean +- sd): gait cycle {gc:.4} +- {gc_sd:.4} s \
         ({:.2} %)",
        rest.len(),
        100.0 * gc_sd / gc
    );
    if let Some((m, sd)) = stat(&|m| Some(m.stance_right_pct)) {
        let _ = write!(s, ", stance R {m:.1} +- {sd:.1} %");
    }
    if let Some((m, sd)) = stat(&|m| Some(m.com_oscillation_m)) {
        let _ = write!(s, ", CoM oscillation {m:.4} +- {sd:.4} m");
    }
    for k in 0..2 {
        if let Some((m, sd)) = stat(&|m| m.grf_right_y_peaks_bw.get(k).copied()) {
            let _ = write!(s, ", GRF_y peak {} {m:.1} +- {sd:.1} % BW", k + 1);
        }
    }
    if let Some((m, sd)) = stat(&|m| Some(m.trunk_pitch_change_rad)) {
        let _ = write!(s, ", trunk pitch change {m:+.4} +- {sd:.4} rad per stride");
    }
    s.push('\n');
    s
}
