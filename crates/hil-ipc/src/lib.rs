//! The run's parts as separate processes: the numerical model, the transfer system, the bench
//! and the recorder, coupled through iceoryx2 publish-subscribe services in shared memory.
//!
//! ```text
//!             ModelRequest (wrench)            BenchRequest (leg commands)
//!   model  <-------------------------  transfer  -------------------------->  bench
//!          ------------------------->            <--------------------------
//!             ModelReply (sample, state)           BenchReply (sensor frame)
//!                                         |
//!                                         | TickRecord per model tick, RunEnd + summary
//!                                         v
//!                                     recorder  --ack--> transfer
//!   every process <-> status (ready, running, done, safe, fault; heartbeat)
//! ```
//!
//! Lockstep (the default clock): the transfer process drives. For each base tick it sends the
//! leg commands and waits for the bench's frame; for each model tick it sends the interface
//! wrench and waits for the model's new state; every process consumes tick k's inputs before
//! it produces tick k's outputs, so a run gives the same messages as the in-process run, bit
//! for bit. The recorder acknowledges each tick; the transfer process runs at most
//! [`RECORD_WINDOW_TICKS`] ahead of it (two control ticks), so a dead recorder is noticed
//! within two control ticks and no record is lost to an overflow.
//!
//! Every service name starts with the run's prefix `hil/<run id>/` (two runs on one machine do
//! not hear each other); stale resources of killed runs are removed when a process starts
//! (iceoryx2's dead-node cleanup). A process that waits for a peer checks, while it waits,
//! whether the peer's node is dead and whether the supervisor reported a fault, and gives up
//! after the peer timeout: the fault paths of [`serve`] then bring it to its safe state.
// Unsafe code only where iceoryx2 needs it: `wire` declares its payloads zero-copy safe, and
// `realtime` makes the real-time set-up's libc calls.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod doctor;
pub mod latency;
pub mod launch;
mod link;
pub mod peer;
pub mod perf;
mod ports;
pub mod proxy;
pub mod pubsub_reference;
pub mod realtime;
pub mod recover;
pub mod serve;
pub mod wire;

pub use link::{node_name, Link, HEARTBEAT_PERIOD, PARK_PATIENCE, START_PATIENCE};
pub use peer::Peer;
pub use ports::{check_layout, Inbox, Outbox, SliceInbox, SliceOutbox, MAX_SLICE_BYTES};

use std::time::Duration;

/// The transfer process runs at most this many model ticks ahead of the recorder's
/// acknowledgements in lockstep (two control ticks of 1 ms).
pub const RECORD_WINDOW_TICKS: u64 = 10;

/// Model time the real-time clock's record channel holds at least and at most, s: the
/// recorder may fall this far behind the loop before the run stops.
pub const RECORD_BUFFER_S: (f64, f64) = (10.0, 60.0);

/// Ticks the real-time clock's record channel holds (its buffer in shared memory, filled by
/// the transfer process and drained by the recorder): the run's length at 2 s of model time a
/// stride, at least [`RECORD_BUFFER_S`]`.0` and at most a minute of ticks. A recorder that
/// falls further behind stops the run ("recording fell behind") instead of losing ticks.
/// `--record-buffer-s` (`options.record_buffer_s`) sets it instead.
pub fn record_buffer_ticks(options: &IpcOptions, time_step_s: f64, strides: u32) -> u64 {
    let (lo, hi) = RECORD_BUFFER_S;
    let model_s = options
        .record_buffer_s
        .unwrap_or_else(|| (2.0 * f64::from(strides)).clamp(lo, hi));
    (model_s / time_step_s).ceil().max(2.0) as u64
}

/// Messages the record channel holds in lockstep (the transfer process stays within
/// [`RECORD_WINDOW_TICKS`] of the acknowledgements), and the acknowledgement channel always.
pub const RECORD_LOCKSTEP_TICKS: usize = 256;

/// Ticks the record channel holds, as both its sides open it: in lockstep
/// [`RECORD_LOCKSTEP_TICKS`]; with the real-time clock the whole backlog the recorder may fall
/// behind ([`record_buffer_ticks`]).
pub fn record_channel_ticks(options: &IpcOptions, time_step_s: f64, strides: u32) -> usize {
    match options.clock {
        realtime::Clock::Realtime => record_buffer_ticks(options, time_step_s, strides) as usize,
        realtime::Clock::Lockstep => RECORD_LOCKSTEP_TICKS,
    }
}

/// How a process waits for its next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Busy-poll the subscriber (lowest latency; burns a core per waiting process).
    Spin,
    /// Busy-poll a little, then yield the core to the other processes between polls.
    SpinThenYield,
    /// Sleep on an iceoryx2 event service until the sender notifies.
    Event,
}

