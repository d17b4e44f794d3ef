//! Where our hop's cost over iceoryx2's own benchmark comes from: the reference
//! (`hil_ipc::pubsub_reference`) changed one factor at a time towards what `bench ipc`'s hop
//! does, side by side in one run (two threads pinned to the two cores each time; the last
//! factor, two processes instead of two threads, is `bench ipc`'s own row).
//!
//! `cargo run --release -p hil-ipc --example hop_factors [ROUND_TRIPS] [REPEATS]`

use std::sync::Barrier;
use std::time::Instant;

use hil_ipc::latency::Latency;
use hil_ipc::wire::BenchReply;
use iceoryx2::prelude::*;

/// One factor's setting.
#[derive(Clone, Copy)]
struct Variant {
    name: &'static str,
    /// Our services' shape: 8 publishers, 8 subscribers, 8 nodes, 256 per subscriber (a
    /// subscriber buffer of 16); else iceoryx2's: 1, 1, buffer 1.
    our_shape: bool,
    /// `send_copy` of a `BenchReply` (our `Outbox::send`); else a loaned `[u8]` slice written.
    send_copy: bool,
    /// Our wait loop: a clock read per poll.
    our_wait: bool,
    /// The echo loans its reply's sample before the request comes (iceoryx2's benchmark
    /// does; with `send_copy` false only); else after.
    loan_ahead: bool,
    /// Each side reads the payload it received (with `send_copy` it is copied out always).
    read: bool,
}

const VARIANTS: [Variant; 6] = [
    Variant {
        name: "iceoryx2's own (reference)",
        our_shape: false,
        send_copy: false,
        our_wait: false,
        loan_ahead: true,
        read: false,
    },
    Variant {
        name: "+ our service shape",
        our_shape: true,
        send_copy: false,
        our_wait: false,
        loan_ahead: true,
        read: false,
    },
    Variant {
        name: "+ both read the payload",
        our_shape: true,
        send_copy: false,
        our_wait: false,
        loan_ahead: true,
        read: true,
    },
    Variant {
        name: "+ the echo loans on receipt",
        our_shape: true,
        send_copy: false,
        our_wait: false,
        loan_ahead: false,
        read: true,
    },
    Variant {
        name: "+ send_copy of BenchReply",
        our_shape: true,
        send_copy: true,
        our_wait: false,
        loan_ahead: false,
        read: true,
    },
    Variant {
        name: "+ a clock read per poll",
        our_shape: true,
        send_copy: true,
        our_wait: true,
        loan_ahead: false,
        read: true,
    },
];

/// The service `name` of payload `$t` for variant `$v`.
macro_rules! service {
    ($node:expr, $v:expr, $name:expr, $t:ty) => {{
        let name: ServiceName = $name.as_str().try_into().unwrap();
        let (n, buffer) = if $v.our_shape { (8, 256) } else { (1, 1) };
        $node
            .service_builder(&name)
            .publish_subscribe::<$t>()
            .max_publishers(n)
            .max_subscribers(n)
            .max_nodes(n.max(2))
            .history_size(0)
            .subscriber_max_buffer_size(buffer)
            .enable_safe_overflow(true)
            .create()
            .unwrap()
    }};
}

