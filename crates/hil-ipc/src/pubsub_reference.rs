//! iceoryx2's own publish-subscribe benchmark, as the reference for our hop in
//! `hil-cli bench ipc`.
//!
//! Written from `benchmarks/publish-subscribe/src/main.rs` of eclipse-iceoryx/iceoryx2 (the
//! file is the same at v0.9.3 and on its main branch of 2026-08-21, 0.9.999, the line released
//! as the 0.10.0 in our Cargo.lock), with its settings: one process, two threads pinned to the
//! two cores (0 and 1), two services `a2b` and `b2a` of `[u8]` slices with one publisher and
//! one subscriber each, history 0, a subscriber buffer of 1, safe overflow; each side loans a
//! sample, sends it, and busy-polls `receive` for the answer. Two changes, both to measure
//! what our hop must do: every sample is written (their `--send-copy` mode, 0 into each byte;
//! their default sends loaned memory unwritten), and each round trip is timed on its own so
//! the row has percentiles like ours (theirs prints the mean of all of them, also kept), after
//! the same untimed warm-up as ours ([`warm_up_round_trips`]).
//! `read_payload` adds what their benchmark leaves out and any real hop does: the receiver
//! reads the payload (its cache lines then cross the cores as well). Not
//! taken over: their SCHED priority 255 (a spinning thread at a real-time priority would
//! starve the machine's other work; it is the default policy's only priority there anyway).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Barrier;
use std::time::Instant;

use iceoryx2::prelude::*;
use serde::Serialize;

use crate::latency::Latency;
use crate::IpcError;

/// The round trips run untimed before the timed ones, for `round_trips` timed (a tenth): the
/// first hops after a start are slower (caches, the CPU's clock), and `bench ipc` runs its hops
/// one after the other, the first of them right after the process started. Ours and the
/// reference both warm up so (iceoryx2's benchmark times from its first round trip).
pub fn warm_up_round_trips(round_trips: usize) -> usize {
    round_trips / 10
}

/// What the reference measured.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ReferenceHop {
    /// Payload bytes of each sample.
    pub payload_bytes: usize,
    /// Whether each receiver read the payload.
    pub read_payload: bool,
    /// One-way hop (half of each round trip), µs.
    pub latency: Latency,
    /// The mean one-way hop, µs: the figure iceoryx2's benchmark prints (its whole run's time
    /// over twice its iterations).
    pub mean_us: f64,
}

fn ice<E: std::error::Error + Send + Sync + 'static>(
    what: &'static str,
) -> impl FnOnce(E) -> IpcError {
    move |e| IpcError::Iceoryx {
        what: format!("iceoryx2's own benchmark, {what}"),
        source: Box::new(e),
    }
}

/// `r`, and if it is an error, `failed` set.
fn fail_on_err<T>(failed: &AtomicBool, r: Result<T, IpcError>) -> Result<T, IpcError> {
    if r.is_err() {
        failed.store(true, Ordering::Relaxed);
    }
    r
}

/// Polls `subscriber` until a sample comes, or `give_up` says to (asked every 1024 polls:
/// the other side failed or went silent); with `read`, reads its bytes.
fn spin_receive(
    subscriber: &Subscriber,
    give_up: &dyn Fn() -> bool,
    read: bool,
) -> Result<(), IpcError> {
    let mut polls = 0u32;
    loop {
        if let Some(sample) = subscriber.receive().map_err(ice("receive"))? {
            if read {
                std::hint::black_box(sample.payload().iter().fold(0u8, |a, b| a ^ b));
            }
            return Ok(());
        }
        polls = polls.wrapping_add(1);
        if polls % 1024 == 0 && give_up() {
            return Err(IpcError::Interrupted);
        }
    }
}

type Service =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>;
type Subscriber = iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>;
type Publisher = iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>;

/// The reference's two services, `a2b` and `b2a`, of the run `prefix` (opened if the other
/// side created them), with iceoryx2's benchmark's settings.
fn services(node: &Node<ipc::Service>, prefix: &str) -> Result<(Service, Service), IpcError> {
    let service = |dir: &str| {
        let name: ServiceName = format!("hil/{prefix}/reference/{dir}")
            .as_str()
            .try_into()
            .map_err(ice("service name"))?;
        node.service_builder(&name)
            .publish_subscribe::<[u8]>()
            .max_publishers(1)
            .max_subscribers(1)
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(ice("service"))
    };
    Ok((service("a2b")?, service("b2a")?))
}

/// A new run's node, its prefix (a fresh run id, a tag, whether the payload is read) and its
/// two services.
struct Fresh {
    _node: Node<ipc::Service>,
    prefix: String,
    a2b: Service,
    b2a: Service,
}

