//! `hil-cli sim`: the walking model alone (no bench).

use super::args::Outputs;
use super::error::CliError;
use super::outputs::{finish_recorder, print_stdout, start_recorder};
use clap::{Args, ValueEnum};
use hil_record::for_sim;
use hil_run::config::SimConfig;
use hil_run::sim::simulate_with;
use std::path::PathBuf;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

/// Which walking model.
#[derive(Clone, Copy, ValueEnum)]
pub enum ModelArg {
    /// The original VPP biped (Maus et al. 2010).
    Vpp,
    /// The amputee model of Insam et al. (2021) with the analytic foot.
    Amputee,
}

impl From<ModelArg> for ModelKind {
    fn from(m: ModelArg) -> Self {
        match m {
            ModelArg::Vpp => ModelKind::Vpp,
            ModelArg::Amputee => ModelKind::Amputee,
        }
    }
}

/// The arguments of `sim`.
#[derive(Args)]
pub struct SimArgs {
    /// Which model.
    #[arg(long, value_enum, default_value = "amputee")]
    model: ModelArg,
    /// Config file (TOML); the embedded configs/default.toml when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Gait cycles to run, each from left midstance to the next left midstance.
    #[arg(long, conflicts_with = "steps", value_parser = clap::value_parser!(u32).range(1..))]
    strides: Option<u32>,
    /// Stop after this many touch-downs instead.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    steps: Option<u32>,
    #[command(flatten)]
    outputs: Outputs,
}

/// Simulates, writes the outputs, prints the summary.
pub fn sim(args: SimArgs) -> Result<(), CliError> {
    let config = SimConfig::load(args.config.as_deref())?;
    let kind = args.model.into();
    let stop = match (args.strides, args.steps) {
        (_, Some(n)) => StopRule::Steps(n),
        (Some(n), None) => StopRule::Strides(n),
        (None, None) => StopRule::Strides(1),
    };
    // Both outputs are written to temporary files and renamed only when the run and both
    // files are complete: an error leaves neither.
    let mut csv = args.outputs.create_csv()?;
    let mut recorder = match args.outputs.record_to() {
        None => None,
        Some(out) => Some(start_recorder(for_sim(&config, kind, stop)?, None, out)?),
    };
    let report = simulate_with(
        &config,
        kind,
        stop,
        csv.as_mut().map(|f| f.writer() as &mut dyn std::io::Write),
        |s, e| {
            if let Some(r) = recorder.as_mut() {
                r.model_tick(s, e);
            }
        },
    )?;
    let summary = report.summary_json();
    args.outputs.commit(csv, &summary)?;
    let mut text = report.human_summary();
    if let Some(r) = recorder {
        text.push_str(&finish_recorder(r, None, &summary)?);
    }
    print_stdout(&text)?;
    match &report.outcome.diverged {
        Some(e) => Err(CliError::ModelDiverged(e.clone())),
        None => Ok(()),
    }
}
