//! `hil-cli platform check`: what a platform must do for a gait, against what it can
//! (`hil_cli::platform_check`).

use super::error::CliError;
use super::outputs::{print_stdout, write_summary};
use clap::{Args, Subcommand};
use hil_cli::platform_check::{check, report_text};
use hil_run::run_config::RunConfig;
use std::path::PathBuf;

/// The arguments of `platform`.
#[derive(Args)]
pub struct PlatformArgs {
    #[command(subcommand)]
    command: PlatformCommand,
}

#[derive(Subcommand)]
enum PlatformCommand {
    /// From the numerical twin's trajectory, mapped onto the bench as the run maps it: the legs'
    /// strokes, speeds, accelerations and drive forces per phase (stance, swing) beside the
    /// bounds in force and the platform's limits; the margins, the binding limit, each swing's
    /// pitch turn, and whether the gait fits.
    Check(CheckArgs),
}

/// The arguments of `platform check`.
#[derive(Args)]
struct CheckArgs {
    /// Run config (TOML); the embedded configs/run-default.toml when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Twin strides to check.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=1000))]
    strides: u32,
    /// Write the result here (JSON).
    #[arg(long)]
    summary_json: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn platform(args: PlatformArgs) -> Result<(), CliError> {
    match args.command {
        PlatformCommand::Check(a) => check_command(a),
    }
}

fn check_command(args: CheckArgs) -> Result<(), CliError> {
    let config = RunConfig::load(args.config.as_deref())?;
    let result = check(&config, args.strides)?;
    if let Some(path) = &args.summary_json {
        write_summary(path, &result)?;
    }
    print_stdout(&report_text(&result))
}
