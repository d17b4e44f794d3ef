//! `hil-cli bench`: the HiL stride's wall time against the simulated time, and the share of each
//! part per tick (model, controller with the QP limiter, bench, the rest), with each fidelity
//! of the bench and the limiter's QP solver as configured and clarabel alone (the cost before
//! the active-set step) side by side in one run.

use serde::Serialize;
use transfer::PartTimes;
use vpp_model::sim::StopRule;

use hil_run::run::{run_hil_profiled, RunError};
use hil_run::run_config::RunConfig;
use stewart::QpSolver;
use virtual_bench::config::Fidelity;

/// What one benchmark run measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// The bench's fidelity (`physics.fidelity`).
    pub fidelity: Fidelity,
    /// The limiter's QP solver (`limiter.qp_solver`).
    pub qp_solver: QpSolver,
    /// The foot.
    pub foot: String,
    /// Base ticks of the run phase.
    pub ticks: u64,
    /// Simulated time of the run phase, s.
    pub simulated_s: f64,
    /// Wall time per part.
    pub times: PartTimes,
    /// Simulated time over the loop's wall time (> 1: faster than real time).
    pub real_time_factor: f64,
    /// The loop's own cost over the bench's physics: (control + rest) / bench.
    pub control_and_rest_over_bench: f64,
}

/// The stride with each fidelity of the bench, side by side in one run.
#[derive(Debug, Clone, Serialize)]
pub struct StrideBench {
    /// The config's own fidelity (what `hil-cli run` uses).
    pub configured: Fidelity,
    /// The config's own QP solver.
    pub configured_qp_solver: QpSolver,
    /// Runs of each variant, alternating; the fastest of each is kept.
    pub repeats: u32,
    /// Full, then lean; each with the configured solver, then (if that is not clarabel)
    /// with clarabel alone.
    pub runs: Vec<BenchReport>,
}

fn rest_s(t: &PartTimes) -> f64 {
    t.total_s - t.model_s - t.control_s - t.bench_s
}

/// Runs `strides` HiL strides of `config` with the loop profiled, with the bench's fidelity
/// set to `fidelity` and the limiter's solver to `qp_solver`.
pub fn bench_variant(
    config: &RunConfig,
    strides: u32,
    fidelity: Fidelity,
    qp_solver: QpSolver,
) -> Result<BenchReport, RunError> {
    let mut config = config.clone();
    config.bench.physics.fidelity = fidelity;
    config.platform.limiter.qp_solver = qp_solver;
    let (report, times) = run_hil_profiled(&config, StopRule::Strides(strides), true, |_| {})?;
    let ticks = report.sim.outcome.ticks;
    let simulated_s = ticks as f64 * report.sim.outcome.time_step_s;
    Ok(BenchReport {
        fidelity,
        qp_solver,
        foot: report.foot,
        ticks,
        simulated_s,
        real_time_factor: simulated_s / times.total_s,
        control_and_rest_over_bench: (times.control_s + rest_s(&times)) / times.bench_s,
        times,
    })
}

/// Runs `strides` strides of `config` with each fidelity and solver, alternating, `repeats`
/// times; keeps the fastest run of each.
pub fn bench(config: &RunConfig, strides: u32, repeats: u32) -> Result<StrideBench, RunError> {
    let solver = config.platform.limiter.qp_solver;
    let mut variants = Vec::new();
    for fidelity in [Fidelity::Full, Fidelity::Lean] {
        variants.push((fidelity, solver));
        if solver != QpSolver::Clarabel {
            variants.push((fidelity, QpSolver::Clarabel));
        }
    }
    let mut best: Vec<Option<BenchReport>> = vec![None; variants.len()];
    for _ in 0..repeats.max(1) {
        for (b, &(f, q)) in best.iter_mut().zip(&variants) {
            let r = bench_variant(config, strides, f, q)?;
            if b.as_ref().is_none_or(|b| r.times.total_s < b.times.total_s) {
                *b = Some(r);
            }
        }
    }
    Ok(StrideBench {
        configured: config.bench.physics.fidelity,
        configured_qp_solver: solver,
        repeats: repeats.max(1),
        runs: best.into_iter().flatten().collect(),
    })
}

fn fidelity_name(f: Fidelity) -> &'static str {
    match f {
        Fidelity::Full => "full",
        Fidelity::Lean => "lean",
    }
}

fn solver_name(q: QpSolver) -> &'static str {
    match q {
        QpSolver::ActiveSetFirst => "active set",
        QpSolver::Clarabel => "clarabel",
    }
}

