//! `hil-cli gait find`: a periodic gait of the walking model, written as a model config.

use super::error::{BadInput, CliError, IoFailure};
use super::outputs::{print_stdout, write_summary};
use super::sim::ModelArg;
use clap::{Args, Subcommand};
use hil_run::config::SimConfig;
use hil_run::gait::{config_toml, parse_free, report_text, summary};
use hil_run::output::AtomicFile;
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;
use vpp_model::periodic::{find, FinderSettings, FreeParameter, Progress};

/// The arguments of `gait`.
#[derive(Args)]
pub struct GaitArgs {
    #[command(subcommand)]
    command: GaitCommand,
}

#[derive(Subcommand)]
enum GaitCommand {
    /// Find a fixed point of the stride-to-stride return map on the left-midstance section
    /// (a periodic gait), free in the start state and in the parameters named by --free.
    Find(FindArgs),
}

/// The arguments of `gait find`.
#[derive(Args)]
struct FindArgs {
    /// Which model.
    #[arg(long, value_enum, default_value = "amputee")]
    model: ModelArg,
    /// Model config (TOML); the embedded configs/default.toml when omitted. Its start state
    /// is where the search begins; the forward speed is held unless freed.
    #[arg(long)]
    config: Option<PathBuf>,
    /// A parameter to move within bounds, KEY=LO..HI (KEY=V holds it at V), e.g.
    /// cop_shift.heel_length_m=0.03..0.12; model.initial.vx_mps=LO..HI frees the speed;
    /// stabiliser.speed_gain_deg_per_mps=LO..HI chooses the stabiliser's gain in that range.
    #[arg(long = "free", value_parser = parse_free)]
    free: Vec<FreeParameter>,
    /// Write the found config here (TOML; `sim --config`, `run --model-config`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write the result here (JSON).
    #[arg(long)]
    summary_json: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn gait(args: GaitArgs) -> Result<(), CliError> {
    match args.command {
        GaitCommand::Find(a) => find_command(a),
    }
}

fn find_command(args: FindArgs) -> Result<(), CliError> {
    let config = SimConfig::load(args.config.as_deref())?;
    let origin = args
        .config
        .as_ref()
        .map_or("the embedded configs/default.toml".to_string(), |p| {
            p.display().to_string()
        });
    let started = Instant::now();
    // Progress for the user only (wall clock never enters the search).
    let result = find(
        &config.model,
        args.model.into(),
        &args.free,
        &FinderSettings::default(),
        |p| match p {
            Progress::Averaged {
                iteration,
                residual,
                strides,
            } => eprintln!(
                "  averaged map, iteration {iteration}: residual {residual:.2e} ({strides} strides, {:.1} s)",
                started.elapsed().as_secs_f64()
            ),
            Progress::TickLocked {
                iteration,
                residual,
                strides,
            } => eprintln!(
                "  tick-locked Newton, iteration {iteration}: residual {residual:.2e} ({strides} strides)"
            ),
            Progress::Stabiliser {
                gain_deg_per_mps,
                spectral_radius,
            } => eprintln!(
                "  stabiliser gain {gain_deg_per_mps:+.3} deg/(m/s): spectral radius {spectral_radius:.4}"
            ),
        },
    )
    .map_err(BadInput::Gait)?;
    let wall = started.elapsed().as_secs_f64();
    let mut text = report_text(&result, wall);
    if let Some(path) = &args.out {
        let toml = config_toml(&config, &result, &origin);
        let written = AtomicFile::create(path).and_then(|mut f| {
            f.writer().write_all(toml.as_bytes())?;
            f.commit()
        });
        written.map_err(|source| IoFailure::Write {
            what: "gait config",
            path: path.clone(),
            source,
        })?;
        text.push_str(&format!("wrote {}\n", path.display()));
    }
    if let Some(path) = &args.summary_json {
        write_summary(path, &summary(&result, wall))?;
    }
    print_stdout(&text)
}
