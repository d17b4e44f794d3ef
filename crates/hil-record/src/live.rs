//! The live view (`hil-cli run --live`): the recording's channels, with the same topics and
//! schemas, served over the Foxglove WebSocket protocol (`foxglove.websocket.v1`) by the
//! `foxglove` crate's server, while the run goes on.
//!
//! The loop never waits for a viewer: it hands its ticks to the recorder's bounded lock-free
//! queue as always, and the recorder's writer thread, which encodes each message once, writes
//! it to the file (if any) and hands it to the server (if a viewer subscribed to its channel).
//! Handing a message to the server does not block either: the server queues it for each
//! subscribed viewer, up to [`BACKLOG_MESSAGES`] per viewer, and drops that viewer's oldest
//! queued message when a slow viewer lets the queue fill.
//!
//! What a viewer does not get is counted ([`LiveStats`]): ticks the loop's queue dropped (the
//! recording lost them too), messages of channels no viewer had subscribed to (no viewer yet,
//! or one that shows other channels), and the server's own drops for a slow viewer are
//! flagged: the SDK does not count them, it reports that a viewer's queue was full
//! ([`LiveStats::backlog_full_reports`]).
//!
//! Times: each message carries its simulated time (`tick * dT`, as in the file), so the viewer's
//! clock is the run's simulated time, from 1970-01-01 00:00:00 (time 0), running as fast or as
//! slowly as the run does; it is not paced to the wall clock.

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use serde::Serialize;
use std::collections::BTreeMap;
use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::time::{Duration, Instant};

use super::ChannelSpec;

/// Where `--live` serves without an address.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// How long the server goes on serving after the run's last message while a viewer is
/// connected, so that the viewer gets what is queued for it (the end state among it): the
/// server does not send queued messages once stopped.
pub const LINGER: Duration = Duration::from_secs(1);
/// Messages the server queues per viewer before it drops the oldest (about 5 model ticks per
/// 64 messages: 65536 hold about 1.6 s of simulated time).
pub const BACKLOG_MESSAGES: usize = 1 << 16;

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address does not parse or resolve.
    #[error("{addr} is not an address to serve on: {why} (valid: an address and a port, e.g. 127.0.0.1:8765; port 0 picks a free one)")]
    Address {
        /// The address given.
        addr: String,
        /// What is wrong with it.
        why: String,
    },
    /// The server could not start (e.g. the port is taken).
    #[error("live view: cannot serve on {addr}: {source}")]
    Start {
        /// The address.
        addr: SocketAddr,
        /// The server's error.
        source: foxglove::FoxgloveError,
    },
    /// A channel could not be opened.
    #[error("live view: cannot open channel {topic}: {source}")]
    Channel {
        /// The topic.
        topic: String,
        /// The SDK's error.
        source: foxglove::FoxgloveError,
    },
}

/// What the live view served, and what its viewers did not get.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq, Eq)]
pub struct LiveStats {
    /// Ticks the writer thread handed to the live view (the loop's queue dropped the others:
    /// [`super::RecordStats::dropped_ticks`]).
    pub ticks: u64,
    /// Messages handed to the server for at least one subscribed viewer.
    pub sent: u64,
    /// Messages not sent: no viewer had subscribed to their channel (no viewer connected, or
    /// it shows other channels).
    pub unsubscribed: u64,
    /// Viewers that connected.
    pub viewers: u64,
    /// Times the server reported a viewer's queue full (it then dropped that viewer's oldest
    /// queued messages; the SDK reports this at most once per 30 s and does not count the
    /// messages). 0: no viewer fell behind.
    pub backlog_full_reports: u64,
}

/// What the server's listener saw.
#[derive(Debug, Default, Clone, Copy)]
struct Seen {
    connected: u64,
    disconnected: u64,
    subscriptions: u64,
}

#[derive(Default)]
struct Watch {
    seen: Mutex<Seen>,
    changed: Condvar,
}

impl Watch {
    fn update(&self, f: impl FnOnce(&mut Seen)) {
        let mut s = self.seen.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut s);
        self.changed.notify_all();
    }

    fn seen(&self) -> Seen {
        *self.seen.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl ServerListener for Watch {
    fn on_client_connect(&self) {
        self.update(|s| s.connected += 1);
    }

    fn on_client_disconnect(&self) {
        self.update(|s| s.disconnected += 1);
    }

    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.update(|s| s.subscriptions += 1);
    }
}

/// A running live-view server. Open its channels with [`LiveServer::open`] (the recorder does,
/// with the recording's channels); it stops when dropped.
pub struct LiveServer {
    ctx: Arc<Context>,
    handle: Option<foxglove::WebSocketServerHandle>,
    addr: SocketAddr,
    watch: Arc<Watch>,
    backlog_reports_at_start: u64,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("addr", &self.addr)
            .finish()
    }
}

/// The address `--live` takes: `host:port` (a name resolves to its first address).
pub fn parse_addr(addr: &str) -> Result<SocketAddr, LiveError> {
    let bad = |why: String| LiveError::Address {
        addr: addr.to_string(),
        why,
    };
    let mut found = addr.to_socket_addrs().map_err(|e| bad(e.to_string()))?;
    found
        .next()
        .ok_or_else(|| bad("the name resolves to no address".into()))
}

