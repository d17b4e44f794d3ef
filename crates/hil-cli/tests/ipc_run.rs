//! The run as four processes over iceoryx2: lockstep gives the in-process run's recording byte
//! for byte, runs on one machine do not hear each other, and a killed process brings the
//! others to their safe state with the recording kept up to the fault.

use hil_cli::record::read::Recording;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_hil-cli");

/// The real-time test runs alone (a write lock), the others side by side (read locks): under
/// the real-time clock late commands change the physics, and the other tests' processes on the
/// same two cores would make them late.
static MACHINE: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn shared() -> std::sync::RwLockReadGuard<'static, ()> {
    MACHINE.read().unwrap_or_else(|e| e.into_inner())
}

fn run(dir: &Path, name: &str, extra: &[&str]) -> (Output, PathBuf, PathBuf) {
    let out = dir.join(format!("{name}.mcap"));
    let json = dir.join(format!("{name}.json"));
    let o = Command::new(BIN)
        .arg("run")
        .arg("--out")
        .arg(&out)
        .arg("--summary-json")
        .arg(&json)
        .args(extra)
        .output()
        .unwrap();
    (o, out, json)
}

fn assert_ok(o: &Output) {
    assert!(
        o.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The first difference between two recordings, decoded (for a readable failure).
fn first_difference(a: &Path, b: &Path) -> Option<String> {
    let (ra, rb) = (Recording::read(a).unwrap(), Recording::read(b).unwrap());
    if ra.messages.len() != rb.messages.len() {
        return Some(format!(
            "{} vs {} messages",
            ra.messages.len(),
            rb.messages.len()
        ));
    }
    for (i, (x, y)) in ra.messages.iter().zip(&rb.messages).enumerate() {
        if x.data != y.data || x.log_time_ns != y.log_time_ns || x.channel_id != y.channel_id {
            let topic = &ra.channels[&x.channel_id].topic;
            return Some(format!(
                "message {i} on {topic} at {} ns differs",
                x.log_time_ns
            ));
        }
    }
    (ra.summary != rb.summary).then(|| "the summaries differ".to_string())
}

#[test]
fn lockstep_processes_record_what_the_single_process_records_byte_for_byte() {
    let _machine = shared();
    let dir = tempfile::tempdir().unwrap();
    let (single, single_mcap, single_json) = run(dir.path(), "single", &["--in-process"]);
    assert_ok(&single);
    for wait in ["event", "spin-then-yield"] {
        let (multi, multi_mcap, multi_json) = run(dir.path(), wait, &["--wait", wait]);
        assert_ok(&multi);
        assert_eq!(
            first_difference(&single_mcap, &multi_mcap),
            None,
            "--wait {wait}"
        );
        assert_eq!(
            std::fs::read(&single_mcap).unwrap(),
            std::fs::read(&multi_mcap).unwrap(),
            "--wait {wait}: the files differ"
        );
        assert_eq!(
            std::fs::read_to_string(&single_json).unwrap(),
            std::fs::read_to_string(&multi_json).unwrap()
        );
        // The same table and summary lines, the recording line apart from the path.
        let text = |o: &Output| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .filter(|l| !l.starts_with("recorded "))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(text(&single), text(&multi));
    }
}

#[test]
fn two_runs_at_once_each_give_the_single_run() {
    let _machine = shared();
    let dir = tempfile::tempdir().unwrap();
    let (single, single_mcap, _) = run(dir.path(), "single", &["--in-process"]);
    assert_ok(&single);
    let spawn = |name: &str| {
        Command::new(BIN)
            .arg("run")
            .arg("--out")
            .arg(dir.path().join(format!("{name}.mcap")))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn("a"), spawn("b"));
    for (name, child) in [("a", a), ("b", b)] {
        let o = child.wait_with_output().unwrap();
        assert_ok(&o);
        let path = dir.path().join(format!("{name}.mcap"));
        assert_eq!(first_difference(&single_mcap, &path), None, "run {name}");
    }
}

/// The child of `parent` started as `hil-cli <sub>`.
fn child_pid(parent: u32, sub: &str) -> Option<u32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let after = &stat[stat.rfind(')').map_or(0, |i| i + 1)..];
        let ppid: u32 = after
            .split_whitespace()
            .nth(1)
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        if ppid != parent {
            continue;
        }
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        if args.get(1).is_some_and(|a| *a == sub.as_bytes()) {
            return Some(pid);
        }
    }
    None
}

/// The size of the recorder's temporary file for `out`, if it is there.
fn tmp_size(out: &Path) -> u64 {
    let name = out.file_name().unwrap().to_string_lossy().to_string();
    std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .flatten()
        .filter(|e| {
            let n = e.file_name().to_string_lossy().to_string();
            n.starts_with(&name) && n.ends_with(".tmp")
        })
        .filter_map(|e| e.metadata().ok())
        .map(|m| m.len())
        .max()
        .unwrap_or(0)
}

