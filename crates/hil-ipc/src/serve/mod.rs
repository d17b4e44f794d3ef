//! The bodies of the run's processes: `hil-cli model`, `hil-cli bench-driver`,
//! `hil-cli record` serve requests until the transfer process ends the run;
//! `hil-cli transfer` drives the run ([`run_transfer`]).
//!
//! Fault paths (a peer died or stopped answering, [`IpcError::PeerLost`]):
//! - the bench process parks the platform on its own when the transfer process is lost
//!   ([`transfer::park`] with a controller of its own) and reports `safe`;
//! - the model process reports `safe` and ends (there is nothing to park);
//! - the transfer process stops the run with [`StopReason::PeerLost`] within two control
//!   ticks of the loss, parks through the bench if the bench is alive, and ends the
//!   recording;
//! - the recorder closes the file with everything it received and the fault in the summary.

use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;

use crate::Peer;

use crate::realtime::Clock;
use crate::wire::{self, State};
use crate::{IpcError, IpcOptions, Link};
use hil_record::RecordError;
use hil_run::run::RunError;

mod bench_process;
mod model_process;
mod recorder_process;
mod transfer_process;

pub use bench_process::{serve_bench, PARK_ALONE_TIMEOUT_S};
pub use model_process::serve_model;
pub use recorder_process::{serve_recorder, RecordArgs, RunEnd};
pub use transfer_process::{not_real_time_mark, run_transfer, TransferEnd};

/// Why a process of a run failed.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The coupling failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The run could not be built or started.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The bench config was refused.
    #[error("bench: {0}")]
    Bench(#[from] virtual_bench::ConfigError),
    /// The platform config was refused.
    #[error("platform: {0}")]
    Platform(#[from] stewart::PlatformError),
    /// The model config was refused.
    #[error(transparent)]
    Model(#[from] vpp_model::ParamError),
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Records never reached the recorder: the recording is incomplete.
    #[error(
        "the recording is incomplete: {lost} of {of} ticks never reached the recorder (its \
         buffer was overwritten); the file holds the others and names the gap in its summary"
    )]
    TicksLost {
        /// Ticks missing.
        lost: u64,
        /// Ticks sent.
        of: u64,
    },
    /// Writing the CSV trace failed.
    #[error("cannot write the CSV trace {path}: {source}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// How a serving process ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ended {
    /// The transfer process ended the run.
    Done,
    /// A peer was lost; the process went to its safe state.
    Safe {
        /// The lost peer.
        lost: Peer,
        /// Why it is taken as lost.
        why: String,
        /// The process's tick when it noticed.
        tick: u64,
        /// Bench only: whether the platform parked.
        parked: Option<bool>,
    },
}

fn lost_of(e: IpcError, tick: u64) -> Result<Ended, ServeError> {
    match e {
        IpcError::PeerLost { peer, why } => Ok(Ended::Safe {
            lost: peer,
            why,
            tick,
            parked: None,
        }),
        IpcError::Interrupted => Ok(Ended::Safe {
            lost: Peer::Supervisor,
            why: "interrupted".into(),
            tick,
            parked: None,
        }),
        e => Err(e.into()),
    }
}

/// With the real-time clock: the process's real-time set-up, reported on stderr. True if the
/// clock is real-time.
fn realtime_start(options: &IpcOptions, me: Peer) -> bool {
    if options.clock != Clock::Realtime {
        return false;
    }
    for note in crate::realtime::setup(me, options.wait) {
        eprintln!("{me} process: {note}");
    }
    true
}

/// Waits until `peer` reported one of `states`.
fn wait_state(link: &Rc<RefCell<Link>>, peer: Peer, states: &[State]) -> Result<(), IpcError> {
    let code = wire::peer_code(peer);
    let deadline = std::time::Instant::now() + link.borrow().options().peer_timeout();
    loop {
        let mut found = false;
        link.borrow_mut().poll_status(|s| {
            if s.process == code && s.state().is_ok_and(|st| states.contains(&st)) {
                found = true;
            }
        })?;
        if found {
            return Ok(());
        }
        if let Some(p) = link.borrow_mut().dead_peer(&[peer]) {
            return Err(IpcError::PeerLost {
                peer: p,
                why: "its node is dead".into(),
            });
        }
        if std::time::Instant::now() > deadline {
            return Err(IpcError::PeerLost {
                peer,
                why: "it did not report".into(),
            });
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}
