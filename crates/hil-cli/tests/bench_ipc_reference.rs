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
