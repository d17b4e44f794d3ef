//! `hil-cli doctor` on this machine (a short measurement), on a fixture root, and refusing
//! bad flags with exit 2.

use std::process::Command;

fn hil_cli() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hil-cli"));
    c.current_dir(env!("CARGO_TARGET_TMPDIR"));
    c
}

#[test]
fn doctor_on_this_machine_measures_its_floor_and_gives_verdicts_that_follow_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("doctor.json");
    let out = hil_cli()
        .args(["doctor", "--measure-s", "0.5", "--summary-json"])
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(d["floor"]["ticks"], 2500, "0.5 s of 0.2 ms slots");
    // An idle thread on every core, as `bench ipc`'s floor: the run's processes use them all.
    let cpus = std::thread::available_parallelism().unwrap().get();
    let cores: Vec<u64> = d["floor"]["cores"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_u64().unwrap())
        .collect();
    assert_eq!(cores, (0..cpus as u64).collect::<Vec<_>>());
    assert!(
        stdout.contains("wake-ups more than 1 ms late per CPU: hil-cli CPU 0 "),
        "{stdout}"
    );
    let names: Vec<&str> = d["findings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    for name in [
        "kernel preemption",
        "isolated cores",
        "CPU frequency governor",
        "CPU idle driver",
        "real-time throttling",
        "SCHED_FIFO",
        "mlockall",
        "cgroup CPU quota",
        "steal time",
        "cyclictest",
    ] {
        assert!(names.contains(&name), "{name} missing from {names:?}");
    }
    // Each tick's measured verdict is what the floor's counts say, and the verdict is never
    // better than it.
    let order = |v: &serde_json::Value| {
        ["holds", "marginal", "will-miss"]
            .iter()
            .position(|w| v == w)
            .unwrap()
    };
    for (tick, late) in [
        ("base_tick", "late_base_ticks"),
        ("control_tick", "late_over_control_period"),
    ] {
        let v = &d[tick];
        assert_eq!(
            v["measured"] == "will-miss",
            d["floor"][late].as_u64().unwrap() > 0,
            "{tick}: {v}"
        );
        assert!(order(&v["verdict"]) >= order(&v["measured"]), "{tick}: {v}");
    }
    // cyclictest ran beside it if installed, and is plainly missing if not.
    let installed = std::env::split_paths(&std::env::var_os("PATH").unwrap())
        .any(|p| p.join("cyclictest").is_file());
    // cyclictest needs SCHED_FIFO: where this process may not take it (a CPU-limited cgroup,
    // as test-under-load's half-core run), cyclictest fails for the same reason, and says so.
    let fifo_allowed = d["privileges"]["sched_fifo"].get("Ok").is_some();
    if installed && fifo_allowed {
        assert_eq!(d["cyclictest"]["status"], "ran", "{}", d["cyclictest"]);
        assert_eq!(
            d["cyclictest"]["figures"]["latency"]["samples"],
            2500 * cpus as u64,
            "a thread on each core"
        );
        assert_eq!(
            d["cyclictest"]["figures"]["late_over_control_period_per_thread"]
                .as_array()
                .unwrap()
                .len(),
            cpus
        );
    } else if installed {
        assert_eq!(d["cyclictest"]["status"], "failed", "{}", d["cyclictest"]);
        let why = d["cyclictest"]["why"].as_str().unwrap();
        assert!(why.contains("scheduling policy"), "{why}");
    } else {
        assert_eq!(d["cyclictest"]["status"], "not-installed");
        assert!(
            stdout.contains("not installed (apt-get install rt-tests)"),
            "{stdout}"
        );
    }
    assert!(stdout.contains("verdict, 0.2 ms base tick: "), "{stdout}");
    assert!(stdout.contains("verdict, 1 ms control tick: "), "{stdout}");
}

#[test]
fn doctor_reads_another_root_and_names_it() {
    let root = tempfile::tempdir().unwrap();
    let write = |p: &str, t: &str| {
        let p = root.path().join(p);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, t).unwrap();
    };
    write(
        "proc/version",
        "Linux version 6.12.0-rt (b@h) #1 SMP PREEMPT_RT Mon",
    );
    write("proc/self/cgroup", "0::/lab\n");
    write("sys/fs/cgroup/lab/cpu.max", "20000 100000");
    // No cyclictest on this PATH: the doctor says so and still ends with exit 0.
    let empty = tempfile::tempdir().unwrap();
    let out = hil_cli()
        .args(["doctor", "--measure-s", "0.5", "--root"])
        .arg(root.path())
        .env("PATH", empty.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains(&format!("(read through {})", root.path().display())),
        "{stdout}"
    );
    assert!(
        stdout.contains("[    ok] kernel preemption: PREEMPT_RT"),
        "{stdout}"
    );
    assert!(
        stdout.contains("[LIMITS] cgroup CPU quota: 0.20 CPUs"),
        "{stdout}"
    );
    assert!(
        stdout.contains("[advice] cyclictest: not installed (apt-get install rt-tests)"),
        "{stdout}"
    );
    // The quota caps both ticks at marginal whatever the floor measured.
    assert!(!stdout.contains(": HOLDS"), "{stdout}");
}

#[test]
fn doctor_refuses_bad_flags_with_exit_2_naming_the_flag_and_the_range() {
    for bad in ["0", "0.1", "601", "abc", "nan"] {
        let out = hil_cli()
            .args(["doctor", "--measure-s", bad])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {stderr}");
        assert!(stderr.contains("--measure-s"), "{bad}: {stderr}");
        assert!(stderr.contains("valid is 0.5 to 600 s"), "{bad}: {stderr}");
    }
    let out = hil_cli()
        .args(["doctor", "--root", "/no/such/folder"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--root") && stderr.contains("is not a folder"),
        "{stderr}"
    );
}
