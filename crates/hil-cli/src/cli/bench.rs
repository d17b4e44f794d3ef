//! `hil-cli bench`: the HiL stride's wall time against the simulated time, or the stride
//! without and with recording.

use super::args::RunSetup;
use super::error::CliError;
use super::outputs::{print_stdout, write_summary};
use clap::Args;
use hil_cli::perf::{bench as bench_stride, bench_recording};
use std::path::PathBuf;

/// What to benchmark besides the stride.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum BenchKind {
    /// The coupling: hop latency over iceoryx2, UDP and in-process; the stride in four
    /// processes against one.
    Ipc,
}

/// The arguments of `bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// `ipc`: benchmark the processes' coupling instead of the stride.
    #[arg(value_enum)]
    kind: Option<BenchKind>,
    /// Round trips per transport (`bench ipc`).
    #[arg(long, default_value_t = 20000, value_parser = clap::value_parser!(u32).range(100..=10_000_000))]
    round_trips: u32,
    /// Paced time of the real-time part of `bench ipc`, s (0: leave it out).
    #[arg(long, default_value_t = 60.0, value_parser = parse_realtime_s)]
    realtime_s: f64,
    #[command(flatten)]
    setup: RunSetup,
    /// Write the figures here (JSON).
    #[arg(long)]
    summary_json: Option<PathBuf>,
    /// Instead: time the stride without and with MCAP recording, and with the live view (no
    /// viewer), side by side (best of 3).
    #[arg(long)]
    recording: bool,
}

/// Runs the benchmark, writes its figures, prints its table.
pub fn bench(args: BenchArgs) -> Result<(), CliError> {
    let config = args.setup.load()?;
    let strides = args.setup.strides;
    let table = if let Some(BenchKind::Ipc) = args.kind {
        let exe = std::env::current_exe().map_err(super::error::IoFailure::Exe)?;
        let report = hil_ipc::perf::bench_ipc(
            &exe,
            &config,
            strides,
            args.round_trips as usize,
            3,
            args.realtime_s,
        )
        .map_err(|e| super::error::IoFailure::IpcBench(e.to_string()))?;
        if let Some(path) = &args.summary_json {
            write_summary(path, &report)?;
        }
        report.table()
    } else if args.recording {
        let dir = std::env::temp_dir().join(format!("hil-cli-bench-{}", std::process::id()));
        let report = bench_recording(&config, strides, 3, &dir);
        let _ = std::fs::remove_dir_all(&dir);
        let report = report?;
        if let Some(path) = &args.summary_json {
            write_summary(path, &report)?;
        }
        report.table()
    } else {
        let report = bench_stride(&config, strides, 3)?;
        if let Some(path) = &args.summary_json {
            write_summary(path, &report)?;
        }
        report.table()
    };
    print_stdout(&table)
}

fn parse_realtime_s(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=3600.0).contains(&v) => Ok(v),
        _ => Err(format!(
            "{s:?}: valid is 0 to 3600 s (0 leaves the real-time part out)"
        )),
    }
}
