//! iceoryx2's own publish-subscribe benchmark, as `bench ipc` runs it beside our hop: every
//! round trip timed, the mean as iceoryx2 prints it, the payload read or not.

use hil_ipc::pubsub_reference::hop;

#[test]
fn the_reference_times_every_round_trip_and_its_mean_agrees_with_them() {
    for read in [false, true] {
        let r = hop(300, 280, read).unwrap();
        assert_eq!(r.latency.samples, 300);
        assert_eq!((r.payload_bytes, r.read_payload), (280, read));
        let l = r.latency;
        assert!(
            0.0 < l.p50_us
                && l.p50_us <= l.p99_us
                && l.p99_us <= l.p999_us
                && l.p999_us <= l.max_us,
            "{l:?}"
        );
        // The whole run's mean (the timed round trips and what lies between them): at least
        // half the hops took the median or more, so it is at least half the median.
        assert!(r.mean_us >= 0.5 * l.p50_us, "{r:?}");
    }
}

/// The benchmark pins its two threads, never the caller: `bench ipc` starts the echo processes
/// and the HiL's four processes after it, and they inherit the caller's CPU affinity (pinned
/// to one core, every later hop and the real-time runs shared that core: the cache line took
/// 4 ms, a scheduler tick, and 42 % of the control ticks missed their deadline).
#[test]
fn the_reference_leaves_the_caller_s_cpus_as_they_were() {
    let before = std::thread::available_parallelism().unwrap();
    hop(100, 280, false).unwrap();
    let after = std::thread::available_parallelism().unwrap();
    assert_eq!(before, after, "the caller's CPU affinity changed");
}
