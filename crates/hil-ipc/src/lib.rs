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
pub mod perf;
pub mod proxy;
pub mod pubsub_reference;
pub mod realtime;
pub mod recover;
pub mod serve;
pub mod wire;

use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use transfer::Peer;

use wire::{Status, LAYOUT_VERSION};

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

fn ice<E: std::error::Error + Send + Sync + 'static>(
    what: impl Into<String>,
) -> impl FnOnce(E) -> IpcError {
    let what = what.into();
    move |e| IpcError::Iceoryx {
        what,
        source: Box::new(e),
    }
}

/// How many subscribers a publish-subscribe service has room for, and how many messages each
/// holds: its shared memory is `subscribers x buffer` messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Shape {
    subscribers: usize,
    buffer: usize,
}

impl Shape {
    /// Every service but the real-time record channel: 8 subscribers of 256 messages.
    const DEFAULT: Shape = Shape {
        subscribers: 8,
        buffer: 256,
    };

    /// One subscriber of `buffer` messages.
    fn single(buffer: usize) -> Shape {
        Shape {
            subscribers: 1,
            buffer: buffer.max(1),
        }
    }
}

/// The sending side of a service (and its event notifier with [`WaitStrategy::Event`]).
pub struct Outbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Option<Notifier<ipc::Service>>,
    name: String,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Outbox<T> {
    /// Sends `value` (copied into shared memory); the number of subscribers reached.
    pub fn send(&self, value: T) -> Result<usize, IpcError> {
        let n = self
            .publisher
            .send_copy(value)
            .map_err(ice(format!("send on {}", self.name)))?;
        if let Some(n) = &self.notifier {
            n.notify()
                .map_err(ice(format!("notify on {}", self.name)))?;
        }
        Ok(n)
    }

    /// Sends `value` without waking the receiver: it finds it at its next wake-up (a
    /// notification of a later [`Outbox::send`], or its wait's 1 ms timeout).
    pub fn send_quietly(&self, value: T) -> Result<usize, IpcError> {
        self.publisher
            .send_copy(value)
            .map_err(ice(format!("send on {}", self.name)))
    }
}

/// The receiving side of a service.
pub struct Inbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Option<Listener<ipc::Service>>,
    name: String,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    /// The next message, if one is there (never blocks).
    pub fn try_receive(&self) -> Result<Option<T>, IpcError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(ice(format!("receive on {}", self.name)))?
            .map(|s| *s.payload()))
    }

    /// Waits a little for a message (the strategy's one wait), without returning it.
    fn idle(&self, wait: WaitStrategy, spins: &mut u32) {
        match wait {
            WaitStrategy::Spin => std::hint::spin_loop(),
            WaitStrategy::SpinThenYield => {
                *spins += 1;
                if *spins > 200 {
                    std::thread::yield_now();
                } else {
                    std::hint::spin_loop();
                }
            }
            WaitStrategy::Event => {
                if let Some(l) = &self.listener {
                    // Drain the notifications; a missed one only costs the 1 ms timeout.
                    let _ = l.timed_wait(|_| {}, Duration::from_millis(1));
                }
            }
        }
    }
}

/// Checks the layout version of a hello `header` from `peer`, received by `me`.
pub fn check_layout(me: Peer, peer: Peer, header: &wire::Header) -> Result<(), IpcError> {
    if header.layout_version != LAYOUT_VERSION {
        return Err(IpcError::LayoutMismatch {
            peer,
            me,
            theirs: header.layout_version,
            ours: LAYOUT_VERSION,
        });
    }
    Ok(())
}

