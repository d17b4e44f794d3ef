//! iceoryx2's own benchmark with its two sides in two processes (`bench ipc`'s like-for-like
//! row for our hop): the echo is `hil-cli bench-echo --reference`; a dead echo is an error that
//! says so, not a hang.

use std::path::Path;

use hil_ipc::pubsub_reference::hop_two_processes;

#[test]
fn the_reference_in_two_processes_times_every_round_trip() {
    let exe = Path::new(env!("CARGO_BIN_EXE_hil-cli"));
    let r = hop_two_processes(exe, 300, 280, true).unwrap();
    assert_eq!(r.latency.samples, 300);
    assert_eq!((r.payload_bytes, r.read_payload), (280, true));
    let l = r.latency;
    assert!(
        0.0 < l.p50_us && l.p50_us <= l.p99_us && l.p99_us <= l.max_us,
        "{l:?}"
    );
    assert!(r.mean_us >= 0.5 * l.p50_us, "{r:?}");
}

#[test]
fn an_echo_process_that_ends_at_once_is_an_error_that_says_so() {
    // `true` ends without opening a port.
    let e = hop_two_processes(Path::new("/bin/true"), 100, 280, false).unwrap_err();
    let s = e.to_string();
    assert!(s.contains("echo process ended"), "{s}");
}

/// The like-for-like ratio from alternating blocks: one ratio per pair, each the p50 of our
/// hop's block over the reference's block after it, and the median among them.
#[test]
fn the_interleaved_ratio_is_the_median_of_its_block_pairs() {
    let exe = Path::new(env!("CARGO_BIN_EXE_hil-cli"));
    let i = hil_ipc::perf::interleaved_like_for_like(exe, 1500, 3).unwrap();
    assert_eq!((i.pairs, i.round_trips_per_block), (3, 500));
    assert_eq!(i.p50_ratios.len(), 3);
    assert!(
        i.p50_ratios.iter().all(|r| r.is_finite() && *r > 0.0),
        "{i:?}"
    );
    let mut sorted = i.p50_ratios.clone();
    sorted.sort_by(f64::total_cmp);
    assert_eq!(i.median_p50_ratio, sorted[1], "{i:?}");
    assert!(i.median_p99_ratio.is_finite() && i.median_p99_ratio > 0.0);
    // Our hop in the reference's shape, in the same pairs (its echo answered every ping).
    assert_eq!(i.p50_ratios_reference_shape.len(), 3);
    let mut shaped = i.p50_ratios_reference_shape.clone();
    assert!(shaped.iter().all(|r| r.is_finite() && *r > 0.0), "{i:?}");
    shaped.sort_by(f64::total_cmp);
    assert_eq!(i.median_p50_ratio_reference_shape, shaped[1], "{i:?}");
}
