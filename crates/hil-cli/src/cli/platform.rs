//! `hil-cli platform check`: what a platform must do for a gait, against what it can
//! (`hil_cli::platform_check`).

use super::error::CliError;
use super::outputs::{print_stdout, write_summary};
use clap::{Args, Subcommand};
use hil_cli::platform_check::{check, report_text, PlatformCheck};
use hil_cli::platform_limits::{find_limits, limits_text, FoundLimits, Limit};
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
    /// Also find the smallest leg speed, acceleration and force limits with which the HiL
    /// itself walks --find-strides strides: a bisection on lockstep (in-process) HiL runs, each
    /// limit on its own.
    #[arg(long)]
    find_limits: bool,
    /// The limits to find (comma-separated).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "speed,accel,force"
    )]
    limits: Vec<Limit>,
    /// Strides each run of --find-limits must walk.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=100))]
    find_strides: u32,
    /// --find-limits stops when its interval is within this share of its upper end.
    #[arg(long, default_value_t = 0.02, value_parser = parse_tolerance)]
    find_tolerance: f64,
}

fn parse_tolerance(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 0.5 => Ok(v),
        _ => Err(format!("{s:?}: valid is a share in (0, 0.5]")),
    }
}

/// `platform check`'s summary: the check, and the found limits if asked for.
#[derive(serde::Serialize)]
struct CheckSummary<'a> {
    #[serde(flatten)]
    check: &'a PlatformCheck,
    #[serde(skip_serializing_if = "Option::is_none")]
    found_limits: Option<&'a FoundLimits>,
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
    let mut text = report_text(&result);
    let found = if args.find_limits {
        print_stdout(&text)?;
        text.clear();
        let started = std::time::Instant::now();
        // Progress for the user only (the runs are lockstep: no wall clock in them).
        let found = find_limits(
            &config,
            &args.limits,
            args.find_strides,
            args.find_tolerance,
            |limit, t| {
                let (key, unit) = limit.key_unit();
                eprintln!(
                    "  {key} = {:.4} {unit}: {} ({} strides, {:.0} s)",
                    t.value,
                    if t.walks { "walks" } else { t.end.as_str() },
                    t.strides,
                    started.elapsed().as_secs_f64()
                );
            },
        )?;
        text = limits_text(&found);
        text.push_str(&format!(
            "wall time {:.1} s\n",
            started.elapsed().as_secs_f64()
        ));
        Some(found)
    } else {
        None
    };
    if let Some(path) = &args.summary_json {
        write_summary(
            path,
            &CheckSummary {
                check: &result,
                found_limits: found.as_ref(),
            },
        )?;
    }
    print_stdout(&text)
}