fn fresh_services(tag: &str, read_payload: bool) -> Result<Fresh, IpcError> {
    // As `Link::new` does: iceoryx2's warnings (no config file) are not the user's concern.
    set_log_level(LogLevel::Error);
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(ice("node"))?;
    let prefix = format!(
        "{}-{tag}{}",
        crate::launch::fresh_run_id(),
        u8::from(read_payload)
    );
    let (a2b, b2a) = services(&node, &prefix)?;
    Ok(Fresh {
        _node: node,
        prefix,
        a2b,
        b2a,
    })
}

/// The CPUs of a hop's two sides, the timing side's and the echo's: 0 and 1 (`bench ipc`'s
/// own hop is pinned the same way).
pub(crate) fn cores() -> (usize, usize) {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    (0, 1.min(cpus - 1))
}

/// One side's ports: a publisher on `outgoing` for samples of `payload_bytes`, a subscriber
/// on `incoming`.
fn side_ports(
    outgoing: &Service,
    incoming: &Service,
    payload_bytes: usize,
) -> Result<(Publisher, Subscriber), IpcError> {
    let publisher = outgoing
        .publisher_builder()
        .initial_max_slice_len(payload_bytes)
        .create()
        .map_err(ice("publisher"))?;
    let subscriber = incoming
        .subscriber_builder()
        .create()
        .map_err(ice("subscriber"))?;
    Ok((publisher, subscriber))
}

/// The echo side: pinned to `core`, its ports made, `ready`, then `round_trips` times: loan
/// and write its answer, wait for the request, send the answer.
fn echo_side(
    (a2b, b2a): (&Service, &Service),
    core: usize,
    (round_trips, payload_bytes, read_payload): (usize, usize, bool),
    give_up: &dyn Fn() -> bool,
    ready: impl FnOnce(),
) -> Result<(), IpcError> {
    let _ = crate::realtime::pin_to(core);
    let (publisher, subscriber) = side_ports(b2a, a2b, payload_bytes)?;
    ready();
    for _ in 0..warm_up_round_trips(round_trips) + round_trips {
        let sample = publisher
            .loan_slice_uninit(payload_bytes)
            .map_err(ice("loan"))?
            .write_from_fn(|_| 0u8);
        spin_receive(&subscriber, give_up, read_payload)?;
        sample.send().map_err(ice("send"))?;
    }
    Ok(())
}

/// The timing side: pinned to `core`, its ports made, `ready` (returns when the echo is),
/// then `round_trips` timed round trips. Returns each one-way time, s, and the whole run's, s.
fn timing_side(
    (a2b, b2a): (&Service, &Service),
    core: usize,
    (round_trips, payload_bytes, read_payload): (usize, usize, bool),
    give_up: &dyn Fn() -> bool,
    ready: impl FnOnce() -> Result<(), IpcError>,
) -> Result<(Vec<f64>, f64), IpcError> {
    let _ = crate::realtime::pin_to(core);
    let (publisher, subscriber) = side_ports(a2b, b2a, payload_bytes)?;
    let mut times = Vec::with_capacity(round_trips);
    ready()?;
    let warm_up = warm_up_round_trips(round_trips);
    let mut all = Instant::now();
    for i in 0..warm_up + round_trips {
        if i == warm_up {
            all = Instant::now();
        }
        let t = Instant::now();
        publisher
            .loan_slice_uninit(payload_bytes)
            .map_err(ice("loan"))?
            .write_from_fn(|_| 0u8)
            .send()
            .map_err(ice("send"))?;
        spin_receive(&subscriber, give_up, read_payload)?;
        if i >= warm_up {
            times.push(t.elapsed().as_secs_f64() / 2.0);
        }
    }
    Ok((times, all.elapsed().as_secs_f64()))
}

fn reference_hop(
    (round_trips, payload_bytes, read_payload): (usize, usize, bool),
    (times, total_s): (Vec<f64>, f64),
) -> ReferenceHop {
    let mut times = times;
    ReferenceHop {
        payload_bytes,
        read_payload,
        mean_us: total_s / (2.0 * round_trips as f64) * 1e6,
        latency: Latency::of(&mut times),
    }
}

/// `round_trips` round trips of a `payload_bytes` sample between two threads pinned to
/// CPUs 0 and 1 (see the module's text), the receivers reading the payload if `read_payload`.
pub fn hop(
    round_trips: usize,
    payload_bytes: usize,
    read_payload: bool,
) -> Result<ReferenceHop, IpcError> {
    let fresh = fresh_services("t", read_payload)?;
    let (a2b, b2a) = (&fresh.a2b, &fresh.b2a);
    let (core_1, core_2) = cores();
    let run = (round_trips, payload_bytes, read_payload);
    let start = Barrier::new(2);
    let failed = AtomicBool::new(false);
    let give_up = || failed.load(Ordering::Relaxed);
    let measured = std::thread::scope(|s| {
        let echo = s.spawn(|| {
            let r = echo_side((a2b, b2a), core_2, run, &give_up, || {
                start.wait();
            });
            fail_on_err(&failed, r)
        });
        // On a thread of its own too: a pin on the calling thread would stay there, and every
        // process `bench ipc` starts afterwards (the echoes, the HiL's four processes) would
        // inherit it and share one core with all the others.
        let timing = s.spawn(|| {
            let r = timing_side((a2b, b2a), core_1, run, &give_up, || {
                start.wait();
                Ok(())
            });
            fail_on_err(&failed, r)
        });
        let timing = timing.join().expect("the timing thread does not panic");
        let echoed = echo.join().expect("the echo thread does not panic");
        // The first failure is the one to report (the other side's is only its echo).
        match (timing, echoed) {
            (Ok(r), Ok(())) => Ok(r),
            (Err(IpcError::Interrupted), Err(e)) | (Err(e), _) | (Ok(_), Err(e)) => Err(e),
        }
    })?;
    Ok(reference_hop(run, measured))
}