impl WaitStrategy {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            WaitStrategy::Spin => "spin",
            WaitStrategy::SpinThenYield => "spin-then-yield",
            WaitStrategy::Event => "event",
        }
    }

    /// How many empty polls of a wait go by between two reads of the clock (the peer checks
    /// and the timeout, every 5 ms): a busy poll reads the clock every 64th time, so that a
    /// poll is the subscriber's read alone (with the loan ahead, docs/PERFORMANCE.md "Loaned
    /// ahead": our hop 1.08-1.27x iceoryx2's own with the loan alone, 1.01-1.17x with both);
    /// a yield or a sleep between polls takes far longer than the clock read.
    pub(crate) fn polls_per_clock_read(self) -> u32 {
        match self {
            WaitStrategy::Spin => 64,
            WaitStrategy::SpinThenYield | WaitStrategy::Event => 1,
        }
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> Option<Self> {
        [
            WaitStrategy::Spin,
            WaitStrategy::SpinThenYield,
            WaitStrategy::Event,
        ]
        .into_iter()
        .find(|w| w.name() == s)
    }
}

/// What every process of a run is started with.
#[derive(Debug, Clone, PartialEq)]
pub struct IpcOptions {
    /// The run's id: the service prefix is `hil/<run_id>/`. Letters, digits, `-` and `_`.
    pub run_id: String,
    /// How to wait.
    pub wait: WaitStrategy,
    /// A peer that has sent nothing (no reply, no heartbeat) for this many control ticks of
    /// wall time is taken as lost (the wall clock never enters the physics).
    pub peer_timeout_ticks: u64,
    /// The run's control period, s: the length of one of those ticks.
    pub control_period_s: f64,
    /// Which clock drives the run.
    pub clock: realtime::Clock,
    /// With the real-time clock: the model time the record channel holds, s (`None`: from
    /// the run's length, [`record_buffer_ticks`]).
    pub record_buffer_s: Option<f64>,
}

impl IpcOptions {
    /// The peer timeout as wall time.
    pub fn peer_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.peer_timeout_ticks as f64 * self.control_period_s)
    }

    /// The peer timeout for a message: `10000 control ticks (10.0 s, --peer-timeout-ticks)`.
    pub fn peer_timeout_text(&self) -> String {
        format!(
            "{} control ticks ({:.1} s, --peer-timeout-ticks)",
            self.peer_timeout_ticks,
            self.peer_timeout().as_secs_f64()
        )
    }
}

/// Why the coupling failed.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {what}: {source}")]
    Iceoryx {
        /// What was being done.
        what: String,
        /// The iceoryx2 error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The run id is not usable in a service name.
    #[error("--run-id {0:?}: valid is 1 to 64 letters, digits, '-' or '_'")]
    BadRunId(String),
    /// A peer speaks another payload layout.
    #[error(
        "the {peer} process speaks payload layout version {theirs}, this {me} process version \
         {ours}: run processes of the same hil-cli build"
    )]
    LayoutMismatch {
        /// Who.
        peer: Peer,
        /// This process.
        me: Peer,
        /// Their version.
        theirs: u32,
        /// Ours.
        ours: u32,
    },
    /// A peer died or stopped answering.
    #[error("the {peer} process died or stopped answering ({why})")]
    PeerLost {
        /// Who.
        peer: Peer,
        /// Dead node, supervisor's fault report, or timeout.
        why: String,
    },
    /// The user interrupted the run.
    #[error("interrupted")]
    Interrupted,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::LAYOUT_VERSION;

    #[test]
    fn another_layout_version_is_refused_with_both_versions_named() {
        let mut h = wire::Header::new(wire::Kind::Hello, 1);
        assert!(check_layout(Peer::Transfer, Peer::Bench, &h).is_ok());
        h.layout_version = LAYOUT_VERSION + 1;
        let e = check_layout(Peer::Transfer, Peer::Bench, &h).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("the bench process speaks payload layout version")
                && text.contains(&format!("{}", LAYOUT_VERSION + 1))
                && text.contains(&format!("this transfer process version {LAYOUT_VERSION}")),
            "{text}"
        );
    }

    #[test]
    fn run_ids_and_wait_names() {
        for w in [
            WaitStrategy::Spin,
            WaitStrategy::SpinThenYield,
            WaitStrategy::Event,
        ] {
            assert_eq!(WaitStrategy::parse(w.name()), Some(w));
        }
        assert_eq!(node_name("r1", Peer::Bench), "hil/r1/bench");
    }
}
