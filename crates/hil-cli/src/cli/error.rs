//! The binary's error: what went wrong, sorted into the kinds the exit status tells apart.
//! [`CliError::exit_code`] is the one mapping from an error to the exit status; the `From`
//! impls sort each library error into its kind.

use hil_cli::perf::RecordingBenchError;
use hil_ipc::launch::LaunchError;
use hil_ipc::serve::ServeError;
use hil_ipc::IpcError;
use hil_record::RecordError;
use hil_report::report::ReportError;
use hil_run::config::ConfigError;
use hil_run::run::RunError;
use hil_run::sim::SimError;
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
        hil_run::run::end_text(.0, false)
    )]
    SafetyStop(SupervisorState),
    /// A process of a multi-process run died or stopped answering (exit 6); the others went
    /// to their safe state, the recording holds everything up to the fault.
    #[error(
        "the {process} process of the run died or stopped answering ({why}); the others went \
         to their safe state"
    )]
    ProcessFault {
        /// Which process.
        process: hil_ipc::Peer,
        /// How it ended.
        why: String,
    },
    /// This process of a multi-process run lost a peer (exit 6) and went to its safe state.
    #[error("the {process} process died or stopped answering ({why}); went to the safe state")]
    PeerLost {
        /// Which process.
        process: hil_ipc::Peer,
        /// Why it is taken as lost.
        why: String,
    },
    /// A process of a multi-process run ended with this status and printed its own error
    /// above (the run's result, a refused config, an output that could not be written).
    #[error("a process of the run ended with exit status {0} (its message is above)")]
    Exited(u8),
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
            CliError::ProcessFault { .. } | CliError::PeerLost { .. } => 6,
            CliError::Exited(code) => *code,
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
    /// Arguments `gait find --bench` cannot take.
    #[error("gait find --bench: {0}")]
    GaitBench(String),
    /// A run config the bench or the HiL loop refuses.
    #[error(transparent)]
    Run(RunError),
    /// A recording that is not MCAP, not a hil-cli recording, damaged or incomplete.
    #[error(transparent)]
    Recording(ReportError),
    /// A run id or payload layout the coupling refuses.
    #[error(transparent)]
    Ipc(IpcError),
    /// A config a process of the run refuses.
    #[error(transparent)]
    Serve(ServeError),
    /// A study file, one of its values, or a folder of another study.
    #[error(transparent)]
    Study(hil_study::StudyError),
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
    /// A thread of the run (the gait metrics') could not start.
    #[error("{0}")]
    Thread(String),
    /// This program's path (to start the run's processes) is not known.
    #[error("cannot find this program to start the run's processes: {0}")]
    Exe(std::io::Error),
    /// The resolved run config does not serialise.
    #[error("cannot write the run config for the processes: {0}")]
    ConfigToml(String),
    /// The processes' shared-memory coupling failed.
    #[error("iceoryx2 coupling: {0}")]
    Ipc(IpcError),
    /// The recording is missing ticks (kept as far as it goes, the gap in its summary).
    #[error(transparent)]
    Incomplete(ServeError),
    /// A process of the run could not be started.
    #[error(transparent)]
    Launch(LaunchError),
    /// A study's files, processes or scheduler.
    #[error(transparent)]
    Study(hil_study::StudyError),
    /// The coupling benchmark failed.
    #[error("bench ipc: {0}")]
    IpcBench(String),
}

impl From<IpcError> for CliError {
    fn from(e: IpcError) -> Self {
        match e {
            IpcError::PeerLost { peer, why } => CliError::PeerLost { process: peer, why },
            IpcError::Interrupted => CliError::PeerLost {
                process: hil_ipc::Peer::Supervisor,
                why: "interrupted".into(),
            },
            e @ (IpcError::BadRunId(_) | IpcError::LayoutMismatch { .. }) => {
                BadInput::Ipc(e).into()
            }
            e => IoFailure::Ipc(e).into(),
        }
    }
}

impl From<LaunchError> for CliError {
    fn from(e: LaunchError) -> Self {
        match e {
            LaunchError::Ipc(e) => e.into(),
            e => IoFailure::Launch(e).into(),
        }
    }
}

impl From<ServeError> for CliError {
    fn from(e: ServeError) -> Self {
        match e {
            ServeError::Ipc(e) => e.into(),
            ServeError::Run(e) => e.into(),
            ServeError::Record(e) => e.into(),
            ServeError::Csv { source, .. } => IoFailure::Csv(source).into(),
            e @ ServeError::TicksLost { .. } => IoFailure::Incomplete(e).into(),
            e => BadInput::Serve(e).into(),
        }
    }
}

impl From<hil_study::StudyError> for CliError {
    fn from(e: hil_study::StudyError) -> Self {
        if e.is_bad_input() {
            BadInput::Study(e).into()
        } else {
            IoFailure::Study(e).into()
        }
    }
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
            e @ SimError::Thread(_) => IoFailure::Thread(e.to_string()).into(),
        }
    }
}

impl From<RunError> for CliError {
    fn from(e: RunError) -> Self {
        match e {
            RunError::Csv(e) => IoFailure::Csv(e).into(),
            e @ RunError::Thread(_) => IoFailure::Thread(e.to_string()).into(),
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
