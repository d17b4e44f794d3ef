//! Arguments more than one subcommand takes: the run set-up (`run`, `bench`) and the outputs
//! (`run`, `sim`).

use super::error::{BadInput, CliError};
use clap::{Args, ValueEnum};
use hil_run::config::SimConfig;
use hil_run::run_config::{foot_from_arg, RunConfig};
use std::path::PathBuf;

/// The rapier scene's fidelity.
#[derive(Clone, Copy, ValueEnum)]
pub enum FidelityArg {
    /// Every leg a cylinder and a piston on its joints.
    Full,
    /// The legs as force elements, their masses lumped into the plate (about 3x cheaper).
    Lean,
}

impl From<FidelityArg> for virtual_bench::Fidelity {
    fn from(f: FidelityArg) -> Self {
        match f {
            FidelityArg::Full => virtual_bench::Fidelity::Full,
            FidelityArg::Lean => virtual_bench::Fidelity::Lean,
        }
    }
}

/// What `run` and `bench` set up: the config, the foot, the strides, the scene's fidelity.
#[derive(Args)]
pub struct RunSetup {
    /// Run config (TOML); the embedded configs/run-default.toml when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The foot: c-walk, soft, rigid (shipped), twin-axial (the twin's analytic foot, for
    /// checking the coupling) or a foot config file.
    #[arg(long)]
    foot: Option<String>,
    /// A model config file (`[model.*]`, as `sim --config` takes, e.g. from `gait find`)
    /// instead of the run config's model.
    #[arg(long)]
    model_config: Option<PathBuf>,
    /// Gait cycles to run, each from left midstance to the next left midstance.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub strides: u32,
    /// The rapier scene's fidelity (overrides the bench config's `physics.fidelity`).
    #[arg(long, value_enum)]
    fidelity: Option<FidelityArg>,
}

impl RunSetup {
    /// The run config with the `--foot` and `--fidelity` overrides.
    pub fn load(&self) -> Result<RunConfig, CliError> {
        let mut config = RunConfig::load(self.config.as_deref())?;
        if let Some(path) = &self.model_config {
            config.model = SimConfig::load(Some(path))?.model;
        }
        if let Some(f) = &self.foot {
            config.foot = foot_from_arg(f).map_err(BadInput::Foot)?;
        }
        if let Some(f) = self.fidelity {
            config.bench.physics.fidelity = f.into();
        }
        Ok(config)
    }
}

/// What `run` and `sim` write: the trace, the summary, the recording.
#[derive(Args)]
pub struct Outputs {
    /// Write the trace at every model step (0.2 ms) here (CSV, units in the header).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write the summary here (JSON).
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Record the run to this MCAP file (default: runs/<command>-<foot>-<config hash>.mcap).
    #[arg(long, conflicts_with = "no_record")]
    out: Option<PathBuf>,
    /// Do not record the run.
    #[arg(long)]
    no_record: bool,
}

impl Outputs {
    /// `None`: do not record; `Some(path)`: record to `path`, or the default path for `None`.
    pub fn record_to(&self) -> Option<Option<PathBuf>> {
        (!self.no_record).then(|| self.out.clone())
    }
}
