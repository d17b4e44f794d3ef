//! `hil-cli bench`: the HiL stride's wall time against the simulated time, or the stride
//! without and with recording.

use super::args::RunSetup;
use super::error::CliError;
use super::outputs::{print_stdout, write_summary};
use clap::Args;
use hil_cli::bench::{bench as bench_stride, bench_recording};
use std::path::PathBuf;

/// The arguments of `bench`.
#[derive(Args)]
pub struct BenchArgs {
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
    let table = if args.recording {
        let dir = std::env::temp_dir().join(format!("hil-cli-bench-{}", std::process::id()));
        let report = bench_recording(&config, strides, 3, &dir);
        let _ = std::fs::remove_dir_all(&dir);
        let report = report?;
        if let Some(path) = &args.summary_json {
            write_summary(path, &report)?;
        }
        report.table()
    } else {
        let report = bench_stride(&config, strides)?;
        if let Some(path) = &args.summary_json {
            write_summary(path, &report)?;
        }
        report.table()
    };
    print_stdout(&table)
}
