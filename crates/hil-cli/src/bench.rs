//! `hil-cli bench`: the HiL stride's wall time against the simulated time, and the share of each
//! part per tick (model, controller with the QP limiter, bench), measured in one run.

use serde::Serialize;
use transfer::PartTimes;
use vpp_model::sim::StopRule;

use crate::run::{run_hil_profiled, RunError};
use crate::run_config::RunConfig;

/// What one benchmark run measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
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
}

/// Runs `strides` HiL strides of `config` with the loop profiled.
pub fn bench(config: &RunConfig, strides: u32) -> Result<BenchReport, RunError> {
    let (report, times) = run_hil_profiled(config, StopRule::Strides(strides), true, |_| {})?;
    let ticks = report.sim.outcome.ticks;
    let simulated_s = ticks as f64 * report.sim.outcome.time_step_s;
    Ok(BenchReport {
        foot: report.foot,
        ticks,
        simulated_s,
        real_time_factor: simulated_s / times.total_s,
        times,
    })
}

impl BenchReport {
    /// The table printed by `hil-cli bench`.
    pub fn table(&self) -> String {
        let t = &self.times;
        let per_tick = |s: f64| 1e6 * s / self.ticks as f64;
        let share = |s: f64| 100.0 * s / t.total_s;
        let rest = t.total_s - t.model_s - t.control_s - t.bench_s;
        let mut out = format!(
            "HiL stride, foot {}: {:.3} s simulated ({} ticks) in {:.3} s wall: {:.2}x real time\n",
            self.foot, self.simulated_s, self.ticks, t.total_s, self.real_time_factor
        );
        out.push_str(&format!(
            "{:<38} {:>10} {:>8}\n",
            "part", "us/tick", "share"
        ));
        for (name, s) in [
            ("model (vpp-model step)", t.model_s),
            ("control (QP limiter, IK, leg loops)", t.control_s),
            ("bench (rapier tick)", t.bench_s),
            ("rest (frames, adaptation, supervisor)", rest),
            ("total", t.total_s),
        ] {
            out.push_str(&format!(
                "{:<38} {:>10.2} {:>7.1}%\n",
                name,
                per_tick(s),
                share(s)
            ));
        }
        out
    }
}
