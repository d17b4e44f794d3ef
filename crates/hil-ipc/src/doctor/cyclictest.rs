//! `cyclictest` (Debian's `rt-tests`), the wake-up latency real-time users trust: run with the
//! bench's slot and priority, a thread on each core, side by side with our own idle floor.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::privileges::BENCH_PRIORITY;
use crate::latency::Latency;

/// Histogram buckets asked for, µs: past the 1 ms control period, so the counts over both
/// deadlines come from the histogram (later wake-ups are its overflows).
pub const HISTOGRAM_US: u32 = 1100;

/// What cyclictest measured: one thread on each CPU it was given, the counts over all of
/// them (its threads are not on common slots, so these count wake-ups, not slots).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CyclictestFigures {
    /// Wake-up latency of all threads, µs (whole µs, as cyclictest counts; overflows taken at
    /// their thread's max).
    pub latency: Latency,
    /// Wake-ups later than the 0.2 ms base tick (201 µs or more), all threads.
    pub late_base_ticks: u64,
    /// Wake-ups later than the 1 ms control period (1001 µs or more), all threads.
    pub late_over_control_period: u64,
    /// Per thread (in the order of the CPUs given): its wake-ups later than the control period.
    pub late_over_control_period_per_thread: Vec<u64>,
}

/// cyclictest's part of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "status")]
pub enum Cyclictest {
    /// Not on the PATH.
    NotInstalled,
    /// It ran.
    Ran {
        /// The program.
        program: PathBuf,
        /// Its arguments.
        args: Vec<String>,
        /// Its figures.
        figures: CyclictestFigures,
    },
    /// It ran and failed, or its output could not be read.
    Failed {
        /// The program.
        program: PathBuf,
        /// Why (its status and standard error).
        why: String,
    },
}

/// `cyclictest` on the folders of `path` (a PATH value).
pub fn find(path: &OsStr) -> Option<PathBuf> {
    std::env::split_paths(path)
        .map(|d| d.join("cyclictest"))
        .find(|p| p.is_file())
}

/// Runs cyclictest for `slots` slots of `interval_us` with one thread on each of `cpus`, at
/// the bench's priority with its memory locked, if it is on `path`.
pub fn run(path: &OsStr, interval_us: u32, slots: u64, cpus: &[usize]) -> Cyclictest {
    let Some(program) = find(path) else {
        return Cyclictest::NotInstalled;
    };
    let list: Vec<String> = cpus.iter().map(usize::to_string).collect();
    let args: Vec<String> = vec![
        "--mlockall".into(),
        format!("--priority={BENCH_PRIORITY}"),
        format!("--interval={interval_us}"),
        format!("--loops={slots}"),
        format!("--threads={}", cpus.len().max(1)),
        format!("--affinity={}", list.join(",")),
        format!("--histogram={HISTOGRAM_US}"),
        "--quiet".into(),
    ];
    match run_program(&program, &args, interval_us, slots) {
        Ok(figures) => Cyclictest::Ran {
            program,
            args,
            figures,
        },
        Err(why) => Cyclictest::Failed { program, why },
    }
}

fn run_program(
    program: &Path,
    args: &[String],
    interval_us: u32,
    slots: u64,
) -> Result<CyclictestFigures, String> {
    let mut child = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start it: {e}"))?;
    // Twice the measurement and 10 s more, then it is taken as hung.
    let limit = Duration::from_secs_f64(2.0 * slots as f64 * f64::from(interval_us) * 1e-6 + 10.0);
    let start = Instant::now();
    while child.try_wait().map_err(|e| e.to_string())?.is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "no answer within {:.0} s; stopped",
                limit.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().map_err(|e| e.to_string())?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!(
            "{}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    parse_histogram(&stdout).ok_or_else(|| {
        format!(
            "no histogram in its output: {}",
            stdout.lines().take(5).collect::<Vec<_>>().join(" | ")
        )
    })
}

/// The figures of cyclictest's `--histogram` output for one or more threads: lines
/// `000123 000045 000002` (µs, then a count per thread), then `# Max Latencies: 00361 00120`
/// and `# Histogram Overflows: 00000 00003` (per thread).
pub fn parse_histogram(text: &str) -> Option<CyclictestFigures> {
    let mut buckets: Vec<(u64, Vec<u64>)> = Vec::new();
    let (mut max_us, mut overflows) = (None, None);
    let fields = |line: &str, key: &str| -> Option<Vec<u64>> {
        let values: Option<Vec<u64>> = line
            .strip_prefix(key)?
            .split_whitespace()
            .map(|w| w.parse().ok())
            .collect();
        values.filter(|v| !v.is_empty())
    };
    for line in text.lines() {
        let line = line.trim();
        if let Some(v) = fields(line, "# Max Latencies:") {
            max_us = Some(v);
        } else if let Some(v) = fields(line, "# Histogram Overflows:") {
            overflows = Some(v);
        } else if !line.starts_with('#') {
            let w: Option<Vec<u64>> = line.split_whitespace().map(|w| w.parse().ok()).collect();
            if let Some([us, counts @ ..]) = w.as_deref() {
                if !counts.is_empty() {
                    buckets.push((*us, counts.to_vec()));
                }
            }
        }
    }
    let (max_us, overflows) = (max_us?, overflows?);
    let threads = max_us.len();
    if overflows.len() != threads || buckets.iter().any(|(_, c)| c.len() != threads) {
        return None;
    }
    let mut values_s = Vec::new();
    for (us, counts) in &buckets {
        let n: u64 = counts.iter().sum();
        values_s.extend(std::iter::repeat_n(*us as f64 * 1e-6, n as usize));
    }
    for (max, n) in max_us.iter().zip(&overflows) {
        values_s.extend(std::iter::repeat_n(*max as f64 * 1e-6, *n as usize));
    }
    if values_s.is_empty() {
        return None;
    }
    let over = |limit_us: u64, thread: usize| {
        buckets
            .iter()
            .filter(|(us, _)| *us > limit_us)
            .map(|(_, c)| c[thread])
            .sum::<u64>()
            + overflows[thread]
    };
    let per_thread: Vec<u64> = (0..threads).map(|t| over(1000, t)).collect();
    Some(CyclictestFigures {
        late_base_ticks: (0..threads).map(|t| over(200, t)).sum(),
        late_over_control_period: per_thread.iter().sum(),
        late_over_control_period_per_thread: per_thread,
        latency: Latency::of(&mut values_s),
    })
}
