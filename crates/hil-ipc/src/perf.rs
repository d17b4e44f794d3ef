//! `hil-cli bench ipc`: what the coupling costs, measured in one run.
//!
//! - the one-way hop latency (half the round trip of a sensor-frame-sized message to an echo
//!   process and back) over iceoryx2 with each wait strategy, over a UDP loopback socket
//!   (what a Simulink or dSPACE set-up would otherwise use), and as an in-process call;
//! - the HiL stride's wall time as four lockstep processes against one process.

use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::Peer;
use serde::Serialize;

use super::wire::{BenchReply, BenchRequest, Header, Kind};
use super::{Inbox, IpcError, IpcOptions, Link, Outbox, WaitStrategy};
pub use crate::latency::Latency;
use crate::proxy::{MODEL_MESSAGES, REQUESTS};
use crate::realtime::Pacer;

const PING: &str = "echo/ping";
const PONG: &str = "echo/pong";

/// Why the benchmark failed.
#[derive(Debug, thiserror::Error)]
pub enum IpcBenchError {
    /// The coupling failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// A socket or a process failed.
    #[error("{what}: {source}")]
    Io {
        /// What.
        what: String,
        /// Why.
        source: std::io::Error,
    },
    /// The stride could not run.
    #[error(transparent)]
    Run(#[from] hil_run::run::RunError),
    /// The multi-process stride failed.
    #[error("the multi-process stride failed: {0}")]
    Launch(String),
}

fn io(what: &str) -> impl FnOnce(std::io::Error) -> IpcBenchError + '_ {
    move |source| IpcBenchError::Io {
        what: what.to_string(),
        source,
    }
}

/// The service shape of [`hop_iceoryx_in`]'s two services.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HopShape {
    /// The bench's channels' ([`Link::pair_outbox`]): one publisher, one subscriber holding
    /// [`REQUESTS`] messages (as the bench's requests do; its replies hold a control period's
    /// frames or more).
    Ours,
    /// iceoryx2's own benchmark's, and the model's channels' ([`MODEL_MESSAGES`]): one
    /// publisher, one subscriber holding one message.
    Reference,
}

impl HopShape {
    /// One side's ports: a publisher on `out`, a subscriber on `inbox` (the timing side's
    /// pings out and pongs in; the echo's the other way round).
    fn ports<O, I>(
        self,
        link: &Link,
        out: &str,
        inbox: &str,
    ) -> Result<(Outbox<O>, Inbox<I>), IpcError>
    where
        O: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static,
        I: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static,
    {
        let buffer = match self {
            HopShape::Ours => REQUESTS,
            HopShape::Reference => MODEL_MESSAGES,
        };
        Ok((
            link.pair_outbox(out, buffer)?,
            link.pair_inbox(inbox, buffer)?,
        ))
    }
}

/// The echo process over iceoryx2: answers every ping with a pong of its sequence number,
/// pinned to the echo's CPU (1, as iceoryx2's own benchmark pins its echo), its services of
/// `shape`.
pub fn echo_iceoryx(options: &IpcOptions, shape: HopShape) -> Result<(), IpcError> {
    let _ = super::realtime::pin_to(crate::pubsub_reference::cores().1);
    let mut link = Link::new(options, Peer::Bench)?;
    let (pong, ping) = shape.ports::<BenchReply, BenchRequest>(&link, PONG, PING)?;
    loop {
        let r = link.wait_for(&ping, Peer::Transfer, &[], |_| true)?;
        if r.header.kind() == Ok(Kind::Shutdown) {
            return Ok(());
        }
        pong.send(BenchReply {
            header: r.header.reply(),
            ..Default::default()
        })?;
    }
}

/// The echo process over UDP on `127.0.0.1:port`: sends every datagram back; a 1-byte one
/// ends it.
pub fn echo_udp(port: u16, spin: bool) -> std::io::Result<()> {
    let socket = UdpSocket::bind(("127.0.0.1", port))?;
    socket.set_nonblocking(spin)?;
    let mut buf = vec![0u8; 65536];
    loop {
        let (n, from) = match socket.recv_from(&mut buf) {
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::hint::spin_loop();
                continue;
            }
            r => r?,
        };
        if n <= 1 {
            return Ok(());
        }
        socket.send_to(&buf[..n], from)?;
    }
}

fn spawn_echo(exe: &Path, args: &[String]) -> Result<Child, IpcBenchError> {
    Command::new(exe)
        .arg("bench-echo")
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(io("cannot start the echo process"))
}

/// One-way hop latency over iceoryx2 with `wait`: `n` round trips to an echo process, halved;
/// the two sides pinned to CPUs 0 and 1 as iceoryx2's own benchmark's are (the timing side on
/// a thread of its own, so that the pin does not stay on the caller).
pub fn hop_iceoryx(exe: &Path, wait: WaitStrategy, n: usize) -> Result<Latency, IpcBenchError> {
    hop_iceoryx_in(exe, wait, n, HopShape::Ours)
}

