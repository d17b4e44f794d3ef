//! The run as four processes over iceoryx2: lockstep gives the in-process run's recording byte
//! for byte, runs on one machine do not hear each other, and a killed process brings the
//! others to their safe state with the recording kept up to the fault.

use hil_record::read::Recording;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

#[path = "common/run_default.rs"]
mod run_default;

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
    spawn_to_mid_stride_or_end(out, json, extra).unwrap_or_else(|o| {
        panic!(
            "the run ended ({}) before mid-stride: {}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

/// [`spawn_to_mid_stride`], or the run's output if it ended before (a real-time run on a
/// machine that cannot hold its deadlines may stop early, as configured).
fn spawn_to_mid_stride_or_end(out: &Path, json: &Path, extra: &[&str]) -> Result<Child, Output> {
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
        if child.try_wait().unwrap().is_some() {
            return Err(child.wait_with_output().unwrap());
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no recording");
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(child)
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

/// Starts a run to mid-stride and freezes its process `sub` (SIGSTOP) there: a polling thread
/// starved on a busy machine may see the recording pass mid-stride late, so the recording is
/// checked again with the process frozen (far from the stride's 3.3 MB end), and the run is
/// started anew if it went too far. Returns the run and the frozen process's pid.
fn frozen_mid_stride(out: &Path, json: &Path, sub: &str) -> (Child, u32) {
    for _ in 0..5 {
        let child = spawn_to_mid_stride(out, json, &[]);
        let pid = child_pid(child.id(), sub).unwrap_or_else(|| panic!("no {sub} process"));
        let signal = |s: &str| {
            let _ = Command::new("kill").args([s, &pid.to_string()]).status();
        };
        signal("-STOP");
        if tmp_size(out) < 2_000_000 {
            return (child, pid);
        }
        signal("-CONT");
        let _ = wait_output(child, Duration::from_secs(120));
        let _ = std::fs::remove_file(out);
    }
    panic!("{sub}: five runs went past mid-stride before the process could be stopped");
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
        let (child, pid) = frozen_mid_stride(&out, &json, sub);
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
                let stop = s["fault"]["bench_stop_tick"]
                    .as_u64()
                    .unwrap_or_else(|| panic!("{sub}: no fault record: {s}\n{stderr}"));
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

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The real-time record of a summary: the control deadlines the coupled run missed.
fn missed(s: &serde_json::Value) -> u64 {
    s["real_time"]["missed_control_ticks"]
        .as_u64()
        .unwrap_or_else(|| panic!("no real_time record: {s}"))
}

/// Every HiL tick's timing is in the recording, one frame per bench tick in order, as the
/// bench measured it; and every model tick's state. Returns the timing records.
fn assert_every_tick_recorded(mcap: &Path, s: &serde_json::Value) -> Vec<serde_json::Value> {
    let rec = Recording::read(mcap).unwrap();
    assert_eq!(rec.cut, None, "the file was closed");
    assert_eq!(rec.run_value("clock"), Some("realtime"));
    let ticks = s["ticks"].as_u64().unwrap();
    assert_eq!(rec.messages_on("/model/state").count() as u64, ticks);
    let timing: Vec<serde_json::Value> = rec.decode("/bench/timing").unwrap();
    assert_eq!(timing.len() as u64, ticks, "every tick's timing recorded");
    let mut bench_tick = 0;
    let mut missed_so_far = 0;
    let bench_missed = s["real_time"]["bench_missed_control_ticks"]
        .as_u64()
        .unwrap();
    for t in &timing {
        // The bench's running count of missed control ticks: it never falls, and it is at
        // most the count at the bench's last frame (the park and shutdown included).
        let m = t["missed_control_ticks"].as_u64().unwrap();
        assert!(
            m >= missed_so_far && m <= bench_missed,
            "{t} after {missed_so_far}, {s}"
        );
        missed_so_far = m;
        let (late, step) = (t["lateness_us"].as_f64(), t["step_us"].as_f64());
        assert!(late.is_some_and(|l| l >= 0.0), "{t}");
        assert!(step.is_some_and(|s| s > 0.0 && s < 1e8), "{t}");
        assert_eq!(t["missed"].as_bool(), Some(late.unwrap() > 200.0), "{t}");
        if t["commands_applied"] == true {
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
    timing
}

/// A real-time run ended in order: completed (0), or stopped safely by the supervisor (4)
/// with the platform parked; the reason when it stopped.
fn realtime_end(o: &Output, s: &serde_json::Value) -> Option<String> {
    let sup = &s["hil"]["supervisor"];
    match o.status.code() {
        Some(0) => {
            assert_eq!(sup["reason"], serde_json::Value::Null, "{s}");
            None
        }
        Some(4) => {
            assert_eq!(sup["state"], "safe", "parked: {sup}");
            Some(sup["reason"]["kind"].as_str().unwrap().to_string())
        }
        c => panic!(
            "exit {c:?}: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    }
}

/// The real-time clock on whatever machine runs the test: with `--on-overrun continue` the
/// stride completes and every tick is recorded. If no control tick missed its deadline it is
/// the lockstep stride (same events, ticks within 2 %); if some did, the summary and the
/// table carry the count and the "not real time" mark. Late commands may also trip a safety
/// limit, a safe stop (exit 4) with its reason.
#[test]
fn the_real_time_clock_records_every_tick_and_counts_its_missed_deadlines() {
    let _machine = MACHINE.write().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (lockstep, _, lockstep_json) = run(dir.path(), "lockstep", &[]);
    assert_ok(&lockstep);
    let ls = read_json(&lockstep_json);
    assert!(ls.get("real_time").is_none(), "lockstep has no deadlines");
    let (rt, rt_mcap, rt_json) = run(
        dir.path(),
        "realtime",
        &["--clock", "realtime", "--on-overrun", "continue"],
    );
    let s = read_json(&rt_json);
    let stopped = realtime_end(&rt, &s);
    assert_ne!(
        stopped.as_deref(),
        Some("overrun"),
        "continue never stops for it"
    );
    let k = missed(&s);
    let out = String::from_utf8_lossy(&rt.stdout);
    let mark = format!("not real time: {k} deadlines missed");
    if k == 0 && stopped.is_none() {
        // Commands that came in time are applied at their own tick: the lockstep stride.
        assert_eq!(s["real_time"]["real_time"], true, "{s}");
        assert!(!out.contains("not real time"), "{out}");
        assert_eq!(s["completed"], true, "{s}");
        assert_eq!(
            s["events"].as_array().map(Vec::len),
            ls["events"].as_array().map(Vec::len)
        );
        let (t, lt) = (s["ticks"].as_f64().unwrap(), ls["ticks"].as_f64().unwrap());
        assert!(
            (t - lt).abs() <= 0.02 * lt,
            "{t} ticks against lockstep's {lt}"
        );
    } else if k > 0 {
        assert_eq!(s["real_time"]["mark"], mark.as_str(), "{s}");
        assert!(out.contains(&mark), "{out}");
    }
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
    // The bench stepped at least through the start, the stride and the park.
    let used = s["hil"]["start_ticks"].as_u64().unwrap()
        + s["ticks"].as_u64().unwrap()
        + s["hil"]["park_ticks"].as_u64().unwrap();
    assert!(paced >= used, "{paced} paced, {used} used: {line}");
    let err = String::from_utf8_lossy(&rt.stderr);
    assert!(err.contains("bench process: "), "{err}");
    let timing = assert_every_tick_recorded(&rt_mcap, &s);
    // A step applies at most one control tick's commands (a late set may be dropped for a
    // newer one: a missed deadline, counted).
    let applied = timing
        .iter()
        .filter(|t| t["commands_applied"] == true)
        .count();
    assert!(
        applied <= timing.len() / 5 + 1,
        "{applied} command sets applied over {} ticks",
        timing.len()
    );
    // Lockstep recordings have no timing channel (they equal the in-process file).
    let rec = Recording::read(&dir.path().join("lockstep.mcap")).unwrap();
    assert!(rec.channel("/bench/timing").is_none());
}

/// Stops process `sub` of the run `child` for `pause` (SIGSTOP, SIGCONT).
fn pause_child(child: &Child, sub: &str, pause: Duration) {
    let pid = child_pid(child.id(), sub).unwrap_or_else(|| panic!("no {sub} process"));
    let signal = |s: &str| {
        assert!(Command::new("kill")
            .args([s, &pid.to_string()])
            .status()
            .unwrap()
            .success())
    };
    signal("-STOP");
    std::thread::sleep(pause);
    signal("-CONT");
}

/// A transfer process stalled for 0.1 s misses about 100 control deadlines: with the default
/// `--on-overrun stop` the run stops safely for the overrun (exit 4), parked, and the
/// recording holds every tick up to the stop.
#[test]
fn a_stalled_transfer_process_misses_deadlines_and_the_run_stops_for_the_overrun() {
    let _machine = MACHINE.write().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (out, json) = (dir.path().join("stall.mcap"), dir.path().join("stall.json"));
    // A machine that cannot hold the deadlines stops the run for its own misses first.
    let o = match spawn_to_mid_stride_or_end(&out, &json, &["--clock", "realtime"]) {
        Ok(child) => {
            pause_child(&child, "transfer", Duration::from_millis(100));
            wait_output(child, Duration::from_secs(120))
        }
        Err(o) => o,
    };
    let s = read_json(&json);
    assert_eq!(realtime_end(&o, &s).as_deref(), Some("overrun"), "{s}");
    let reason = &s["hil"]["supervisor"]["reason"];
    assert!(
        reason["missed_control_ticks"].as_u64().unwrap() >= 5,
        "{reason}"
    );
    assert_eq!(reason["window_control_ticks"], 1000);
    assert!(missed(&s) >= 5, "{s}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("overrun: "), "{err}");
    assert_every_tick_recorded(&out, &s);
}

/// With `--on-overrun continue` the same stall is counted and marked, the run goes on, and
/// `report` shows the mark for the file.
#[test]
fn with_on_overrun_continue_a_stalled_run_walks_on_marked_not_real_time() {
    let _machine = MACHINE.write().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (out, json) = (dir.path().join("cont.mcap"), dir.path().join("cont.json"));
    let o = match spawn_to_mid_stride_or_end(
        &out,
        &json,
        &["--clock", "realtime", "--on-overrun", "continue"],
    ) {
        Ok(child) => {
            pause_child(&child, "transfer", Duration::from_millis(20));
            wait_output(child, Duration::from_secs(120))
        }
        // Late commands tripped a safety limit before mid-stride (checked below).
        Err(o) => o,
    };
    let s = read_json(&json);
    let stopped = realtime_end(&o, &s);
    assert_ne!(stopped.as_deref(), Some("overrun"), "{s}");
    let k = missed(&s);
    if k == 0 {
        // Only a run that stopped on its own before the stall can have missed nothing.
        assert!(stopped.is_some(), "the stall missed deadlines: {s}");
        assert_every_tick_recorded(&out, &s);
        return;
    }
    let mark = format!("not real time: {k} deadlines missed");
    assert_eq!(s["real_time"]["mark"], mark.as_str(), "{s}");
    assert!(String::from_utf8_lossy(&o.stdout).contains(&mark));
    let timing = assert_every_tick_recorded(&out, &s);
    // The recording locates the misses: the bench's running count rises over the recorded
    // ticks by at least the coupled run's count (the monitor reads it on those ticks).
    let count = |t: &serde_json::Value| t["missed_control_ticks"].as_u64().unwrap();
    let risen = count(timing.last().unwrap()) - count(&timing[0]);
    assert!(risen >= k, "{risen} rises recorded, {k} missed: {s}");
    let r = Command::new(BIN).arg("report").arg(&out).output().unwrap();
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{text}");
    assert!(text.contains(&format!("NOT REAL TIME: {mark}")), "{text}");
}

/// A recorder that stops taking ticks (SIGSTOP) while the real-time loop goes on: once the
/// record channel's buffer (here 0.1 s of ticks) is full, the run stops safely with "recording
/// fell behind" (exit 4) before any tick is lost; resumed, the recorder writes every tick.
#[test]
fn a_recorder_that_falls_behind_stops_the_run_before_a_tick_is_lost() {
    let _machine = MACHINE.write().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (out, json) = (
        dir.path().join("behind.mcap"),
        dir.path().join("behind.json"),
    );
    let flags = [
        "--clock",
        "realtime",
        "--on-overrun",
        "continue",
        "--record-buffer-s",
        "0.1",
    ];
    let o = match spawn_to_mid_stride_or_end(&out, &json, &flags) {
        Ok(child) => {
            pause_child(&child, "record", Duration::from_millis(1500));
            wait_output(child, Duration::from_secs(120))
        }
        Err(o) => {
            // Late commands tripped a safety limit before mid-stride: a safe stop, and the
            // recording still holds every tick.
            let s = read_json(&json);
            assert!(realtime_end(&o, &s).is_some(), "{s}");
            assert_every_tick_recorded(&out, &s);
            return;
        }
    };
    let s = read_json(&json);
    let end = realtime_end(&o, &s);
    if matches!(end.as_deref(), Some("tracking_error" | "force_limit")) {
        // On a machine too slow for the real-time clock (half a core in
        // scripts/test-under-load.sh), late commands may stop the run safely while the recorder
        // is paused, before its buffer has filled: the recorder's limit cannot be shown there,
        // but the stop is safe and, the recorder resumed, no tick is lost.
        eprintln!("the run stopped for {end:?} before the recorder's buffer filled");
        assert_every_tick_recorded(&out, &s);
        return;
    }
    assert_eq!(end.as_deref(), Some("recording_fell_behind"), "{s}");
    let reason = &s["hil"]["supervisor"]["reason"];
    assert_eq!(reason["capacity_ticks"], 500, "{reason}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("recording fell behind"), "{err}");
    assert_every_tick_recorded(&out, &s);
}

/// A transfer process whose own park fails (here a park time of 10 ms) leaves the platform
/// to the bench process, which parks it on its own before it ends.
#[test]
fn a_transfer_process_that_cannot_park_leaves_the_park_to_the_bench() {
    let _machine = shared();
    let dir = tempfile::tempdir().unwrap();
    let text =
        run_default::run_default_toml().replace("park_timeout_s = 3.0", "park_timeout_s = 0.01");
    let cfg = dir.path().join("short-park.toml");
    std::fs::write(&cfg, text).unwrap();
    let (o, _, json) = run(
        dir.path(),
        "short-park",
        &["--config", cfg.to_str().unwrap()],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    let s = read_json(&json);
    assert_eq!(s["hil"]["supervisor"]["state"], "park_failed", "{s}");
    assert!(
        err.contains("without parking the platform; parked it on its own"),
        "{err}"
    );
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