impl LiveServer {
    /// Starts serving on `addr` (port 0: a free port, see [`LiveServer::addr`]) with a queue of
    /// `backlog_messages` per viewer; `info` goes into the `serverInfo` message's metadata.
    pub fn start(
        addr: SocketAddr,
        backlog_messages: usize,
        info: &BTreeMap<String, String>,
    ) -> Result<LiveServer, LiveError> {
        let backlog_reports_at_start = backlog_full_reports();
        let ctx = Context::new();
        let watch = Arc::new(Watch::default());
        let host = match addr {
            SocketAddr::V4(a) => a.ip().to_string(),
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
        };
        let handle = WebSocketServer::new()
            .name(format!("hil-cli {}", env!("CARGO_PKG_VERSION")))
            .bind(host, addr.port())
            .context(&ctx)
            .listener(watch.clone())
            .message_backlog_size(backlog_messages.max(1))
            .server_info(info.clone().into_iter().collect())
            .start_blocking()
            .map_err(|source| LiveError::Start { addr, source })?;
        let addr = SocketAddr::new(addr.ip(), handle.port());
        Ok(LiveServer {
            ctx,
            handle: Some(handle),
            addr,
            watch,
            backlog_reports_at_start,
        })
    }

    /// The address it serves on (the port it got, for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL a viewer opens: `ws://host:port`.
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// Opens (advertises) the channels.
    pub fn open(&self, specs: &[ChannelSpec]) -> Result<Vec<Arc<RawChannel>>, LiveError> {
        specs
            .iter()
            .map(|s| {
                self.ctx
                    .channel_builder(s.topic)
                    .message_encoding(s.message_encoding)
                    .schema(Schema::new(
                        s.schema_name.clone(),
                        s.schema_encoding.clone(),
                        s.schema_data.clone(),
                    ))
                    .build_raw()
                    .map_err(|source| LiveError::Channel {
                        topic: s.topic.to_string(),
                        source,
                    })
            })
            .collect()
    }

    /// Waits until a viewer has subscribed to a channel, at most `timeout` (`None`: for ever).
    /// True if one did.
    pub fn wait_for_subscriber(&self, timeout: Option<Duration>) -> bool {
        let end = timeout.map(|t| Instant::now() + t);
        let mut seen = self.watch.seen.lock().unwrap_or_else(|e| e.into_inner());
        while seen.subscriptions == 0 {
            let wait = match end {
                Some(end) => match end.checked_duration_since(Instant::now()) {
                    Some(d) if !d.is_zero() => d,
                    _ => return false,
                },
                None => Duration::from_secs(1),
            };
            seen = self
                .watch
                .changed
                .wait_timeout(seen, wait)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        true
    }

    /// Viewers that connected so far.
    pub fn viewers(&self) -> u64 {
        self.watch.seen().connected
    }

    /// The server's reports of a full viewer queue since this server started.
    pub fn backlog_full_reports(&self) -> u64 {
        backlog_full_reports().saturating_sub(self.backlog_reports_at_start)
    }

    /// Stops serving: after [`LINGER`] if a viewer is connected (what is queued for it is sent
    /// meanwhile), at once if none is. Viewers are then disconnected.
    pub fn stop(mut self) {
        let s = self.watch.seen();
        if s.connected > s.disconnected {
            std::thread::sleep(LINGER);
        }
        self.shutdown();
    }

    fn shutdown(&mut self) {
        if let Some(h) = self.handle.take() {
            // Detached: a viewer that does not read must not hold the run's end.
            h.stop().detach_all();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The writer thread's side: the channels and the counts.
pub(super) struct LiveOut {
    pub(super) channels: Vec<Arc<RawChannel>>,
    pub(super) stats: LiveStats,
}

impl LiveOut {
    /// True if a viewer subscribed to channel `i` (else the message is counted as unsent).
    pub(super) fn wants(&mut self, i: usize) -> bool {
        let w = self.channels[i].has_sinks();
        if !w {
            self.stats.unsubscribed += 1;
        }
        w
    }

    /// Hands one encoded message to the server, stamped `ns` of simulated time.
    pub(super) fn publish(&mut self, i: usize, ns: u64, data: &[u8]) {
        self.channels[i].log_with_meta(data, PartialMetadata::with_log_time(ns));
        self.stats.sent += 1;
    }
}

// The server's report of a full viewer queue is a `tracing` event (the SDK counts nothing
// else); a minimal subscriber, installed once per process if no other is, counts them.

static BACKLOG_FULL: AtomicU64 = AtomicU64::new(0);
static INSTALLED: OnceLock<bool> = OnceLock::new();

fn backlog_full_reports() -> u64 {
    INSTALLED.get_or_init(|| tracing::subscriber::set_global_default(BacklogWatch).is_ok());
    BACKLOG_FULL.load(Ordering::Relaxed)
}

/// Counts the SDK's `outbox for client ... full` events; ignores every other event.
struct BacklogWatch;

struct MessageIs<'a>(&'a mut bool);

impl tracing::field::Visit for MessageIs<'_> {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let text = format!("{value:?}");
            *self.0 = text.starts_with("outbox for client") && text.ends_with("full");
        }
    }
}

impl tracing::Subscriber for BacklogWatch {
    fn enabled(&self, m: &tracing::Metadata<'_>) -> bool {
        m.is_event() && m.target().starts_with("foxglove")
    }
    fn new_span(&self, _: &tracing::span::Attributes<'_>) -> tracing::span::Id {
        tracing::span::Id::from_u64(1)
    }
    fn record(&self, _: &tracing::span::Id, _: &tracing::span::Record<'_>) {}
    fn record_follows_from(&self, _: &tracing::span::Id, _: &tracing::span::Id) {}
    fn event(&self, e: &tracing::Event<'_>) {
        let mut full = false;
        e.record(&mut MessageIs(&mut full));
        if full {
            BACKLOG_FULL.fetch_add(1, Ordering::Relaxed);
        }
    }
    fn enter(&self, _: &tracing::span::Id) {}
    fn exit(&self, _: &tracing::span::Id) {}
}