/// `open_or_create` of a service, tried again for up to a second: when two processes create
/// the same service at the same moment, iceoryx2 can refuse the one that came second while
/// the first is still writing it (it "does not exist" yet, or is "being created").
fn retry_open<R, E: std::error::Error + Send + Sync + 'static>(
    topic: &str,
    mut open: impl FnMut() -> Result<R, E>,
) -> Result<R, IpcError> {
    let mut tries = 0;
    loop {
        match open() {
            Ok(r) => return Ok(r),
            Err(e) if tries >= 200 => return Err(ice(format!("open service {topic}"))(e)),
            Err(_) => {
                tries += 1;
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    }
}

/// A publisher of byte strings (the run's summary JSON), up to [`MAX_SLICE_BYTES`].
pub struct SliceOutbox {
    publisher: Publisher<ipc::Service, [u8], ()>,
    name: String,
}

/// The largest byte string a [`SliceOutbox`] sends.
pub const MAX_SLICE_BYTES: usize = 4 << 20;

impl SliceOutbox {
    /// Sends `bytes`.
    pub fn send(&self, bytes: &[u8]) -> Result<usize, IpcError> {
        let sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(ice(format!("loan on {}", self.name)))?;
        sample
            .write_from_slice(bytes)
            .send()
            .map_err(ice(format!("send on {}", self.name)))
    }
}

/// A subscriber of byte strings.
pub struct SliceInbox {
    subscriber: Subscriber<ipc::Service, [u8], ()>,
    name: String,
}

impl SliceInbox {
    /// The next byte string, if one is there.
    pub fn try_receive(&self) -> Result<Option<Vec<u8>>, IpcError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(ice(format!("receive on {}", self.name)))?
            .map(|s| s.payload().to_vec()))
    }
}

/// One process's attachment to a run: its iceoryx2 node, the status service, the options.
pub struct Link {
    node: Node<ipc::Service>,
    options: IpcOptions,
    me: Peer,
    status_out: Outbox<Status>,
    status_in: Inbox<Status>,
    /// The peers the supervisor reported lost, first first.
    faults: Vec<Peer>,
    /// Peers seen alive (their nodes listed).
    seen: Vec<Peer>,
    /// Calls of [`Link::heartbeat`].
    beats: u64,
    /// When the last heartbeat went out.
    last_beat: std::cell::Cell<Instant>,
    /// The tick of the last [`Link::heartbeat`] (the tick a waiting process's beats carry).
    last_tick: u64,
    /// Peers heard from (any status: ready, heartbeat, done, ...). Until a peer has said it
    /// is there, a wait for it allows [`START_PATIENCE`]: a process still starting on a
    /// loaded machine is not a lost one.
    heard: Vec<Peer>,
}

/// While the platform parks, a bench whose node is alive is waited for at least this long
/// before it counts as lost (the peer timeout if that is longer): a slow bench on a loaded
/// machine must not turn a park into a failed one.
pub const PARK_PATIENCE: Duration = Duration::from_secs(60);

/// Until a peer has said it is there (its first status), a wait for it allows at least this
/// long: starting a process and its iceoryx2 node can take seconds on a loaded machine, and the
/// peer timeout is for a peer that stopped answering, not one that has not started yet.
pub const START_PATIENCE: Duration = Duration::from_secs(30);

/// How often a busy process says it is alive (a peer waiting for it resets its timeout).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(20);

/// The node name of `peer` in the run `run_id`.
pub fn node_name(run_id: &str, peer: Peer) -> String {
    format!("hil/{run_id}/{}", peer.name())
}

