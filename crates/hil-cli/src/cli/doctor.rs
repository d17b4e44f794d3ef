//! `hil-cli doctor`: is this machine fit for `--clock realtime`? The body is
//! `hil_ipc::doctor`; this file holds its arguments.

use super::error::CliError;
use super::outputs::{print_stdout, write_summary};
use clap::Args;
use hil_ipc::doctor::{DoctorOptions, MEASURE_S};
use std::path::PathBuf;

/// The arguments of `doctor`.
#[derive(Args)]
pub struct DoctorArgs {
    /// The folder read as `/` (its proc/ and sys/; a copy of another machine's, or a test's).
    #[arg(long, default_value = "/", value_parser = parse_root)]
    root: PathBuf,
    /// The idle-floor measurement at the 0.2 ms slot, s (cyclictest runs as long after it).
    #[arg(long, default_value_t = 10.0, value_parser = parse_measure_s)]
    measure_s: f64,
    /// Write every finding, figure and verdict here (JSON).
    #[arg(long)]
    summary_json: Option<PathBuf>,
}

/// Looks at the machine, measures its floor, prints the findings and the verdicts.
pub fn doctor(args: DoctorArgs) -> Result<(), CliError> {
    let report = hil_ipc::doctor::run(&DoctorOptions {
        root: args.root,
        measure_s: args.measure_s,
        path: std::env::var_os("PATH").unwrap_or_default(),
    });
    if let Some(path) = &args.summary_json {
        write_summary(path, &report)?;
    }
    print_stdout(&report.table())
}

fn parse_measure_s(s: &str) -> Result<f64, String> {
    let (lo, hi) = MEASURE_S;
    match s.parse::<f64>() {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        _ => Err(format!("{s:?}: valid is {lo} to {hi} s")),
    }
}

fn parse_root(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if p.is_dir() {
        Ok(p)
    } else {
        Err(format!(
            "{s:?} is not a folder (valid: a folder holding proc/ and sys/, default /)"
        ))
    }
}