/// Starts `hil-cli run` recording to `out` (with `extra` flags) and returns once it is
/// mid-stride: the recording has passed about 0.9 MB of the stride's 3.3 MB.
fn spawn_to_mid_stride(out: &Path, json: &Path, extra: &[&str]) -> Child {
    let mut child = Command::new(BIN)
        .arg("run")
        .arg("--out")
        .arg(out)
        .arg("--summary-json")
        .arg(json)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while tmp_size(out) < 900_000 {
        if let Some(s) = child.try_wait().unwrap() {
            let o = child.wait_with_output().unwrap();
            panic!(
                "the run ended ({s}) before mid-stride: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no recording");
        std::thread::sleep(Duration::from_millis(2));
    }
    child
}

fn wait_output(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("the run did not end within {limit:?} after the kill");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn a_killed_process_brings_the_others_to_their_safe_state_and_the_recording_is_kept() {
    let _machine = shared();
    let dir = tempfile::tempdir().unwrap();
    for (sub, name) in [
        ("model", "model"),
        ("bench-driver", "bench"),
        ("record", "recorder"),
        ("transfer", "transfer"),
    ] {
        let out = dir.path().join(format!("kill-{sub}.mcap"));
        let json = dir.path().join(format!("kill-{sub}.json"));
        let child = spawn_to_mid_stride(&out, &json, &[]);
        let pid = child_pid(child.id(), sub).unwrap_or_else(|| panic!("no {sub} process"));
        let killed = Command::new("kill")
            .arg("-KILL")
            .arg(pid.to_string())
            .status()
            .unwrap();
        assert!(killed.success());
        let o = wait_output(child, Duration::from_secs(60));
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(6), "{sub}: {stderr}");
        assert!(
            stderr.contains(&format!("error: the {name} process of the run died")),
            "{sub}: {stderr}"
        );
        // The recording reads back up to the fault and holds the fault record.
        let rec = Recording::read(&out).unwrap_or_else(|e| panic!("{sub}: {e}"));
        assert_eq!(rec.cut, None, "{sub}: the file was closed");
        let summary: serde_json::Value =
            serde_json::from_str(&rec.summary.as_ref().expect("summary")["summary"]).unwrap();
        assert_eq!(summary["fault"]["process"], name, "{sub}: {summary}");
        let model_ticks: Vec<u64> = rec
            .messages_on("/model/state")
            .map(|m| m.log_time_ns / 200_000)
            .collect();
        let last = *model_ticks.last().expect("model messages");
        assert!(
            last > 500 && last < 3100,
            "{sub}: the fault fell at model tick {last}, not mid-stride"
        );
        match sub {
            "transfer" => {
                // The transfer process is gone: each survivor says it went to its safe
                // state, and the bench parked on its own.
                assert_eq!(
                    stderr
                        .matches("error: the transfer process died or stopped answering")
                        .count(),
                    3,
                    "{stderr}"
                );
                assert!(stderr.contains("platform parked"), "{stderr}");
            }
            _ => {
                // The transfer process stopped the run within two control ticks of the
                // last tick the lost process served, and parked the platform (if the bench
                // is alive).
                let s: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
                let stop = s["fault"]["bench_stop_tick"].as_u64().unwrap();
                let start_ticks = s["hil"]["start_ticks"].as_u64().unwrap();
                let served = s["fault"]["model_tick"].as_u64().unwrap();
                assert!(
                    stop <= start_ticks + served + 10,
                    "{sub}: stopped at bench tick {stop}, {} ticks after the last served",
                    stop - start_ticks - served
                );
                let sup = &s["hil"]["supervisor"];
                assert_eq!(sup["reason"]["kind"], "peer_lost", "{sub}: {sup}");
                assert_eq!(sup["reason"]["process"], name, "{sub}: {sup}");
                if sub != "bench-driver" {
                    assert!(sup.get("parked_tick").is_some(), "{sub}: not parked: {sup}");
                }
            }
        }
    }
    // The next run starts cleanly and gives the normal result.
    let (o, _, _) = run(dir.path(), "after", &[]);
    assert_ok(&o);
}

#[test]
fn a_process_started_by_hand_with_a_bad_run_id_is_refused() {
    let _machine = shared();
    let o = Command::new(BIN)
        .args(["model", "--run-id", "no spaces/here"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--run-id") && e.contains("valid is"), "{e}");
}

#[test]
fn the_real_time_clock_walks_the_stride_and_records_every_ticks_timing() {
    let _machine = MACHINE.write().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (lockstep, _, lockstep_json) = run(dir.path(), "lockstep", &[]);
    assert_ok(&lockstep);
    let (rt, rt_mcap, rt_json) = run(dir.path(), "realtime", &["--clock", "realtime"]);
    assert_ok(&rt);
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (ls, s) = (read(&lockstep_json), read(&rt_json));
    // The bench steps on the wall clock and late commands are applied late, so the physics
    // may differ from lockstep by a few ticks of command latency: the same stride, ending in
    // order, not the same bits.
    assert_eq!(s["completed"], true, "{s}");
    assert_eq!(s["fell"], false, "{s}");
    assert_eq!(
        s["hil"]["supervisor"]["reason"],
        serde_json::Value::Null,
        "{s}"
    );
    assert_eq!(
        s["events"].as_array().map(Vec::len),
        ls["events"].as_array().map(Vec::len)
    );
    let (t, lt) = (s["ticks"].as_f64().unwrap(), ls["ticks"].as_f64().unwrap());
    assert!(
        (t - lt).abs() <= 0.02 * lt,
        "{t} ticks against lockstep's {lt}"
    );
    let out = String::from_utf8_lossy(&rt.stdout);
    let line = out
        .lines()
        .find(|l| l.starts_with("real-time clock: "))
        .unwrap_or_else(|| panic!("no timing line: {out}"));
    assert!(
        line.contains("missed:") && line.contains("command latency"),
        "{line}"
    );
    let paced: u64 = line["real-time clock: ".len()..]
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    // The bench stepped at least through the start, the stride and the park (it steps on
    // its clock until the shutdown).
    let used = s["hil"]["start_ticks"].as_u64().unwrap()
        + s["ticks"].as_u64().unwrap()
        + s["hil"]["park_ticks"].as_u64().unwrap();
    assert!(paced >= used, "{paced} paced, {used} used: {line}");
    // The stderr says what real-time set-up each process got.
    let err = String::from_utf8_lossy(&rt.stderr);
    assert!(err.contains("bench process: "), "{err}");
    // Every HiL tick's timing is in the recording, as the bench measured it; a step applies
    // at most one control tick's commands (a late set may be dropped for a newer one, a
    // missed deadline, but not most of them).
    let rec = Recording::read(&rt_mcap).unwrap();
    assert_eq!(rec.run_value("clock"), Some("realtime"));
    let timing: Vec<serde_json::Value> = rec.decode("/bench/timing").unwrap();
    assert_eq!(timing.len() as u64, s["ticks"].as_u64().unwrap());
    let mut bench_tick = 0;
    let mut applied = 0;
    for t in &timing {
        let (late, step) = (t["lateness_us"].as_f64(), t["step_us"].as_f64());
        assert!(late.is_some_and(|l| l >= 0.0), "{t}");
        assert!(step.is_some_and(|s| s > 0.0 && s < 1e6), "{t}");
        assert_eq!(t["missed"].as_bool(), Some(late.unwrap() > 200.0), "{t}");
        if t["commands_applied"] == true {
            applied += 1;
            assert!(
                t["command_latency_us"].as_f64().is_some_and(|c| c >= 0.0),
                "{t}"
            );
        } else {
            assert_eq!(t["command_latency_us"].as_f64(), Some(0.0), "{t}");
        }
        let b = t["bench_tick"].as_u64().unwrap();
        if bench_tick > 0 {
            assert_eq!(b, bench_tick + 1, "one frame per bench tick, in order: {t}");
        }
        bench_tick = b;
    }
    let control_ticks = timing.len() / 5;
    assert!(
        2 * applied >= control_ticks && applied <= control_ticks + 1,
        "{applied} command sets applied over {} ticks",
        timing.len()
    );
    // Lockstep recordings have no timing channel (they equal the in-process file).
    let rec = Recording::read(&dir.path().join("lockstep.mcap")).unwrap();
    assert!(rec.channel("/bench/timing").is_none());
}

#[test]
fn a_process_that_stops_answering_is_lost_after_the_peer_timeout_in_control_ticks() {
    let _machine = shared();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stopped.mcap");
    let json = dir.path().join("stopped.json");
    let child = spawn_to_mid_stride(&out, &json, &["--peer-timeout-ticks", "300"]);
    // SIGSTOP: the model process is alive (its node too) but sends nothing, not even its
    // heartbeat: only the timeout can tell.
    let pid = child_pid(child.id(), "model").expect("no model process");
    let stopped = Command::new("kill")
        .args(["-STOP", &pid.to_string()])
        .status()
        .unwrap();
    assert!(stopped.success());
    let stopped_at = Instant::now();
    let o = wait_output(child, Duration::from_secs(60));
    // The launcher kills a survivor that does not end; this is in case it did not.
    let _ = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .stderr(Stdio::null())
        .status();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(6), "{stderr}");
    assert!(
        stderr.contains("model process") && stderr.contains("no answer for 300 control ticks"),
        "{stderr}"
    );
    // Not before the timeout (0.3 s of wall time).
    assert!(stopped_at.elapsed() >= Duration::from_millis(300));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["fault"]["process"], "model", "{s}");
    let sup = &s["hil"]["supervisor"];
    assert_eq!(sup["reason"]["process"], "model", "{sup}");
    assert!(sup.get("parked_tick").is_some(), "not parked: {sup}");
    let rec = Recording::read(&out).unwrap();
    assert_eq!(rec.cut, None, "the file was closed");
}
