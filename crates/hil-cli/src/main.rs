//! `hil-cli`: the command-line front end of the prosthetic-foot HiL bench.
//!
//! Exit status: 0 the command ran (a fall is a result, see the summary), 1 a run-time failure
//! (I/O), 2 bad input (arguments, config file, config values), 3 the model diverged.

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use hil_cli::config::HilConfig;
use hil_cli::output::{write_atomic, AtomicFile};
use hil_cli::sim::simulate;
use std::path::PathBuf;
use std::process::ExitCode;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

#[derive(Parser)]
#[command(
    name = "hil-cli",
    version,
    about = "Hardware-in-the-loop bench for prosthetic feet"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum ModelArg {
    /// The original VPP biped (Maus et al. 2010).
    Vpp,
    /// The amputee model of Insam et al. (2021) with the analytic foot.
    Amputee,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate the walking model alone (no bench).
    Sim {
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
        /// Write the trace at every step here (CSV, units in the header).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Write the summary here (JSON).
        #[arg(long)]
        summary_json: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Sim {
            model,
            config,
            strides,
            steps,
            csv,
            summary_json,
        } => {
            let config = match HilConfig::load(config.as_deref()) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let kind = match model {
                ModelArg::Vpp => ModelKind::Vpp,
                ModelArg::Amputee => ModelKind::Amputee,
            };
            let stop = match (strides, steps) {
                (_, Some(n)) => StopRule::Steps(n),
                (Some(n), None) => StopRule::Strides(n),
                (None, None) => StopRule::Strides(1),
            };
            let report = simulate(&config, kind, stop);
            let written = (|| -> anyhow::Result<()> {
                if let Some(path) = &csv {
                    let mut f = AtomicFile::create(path)
                        .with_context(|| format!("cannot create CSV file {}", path.display()))?;
                    report
                        .write_csv(f.writer())
                        .with_context(|| format!("cannot write CSV file {}", path.display()))?;
                    f.commit()
                        .with_context(|| format!("cannot write CSV file {}", path.display()))?;
                }
                if let Some(path) = &summary_json {
                    let text = serde_json::to_string_pretty(&report.summary_json())? + "\n";
                    write_atomic(path, text.as_bytes())
                        .with_context(|| format!("cannot write summary file {}", path.display()))?;
                }
                Ok(())
            })();
            print!("{}", report.human_summary());
            if let Err(e) = written {
                eprintln!("error: {e:#}");
                return ExitCode::from(1);
            }
            if report.outcome.diverged.is_some() {
                return ExitCode::from(3);
            }
            ExitCode::SUCCESS
        }
    }
}