fn run(v: Variant, n: usize, tag: usize) -> Latency {
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let sub_buffer = if v.our_shape { 16 } else { 1 };
    let bytes = std::mem::size_of::<BenchReply>();
    let name = |dir: &str| format!("hop-factors/{}/{tag}/{dir}", std::process::id());
    let barrier = Barrier::new(2);
    let poll_clock = || {
        if v.our_wait {
            std::hint::black_box(Instant::now());
        }
    };
    if v.send_copy {
        let (a2b, b2a) = (
            service!(node, v, name("a2b"), BenchReply),
            service!(node, v, name("b2a"), BenchReply),
        );
        std::thread::scope(|s| {
            s.spawn(|| {
                hil_ipc::realtime::pin_to(1).unwrap();
                let p = b2a.publisher_builder().create().unwrap();
                let sub = a2b
                    .subscriber_builder()
                    .buffer_size(sub_buffer)
                    .create()
                    .unwrap();
                barrier.wait();
                for _ in 0..n {
                    let r = loop {
                        if let Some(s) = sub.receive().unwrap() {
                            break *s.payload();
                        }
                        poll_clock();
                    };
                    p.send_copy(BenchReply {
                        header: r.header,
                        ..Default::default()
                    })
                    .unwrap();
                }
            });
            hil_ipc::realtime::pin_to(0).unwrap();
            let p = a2b.publisher_builder().create().unwrap();
            let sub = b2a
                .subscriber_builder()
                .buffer_size(sub_buffer)
                .create()
                .unwrap();
            let mut times = Vec::with_capacity(n);
            barrier.wait();
            for _ in 0..n {
                let t = Instant::now();
                p.send_copy(BenchReply::default()).unwrap();
                loop {
                    if let Some(s) = sub.receive().unwrap() {
                        std::hint::black_box(*s.payload());
                        break;
                    }
                    poll_clock();
                }
                times.push(t.elapsed().as_secs_f64() / 2.0);
            }
            Latency::of(&mut times)
        })
    } else {
        let (a2b, b2a) = (
            service!(node, v, name("a2b"), [u8]),
            service!(node, v, name("b2a"), [u8]),
        );
        std::thread::scope(|s| {
            s.spawn(|| {
                hil_ipc::realtime::pin_to(1).unwrap();
                let p = b2a
                    .publisher_builder()
                    .initial_max_slice_len(bytes)
                    .create()
                    .unwrap();
                let sub = a2b
                    .subscriber_builder()
                    .buffer_size(sub_buffer)
                    .create()
                    .unwrap();
                barrier.wait();
                for _ in 0..n {
                    let ahead = v
                        .loan_ahead
                        .then(|| p.loan_slice_uninit(bytes).unwrap().write_from_fn(|_| 0u8));
                    let received = loop {
                        if let Some(s) = sub.receive().unwrap() {
                            break s;
                        }
                    };
                    if v.read {
                        std::hint::black_box(received.payload().iter().fold(0u8, |a, b| a ^ b));
                    }
                    drop(received);
                    let sample = ahead.unwrap_or_else(|| {
                        p.loan_slice_uninit(bytes).unwrap().write_from_fn(|_| 0u8)
                    });
                    sample.send().unwrap();
                }
            });
            hil_ipc::realtime::pin_to(0).unwrap();
            let p = a2b
                .publisher_builder()
                .initial_max_slice_len(bytes)
                .create()
                .unwrap();
            let sub = b2a
                .subscriber_builder()
                .buffer_size(sub_buffer)
                .create()
                .unwrap();
            let mut times = Vec::with_capacity(n);
            barrier.wait();
            for _ in 0..n {
                let t = Instant::now();
                p.loan_slice_uninit(bytes)
                    .unwrap()
                    .write_from_fn(|_| 0u8)
                    .send()
                    .unwrap();
                let received = loop {
                    if let Some(s) = sub.receive().unwrap() {
                        break s;
                    }
                };
                if v.read {
                    std::hint::black_box(received.payload().iter().fold(0u8, |a, b| a ^ b));
                }
                drop(received);
                times.push(t.elapsed().as_secs_f64() / 2.0);
            }
            Latency::of(&mut times)
        })
    }
}

fn main() {
    let mut args = std::env::args()
        .skip(1)
        .map(|a| a.parse::<usize>().expect("a count"));
    let n = args.next().unwrap_or(20_000);
    let repeats = args.next().unwrap_or(3);
    println!(
        "{:<30} {:>8} {:>8}   (one-way hop, us; {n} round trips, the variants in turn)",
        "variant", "p50", "p99"
    );
    for r in 0..repeats {
        for (i, v) in VARIANTS.iter().enumerate() {
            let l = run(*v, n, r * 10 + i);
            println!("{:<30} {:>8.3} {:>8.3}", v.name, l.p50_us, l.p99_us);
        }
    }
}