/// [`hop_iceoryx`] over services of `shape`.
pub fn hop_iceoryx_in(
    exe: &Path,
    wait: WaitStrategy,
    n: usize,
    shape: HopShape,
) -> Result<Latency, IpcBenchError> {
    let options = IpcOptions {
        run_id: format!("{}-echo-{}", super::launch::fresh_run_id(), wait.name()),
        wait,
        peer_timeout_ticks: 10_000,
        control_period_s: transfer::BASE_TICK_S * transfer::TICKS_PER_CONTROL_PERIOD as f64,
        clock: super::realtime::Clock::Lockstep,
        record_buffer_s: None,
    };
    let mut args = vec![
        "--run-id".to_string(),
        options.run_id.clone(),
        "--wait".into(),
        wait.name().into(),
    ];
    if shape == HopShape::Reference {
        args.push("--reference-shape".into());
    }
    let mut child = spawn_echo(exe, &args)?;
    let result = std::thread::scope(|s| {
        s.spawn(|| timed_hops(&options, n, shape))
            .join()
            .expect("the timing thread does not panic")
    });
    if result.is_err() {
        let _ = child.kill();
    }
    let _ = child.wait();
    result
}

/// The timing side of [`hop_iceoryx`], pinned to its CPU.
fn timed_hops(options: &IpcOptions, n: usize, shape: HopShape) -> Result<Latency, IpcBenchError> {
    let _ = super::realtime::pin_to(crate::pubsub_reference::cores().0);
    (|| {
        let mut link = Link::new(options, Peer::Transfer)?;
        let (ping, pong) = shape.ports::<BenchRequest, BenchReply>(&link, PING, PONG)?;
        let hello = BenchRequest {
            header: Header::new(Kind::Hello, 0),
            ..Default::default()
        };
        link.hello(&ping, hello, &pong, Peer::Bench, |r| r.header.seq == 0)?;
        let mut times = Vec::with_capacity(n);
        // After the same untimed warm-up as the reference's.
        let warm_up = crate::pubsub_reference::warm_up_round_trips(n) as u64;
        for seq in 1..=warm_up + n as u64 {
            let t = Instant::now();
            ping.send(BenchRequest {
                header: Header::new(Kind::Step, seq),
                ..Default::default()
            })?;
            link.wait_for(&pong, Peer::Bench, &[], |r| r.header.seq == seq)?;
            if seq > warm_up {
                times.push(t.elapsed().as_secs_f64() / 2.0);
            }
        }
        ping.send(BenchRequest {
            header: Header::new(Kind::Shutdown, 0),
            ..Default::default()
        })?;
        Ok::<_, IpcBenchError>(Latency::of(&mut times))
    })()
}

/// One-way hop latency over a UDP loopback socket: `n` round trips of a sensor-frame-sized
/// datagram to an echo process, halved; both sides block in `recv`, or with `spin` poll the
/// socket (the like of iceoryx2's spin strategy).
pub fn hop_udp(exe: &Path, n: usize, spin: bool) -> Result<Latency, IpcBenchError> {
    let socket = UdpSocket::bind("127.0.0.1:0").map_err(io("UDP socket"))?;
    // A free port for the echo process: bind, read it, release.
    let port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map_err(io("UDP port"))?
        .port();
    let mut args = vec!["--udp".to_string(), port.to_string()];
    if spin {
        args.push("--spin".into());
    }
    let mut child = spawn_echo(exe, &args)?;
    let size = std::mem::size_of::<BenchReply>();
    let result = (|| {
        socket
            .set_read_timeout(Some(Duration::from_millis(200)))
            .map_err(io("UDP timeout"))?;
        let msg = vec![7u8; size];
        let mut buf = vec![0u8; size + 16];
        // Until the echo process listens.
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            socket
                .send_to(&msg, ("127.0.0.1", port))
                .map_err(io("UDP send"))?;
            if socket.recv(&mut buf).is_ok() {
                break;
            }
            if Instant::now() > deadline {
                return Err(IpcBenchError::Launch("the UDP echo did not answer".into()));
            }
        }
        socket
            .set_read_timeout(Some(Duration::from_secs(5)))
            .and_then(|()| socket.set_nonblocking(spin))
            .map_err(io("UDP timeout"))?;
        let mut times = Vec::with_capacity(n);
        for _ in 0..n {
            let t = Instant::now();
            socket
                .send_to(&msg, ("127.0.0.1", port))
                .map_err(io("UDP send"))?;
            loop {
                match socket.recv(&mut buf) {
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                        if t.elapsed() > Duration::from_secs(5) {
                            return Err(io("UDP receive")(e));
                        }
                        std::hint::spin_loop();
                    }
                    r => {
                        r.map_err(io("UDP receive"))?;
                        break;
                    }
                }
            }
            times.push(t.elapsed().as_secs_f64() / 2.0);
        }
        let _ = socket.send_to(&[0u8], ("127.0.0.1", port));
        Ok(Latency::of(&mut times))
    })();
    if result.is_err() {
        let _ = child.kill();
    }
    let _ = child.wait();
    result
}

#[inline(never)]
fn echo_call(r: &BenchRequest) -> BenchReply {
    BenchReply {
        header: r.header.reply(),
        ..Default::default()
    }
}

/// The same hop as an in-process call (the echo as a function, not inlined).
pub fn hop_in_process(n: usize) -> Latency {
    let mut times = Vec::with_capacity(n);
    for seq in 1..=n as u64 {
        let t = Instant::now();
        let r = std::hint::black_box(echo_call(std::hint::black_box(&BenchRequest {
            header: Header::new(Kind::Step, seq),
            ..Default::default()
        })));
        std::hint::black_box(r);
        times.push(t.elapsed().as_secs_f64());
    }
    Latency::of(&mut times)
}

