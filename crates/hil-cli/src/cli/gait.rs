//! `hil-cli gait find`: a periodic gait of the walking model, written as a model config.

use super::error::{BadInput, CliError, IoFailure};
use super::outputs::{print_stdout, write_summary};
use super::sim::ModelArg;
use clap::{Args, Subcommand};
use hil_run::config::SimConfig;
use hil_run::gait::{config_toml, parse_free, report_text, summary, GaitMap};
use hil_run::gait_bench::{bench_settings, find_on_bench, BenchProgress, DEFAULT_STRIDES};
use hil_run::output::AtomicFile;
use hil_run::run_config::{foot_from_arg, RunConfig};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use vpp_model::periodic::{find, FinderSettings, FixedPoint, FreeParameter, Progress};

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
    /// is where the search begins; the forward speed is held unless freed. With --bench: a run
    /// config (`hil-cli run`'s; the embedded run-default.toml when omitted), its model's start
    /// state where the search begins.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Search on the HiL's own return map, the virtual bench in the loop (lockstep, in this
    /// process) instead of the twin: each evaluation is a HiL run of --strides strides, the map
    /// taken between its last two left midstances (the first stride is the lead-in from the
    /// bench's start). No tick-locked stage: the averaged stage's residual is the result.
    #[arg(long)]
    bench: bool,
    /// With --bench: the foot on the bench instead of the run config's (c-walk, soft, rigid or
    /// a foot config file).
    #[arg(long, requires = "bench")]
    foot: Option<String>,
    /// With --bench: HiL strides per evaluation (at least 2).
    #[arg(long, default_value_t = DEFAULT_STRIDES, value_parser = clap::value_parser!(u32).range(2..=20))]
    strides: u32,
    /// With --bench: HiL runs at once (threads; the result does not depend on it).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    jobs: u32,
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

/// The twin's progress line of `p`, on standard error.
fn print_progress(p: &Progress, started: &Instant) {
    match p {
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
    }
}

fn find_command(args: FindArgs) -> Result<(), CliError> {
    if args.bench {
        return bench_command(args);
    }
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
        |p| print_progress(p, &started),
    )
    .map_err(BadInput::Gait)?;
    let wall = started.elapsed().as_secs_f64();
    write_outputs(&args, &config, &result, &origin, wall, &GaitMap::Twin)
}

/// `gait find --bench`: the search on the HiL's map of the run config.
fn bench_command(args: FindArgs) -> Result<(), CliError> {
    if matches!(args.model, ModelArg::Vpp) {
        return Err(BadInput::GaitBench(
            "the HiL runs the amputee model; --model vpp has no bench".into(),
        )
        .into());
    }
    let mut run = RunConfig::load(args.config.as_deref())?;
    if let Some(foot) = &args.foot {
        run.foot = foot_from_arg(foot).map_err(BadInput::Foot)?;
    }
    let origin = args
        .config
        .as_deref()
        .map_or("the embedded run-default.toml".to_string(), |p: &Path| {
            format!("the run config {}", p.display())
        });
    let map = GaitMap::Bench {
        foot: run.foot.name.clone(),
        strides: args.strides,
    };
    let started = Instant::now();
    eprintln!(
        "gait find --bench: foot {}, {} HiL strides per evaluation, {} at once",
        run.foot.name, args.strides, args.jobs
    );
    // Progress and wall time for the user only (the wall clock never enters the search).
    let result = find_on_bench(
        &run,
        &args.free,
        &bench_settings(),
        args.strides,
        args.jobs as usize,
        |p| print_progress(p, &started),
        |b: &BenchProgress| {
            eprintln!(
                "  bench: {} HiL runs ({} of this batch of {} walked), {:.1} s",
                b.runs,
                b.walked,
                b.batch,
                started.elapsed().as_secs_f64()
            )
        },
    )
    .map_err(BadInput::Gait)?;
    let wall = started.elapsed().as_secs_f64();
    write_outputs(&args, &run.model_config(), &result, &origin, wall, &map)
}

/// The report on standard output, the config (`--out`) and the summary (`--summary-json`).
fn write_outputs(
    args: &FindArgs,
    config: &SimConfig,
    result: &FixedPoint,
    origin: &str,
    wall: f64,
    map: &GaitMap,
) -> Result<(), CliError> {
    let mut text = report_text(result, wall, map);
    if let Some(path) = &args.out {
        let toml = config_toml(config, result, origin, map);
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
        write_summary(path, &summary(result, wall, map))?;
    }
    print_stdout(&text)
}
