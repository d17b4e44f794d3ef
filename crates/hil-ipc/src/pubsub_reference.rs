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
//! the row has percentiles like ours (theirs prints the mean of all of them, also kept).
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

/// Polls `subscriber` until a sample comes, or `failed` says the other side gave up; with
/// `read`, reads its bytes.
fn spin_receive(
    subscriber: &iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>,
    failed: &AtomicBool,
    read: bool,
) -> Result<(), IpcError> {
    loop {
        if let Some(sample) = subscriber.receive().map_err(ice("receive"))? {
            if read {
                std::hint::black_box(sample.payload().iter().fold(0u8, |a, b| a ^ b));
            }
            return Ok(());
        }
        if failed.load(Ordering::Relaxed) {
            return Err(IpcError::Interrupted);
        }
    }
}

/// `round_trips` round trips of a `payload_bytes` sample between two threads pinned to
/// CPUs 0 and 1 (see the module's text), the receivers reading the payload if `read_payload`.
pub fn hop(
    round_trips: usize,
    payload_bytes: usize,
    read_payload: bool,
) -> Result<ReferenceHop, IpcError> {
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(ice("node"))?;
    let prefix = format!(
        "{}-{}",
        crate::launch::fresh_run_id(),
        u8::from(read_payload)
    );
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
            .create()
            .map_err(ice("service"))
    };
    let (a2b, b2a) = (service("a2b")?, service("b2a")?);
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (core_1, core_2) = (0, 1.min(cpus - 1));
    let start = Barrier::new(2);
    let failed = AtomicBool::new(false);
    let (times, total_s) = std::thread::scope(|s| {
        let echo = s.spawn(|| {
            fail_on_err(
                &failed,
                (|| -> Result<(), IpcError> {
                    let _ = crate::realtime::pin_to(core_2);
                    let publisher = b2a
                        .publisher_builder()
                        .initial_max_slice_len(payload_bytes)
                        .create()
                        .map_err(ice("publisher"))?;
                    let subscriber = a2b
                        .subscriber_builder()
                        .create()
                        .map_err(ice("subscriber"))?;
                    start.wait();
                    for _ in 0..round_trips {
                        let sample = publisher
                            .loan_slice_uninit(payload_bytes)
                            .map_err(ice("loan"))?
                            .write_from_fn(|_| 0u8);
                        spin_receive(&subscriber, &failed, read_payload)?;
                        sample.send().map_err(ice("send"))?;
                    }
                    Ok(())
                })(),
            )
        });
        // On a thread of its own too: a pin on the calling thread would stay there, and every
        // process `bench ipc` starts afterwards (the echoes, the HiL's four processes) would
        // inherit it and share one core with all the others.
        let timing = s.spawn(|| {
            fail_on_err(
                &failed,
                (|| -> Result<(Vec<f64>, f64), IpcError> {
                    let _ = crate::realtime::pin_to(core_1);
                    let publisher = a2b
                        .publisher_builder()
                        .initial_max_slice_len(payload_bytes)
                        .create()
                        .map_err(ice("publisher"))?;
                    let subscriber = b2a
                        .subscriber_builder()
                        .create()
                        .map_err(ice("subscriber"))?;
                    let mut times = Vec::with_capacity(round_trips);
                    start.wait();
                    let all = Instant::now();
                    for _ in 0..round_trips {
                        let t = Instant::now();
                        publisher
                            .loan_slice_uninit(payload_bytes)
                            .map_err(ice("loan"))?
                            .write_from_fn(|_| 0u8)
                            .send()
                            .map_err(ice("send"))?;
                        spin_receive(&subscriber, &failed, read_payload)?;
                        times.push(t.elapsed().as_secs_f64() / 2.0);
                    }
                    Ok((times, all.elapsed().as_secs_f64()))
                })(),
            )
        });
        let timing = timing.join().expect("the timing thread does not panic");
        let echoed = echo.join().expect("the echo thread does not panic");
        // The first failure is the one to report (the other side's is only its echo).
        match (timing, echoed) {
            (Ok(r), Ok(())) => Ok(r),
            (Err(IpcError::Interrupted), Err(e)) | (Err(e), _) | (Ok(_), Err(e)) => Err(e),
        }
    })?;
    let mut times = times;
    Ok(ReferenceHop {
        payload_bytes,
        read_payload,
        mean_us: total_s / (2.0 * round_trips as f64) * 1e6,
        latency: Latency::of(&mut times),
    })
}