/// One-way latency of a cache line bounced between two threads pinned to the first and the
/// last core (each waits, spinning, for the other's store to an atomic counter): the floor of
/// any shared-memory hop between two cores of this machine, whatever the transport.
pub fn hop_cache_line(n: usize) -> Latency {
    use std::sync::atomic::{AtomicU64, Ordering};
    let cpus = std::thread::available_parallelism().map_or(1, |c| c.get());
    let line = std::sync::Arc::new(AtomicU64::new(0));
    let other = line.clone();
    let n = n as u64;
    let echo = std::thread::spawn(move || {
        let _ = super::realtime::pin_to(0);
        for i in 0..n {
            while other.load(Ordering::Acquire) != 2 * i + 1 {
                std::hint::spin_loop();
            }
            other.store(2 * i + 2, Ordering::Release);
        }
    });
    // On a thread of its own too: the pin must not stay on the caller (the processes it
    // starts later would inherit it).
    let mut times = std::thread::spawn(move || {
        let _ = super::realtime::pin_to(cpus - 1);
        let mut times = Vec::with_capacity(n as usize);
        for i in 0..n {
            let t = Instant::now();
            line.store(2 * i + 1, Ordering::Release);
            while line.load(Ordering::Acquire) != 2 * i + 2 {
                std::hint::spin_loop();
            }
            times.push(t.elapsed().as_secs_f64() / 2.0);
        }
        times
    })
    .join()
    .expect("the timing thread does not panic");
    echo.join().expect("the echo thread does not panic");
    Latency::of(&mut times)
}

/// A stride's wall time in one process and as four lockstep processes.
#[derive(Debug, Clone, Serialize)]
pub struct StrideTimes {
    /// Wait strategy of the processes.
    pub wait: &'static str,
    /// One process, s (best of the repeats).
    pub in_process_s: f64,
    /// Four processes, s (best of the repeats, process start included).
    pub multi_process_s: f64,
    /// `in_process_s / multi_process_s` (1: as fast; the goal is at least 0.5).
    pub speed_ratio: f64,
}

