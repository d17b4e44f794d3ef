//! One process's attachment to a run ([`Link`]): its iceoryx2 node, the ports it opens, the
//! status service (ready, heartbeat, done, safe, fault) and the waits that watch the peers.

use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::ports::{check_layout, ice, retry_open, Shape};
use crate::wire::Status;
use crate::{wire, Inbox, IpcError, IpcOptions, Outbox, Peer, SliceInbox, SliceOutbox};
use crate::{WaitStrategy, MAX_SLICE_BYTES};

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
                .max_publishers(shape.publishers)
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
        let outbox = Outbox {
            publisher,
            notifier,
            name: topic.to_string(),
            ahead: std::cell::RefCell::new(None),
        };
        outbox.loan_ahead();
        Ok(outbox)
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

    /// The publisher of a channel between two processes ([`Link::pair_inbox`] on the other
    /// side, with the same `capacity`): one publisher, one subscriber holding up to `capacity`
    /// messages. Every request and reply channel of a run is one (the bench's, the model's, the
    /// recorder's). With the real-time clock the buffer in shared memory is a backlog: the
    /// bench's frames, the recording's tick records.
    pub fn pair_outbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &str,
        capacity: usize,
    ) -> Result<Outbox<T>, IpcError> {
        Self::outbox_of(&self.node, &self.options, topic, 4, Shape::pair(capacity))
    }

    /// The subscriber of a [`Link::pair_outbox`], holding up to `capacity` messages.
    pub fn pair_inbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &str,
        capacity: usize,
    ) -> Result<Inbox<T>, IpcError> {
        let shape = Shape::pair(capacity);
        Self::inbox_of(&self.node, &self.options, topic, shape.buffer, shape)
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
        self.status(wire::State::Running, tick, None)
    }

    /// Publishes this process's status.
    pub fn status(
        &self,
        state: wire::State,
        tick: u64,
        fault: Option<Peer>,
    ) -> Result<(), IpcError> {
        self.status_out
            .send(Status {
                header: wire::Header::new(wire::Kind::Message, 0),
                process: wire::peer_code(self.me),
                state: state.code(),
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
            if s.state() == Ok(wire::State::Fault) && s.fault_process != u32::MAX {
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
        let mut polls = 0u32;
        let clock_every = self.options.wait.polls_per_clock_read();
        let from_code = wire::peer_code(from);
        loop {
            if let Some(r) = poll()? {
                return Ok(r);
            }
            polls = polls.wrapping_add(1);
            if polls % clock_every != 0 {
                inbox.idle(self.options.wait, &mut spins);
                continue;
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