impl Link {
    /// Joins the run of `options` as `me`: removes what dead nodes of earlier runs left,
    /// creates the node and the status ports.
    pub fn new(options: &IpcOptions, me: Peer) -> Result<Self, IpcError> {
        let id = &options.run_id;
        if id.is_empty()
            || id.len() > 64
            || !id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(IpcError::BadRunId(id.clone()));
        }
        set_log_level(LogLevel::Error);
        let name: NodeName = node_name(id, me)
            .as_str()
            .try_into()
            .map_err(ice("node name"))?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(ice("create node"))?;
        node.try_cleanup_dead_nodes();
        let status_out = Self::outbox_of(&node, options, "status", 16, Shape::DEFAULT)?;
        let status_in = Self::inbox_of(&node, options, "status", 64, Shape::DEFAULT)?;
        Ok(Self {
            node,
            options: options.clone(),
            me,
            status_out,
            status_in,
            faults: Vec::new(),
            seen: Vec::new(),
            beats: 0,
            last_beat: std::cell::Cell::new(Instant::now()),
            last_tick: 0,
            heard: Vec::new(),
        })
    }

    /// This process.
    pub fn me(&self) -> Peer {
        self.me
    }

    /// The options.
    pub fn options(&self) -> &IpcOptions {
        &self.options
    }

    fn service_name(options: &IpcOptions, topic: &str) -> Result<ServiceName, IpcError> {
        format!("hil/{}/{topic}", options.run_id)
            .as_str()
            .try_into()
            .map_err(ice(format!("service name {topic}")))
    }

    fn pubsub<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        node: &Node<ipc::Service>,
        options: &IpcOptions,
        topic: &str,
        shape: Shape,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        IpcError,
    > {
        let name = Self::service_name(options, topic)?;
        retry_open(topic, || {
            node.service_builder(&name)
                .publish_subscribe::<T>()
                .max_publishers(8)
                .max_subscribers(shape.subscribers)
                .max_nodes(8)
                .subscriber_max_buffer_size(shape.buffer)
                .history_size(0)
                .enable_safe_overflow(true)
                .open_or_create()
        })
    }

    fn event(
        node: &Node<ipc::Service>,
        options: &IpcOptions,
        topic: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, IpcError> {
        let name = Self::service_name(options, &format!("{topic}/event"))?;
        retry_open(topic, || {
            node.service_builder(&name)
                .event()
                .max_notifiers(8)
                .max_listeners(8)
                .max_nodes(8)
                .open_or_create()
        })
    }

    fn outbox_of<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        node: &Node<ipc::Service>,
        options: &IpcOptions,
        topic: &str,
        loans: usize,
        shape: Shape,
    ) -> Result<Outbox<T>, IpcError> {
        let publisher = Self::pubsub::<T>(node, options, topic, shape)?
            .publisher_builder()
            .max_loaned_samples(loans.max(1))
            .create()
            .map_err(ice(format!("publisher {topic}")))?;
        let notifier = match options.wait {
            WaitStrategy::Event => Some(
                Self::event(node, options, topic)?
                    .notifier_builder()
                    .create()
                    .map_err(ice(format!("notifier {topic}")))?,
            ),
            _ => None,
        };
        Ok(Outbox {
            publisher,
            notifier,
            name: topic.to_string(),
        })
    }

    fn inbox_of<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        node: &Node<ipc::Service>,
        options: &IpcOptions,
        topic: &str,
        buffer: usize,
        shape: Shape,
    ) -> Result<Inbox<T>, IpcError> {
        let subscriber = Self::pubsub::<T>(node, options, topic, shape)?
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, shape.buffer))
            .create()
            .map_err(ice(format!("subscriber {topic}")))?;
        let listener = match options.wait {
            WaitStrategy::Event => Some(
                Self::event(node, options, topic)?
                    .listener_builder()
                    .create()
                    .map_err(ice(format!("listener {topic}")))?,
            ),
            _ => None,
        };
        Ok(Inbox {
            subscriber,
            listener,
            name: topic.to_string(),
        })
    }

    /// A publisher on `topic` of this run.
    pub fn outbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &str,
    ) -> Result<Outbox<T>, IpcError> {
        Self::outbox_of(&self.node, &self.options, topic, 4, Shape::DEFAULT)
    }

    /// A publisher on `topic` whose one subscriber holds up to `capacity` messages: the
    /// real-time clock's record channel, where the buffer in shared memory is the recording's
    /// backlog ([`Link::buffered_inbox`] on the other side, with the same `capacity`).
    pub fn buffered_outbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &str,
        capacity: usize,
    ) -> Result<Outbox<T>, IpcError> {
        Self::outbox_of(&self.node, &self.options, topic, 4, Shape::single(capacity))
    }

    /// The subscriber of a [`Link::buffered_outbox`], holding up to `capacity` messages.
    pub fn buffered_inbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &str,
        capacity: usize,
    ) -> Result<Inbox<T>, IpcError> {
        let shape = Shape::single(capacity);
        Self::inbox_of(&self.node, &self.options, topic, shape.buffer, shape)
    }

    /// A subscriber on `topic` of this run, holding up to `buffer` messages.
    pub fn inbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &str,
        buffer: usize,
    ) -> Result<Inbox<T>, IpcError> {
        Self::inbox_of(&self.node, &self.options, topic, buffer, Shape::DEFAULT)
    }

    fn slices(
        &self,
        topic: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>,
        IpcError,
    > {
        let name = Self::service_name(&self.options, topic)?;
        retry_open(topic, || {
            self.node
                .service_builder(&name)
                .publish_subscribe::<[u8]>()
                .max_publishers(4)
                .max_subscribers(8)
                .max_nodes(8)
                .subscriber_max_buffer_size(4)
                .history_size(0)
                .open_or_create()
        })
    }

    /// A publisher of byte strings on `topic`.
    pub fn slice_outbox(&self, topic: &str) -> Result<SliceOutbox, IpcError> {
        let publisher = self
            .slices(topic)?
            .publisher_builder()
            .initial_max_slice_len(MAX_SLICE_BYTES)
            .create()
            .map_err(ice(format!("publisher {topic}")))?;
        Ok(SliceOutbox {
            publisher,
            name: topic.to_string(),
        })
    }

    /// A subscriber of byte strings on `topic`.
    pub fn slice_inbox(&self, topic: &str) -> Result<SliceInbox, IpcError> {
        let subscriber = self
            .slices(topic)?
            .subscriber_builder()
            .buffer_size(4)
            .create()
            .map_err(ice(format!("subscriber {topic}")))?;
        Ok(SliceInbox {
            subscriber,
            name: topic.to_string(),
        })
    }

    /// Publishes a heartbeat (status `running` at `tick`) if the last one is older than
    /// [`HEARTBEAT_PERIOD`]; cheap to call every tick.
    pub fn heartbeat(&mut self, tick: u64) -> Result<(), IpcError> {
        self.beats += 1;
        self.last_tick = tick;
        if self.beats % 64 != 0 {
            return Ok(());
        }
        self.beat_if_due()
    }

    /// Publishes a heartbeat if the last one is older than [`HEARTBEAT_PERIOD`]. A process
    /// that waits for one peer beats too: the peers that wait for it must not take it for
    /// lost while it waits (a bench waiting for the transfer process's next request while the
    /// transfer process waits for a stopped model would otherwise time out in the same
    /// moment, and the park would have no bench).
    fn beat_if_due(&self) -> Result<(), IpcError> {
        let tick = self.last_tick;
        let now = Instant::now();
        if now.duration_since(self.last_beat.get()) < HEARTBEAT_PERIOD {
            return Ok(());
        }
        self.last_beat.set(now);
        self.status(wire::state::RUNNING, tick, None)
    }

    /// Publishes this process's status.
    pub fn status(&self, state: u32, tick: u64, fault: Option<Peer>) -> Result<(), IpcError> {
        self.status_out
            .send(Status {
                header: wire::Header::new(0, 0),
                process: wire::peer_code(self.me),
                state,
                tick,
                fault_process: fault.map_or(u32::MAX, wire::peer_code),
                pid: std::process::id(),
            })
            .map(|_| ())
    }

    /// Reads the status messages that arrived; the statuses of others go to `seen`. Returns
    /// the first peer the supervisor reported lost.
    pub fn poll_status(&mut self, mut seen: impl FnMut(&Status)) -> Result<Option<Peer>, IpcError> {
        while let Some(s) = self.status_in.try_receive()? {
            let from = wire::peer_of(s.process);
            if !self.heard.contains(&from) {
                self.heard.push(from);
            }
            if s.state == wire::state::FAULT && s.fault_process != u32::MAX {
                let p = wire::peer_of(s.fault_process);
                if !self.faults.contains(&p) {
                    self.faults.push(p);
                }
            }
            seen(&s);
        }
        Ok(self.faults.first().copied())
    }

    /// Whether the supervisor reported `peer` lost (as of the last [`Link::poll_status`]).
    pub fn is_reported_lost(&self, peer: Peer) -> bool {
        self.faults.contains(&peer)
    }

    /// The first of `peers` whose node is dead (or gone after it was seen alive).
    pub fn dead_peer(&mut self, peers: &[Peer]) -> Option<Peer> {
        let mut alive = Vec::new();
        let mut dead = Vec::new();
        let names: Vec<(Peer, String)> = peers
            .iter()
            .map(|p| (*p, node_name(&self.options.run_id, *p)))
            .collect();
        let _ = Node::<ipc::Service>::list(self.node.config(), |state| {
            let (details, is_dead) = match &state {
                NodeState::Alive(v) => (v.details().clone(), false),
                NodeState::Dead(v) => (v.details().clone(), true),
                _ => (None, false),
            };
            if let Some(d) = details {
                for (p, n) in &names {
                    if d.name().as_str() == n {
                        if is_dead {
                            dead.push(*p);
                        } else {
                            alive.push(*p);
                        }
                    }
                }
            }
            CallbackProgression::Continue
        });
        for p in &alive {
            if !self.seen.contains(p) {
                self.seen.push(*p);
            }
        }
        dead.first().copied().or_else(|| {
            peers
                .iter()
                .find(|p| self.seen.contains(p) && !alive.contains(p))
                .copied()
        })
    }

    /// True once the user asked the process to end (Ctrl-C, SIGTERM). Only the transfer
    /// process acts on it (it stops the run in order and ends the others); the other
    /// processes of a run ignore it and follow the transfer process's shutdown, so Ctrl-C
    /// on the whole process group ends the run the same orderly way.
    pub fn interrupted(&self) -> bool {
        self.me == Peer::Transfer && self.node.wait(Duration::ZERO).is_err()
    }

    /// Waits for the next message on `inbox` from `from` that `accept` takes (others are
    /// dropped: stale replies of an earlier exchange); see [`Link::wait_poll`].
    pub fn wait_for<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &mut self,
        inbox: &Inbox<T>,
        from: Peer,
        watch: &[Peer],
        mut accept: impl FnMut(&T) -> bool,
    ) -> Result<T, IpcError> {
        self.wait_poll(inbox, from, watch, || {
            while let Some(m) = inbox.try_receive()? {
                if accept(&m) {
                    return Ok(Some(m));
                }
            }
            Ok(None)
        })
    }

    /// Waits until `poll` returns something, idling on `inbox`'s strategy between polls.
    /// While it waits, it checks every 5 ms that `from` (and `watch`) are alive, that the
    /// supervisor reported no fault and that the user did not interrupt, and it gives up
    /// after the peer timeout.
    pub fn wait_poll<T: std::fmt::Debug + ZeroCopySend + Copy + 'static, R>(
        &mut self,
        inbox: &Inbox<T>,
        from: Peer,
        watch: &[Peer],
        poll: impl FnMut() -> Result<Option<R>, IpcError>,
    ) -> Result<R, IpcError> {
        let timeout = self.options.peer_timeout();
        self.wait_poll_within(inbox, from, watch, timeout, poll)
    }

    /// [`Link::wait_poll`] giving up after `timeout` of silence instead of the peer timeout
    /// (a dead node or the supervisor's report still ends the wait at once).
    pub fn wait_poll_within<T: std::fmt::Debug + ZeroCopySend + Copy + 'static, R>(
        &mut self,
        inbox: &Inbox<T>,
        from: Peer,
        watch: &[Peer],
        timeout: Duration,
        mut poll: impl FnMut() -> Result<Option<R>, IpcError>,
    ) -> Result<R, IpcError> {
        let start = Instant::now();
        let mut last_check = start;
        let mut last_heard = start;
        let mut spins = 0;
        let from_code = wire::peer_code(from);
        loop {
            if let Some(r) = poll()? {
                return Ok(r);
            }
            let now = Instant::now();
            if now.duration_since(last_check) >= Duration::from_millis(5) {
                last_check = now;
                self.beat_if_due()?;
                let mut peers = vec![from];
                peers.extend_from_slice(watch);
                // A heartbeat of the peer we wait for: it is busy, not gone.
                self.poll_status(|s| {
                    if s.process == from_code {
                        last_heard = now;
                    }
                })?;
                if let Some(p) = self.faults.iter().find(|p| peers.contains(p)) {
                    return Err(IpcError::PeerLost {
                        peer: *p,
                        why: "the supervisor reported it lost".into(),
                    });
                }
                if let Some(p) = self.dead_peer(&peers) {
                    return Err(IpcError::PeerLost {
                        peer: p,
                        why: "its node is dead".into(),
                    });
                }
                if self.interrupted() {
                    return Err(IpcError::Interrupted);
                }
                // A peer that has not said it is there yet may still be starting.
                let limit = match self.heard.contains(&from) {
                    true => timeout,
                    false => timeout.max(START_PATIENCE),
                };
                if now.duration_since(last_heard) >= limit {
                    let why = match timeout == self.options.peer_timeout() {
                        true => format!("no answer for {}", self.options.peer_timeout_text()),
                        false => format!("no answer for {:.1} s", timeout.as_secs_f64()),
                    };
                    return Err(IpcError::PeerLost { peer: from, why });
                }
            }
            inbox.idle(self.options.wait, &mut spins);
        }
    }

    /// The hello of a connection: sends `msg` on `out` every 20 ms until `inbox` has the
    /// reply `accept` takes (the peer may still be creating its ports), or the peer timeout.
    pub fn hello<Q, R>(
        &mut self,
        out: &Outbox<Q>,
        msg: Q,
        inbox: &Inbox<R>,
        peer: Peer,
        accept: impl Fn(&R) -> bool,
    ) -> Result<R, IpcError>
    where
        Q: std::fmt::Debug + ZeroCopySend + Copy + 'static,
        R: std::fmt::Debug + ZeroCopySend + Copy + 'static,
    {
        // The peer may still be starting: at least START_PATIENCE, and its death or the
        // supervisor's report of it ends the wait at once.
        let patience = self.options.peer_timeout().max(START_PATIENCE);
        let deadline = Instant::now() + patience;
        loop {
            out.send(msg)?;
            for _ in 0..20 {
                std::thread::sleep(Duration::from_millis(1));
                while let Some(r) = inbox.try_receive()? {
                    if accept(&r) {
                        return Ok(r);
                    }
                }
            }
            self.beat_if_due()?;
            self.poll_status(|_| {})?;
            if self.faults.contains(&peer) {
                return Err(IpcError::PeerLost {
                    peer,
                    why: "the supervisor reported it lost before it answered the hello".into(),
                });
            }
            if Instant::now() > deadline {
                return Err(IpcError::PeerLost {
                    peer,
                    why: format!(
                        "no answer to the hello within {:.1} s",
                        patience.as_secs_f64()
                    ),
                });
            }
            if self.interrupted() {
                return Err(IpcError::Interrupted);
            }
        }
    }

    /// Checks a hello's layout version ([`check_layout`]).
    pub fn check_layout(&self, peer: Peer, header: &wire::Header) -> Result<(), IpcError> {
        check_layout(self.me, peer, header)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn another_layout_version_is_refused_with_both_versions_named() {
        let mut h = wire::Header::new(wire::kind::HELLO, 1);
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