/// Everything `hil-cli bench ipc` measured.
#[derive(Debug, Clone, Serialize)]
pub struct IpcBench {
    /// Round trips per transport.
    pub round_trips: usize,
    /// Payload bytes of a hop (one sensor frame reply).
    pub payload_bytes: usize,
    /// One-way hop over iceoryx2, per wait strategy.
    pub iceoryx2: Vec<(&'static str, Latency)>,
    /// iceoryx2's own publish-subscribe benchmark, the same payload ([`crate::pubsub_reference`]).
    pub iceoryx2_own: crate::pubsub_reference::ReferenceHop,
    /// The same with each receiver reading the payload, as our hop's receivers do.
    pub iceoryx2_own_read: crate::pubsub_reference::ReferenceHop,
    /// The same, the payload read, with its two sides in two processes (as our hop's are)
    /// instead of two threads ([`crate::pubsub_reference::hop_two_processes`]).
    pub iceoryx2_own_processes: crate::pubsub_reference::ReferenceHop,
    /// Our spin hop over that, at p50 and p99: like for like, two processes each.
    pub ours_over_own_processes: (f64, f64),
    /// The same ratio from alternating blocks ([`interleaved_like_for_like`]): the one that a
    /// change of the host's speed between two rows cannot move.
    pub ours_over_own_interleaved: Interleaved,
    /// Our spin hop over iceoryx2's own, at p50 and p99 (the goal is at most 1.2 at p50).
    pub ours_over_own: (f64, f64),
    /// Our spin hop over iceoryx2's own with the payload read, at p50 and p99.
    pub ours_over_own_read: (f64, f64),
    /// One-way hop over UDP loopback, both sides blocking in `recv`.
    pub udp: Latency,
    /// One-way hop over UDP loopback, both sides polling the socket.
    pub udp_spin: Latency,
    /// The hop as an in-process call.
    pub in_process: Latency,
    /// A cache line between the two cores: the floor of any shared-memory hop.
    pub cache_line: Latency,
    /// Blocking UDP's p50 over the best iceoryx2 p50 (the goal is at least 10).
    pub udp_over_iceoryx2_p50: f64,
    /// Polling UDP's p50 over the best iceoryx2 p50 (like for like with spin).
    pub udp_polling_over_iceoryx2_p50: f64,
    /// The stride, multi-process against in-process, per wait strategy.
    pub stride: Vec<StrideTimes>,
    /// The real-time clock over repeated strides (none if not asked for).
    pub realtime: Option<RealtimeTotals>,
    /// The machine's own floor over as long: a paced thread that does no work.
    pub machine: Option<MachineFloor>,
}

/// How late a thread that only waits for its 0.2 ms slots wakes, with the bench's real-time
/// set-up and its way of waiting ([`Pacer`]): what the machine itself (kernel, hypervisor)
/// costs, below which no run can go. Paced on one core or on several at once (one idle
/// thread pinned to each, all on the same slots); a slot counts as late by the latest of its
/// wake-ups, so a stall of any of those cores counts.
#[derive(Debug, Clone, Serialize)]
pub struct MachineFloor {
    /// What the real-time set-up got.
    pub setup: Vec<String>,
    /// The cores paced, one idle thread on each.
    pub cores: Vec<usize>,
    /// Slots paced.
    pub ticks: u64,
    /// Wake-up lateness (per slot, the latest of the cores' wake-ups), µs.
    pub lateness: Latency,
    /// Slots woken later than one base tick (on any of the cores).
    pub late_base_ticks: u64,
    /// Slots woken later than the 1 ms control period (on any of the cores).
    pub late_over_control_period: u64,
    /// Control periods (5 slots, from slot 0) with a slot woken later than the control period:
    /// the unit of the run's missed control ticks. One stall of d ms makes about 5 (d - 1)
    /// slots later than 1 ms, but only about d - 1 control periods, as it makes the run miss
    /// about d - 1 control ticks.
    pub late_control_periods: u64,
    /// Per core (in the order of `cores`): its slots woken later than the control period.
    pub late_over_control_period_per_core: Vec<u64>,
}

/// Paces an idle thread on each core for `seconds` on the bench's slots (see
/// [`MachineFloor`]): the run's processes work on every core (the bench pinned to the last,
/// the others where there is room), so a stall of any core is one the run feels.
pub fn machine_floor(seconds: f64) -> MachineFloor {
    machine_floor_on(seconds, &all_cores())
}

/// Every core of the machine, for [`machine_floor_on`]: the run's processes use them all (the
/// bench pinned to the last, the others where there is room).
pub fn all_cores() -> Vec<usize> {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    (0..cpus).collect()
}

/// Paces an idle thread on each of `cores` at once for `seconds`, all on the same slots (see
/// [`MachineFloor`]).
pub fn machine_floor_on(seconds: f64, cores: &[usize]) -> MachineFloor {
    let ticks = (seconds / transfer::BASE_TICK_S).round() as u64;
    let (setup, per_core) = paced_idle_threads(ticks, cores);
    floor_of(setup, cores, &per_core)
}

/// `ticks` slots paced by an idle thread on each of `cores`, from one start 10 ms ahead: the
/// set-up notes (the first thread's, then each thread's pin) and each core's wake-up lateness
/// per slot, whole µs.
fn paced_idle_threads(ticks: u64, cores: &[usize]) -> (Vec<String>, Vec<Vec<u32>>) {
    let t0 = Instant::now() + Duration::from_millis(10);
    let paced: Vec<(Vec<String>, String, Vec<u32>)> = std::thread::scope(|s| {
        let threads: Vec<_> = cores
            .iter()
            .map(|&core| {
                s.spawn(move || {
                    // The set-up pins to the bench's core; each thread re-pins to its own.
                    let mut setup = super::realtime::setup(Peer::Bench, WaitStrategy::Event);
                    setup.retain(|n| !n.contains("pinned to CPU"));
                    let pin = match super::realtime::pin_to(core) {
                        Ok(()) => format!("pinned to CPU {core}"),
                        Err(e) => format!("NOT pinned to CPU {core}: sched_setaffinity: {e}"),
                    };
                    let mut pacer = Pacer::new(
                        transfer::BASE_TICK_S,
                        transfer::TICKS_PER_CONTROL_PERIOD,
                        WaitStrategy::Event,
                    );
                    pacer.start_at(t0, 0);
                    for k in 0..ticks {
                        pacer.wait_slot(k);
                        pacer.step_done();
                    }
                    (setup, pin, pacer.timing().lateness_us)
                })
            })
            .collect();
        threads
            .into_iter()
            .map(|t| t.join().expect("a pacing thread does not panic"))
            .collect()
    });
    let mut setup = paced.first().map(|(n, _, _)| n.clone()).unwrap_or_default();
    setup.extend(paced.iter().map(|(_, pin, _)| pin.clone()));
    (setup, paced.into_iter().map(|(_, _, l)| l).collect())
}

/// The floor of the lateness `per_core[i][slot]` (µs) of `cores[i]`.
fn floor_of(setup: Vec<String>, cores: &[usize], per_core: &[Vec<u32>]) -> MachineFloor {
    let base_us = (transfer::BASE_TICK_S * 1e6).round() as u32;
    let period_us = base_us * transfer::TICKS_PER_CONTROL_PERIOD as u32;
    let slots = per_core.iter().map(Vec::len).min().unwrap_or(0);
    let latest: Vec<u32> = (0..slots)
        .map(|k| per_core.iter().map(|l| l[k]).max().unwrap_or(0))
        .collect();
    let mut seconds: Vec<f64> = latest.iter().map(|&l| f64::from(l) * 1e-6).collect();
    MachineFloor {
        setup,
        cores: cores.to_vec(),
        ticks: slots as u64,
        lateness: Latency::of(&mut seconds),
        late_base_ticks: latest.iter().filter(|&&l| l > base_us).count() as u64,
        late_over_control_period: latest.iter().filter(|&&l| l > period_us).count() as u64,
        late_control_periods: latest
            .chunks(transfer::TICKS_PER_CONTROL_PERIOD as usize)
            .filter(|c| c.iter().any(|&l| l > period_us))
            .count() as u64,
        late_over_control_period_per_core: per_core
            .iter()
            .map(|l| l.iter().filter(|&&l| l > period_us).count() as u64)
            .collect(),
    }
}

/// The real-time clock's figures over several paced runs (`--wait event`, recording on).
#[derive(Debug, Clone, Serialize)]
pub struct RealtimeTotals {
    /// Runs paced.
    pub runs: usize,
    /// Base ticks paced in all.
    pub ticks: u64,
    /// Paced time, s (ticks x 0.2 ms).
    pub paced_s: f64,
    /// The bench's own lateness over all ticks, µs (whole µs).
    pub lateness: Latency,
    /// The command latency over all control ticks, µs (whole µs).
    pub command_latency: Latency,
    /// Base ticks later than 0.2 ms.
    pub missed_ticks: u64,
    /// Control ticks later than 1 ms.
    pub missed_control_ticks: u64,
}

/// Paced one-stride runs of `config` until `seconds` of paced time, with recording to a
/// scratch file (the full set of processes), the lateness of every tick pooled; after each
/// run, the machine's floor ([`MachineFloor`]) on every core for as many slots as the run
/// paced (rounded up to whole control periods). Interleaved so, the runs and the floor see the same host: its noise comes and goes
/// over seconds (docs/PERFORMANCE.md), and a floor measured after all the runs compared two
/// moments of it.
pub fn bench_realtime(
    exe: &Path,
    config: &hil_run::run_config::RunConfig,
    seconds: f64,
) -> Result<(RealtimeTotals, MachineFloor), IpcBenchError> {
    let cores = all_cores();
    let mut floor_setup = Vec::new();
    let mut floor_per_core: Vec<Vec<u32>> = vec![Vec::new(); cores.len()];
    let config_toml = toml::to_string(config).map_err(|e| IpcBenchError::Launch(e.to_string()))?;
    let dir = std::env::temp_dir().join(format!("hil-cli-bench-rt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(io("scratch folder"))?;
    let (mut all, mut commands) = (Vec::new(), Vec::new());
    let (mut runs, mut missed, mut missed_control) = (0, 0, 0);
    while (all.len() as f64) * transfer::BASE_TICK_S < seconds {
        let args = super::launch::LaunchArgs {
            out: Some(dir.join("rt.mcap")),
            ..super::launch::LaunchArgs::bare(
                config_toml.clone(),
                1,
                IpcOptions {
                    run_id: super::launch::fresh_run_id(),
                    wait: WaitStrategy::Event,
                    peer_timeout_ticks: 10_000,
                    control_period_s: transfer::BASE_TICK_S
                        * transfer::TICKS_PER_CONTROL_PERIOD as f64,
                    clock: super::realtime::Clock::Realtime,
                    record_buffer_s: None,
                },
            )
        };
        let l =
            super::launch::launch(exe, &args).map_err(|e| IpcBenchError::Launch(e.to_string()))?;
        let t = super::launch::timing_of(&l.bench_stdout)
            .ok_or_else(|| IpcBenchError::Launch("the bench process gave no timing".into()))?;
        runs += 1;
        missed += t["missed_ticks"].as_u64().unwrap_or(0);
        missed_control += t["missed_control_ticks"].as_u64().unwrap_or(0);
        let seconds_of = |key: &str| -> Vec<f64> {
            t[key]
                .as_array()
                .into_iter()
                .flatten()
                .map(|v| v.as_f64().unwrap_or(f64::NAN) * 1e-6)
                .collect()
        };
        // Rounded up to whole control periods, so that the pooled floor's periods stay
        // aligned with each segment's first slot.
        let run_ticks = (t["lateness_us"].as_array().map_or(0, Vec::len) as u64)
            .div_ceil(transfer::TICKS_PER_CONTROL_PERIOD)
            * transfer::TICKS_PER_CONTROL_PERIOD;
        all.extend(seconds_of("lateness_us"));
        commands.extend(seconds_of("command_latency_us"));
        let (setup, per_core) = paced_idle_threads(run_ticks, &cores);
        floor_setup = setup;
        for (pooled, l) in floor_per_core.iter_mut().zip(per_core) {
            pooled.extend(l);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let floor = floor_of(floor_setup, &cores, &floor_per_core);
    let totals = RealtimeTotals {
        runs,
        ticks: all.len() as u64,
        paced_s: all.len() as f64 * transfer::BASE_TICK_S,
        lateness: Latency::of(&mut all),
        command_latency: Latency::of(&mut commands),
        missed_ticks: missed,
        missed_control_ticks: missed_control,
    };
    Ok((totals, floor))
}

/// Our spin hop against iceoryx2's own in two processes (the payload read), measured in
/// alternating blocks: `pairs` times our hop over `round_trips / pairs` round trips, our hop
/// over services of the reference's shape ([`HopShape::Reference`]) as many, then the
/// reference over as many (each with its own echo process, as the rows of [`bench_ipc`]), so
/// that the blocks of a pair are tenths of a second apart. The host's speed drifts over seconds
/// (docs/PERFORMANCE.md: our hop's row 0.34-0.95 us p50 in runs whose reference, measured
/// seconds later, was 0.30 us); a pair's ratio sees the same host.
#[derive(Debug, Clone, Serialize)]
pub struct Interleaved {
    /// Block pairs.
    pub pairs: usize,
    /// Round trips per block.
    pub round_trips_per_block: usize,
    /// Ours over theirs at p50, per pair, in the order measured.
    pub p50_ratios: Vec<f64>,
    /// The median of `p50_ratios` (the goal is at most 1.2).
    pub median_p50_ratio: f64,
    /// Ours over theirs at p99, the median over the pairs.
    pub median_p99_ratio: f64,
    /// Ours in the reference's service shape (the model's channels') over theirs at p50, per
    /// pair: what is left of the gap without the subscriber buffer the bench's channels need.
    pub p50_ratios_reference_shape: Vec<f64>,
    /// The median of `p50_ratios_reference_shape`.
    pub median_p50_ratio_reference_shape: f64,
}

/// Measures [`Interleaved`].
pub fn interleaved_like_for_like(
    exe: &Path,
    round_trips: usize,
    pairs: usize,
) -> Result<Interleaved, IpcBenchError> {
    let pairs = pairs.max(1);
    let n = (round_trips / pairs).max(100);
    let bytes = std::mem::size_of::<BenchReply>();
    let (mut p50, mut p99) = (Vec::with_capacity(pairs), Vec::with_capacity(pairs));
    let mut p50_shaped = Vec::with_capacity(pairs);
    for _ in 0..pairs {
        let ours = hop_iceoryx(exe, WaitStrategy::Spin, n)?;
        let shaped = hop_iceoryx_in(exe, WaitStrategy::Spin, n, HopShape::Reference)?;
        let theirs = crate::pubsub_reference::hop_two_processes(exe, n, bytes, true)?.latency;
        p50.push(ours.p50_us / theirs.p50_us);
        p99.push(ours.p99_us / theirs.p99_us);
        p50_shaped.push(shaped.p50_us / theirs.p50_us);
    }
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        let m = v.len() / 2;
        if v.len() % 2 == 1 {
            v[m]
        } else {
            0.5 * (v[m - 1] + v[m])
        }
    };
    Ok(Interleaved {
        pairs,
        round_trips_per_block: n,
        median_p50_ratio: median(&p50),
        median_p99_ratio: median(&p99),
        p50_ratios: p50,
        median_p50_ratio_reference_shape: median(&p50_shaped),
        p50_ratios_reference_shape: p50_shaped,
    })
}

/// Block pairs of [`interleaved_like_for_like`] in `bench ipc`.
const INTERLEAVED_PAIRS: usize = 10;

/// Runs the hop and stride measurements; the stride runs `config` for `strides` strides,
/// `repeats` times each way.
pub fn bench_ipc(
    exe: &Path,
    config: &hil_run::run_config::RunConfig,
    strides: u32,
    round_trips: usize,
    repeats: usize,
    realtime_s: f64,
) -> Result<IpcBench, IpcBenchError> {
    let waits = [
        WaitStrategy::Spin,
        WaitStrategy::SpinThenYield,
        WaitStrategy::Event,
    ];
    let mut iceoryx2 = Vec::new();
    for w in waits {
        iceoryx2.push((w.name(), hop_iceoryx(exe, w, round_trips)?));
    }
    let bytes = std::mem::size_of::<BenchReply>();
    let iceoryx2_own = crate::pubsub_reference::hop(round_trips, bytes, false)?;
    let iceoryx2_own_read = crate::pubsub_reference::hop(round_trips, bytes, true)?;
    let iceoryx2_own_processes =
        crate::pubsub_reference::hop_two_processes(exe, round_trips, bytes, true)?;
    let interleaved = interleaved_like_for_like(exe, round_trips, INTERLEAVED_PAIRS)?;
    let spin = iceoryx2[0].1;
    let udp = hop_udp(exe, round_trips, false)?;
    let udp_spin = hop_udp(exe, round_trips, true)?;
    let in_process = hop_in_process(round_trips);
    let cache_line = hop_cache_line(round_trips);
    let best = iceoryx2
        .iter()
        .map(|(_, l)| l.p50_us)
        .fold(f64::INFINITY, f64::min);
    let stride = stride_times(exe, config, strides, repeats)?;
    let (realtime, machine) = match realtime_s > 0.0 {
        true => {
            let (r, m) = bench_realtime(exe, config, realtime_s)?;
            (Some(r), Some(m))
        }
        false => (None, None),
    };
    Ok(IpcBench {
        realtime,
        machine,
        round_trips,
        payload_bytes: std::mem::size_of::<BenchReply>(),
        iceoryx2,
        ours_over_own: (
            spin.p50_us / iceoryx2_own.latency.p50_us,
            spin.p99_us / iceoryx2_own.latency.p99_us,
        ),
        ours_over_own_read: (
            spin.p50_us / iceoryx2_own_read.latency.p50_us,
            spin.p99_us / iceoryx2_own_read.latency.p99_us,
        ),
        ours_over_own_processes: (
            spin.p50_us / iceoryx2_own_processes.latency.p50_us,
            spin.p99_us / iceoryx2_own_processes.latency.p99_us,
        ),
        ours_over_own_interleaved: interleaved,
        iceoryx2_own,
        iceoryx2_own_read,
        iceoryx2_own_processes,
        udp,
        udp_spin,
        in_process,
        cache_line,
        udp_over_iceoryx2_p50: udp.p50_us / best,
        udp_polling_over_iceoryx2_p50: udp_spin.p50_us / best,
        stride,
    })
}

/// The stride's wall time in one process and in four lockstep processes (each wait strategy
/// but spin), best of `repeats`.
fn stride_times(
    exe: &Path,
    config: &hil_run::run_config::RunConfig,
    strides: u32,
    repeats: usize,
) -> Result<Vec<StrideTimes>, IpcBenchError> {
    let mut stride = Vec::new();
    let config_toml = toml::to_string(config).map_err(|e| IpcBenchError::Launch(e.to_string()))?;
    let mut single = f64::INFINITY;
    for _ in 0..repeats {
        let t = Instant::now();
        hil_run::run::run_hil(config, vpp_model::sim::StopRule::Strides(strides), |_| {})?;
        single = single.min(t.elapsed().as_secs_f64());
    }
    // Spin is left out of the stride: four spinning processes on two cores starve each other
    // (measured: about 60 times slower), which the hop figures already show the reason for.
    for w in [WaitStrategy::SpinThenYield, WaitStrategy::Event] {
        let mut multi = f64::INFINITY;
        for _ in 0..repeats {
            let args = super::launch::LaunchArgs::bare(
                config_toml.clone(),
                strides,
                IpcOptions {
                    run_id: super::launch::fresh_run_id(),
                    wait: w,
                    peer_timeout_ticks: 10_000,
                    control_period_s: transfer::BASE_TICK_S
                        * transfer::TICKS_PER_CONTROL_PERIOD as f64,
                    clock: super::realtime::Clock::Lockstep,
                    record_buffer_s: None,
                },
            );
            let t = Instant::now();
            let l = super::launch::launch(exe, &args)
                .map_err(|e| IpcBenchError::Launch(e.to_string()))?;
            if l.fault.is_some() || l.transfer_code != Some(0) {
                return Err(IpcBenchError::Launch(format!(
                    "{:?} (transfer exit {:?})",
                    l.fault, l.transfer_code
                )));
            }
            multi = multi.min(t.elapsed().as_secs_f64());
        }
        stride.push(StrideTimes {
            wait: w.name(),
            in_process_s: single,
            multi_process_s: multi,
            speed_ratio: single / multi,
        });
    }
    Ok(stride)
}

/// `values` as "a, b, c".
fn join<T: std::fmt::Display>(values: &[T]) -> String {
    values
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

impl IpcBench {
    /// The table printed by `hil-cli bench ipc`.
    pub fn table(&self) -> String {
        let mut s = format!(
            "one-way hop, {} B payload, {} round trips each (half the round trip), us\n",
            self.payload_bytes, self.round_trips
        );
        s.push_str(&format!(
            "{:<28} {:>9} {:>9} {:>9} {:>9}\n",
            "transport", "p50", "p99", "p99.9", "max"
        ));
        let row = |name: &str, l: &Latency| {
            format!(
                "{:<28} {:>9.2} {:>9.2} {:>9.2} {:>9.1}\n",
                name, l.p50_us, l.p99_us, l.p999_us, l.max_us
            )
        };
        for (w, l) in &self.iceoryx2 {
            s.push_str(&row(&format!("iceoryx2 ({w})"), l));
        }
        s.push_str(&row("iceoryx2's own benchmark", &self.iceoryx2_own.latency));
        s.push_str(&row(
            "iceoryx2's own, payload read",
            &self.iceoryx2_own_read.latency,
        ));
        s.push_str(&row(
            "iceoryx2's own, 2 processes",
            &self.iceoryx2_own_processes.latency,
        ));
        s.push_str(&row("UDP loopback (blocking)", &self.udp));
        s.push_str(&row("UDP loopback (polling)", &self.udp_spin));
        s.push_str(&row("in-process call", &self.in_process));
        s.push_str(&row("cache line, core to core", &self.cache_line));
        s.push_str(&format!(
            "UDP p50 / best iceoryx2 p50 (goal >= 10): {:.1}x blocking, {:.1}x polling; over the \
             cache line's p50 (the most any shared-memory hop could reach here): {:.1}x, {:.1}x\n",
            self.udp_over_iceoryx2_p50,
            self.udp_polling_over_iceoryx2_p50,
            self.udp.p50_us / self.cache_line.p50_us,
            self.udp_spin.p50_us / self.cache_line.p50_us
        ));
        s.push_str(&format!(
            "our hop (spin) / iceoryx2's own (its publish-subscribe benchmark: 2 threads, loaned \
             samples, buffer 1; mean {:.2} us), goal <= 1.2 at p50: {:.2}x at p50, {:.2}x at p99; \
             over it with the payload read: {:.2}x, {:.2}x; over it in two processes, the \
             payload read (like for like): {:.2}x, {:.2}x\n",
            self.iceoryx2_own.mean_us,
            self.ours_over_own.0,
            self.ours_over_own.1,
            self.ours_over_own_read.0,
            self.ours_over_own_read.1,
            self.ours_over_own_processes.0,
            self.ours_over_own_processes.1
        ));
        let i = &self.ours_over_own_interleaved;
        let (lo, hi) = i
            .p50_ratios
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(*r), b.max(*r)));
        s.push_str(&format!(
            "like for like in {} alternating block pairs of {} round trips (the host's drift \
             taken out), goal <= 1.2 at p50: median {:.2}x at p50 (pairs {lo:.2}-{hi:.2}x), \
             {:.2}x at p99\n",
            i.pairs, i.round_trips_per_block, i.median_p50_ratio, i.median_p99_ratio
        ));
        s.push_str(&format!(
            "  our hop in the reference's service shape (1 publisher, 1 subscriber holding 1 \
             message, as the model's channels; the bench's hold {REQUESTS} or more), in the same \
             pairs: median {:.2}x at p50\n",
            i.median_p50_ratio_reference_shape
        ));
        s.push_str(&format!(
            "{:<28} {:>12} {:>14} {:>12}\n",
            "stride (no recording)", "in-process s", "4 processes s", "speed ratio"
        ));
        for t in &self.stride {
            s.push_str(&format!(
                "{:<28} {:>12.3} {:>14.3} {:>12.2}\n",
                format!("lockstep, {}", t.wait),
                t.in_process_s,
                t.multi_process_s,
                t.speed_ratio
            ));
        }
        s.push_str("(speed ratio: in-process wall time / multi-process wall time; goal >= 0.5)\n");
        if let Some(r) = &self.realtime {
            s.push_str(&format!(
                "real-time clock (--wait event, recording on): {} runs, {} ticks = {:.1} s paced\n",
                r.runs, r.ticks, r.paced_s
            ));
            s.push_str(&row("command latency", &r.command_latency));
            s.push_str(&row("bench lateness", &r.lateness));
            s.push_str(&format!(
                "missed: {} of {} base ticks (bench > 0.2 ms late), {} of {} control ticks \
                 (commands > 1 ms late or dropped; goal 0)\n",
                r.missed_ticks, r.ticks, r.missed_control_ticks, r.command_latency.samples
            ));
        }
        if let Some(m) = &self.machine {
            s.push_str(&format!(
                "the machine alone, after each run as long: an idle thread on each core ({}) \
                 paced on the same slots ({}), {} slots\n",
                join(&m.cores),
                m.setup.join(", "),
                m.ticks
            ));
            s.push_str(&row("wake-up lateness", &m.lateness));
            s.push_str(&format!(
                "woken > 0.2 ms late: {} slots; > 1 ms late: {} slots (per core: {}; a slot \
                 counts once), in {} control periods (the run's unit; no run can do better)\n",
                m.late_base_ticks,
                m.late_over_control_period,
                join(&m.late_over_control_period_per_core),
                m.late_control_periods
            ));
        }
        if let (Some(r), Some(m)) = (&self.realtime, &self.machine) {
            s.push_str(&format!(
                "real time against the machine's floor (goal: missed control ticks <= its late \
                 control periods): {} <= {}: {}\n",
                r.missed_control_ticks,
                m.late_control_periods,
                if r.missed_control_ticks <= m.late_control_periods {
                    "met"
                } else {
                    "NOT met"
                }
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floor_counts_a_slot_by_its_latest_wake_up_on_any_core() {
        // Two cores, 10 slots, whole µs: core 0 stalls in slot 3 (1500 µs), core 1 in slots
        // 3 and 7 (1200, 2500 µs) and is 0.3 ms late in slot 8.
        let mut core_0 = vec![5u32; 10];
        let mut core_1 = vec![10u32; 10];
        core_0[3] = 1500;
        core_1[3] = 1200;
        core_1[7] = 2500;
        core_1[8] = 300;
        let f = floor_of(vec!["x".into()], &[0, 1], &[core_0, core_1]);
        assert_eq!(f.cores, vec![0, 1]);
        assert_eq!(f.ticks, 10);
        // Slot 3 once, though both cores were late in it.
        assert_eq!(f.late_over_control_period, 2);
        assert_eq!(f.late_over_control_period_per_core, vec![1, 2]);
        assert_eq!(f.late_base_ticks, 3);
        // Slots 3 and 7 are in control periods 0 (slots 0-4) and 1 (slots 5-9).
        assert_eq!(f.late_control_periods, 2);
        assert_eq!(f.lateness.max_us, 2500.0);
        assert_eq!(
            f.lateness.p50_us, 10.0,
            "the latest of each slot: core 1's 10 µs"
        );
        // One core alone is its own floor.
        let one = floor_of(vec![], &[1], &[vec![0, 1001, 1000, 201]]);
        assert_eq!(
            (one.late_over_control_period, one.late_base_ticks),
            (1, 3),
            "later than, not as late as: 1000 is not over 1 ms, 201 is over 0.2 ms"
        );
        // Two late slots of one control period are one late period.
        assert_eq!(one.late_control_periods, 1);
    }

    #[test]
    fn the_floor_paces_every_core_it_is_given() {
        let cores = all_cores();
        let f = machine_floor_on(0.05, &cores);
        assert_eq!(f.cores, cores);
        assert_eq!(f.ticks, 250);
        assert_eq!(f.lateness.samples, 250);
        assert_eq!(f.late_over_control_period_per_core.len(), cores.len());
        // A slot late on one core is late in the union: the union is at least each core's.
        for &c in &f.late_over_control_period_per_core {
            assert!(c <= f.late_over_control_period, "{f:?}");
        }
        for core in &cores {
            let pin = format!("pinned to CPU {core}");
            assert!(f.setup.iter().any(|n| n.contains(&pin)), "{:?}", f.setup);
        }
    }
}