/// [`hop`] with its two sides in two processes instead of two threads (the echo in
/// `exe bench-echo --reference ...`, [`echo_process`], pinned to CPU 1; the timing side on a
/// thread of this process pinned to CPU 0): the one factor between iceoryx2's own benchmark
/// and our hop that the threads leave out. The timing side starts when the echo's ports are
/// there, and gives up when the echo process has ended (which gives up by itself, see
/// [`echo_process`]): no deadline of its own, which a slow or busy machine could pass.
pub fn hop_two_processes(
    exe: &std::path::Path,
    round_trips: usize,
    payload_bytes: usize,
    read_payload: bool,
) -> Result<ReferenceHop, IpcError> {
    let fresh = fresh_services("p", read_payload)?;
    let (a2b, b2a, prefix) = (&fresh.a2b, &fresh.b2a, &fresh.prefix);
    let mut args = vec![
        "bench-echo".to_string(),
        "--reference".into(),
        prefix.clone(),
        "--round-trips".into(),
        round_trips.to_string(),
        "--payload-bytes".into(),
        payload_bytes.to_string(),
    ];
    if read_payload {
        args.push("--read-payload".into());
    }
    let child = std::process::Command::new(exe)
        .args(&args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .map_err(|e| IpcError::Iceoryx {
            what: "iceoryx2's own benchmark, starting its echo process".into(),
            source: Box::new(e),
        })?;
    let child = std::sync::Mutex::new(child);
    let ended = || {
        child
            .lock()
            .map_or(true, |mut c| !matches!(c.try_wait(), Ok(None)))
    };
    let run = (round_trips, payload_bytes, read_payload);
    let (core_1, _) = cores();
    // On a thread of its own, for the pin (see `hop`).
    let measured = std::thread::scope(|s| {
        s.spawn(|| {
            timing_side((a2b, b2a), core_1, run, &ended, || {
                // The echo's subscriber and publisher are there: the first request is not lost.
                loop {
                    let (subs, pubs) = (
                        a2b.dynamic_config().number_of_subscribers(),
                        b2a.dynamic_config().number_of_publishers(),
                    );
                    if subs >= 1 && pubs >= 1 {
                        return Ok(());
                    }
                    if ended() {
                        return Err(IpcError::Interrupted);
                    }
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
            })
        })
        .join()
        .expect("the timing thread does not panic")
    });
    let mut c = child.into_inner().map_err(|_| IpcError::Interrupted)?;
    let status = match &measured {
        Ok(_) => c.wait(),
        Err(_) => c.kill().and_then(|()| c.wait()),
    };
    let measured = measured.map_err(|e| match e {
        IpcError::Interrupted => IpcError::Iceoryx {
            what: format!(
                "iceoryx2's own benchmark in two processes: the echo process ended before \
                 it answered every round trip ({status:?})"
            ),
            source: "no answer".into(),
        },
        e => e,
    })?;
    Ok(reference_hop(run, measured))
}

/// The echo process of [`hop_two_processes`] (`hil-cli bench-echo --reference PREFIX`): opens
/// the run's services and answers `round_trips` requests, pinned to CPU 1.
pub fn echo_process(
    prefix: &str,
    round_trips: usize,
    payload_bytes: usize,
    read_payload: bool,
) -> Result<(), IpcError> {
    // As `Link::new` does: iceoryx2's warnings (no config file) are not the user's concern.
    set_log_level(LogLevel::Error);
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(ice("node"))?;
    let (a2b, b2a) = services(&node, prefix)?;
    let (_, core_2) = cores();
    let started = Instant::now();
    // Gives up when the timing side must have died: after a minute and 10 ms per round trip
    // (a round trip takes about a microsecond; a scheduler tick on a busy machine is 4 ms).
    let limit_s = 60.0 + 1e-2 * round_trips as f64;
    echo_side(
        (&a2b, &b2a),
        core_2,
        (round_trips, payload_bytes, read_payload),
        &|| started.elapsed().as_secs_f64() > limit_s,
        || {},
    )
}