impl StrideBench {
    /// The table printed by `hil-cli bench`.
    pub fn table(&self) -> String {
        let Some(first) = self.runs.first() else {
            return String::new();
        };
        let mut out = format!(
            "HiL stride, foot {}: {:.3} s simulated ({} ticks); per tick, us, fastest of {} runs \
             each (the config's fidelity: {}, QP solver: {}; clarabel alone is the limiter \
             before the active-set step)\n",
            first.foot,
            first.simulated_s,
            first.ticks,
            self.repeats,
            fidelity_name(self.configured),
            solver_name(self.configured_qp_solver)
        );
        let cell = |r: &BenchReport, s: f64| {
            format!(
                "{:>9.2} {:>5.1}%",
                1e6 * s / r.ticks as f64,
                100.0 * s / r.times.total_s
            )
        };
        for (title, name) in [
            (
                "bench fidelity",
                (|r| fidelity_name(r.fidelity)) as fn(&BenchReport) -> _,
            ),
            ("QP solver", |r| solver_name(r.qp_solver)),
        ] {
            out.push_str(&format!("{title:<38}"));
            for r in &self.runs {
                out.push_str(&format!(" {:>16}", name(r)));
            }
            out.push('\n');
        }
        type Part = fn(&PartTimes) -> f64;
        let parts: [(&str, Part); 5] = [
            ("model (vpp-model step)", |t| t.model_s),
            ("control (QP limiter, IK, leg loops)", |t| t.control_s),
            ("bench (rapier tick)", |t| t.bench_s),
            ("rest (frames, adaptation, supervisor)", rest_s),
            ("total", |t| t.total_s),
        ];
        for (name, part) in parts {
            out.push_str(&format!("{name:<38}"));
            for r in &self.runs {
                out.push_str(&format!(" {}", cell(r, part(&r.times))));
            }
            out.push('\n');
        }
        out.push_str(&format!("{:<38}", "real-time factor (goal >= 10)"));
        for r in &self.runs {
            out.push_str(&format!(" {:>15.2}x", r.real_time_factor));
        }
        out.push_str(&format!(
            "\n{:<38}",
            "(control + rest) / bench (goal <= 0.5)"
        ));
        for r in &self.runs {
            out.push_str(&format!(" {:>16.2}", r.control_and_rest_over_bench));
        }
        out.push('\n');
        out
    }
}

/// The stride with and without recording, side by side (`hil-cli bench --recording`).
#[derive(Debug, Clone, Serialize)]
pub struct RecordingBench {
    /// The foot.
    pub foot: String,
    /// Model ticks of the stride.
    pub ticks: u64,
    /// Wall time of the whole run (start, stride, park) without recording, s; best of `repeats`.
    pub without_s: f64,
    /// The same with recording to an MCAP file, s; best of `repeats`.
    pub with_s: f64,
    /// `with / without - 1`, %.
    pub overhead_pct: f64,
    /// The same with the live view on (no file), no viewer connected, s; best of `repeats`.
    pub live_s: f64,
    /// `live / without - 1`, %.
    pub live_overhead_pct: f64,
    /// The file's size, bytes.
    pub file_bytes: u64,
    /// Ticks the recorder dropped (queue full), either kind.
    pub dropped_ticks: u64,
    /// Runs of each kind (the best is kept).
    pub repeats: u32,
    /// The recorder's capacity: the stride's wire records (as the recorder process receives
    /// them, with the real-time clock's timing channel) encoded and written to MCAP as fast as
    /// the recorder goes, ticks per second; best of `repeats`.
    pub recorder_ticks_per_s: f64,
    /// What the real-time clock needs: one tick per base tick, ticks per second.
    pub needed_ticks_per_s: f64,
}

/// Why the recording benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum RecordingBenchError {
    /// The run could not happen.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The recording could not be made.
    #[error(transparent)]
    Record(#[from] hil_record::RecordError),
}

