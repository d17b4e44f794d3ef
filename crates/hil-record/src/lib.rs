//! Recording a run to MCAP, for Foxglove and for `hil-cli report` / `replay`, and serving it
//! live to Foxglove ([`live`]).
//!
//! The loop copies each tick into a bounded lock-free SPSC ring buffer (`rtrb`); a writer
//! thread encodes the messages (JSON for the numeric channels, protobuf for Foxglove's
//! `foxglove.FrameTransform` / `foxglove.SceneUpdate`) once, and writes them with the `mcap`
//! crate and/or hands them to the live view's WebSocket server: one queue, one encoding, two
//! outputs with the same channels ([`channels`]). A tick that finds the queue full waits for
//! room (the wait is counted): a recording never loses a tick. No real-time loop feeds a
//! recorder directly: under the real-time clock the transfer process hands its ticks to the
//! recorder process through the record channel's buffer in shared memory, which holds the
//! backlog (`ipc::record_buffer_ticks`), and the recorder process waits here instead.
//!
//! Times: `log_time = publish_time = tick * dT` in ns (0.2 ms: `tick * 200_000`), the model
//! tick. Chunks are closed at least every [`CHUNK_PERIOD_S`] of simulated time, so a killed
//! run leaves a file readable up to its last closed chunk. The file is written as
//! `<out>.<pid>.tmp` and renamed to `<out>` when complete.
//!
//! The file explains itself: metadata `hil-cli.run` holds the command, the model kind, the
//! stop rule and the run's full resolved config (TOML); metadata `hil-cli.summary`, written at
//! the end, the run's summary JSON and the recorder's counts.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod channels;
mod info;
pub mod live;
pub mod messages;
pub mod read;
mod recorder;
pub mod scene;
pub mod timing;

use std::path::PathBuf;

pub use channels::{channels, ChannelSpec};
pub use info::{default_path, fnv1a64, for_run, for_sim, parse_stop, stop_text, RunInfo};
pub use recorder::{start_for_run, tmp_path, tmp_path_for, Outputs, RecordStats, Recorder};
pub use scene::BenchScene;

/// Chunks close at least this often, s of simulated time.
pub const CHUNK_PERIOD_S: f64 = 0.1;
/// The 3D scene is published every this many model ticks (4 ms at 0.2 ms).
pub const SCENE_EVERY_TICKS: u64 = 20;
/// Ticks the queue holds (about 1.6 s of simulated time at 0.2 ms).
pub const QUEUE_TICKS: usize = 8192;
/// The metadata record with the run's description and config.
pub const RUN_METADATA: &str = "hil-cli.run";
/// The metadata record with the run's summary (written at the end).
pub const SUMMARY_METADATA: &str = "hil-cli.summary";
/// The format version in [`RUN_METADATA`].
pub const FORMAT_VERSION: &str = "1";

/// Topics.
pub mod topic {
    /// The trunk, the energies.
    pub const MODEL_STATE: &str = "/model/state";
    /// The left leg.
    pub const LEG_LEFT: &str = "/model/leg/left";
    /// The right leg.
    pub const LEG_RIGHT: &str = "/model/leg/right";
    /// The interface wrench the model took.
    pub const INTERFACE_WRENCH: &str = "/model/interface_wrench";
    /// The interface command.
    pub const INTERFACE_COMMAND: &str = "/model/interface_command";
    /// Gait events.
    pub const EVENTS: &str = "/model/events";
    /// Raw sensor wrench.
    pub const SENSOR_RAW: &str = "/bench/sensor/raw";
    /// Tared, filtered sensor wrench.
    pub const SENSOR_ADAPTED: &str = "/bench/sensor/adapted";
    /// Leg lengths, speeds, drive forces.
    pub const LEGS: &str = "/bench/legs";
    /// The bench's timing of each tick (real-time clock only).
    pub const TIMING: &str = "/bench/timing";
    /// Foot pose command / desired / limited / actual.
    pub const FOOT_POSE: &str = "/transfer/foot_pose";
    /// Limiter result, active limits, leg setpoints and commands.
    pub const CONTROL: &str = "/platform/control";
    /// Supervisor state and what it checked (every control tick), stop reason.
    pub const SUPERVISOR: &str = "/supervisor";
    /// foxglove.FrameTransform.
    pub const TF: &str = "/tf";
    /// foxglove.SceneUpdate.
    pub const SCENE: &str = "/scene";
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created, written or renamed.
    #[error("recording {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("recording {path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// The config could not be serialised.
    #[error("recording: cannot serialise the config: {0}")]
    Config(String),
    /// The live view could not open its channels.
    #[error(transparent)]
    Live(#[from] live::LiveError),
    /// The writer thread could not start.
    #[error("recording: cannot start the writer thread: {0}")]
    Thread(std::io::Error),
    /// The writer thread panicked.
    #[error("recording {0}: the writer thread panicked")]
    Panicked(String),
}
