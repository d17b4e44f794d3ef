//! The binary's error: what went wrong, sorted into the kinds the exit status tells apart.
//! [`CliError::exit_code`] is the one mapping from an error to the exit status; the `From`
//! impls sort each library error into its kind.

use hil_cli::bench::RecordingBenchError;
use hil_cli::config::ConfigError;
use hil_cli::record::RecordError;
use hil_cli::report::ReportError;
use hil_cli::run::RunError;
use hil_cli::sim::SimError;
use std::path::PathBuf;
use transfer::SupervisorState;
use vpp_model::{ParamError, StepError};

/// Why a command did not succeed.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Arguments, a config file or value, or a recording that cannot be used (exit 2).
    #[error(transparent)]
    BadInput(#[from] BadInput),
    /// An output that cannot be created or written (exit 1).
    #[error(transparent)]
    Io(#[from] IoFailure),
    /// The model's state became non-finite (exit 3); the summary was written and printed.
    #[error("the model diverged: {0}")]
    ModelDiverged(StepError),
    /// The safety supervisor stopped the HiL run or the platform could not park (exit 4);
    /// the summary was written and printed.
    #[error(
        "the safety supervisor stopped the run: {}",
        hil_cli::run::end_text(.0, false)
    )]
    SafetyStop(SupervisorState),
    /// The replay differs from the recording (exit 5); the first difference was printed.
    #[error(
        "replay of {}: not reproduced ({mismatched_ticks} of {ticks} ticks differ)",
        path.display()
    )]
    NotReproduced {
        /// The recording.
        path: PathBuf,
        /// Ticks whose model messages differ.
        mismatched_ticks: usize,
        /// Ticks replayed.
        ticks: usize,
    },
}

impl CliError {
    /// The process's exit status for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Io(_) => 1,
            CliError::BadInput(_) => 2,
            CliError::ModelDiverged(_) => 3,
            CliError::SafetyStop(_) => 4,
            CliError::NotReproduced { .. } => 5,
        }
    }
}

/// Bad input: the message names the thing and what would be valid.
#[derive(Debug, thiserror::Error)]
pub enum BadInput {
    /// A config file that cannot be read or parsed, or a value out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The `--foot` argument.
    #[error("--foot: {0}")]
    Foot(ConfigError),
    /// A model config the simulation refuses (e.g. explicit Euler unstable).
    #[error("config: {0}")]
    Model(ParamError),
    /// A gait search that found no fixed point or was given bad bounds.
    #[error("gait find: {0}")]
    Gait(vpp_model::periodic::FindError),
    /// A run config the bench or the HiL loop refuses.
    #[error(transparent)]
    Run(RunError),
    /// A recording that is not MCAP, not a hil-cli recording, damaged or incomplete.
    #[error(transparent)]
    Recording(ReportError),
    /// A recording that ends early (what could be read was reported).
    #[error("{} was cut: {reason}", path.display())]
    Cut {
        /// The recording.
        path: PathBuf,
        /// Where and why reading stopped.
        reason: String,
    },
}

/// A run-time failure writing an output.
#[derive(Debug, thiserror::Error)]
pub enum IoFailure {
    /// An output file could not be created.
    #[error("cannot create {what} file {}: {source}", path.display())]
    Create {
        /// Which output (`CSV`, `summary`).
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An output file could not be written or renamed into place.
    #[error("cannot write {what} file {}: {source}", path.display())]
    Write {
        /// Which output (`CSV`, `summary`).
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Streaming the CSV trace failed.
    #[error("cannot write the CSV trace: {0}")]
    Csv(std::io::Error),
    /// Standard output could not be written.
    #[error("cannot write to standard output: {0}")]
    Stdout(std::io::Error),
    /// The recording could not be made.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A report's CSV or figures could not be written.
    #[error(transparent)]
    Report(ReportError),
}

impl From<ConfigError> for CliError {
    fn from(e: ConfigError) -> Self {
        BadInput::Config(e).into()
    }
}

impl From<RecordError> for CliError {
    fn from(e: RecordError) -> Self {
        IoFailure::Record(e).into()
    }
}

impl From<SimError> for CliError {
    fn from(e: SimError) -> Self {
        match e {
            SimError::Config(e) => BadInput::Model(e).into(),
            SimError::Csv(e) => IoFailure::Csv(e).into(),
        }
    }
}

impl From<RunError> for CliError {
    fn from(e: RunError) -> Self {
        match e {
            RunError::Csv(e) => IoFailure::Csv(e).into(),
            e => BadInput::Run(e).into(),
        }
    }
}

impl From<ReportError> for CliError {
    fn from(e: ReportError) -> Self {
        match e {
            ReportError::Write { .. } | ReportError::Plot { .. } => IoFailure::Report(e).into(),
            ReportError::Read(_) | ReportError::Invalid { .. } => BadInput::Recording(e).into(),
        }
    }
}

impl From<RecordingBenchError> for CliError {
    fn from(e: RecordingBenchError) -> Self {
        match e {
            RecordingBenchError::Run(e) => e.into(),
            RecordingBenchError::Record(e) => e.into(),
        }
    }
}