/// Times `strides` strides of `config` without and with recording (into `dir`), and with the
/// live view (no viewer), alternating, `repeats` times each; keeps the best of each.
pub fn bench_recording(
    config: &RunConfig,
    strides: u32,
    repeats: u32,
    dir: &std::path::Path,
) -> Result<RecordingBench, RecordingBenchError> {
    use hil_record::live::{LiveServer, BACKLOG_MESSAGES};
    use hil_record::{for_run, Outputs, Recorder};
    let stop = StopRule::Strides(strides);
    let mut without = f64::INFINITY;
    let mut with = f64::INFINITY;
    let mut live = f64::INFINITY;
    let mut bytes = 0;
    let mut dropped = 0;
    let mut ticks = 0;
    let mut foot = String::new();
    let path = dir.join("bench-recording.mcap");
    let mut records = Vec::new();
    let mut capacity: f64 = 0.0;
    for _ in 0..repeats.max(1) {
        let t0 = std::time::Instant::now();
        let r = hil_run::run::run_hil(config, stop, |_| {})?;
        without = without.min(t0.elapsed().as_secs_f64());
        if records.is_empty() {
            hil_run::run::run_hil(config, stop, |t| {
                let seq = records.len() as u64 + 1;
                records.push(hil_ipc::wire::TickRecord::of(t, seq, Default::default()));
            })?;
        }
        capacity = capacity.max(recorder_capacity(config, strides, &records, &path)?);
        ticks = r.sim.outcome.ticks;
        foot = r.foot.clone();
        let t0 = std::time::Instant::now();
        let (info, scene) = for_run(config, strides)?;
        let mut rec = Recorder::start(&path, &info, Some(scene))?;
        let r = hil_run::run::run_hil(config, stop, |t| rec.hil_tick(t))?;
        let stats = rec.finish(Some(&r.hil.supervisor), &r.summary_json())?;
        with = with.min(t0.elapsed().as_secs_f64());
        dropped = dropped.max(stats.dropped_ticks);
        bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        let t0 = std::time::Instant::now();
        let (info, scene) = for_run(config, strides)?;
        let any_port = std::net::SocketAddr::from(([127, 0, 0, 1], 0));
        let server = LiveServer::start(any_port, BACKLOG_MESSAGES, &info.description())
            .map_err(hil_record::RecordError::from)?;
        let outputs = Outputs {
            file: None,
            live: Some(server),
        };
        let mut rec = Recorder::start_outputs(outputs, &info, Some(scene))?;
        let r = hil_run::run::run_hil(config, stop, |t| rec.hil_tick(t))?;
        let stats = rec.finish(Some(&r.hil.supervisor), &r.summary_json())?;
        live = live.min(t0.elapsed().as_secs_f64());
        dropped = dropped.max(stats.dropped_ticks);
    }
    Ok(RecordingBench {
        foot,
        ticks,
        without_s: without,
        with_s: with,
        overhead_pct: 100.0 * (with / without - 1.0),
        live_s: live,
        live_overhead_pct: 100.0 * (live / without - 1.0),
        file_bytes: bytes,
        dropped_ticks: dropped,
        repeats: repeats.max(1),
        recorder_ticks_per_s: capacity,
        needed_ticks_per_s: 1.0 / config.model.integration.time_step_s,
    })
}

/// Ticks per second the recorder takes `records` at (what the recorder process does with each
/// record it receives under the real-time clock, timing channel included), recorded to `path`.
fn recorder_capacity(
    config: &RunConfig,
    strides: u32,
    records: &[hil_ipc::wire::TickRecord],
    path: &std::path::Path,
) -> Result<f64, RecordingBenchError> {
    let t0 = std::time::Instant::now();
    let mut rec =
        hil_record::start_for_run(config, strides, Some(path.to_path_buf()), None, false, true)?
            .expect("a file to record to");
    for r in records {
        r.with_tick(|t| rec.hil_tick_timed(t, Some(r.timing)));
    }
    rec.finish(None, &serde_json::Value::Null)?;
    Ok(records.len() as f64 / t0.elapsed().as_secs_f64())
}

impl RecordingBench {
    /// The side-by-side table.
    pub fn table(&self) -> String {
        format!(
            "HiL stride, foot {}, {} model ticks, best of {} runs each (start, stride, park):\n\
             {:<34} {:>10}\n{:<34} {:>10.3}\n{:<34} {:>10.3}\n{:<34} {:>9.1}%\n\
             {:<34} {:>10.3}\n{:<34} {:>9.1}%\n\
             {:<34} {:>10.2}\n{:<34} {:>10}\n\
             {:<34} {:>10.0}\n{:<34} {:>10.0}\n{:<34} {:>9.1}x\n",
            self.foot,
            self.ticks,
            self.repeats,
            "",
            "wall [s]",
            "without recording",
            self.without_s,
            "with recording (MCAP, zstd)",
            self.with_s,
            "overhead",
            self.overhead_pct,
            "with the live view, no viewer",
            self.live_s,
            "overhead",
            self.live_overhead_pct,
            "file size [MB]",
            self.file_bytes as f64 / 1e6,
            "ticks dropped by the recorder",
            self.dropped_ticks,
            "recorder capacity [ticks/s]",
            self.recorder_ticks_per_s,
            "real-time clock needs [ticks/s]",
            self.needed_ticks_per_s,
            "recorder headroom",
            self.recorder_ticks_per_s / self.needed_ticks_per_s,
        )
    }
}
