//! `cyclictest` (Debian's `rt-tests`), the wake-up latency real-time users trust: run with the
//! bench's slot, priority and core, side by side with our own idle floor.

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

/// What cyclictest measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CyclictestFigures {
    /// Wake-up latency, µs (whole µs, as cyclictest counts; overflows taken at its max).
    pub latency: Latency,
    /// Wake-ups later than the 0.2 ms base tick (201 µs or more).
    pub late_base_ticks: u64,
    /// Wake-ups later than the 1 ms control period (1001 µs or more).
    pub late_over_control_period: u64,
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

/// Runs cyclictest for `slots` slots of `interval_us` on `cpu` at the bench's priority with
/// its memory locked, if it is on `path`.
pub fn run(path: &OsStr, interval_us: u32, slots: u64, cpu: usize) -> Cyclictest {
    let Some(program) = find(path) else {
        return Cyclictest::NotInstalled;
    };
    let args: Vec<String> = vec![
        "--mlockall".into(),
        format!("--priority={BENCH_PRIORITY}"),
        format!("--interval={interval_us}"),
        format!("--loops={slots}"),
        "--threads=1".into(),
        format!("--affinity={cpu}"),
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

/// The figures of cyclictest's `--histogram` output for one thread: lines `000123 000045`
/// (µs, count), then `# Max Latencies: 00361` and `# Histogram Overflows: 00000`.
pub fn parse_histogram(text: &str) -> Option<CyclictestFigures> {
    let mut buckets: Vec<(u64, u64)> = Vec::new();
    let (mut max_us, mut overflows) = (None, None);
    let field = |line: &str, key: &str| -> Option<u64> {
        line.strip_prefix(key)?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    };
    for line in text.lines() {
        let line = line.trim();
        if let Some(v) = field(line, "# Max Latencies:") {
            max_us = Some(v);
        } else if let Some(v) = field(line, "# Histogram Overflows:") {
            overflows = Some(v);
        } else if !line.starts_with('#') {
            let mut w = line.split_whitespace().map(str::parse::<u64>);
            if let (Some(Ok(us)), Some(Ok(n))) = (w.next(), w.next()) {
                buckets.push((us, n));
            }
        }
    }
    let (max_us, overflows) = (max_us?, overflows?);
    let mut values_s = Vec::new();
    for &(us, n) in &buckets {
        values_s.extend(std::iter::repeat_n(us as f64 * 1e-6, n as usize));
    }
    values_s.extend(std::iter::repeat_n(
        max_us as f64 * 1e-6,
        overflows as usize,
    ));
    if values_s.is_empty() {
        return None;
    }
    let over = |limit_us: u64| {
        buckets
            .iter()
            .filter(|&&(us, _)| us > limit_us)
            .map(|&(_, n)| n)
            .sum::<u64>()
            + overflows
    };
    Some(CyclictestFigures {
        late_base_ticks: over(200),
        late_over_control_period: over(1000),
        latency: Latency::of(&mut values_s),
    })
}
