//! `hil-cli doctor`: is this machine fit for `--clock realtime`?
//!
//! - [`probes`]: what the machine says of itself, read through a root folder (`/`, or a
//!   fixture standing in for `/proc` and `/sys`);
//! - [`privileges`]: whether this process may take SCHED_FIFO and `mlockall` (tried, undone);
//! - the idle floor of `bench ipc` ([`crate::perf::machine_floor`]) at the 0.2 ms slot, an
//!   idle thread on each core, the steal time of `/proc/stat` over it, and [`cyclictest`]
//!   after it (a thread on each core too) if it is installed;
//! - [`verdict`]: the findings, each with what to change, and the verdict for the 0.2 ms base
//!   tick and the 1 ms control tick.

pub mod cyclictest;
pub mod privileges;
pub mod probes;
pub mod verdict;

use std::ffi::OsString;
use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::perf::MachineFloor;
use cyclictest::Cyclictest;
use privileges::Privileges;
use probes::{CpuTimes, Facts, Steal};
use verdict::{Finding, Level, TickVerdict};

/// The measurement's length a run may ask for, s.
pub const MEASURE_S: (f64, f64) = (0.5, 600.0);

/// What the doctor looks at.
#[derive(Debug, Clone)]
pub struct DoctorOptions {
    /// The folder standing in for `/` (its `proc/` and `sys/`).
    pub root: PathBuf,
    /// The idle floor's length, s (and cyclictest's).
    pub measure_s: f64,
    /// The PATH cyclictest is looked for on.
    pub path: OsString,
}

/// Everything the doctor found.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    /// What was read.
    pub facts: Facts,
    /// What was granted.
    pub privileges: Privileges,
    /// The idle floor at the 0.2 ms slot.
    pub floor: MachineFloor,
    /// cyclictest at the same slot, if installed.
    pub cyclictest: Cyclictest,
    /// Steal time over the measurement (None: no `/proc/stat`).
    pub steal: Option<Steal>,
    /// The findings, in order.
    pub findings: Vec<Finding>,
    /// The 0.2 ms base tick.
    pub base_tick: TickVerdict,
    /// The 1 ms control tick.
    pub control_tick: TickVerdict,
}

/// Looks at the machine and measures its floor (blocks for about twice `measure_s` with
/// cyclictest, once without).
pub fn run(options: &DoctorOptions) -> Diagnosis {
    let facts = probes::probe(&options.root);
    let privileges = privileges::probe();
    let before = CpuTimes::read(&options.root);
    let start = Instant::now();
    let floor = crate::perf::machine_floor(options.measure_s);
    let cyclictest = cyclictest::run(
        &options.path,
        (transfer::BASE_TICK_S * 1e6).round() as u32,
        floor.ticks,
        &floor.cores,
    );
    let wall_s = start.elapsed().as_secs_f64();
    let steal = before
        .zip(CpuTimes::read(&options.root))
        .map(|(b, a)| Steal::between(b, a, wall_s, facts.isolation.cpus));
    diagnose(facts, privileges, floor, steal, cyclictest)
}

/// The findings and verdicts of what was read and measured.
pub fn diagnose(
    facts: Facts,
    privileges: Privileges,
    floor: MachineFloor,
    steal: Option<Steal>,
    cyclictest: Cyclictest,
) -> Diagnosis {
    let findings = verdict::findings(&facts, &privileges, steal.as_ref(), &cyclictest);
    let (base_tick, control_tick) = verdict::verdicts(&floor, &findings);
    Diagnosis {
        facts,
        privileges,
        floor,
        cyclictest,
        steal,
        findings,
        base_tick,
        control_tick,
    }
}

impl Diagnosis {
    /// The report `hil-cli doctor` prints.
    pub fn table(&self) -> String {
        let mut s = format!(
            "hil-cli doctor: is this machine fit for --clock realtime? (read through {})\n",
            self.facts.root.display()
        );
        for f in &self.findings {
            let mark = match f.level {
                Level::Ok => "ok",
                Level::Advice => "advice",
                Level::Limits => "LIMITS",
            };
            s.push_str(&format!("[{mark:>6}] {}: {}\n", f.name, f.observed));
            if let Some(a) = &f.advice {
                s.push_str(&format!("         -> {a}\n"));
            }
        }
        s.push_str(&format!(
            "idle floor at the 0.2 ms slot, {} slots ({:.1} s; {}), an idle thread on each of \
             CPUs {}, wake-up lateness, us (hil-cli: per slot the latest of its CPUs; \
             cyclictest: every wake-up of its threads):\n",
            self.floor.ticks,
            self.floor.ticks as f64 * transfer::BASE_TICK_S,
            self.floor.setup.join(", "),
            cpu_names(&self.floor.cores)
        ));
        s.push_str(&format!(
            "{:<24} {:>8} {:>8} {:>8} {:>8} {:>10} {:>8}\n",
            "", "p50", "p99", "p99.9", "max", "> 0.2 ms", "> 1 ms"
        ));
        let row = |name: &str, l: &crate::latency::Latency, base: u64, control: u64| {
            format!(
                "{:<24} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>10} {:>8}\n",
                name, l.p50_us, l.p99_us, l.p999_us, l.max_us, base, control
            )
        };
        s.push_str(&row(
            "hil-cli (bench's pacer)",
            &self.floor.lateness,
            self.floor.late_base_ticks,
            self.floor.late_over_control_period,
        ));
        match &self.cyclictest {
            Cyclictest::Ran { figures, .. } => s.push_str(&row(
                "cyclictest",
                &figures.latency,
                figures.late_base_ticks,
                figures.late_over_control_period,
            )),
            Cyclictest::NotInstalled => {
                s.push_str("cyclictest               not installed (apt-get install rt-tests)\n")
            }
            Cyclictest::Failed { why, .. } => {
                s.push_str(&format!("cyclictest               failed: {why}\n"))
            }
        }
        let per_cpu = |counts: &[u64]| {
            self.floor
                .cores
                .iter()
                .zip(counts)
                .map(|(c, n)| format!("CPU {c} {n}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        s.push_str(&format!(
            "wake-ups more than 1 ms late per CPU: hil-cli {}",
            per_cpu(&self.floor.late_over_control_period_per_core)
        ));
        if let Cyclictest::Ran { figures, .. } = &self.cyclictest {
            s.push_str(&format!(
                "; cyclictest {}",
                per_cpu(&figures.late_over_control_period_per_thread)
            ));
        }
        s.push('\n');
        for (name, v) in [
            ("0.2 ms base tick", &self.base_tick),
            ("1 ms control tick", &self.control_tick),
        ] {
            s.push_str(&format!(
                "verdict, {name}: {}\n",
                v.verdict.words().to_uppercase()
            ));
            for w in &v.why {
                s.push_str(&format!("  - {w}\n"));
            }
        }
        s
    }
}

/// `0, 1` for the CPUs 0 and 1.
fn cpu_names(cores: &[usize]) -> String {
    let names: Vec<String> = cores.iter().map(usize::to_string).collect();
    names.join(", ")
}
