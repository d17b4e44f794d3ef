//! `hil-cli doctor` against fixture folders standing in for `/proc` and `/sys`, built in a
//! temporary folder per test: each finding, each verdict, and cyclictest missing, failing and
//! running (a stand-in script on the test's own PATH).

use std::io::Write;
use std::path::Path;

use hil_ipc::doctor::cyclictest::{self, Cyclictest, CyclictestFigures};
use hil_ipc::doctor::privileges::Privileges;
use hil_ipc::doctor::probes::{self, CpuTimes, Preemption, Steal};
use hil_ipc::doctor::verdict::{Caps, Finding, Level, Verdict};
use hil_ipc::doctor::{diagnose, Diagnosis};
use hil_ipc::perf::{Latency, MachineFloor};

/// A fixture folder with these files (path under the root, content).
fn fixture(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (path, text) in files {
        let p = dir.path().join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    dir
}

/// A real-time machine as a lab would set it up: PREEMPT_RT, the bench's core (CPU 3 of 4)
/// isolated, the performance governor, no throttling, no quota.
const RT_MACHINE: &[(&str, &str)] = &[
    (
        "proc/version",
        "Linux version 6.12.0-rt (b@h) #1 SMP PREEMPT_RT Mon",
    ),
    ("sys/kernel/realtime", "1"),
    ("proc/cmdline", "quiet isolcpus=3 nohz_full=3 rcu_nocbs=3"),
    ("sys/devices/system/cpu/present", "0-3"),
    ("sys/devices/system/cpu/isolated", "3"),
    ("sys/devices/system/cpu/nohz_full", "3"),
    (
        "sys/devices/system/cpu/cpu0/cpufreq/scaling_governor",
        "performance",
    ),
    (
        "sys/devices/system/cpu/cpu1/cpufreq/scaling_governor",
        "performance",
    ),
    (
        "sys/devices/system/cpu/cpu2/cpufreq/scaling_governor",
        "performance",
    ),
    (
        "sys/devices/system/cpu/cpu3/cpufreq/scaling_governor",
        "performance",
    ),
    ("sys/devices/system/cpu/cpuidle/current_driver", "none"),
    ("proc/sys/kernel/sched_rt_runtime_us", "-1"),
    ("proc/sys/kernel/sched_rt_period_us", "1000000"),
    ("proc/self/cgroup", "0::/user.slice/lab.service\n"),
    ("sys/fs/cgroup/user.slice/lab.service/cpu.max", "max 100000"),
    ("sys/fs/cgroup/user.slice/cpu.max", "max 100000"),
    (
        "proc/stat",
        "cpu  100 0 50 1000 0 0 0 0 0 0\ncpu0 25 0 12 250 0 0 0 0 0 0\n",
    ),
];

/// `RT_MACHINE` with some files replaced or added.
fn rt_machine_with(changes: &[(&'static str, &'static str)]) -> tempfile::TempDir {
    let mut files: Vec<(&str, &str)> = RT_MACHINE
        .iter()
        .filter(|(p, _)| !changes.iter().any(|(q, _)| q == p))
        .copied()
        .collect();
    files.extend(changes.iter().filter(|(_, t)| !t.is_empty()));
    fixture(&files)
}

fn granted() -> Privileges {
    Privileges {
        sched_fifo: Ok(()),
        mlockall: Ok(()),
    }
}

/// An idle floor of 50 000 slots whose latest wake-up is `max_us`, with `late_base` slots
/// later than 0.2 ms and `late_control` later than 1 ms.
fn floor(max_us: f64, late_base: u64, late_control: u64) -> MachineFloor {
    MachineFloor {
        setup: vec!["SCHED_FIFO priority 80".into()],
        cores: vec![1],
        ticks: 50_000,
        lateness: Latency {
            samples: 50_000,
            p50_us: 2.0,
            p99_us: 10.0,
            p999_us: 30.0,
            max_us,
        },
        late_base_ticks: late_base,
        late_over_control_period: late_control,
        late_control_periods: late_control,
        late_over_control_period_per_core: vec![late_control],
    }
}

fn ran() -> Cyclictest {
    Cyclictest::Ran {
        program: "/usr/bin/cyclictest".into(),
        args: vec![],
        figures: CyclictestFigures {
            latency: floor(20.0, 0, 0).lateness,
            late_base_ticks: 0,
            late_over_control_period: 0,
            late_over_control_period_per_thread: vec![0],
        },
    }
}

fn no_steal() -> Option<Steal> {
    Some(Steal::between(
        CpuTimes { total: 0, steal: 0 },
        CpuTimes {
            total: 2000,
            steal: 0,
        },
        10.0,
        2,
    ))
}

fn diagnose_at(
    root: &Path,
    privileges: Privileges,
    f: MachineFloor,
    steal: Option<Steal>,
) -> Diagnosis {
    diagnose(probes::probe(root), privileges, f, steal, ran())
}

fn finding<'a>(d: &'a Diagnosis, name: &str) -> &'a Finding {
    d.findings
        .iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("no finding {name:?} in {:#?}", d.findings))
}

fn verdicts(d: &Diagnosis) -> (Verdict, Verdict) {
    (d.base_tick.verdict, d.control_tick.verdict)
}

#[test]
fn a_real_time_machine_with_a_quiet_floor_holds_both_ticks_and_every_finding_is_ok() {
    let root = fixture(RT_MACHINE);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    for f in &d.findings {
        assert_eq!(f.level, Level::Ok, "{f:#?}");
        assert_eq!(f.advice, None, "{f:#?}");
    }
    assert_eq!(d.facts.kernel.preemption, Preemption::Rt);
    assert!(d.facts.isolation.bench_cpu_isolated);
    assert_eq!(d.facts.isolation.bench_cpu, 3);
    assert_eq!(d.facts.power.governors.len(), 4);
    assert_eq!(d.facts.quota.quota_us, None);
    assert_eq!(verdicts(&d), (Verdict::Holds, Verdict::Holds));
    let table = d.table();
    assert!(
        table.contains("verdict, 0.2 ms base tick: HOLDS"),
        "{table}"
    );
    assert!(
        table.contains("verdict, 1 ms control tick: HOLDS"),
        "{table}"
    );
}

#[test]
fn the_measured_floor_alone_gives_each_verdict() {
    let root = fixture(RT_MACHINE);
    let at = |f| verdicts(&diagnose_at(root.path(), granted(), f, no_steal()));
    // The latest wake-up past half the base tick (100 us) but within it: marginal.
    assert_eq!(at(floor(150.0, 0, 0)), (Verdict::Marginal, Verdict::Holds));
    // Slots later than the base tick: it will miss; within half the control period.
    assert_eq!(at(floor(450.0, 3, 0)), (Verdict::WillMiss, Verdict::Holds));
    // Past half the control period.
    assert_eq!(
        at(floor(700.0, 3, 0)),
        (Verdict::WillMiss, Verdict::Marginal)
    );
    // Later than the control period.
    assert_eq!(
        at(floor(2500.0, 9, 2)),
        (Verdict::WillMiss, Verdict::WillMiss)
    );
    let d = diagnose_at(root.path(), granted(), floor(2500.0, 9, 2), no_steal());
    assert!(
        d.control_tick.why[0].contains("2 of 50000 idle slots woke more than 1000 us late"),
        "{:?}",
        d.control_tick.why
    );
    assert_eq!(d.control_tick.measured, Verdict::WillMiss);
}

#[test]
fn a_preemptible_kernel_that_is_not_rt_caps_the_base_tick_only() {
    // PREEMPT_DYNAMIC booted with preempt=full.
    let root = rt_machine_with(&[
        ("sys/kernel/realtime", ""),
        (
            "proc/version",
            "Linux version 6.18.4 (b@h) #1 SMP PREEMPT_DYNAMIC Thu",
        ),
        ("proc/cmdline", "quiet preempt=full isolcpus=3 nohz_full=3"),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    assert_eq!(d.facts.kernel.preemption, Preemption::Full);
    assert!(d.facts.kernel.dynamic);
    let k = finding(&d, "kernel preemption");
    assert_eq!((k.level, k.caps), (Level::Limits, Caps::BaseTick));
    assert!(k.advice.as_deref().unwrap().contains("PREEMPT_RT"), "{k:?}");
    assert_eq!(verdicts(&d), (Verdict::Marginal, Verdict::Holds));
    assert_eq!(d.base_tick.measured, Verdict::Holds);
    assert!(
        d.base_tick
            .why
            .iter()
            .any(|w| w.starts_with("kernel preemption")),
        "{:?}",
        d.base_tick.why
    );
    // A CONFIG_PREEMPT kernel (not dynamic) says so in its version.
    let root = rt_machine_with(&[
        ("sys/kernel/realtime", ""),
        (
            "proc/version",
            "Linux version 6.1.0 (b@h) #1 SMP PREEMPT Debian",
        ),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    assert_eq!(
        (d.facts.kernel.preemption, d.facts.kernel.dynamic),
        (Preemption::Full, false)
    );
    assert_eq!(verdicts(&d), (Verdict::Marginal, Verdict::Holds));
    // debugfs, where mounted, names the mode in force.
    let root = rt_machine_with(&[
        ("sys/kernel/realtime", ""),
        (
            "proc/version",
            "Linux version 6.18.4 (b@h) #1 SMP PREEMPT_DYNAMIC Thu",
        ),
        (
            "sys/kernel/debug/sched/preempt",
            "none voluntary full (lazy)",
        ),
    ]);
    assert_eq!(
        probes::probe(root.path()).kernel.preemption,
        Preemption::Lazy
    );
}

#[test]
fn a_kernel_that_does_not_preempt_caps_both_ticks_and_its_mode_comes_from_the_build_config() {
    // A PREEMPT_DYNAMIC kernel without preempt= runs its build's default.
    let root = rt_machine_with(&[
        ("sys/kernel/realtime", ""),
        (
            "proc/version",
            "Linux version 6.18.44-fc (b@h) (gcc) #1 SMP PREEMPT_DYNAMIC @0",
        ),
    ]);
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(b"CONFIG_PREEMPT_BUILD=y\nCONFIG_PREEMPT_NONE=y\n# CONFIG_PREEMPT is not set\nCONFIG_PREEMPT_DYNAMIC=y\n")
        .unwrap();
    std::fs::write(root.path().join("proc/config.gz"), gz.finish().unwrap()).unwrap();
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    assert_eq!(d.facts.kernel.preemption, Preemption::None);
    assert!(
        d.facts
            .kernel
            .source
            .contains("CONFIG_PREEMPT_NONE=y in /proc/config.gz"),
        "{}",
        d.facts.kernel.source
    );
    let k = finding(&d, "kernel preemption");
    assert_eq!((k.level, k.caps), (Level::Limits, Caps::Both));
    assert!(
        k.advice.as_deref().unwrap().contains("preempt=full"),
        "{k:?}"
    );
    assert_eq!(verdicts(&d), (Verdict::Marginal, Verdict::Marginal));
    // The same from /boot/config-<release>; a kernel without PREEMPT in its version is
    // voluntary or none; no /proc/version at all is unknown: both capped.
    let root = rt_machine_with(&[
        ("sys/kernel/realtime", ""),
        (
            "proc/version",
            "Linux version 6.18.44-fc (b@h) (gcc) #1 SMP PREEMPT_DYNAMIC @0",
        ),
        ("boot/config-6.18.44-fc", "CONFIG_PREEMPT_VOLUNTARY=y\n"),
    ]);
    assert_eq!(
        probes::probe(root.path()).kernel.preemption,
        Preemption::Voluntary
    );
    let root = rt_machine_with(&[
        ("sys/kernel/realtime", ""),
        ("proc/version", "Linux version 5.10.0 (b@h) #1 SMP Debian"),
    ]);
    assert_eq!(
        probes::probe(root.path()).kernel.preemption,
        Preemption::Voluntary
    );
    let root = rt_machine_with(&[("sys/kernel/realtime", ""), ("proc/version", "")]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    assert_eq!(d.facts.kernel.preemption, Preemption::Unknown);
    assert_eq!(verdicts(&d), (Verdict::Marginal, Verdict::Marginal));
}

#[test]
fn cores_that_are_not_isolated_get_advice_naming_the_bench_core() {
    let root = rt_machine_with(&[
        ("proc/cmdline", "quiet"),
        ("sys/devices/system/cpu/isolated", ""),
        ("sys/devices/system/cpu/nohz_full", "(null)"),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    let f = finding(&d, "isolated cores");
    assert_eq!((f.level, f.caps), (Level::Advice, Caps::None));
    assert!(
        f.observed.contains("isolated: none; nohz_full: none"),
        "{f:?}"
    );
    assert!(
        f.advice
            .as_deref()
            .unwrap()
            .contains("isolcpus=3 nohz_full=3 rcu_nocbs=3"),
        "{f:?}"
    );
    assert!(
        f.advice.as_deref().unwrap().contains("irqaffinity=0-2"),
        "{f:?}"
    );
    // Advice caps no verdict.
    assert_eq!(verdicts(&d), (Verdict::Holds, Verdict::Holds));
}

#[test]
fn a_governor_that_clocks_down_and_deep_idle_states_get_advice() {
    let root = rt_machine_with(&[
        (
            "sys/devices/system/cpu/cpu1/cpufreq/scaling_governor",
            "powersave",
        ),
        (
            "sys/devices/system/cpu/cpu3/cpufreq/scaling_governor",
            "schedutil",
        ),
        (
            "sys/devices/system/cpu/cpuidle/current_driver",
            "intel_idle",
        ),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    let g = finding(&d, "CPU frequency governor");
    assert_eq!(g.level, Level::Advice);
    assert!(
        g.observed.starts_with("cpu1 powersave, cpu3 schedutil"),
        "{g:?}"
    );
    assert!(
        g.advice.as_deref().unwrap().contains("performance"),
        "{g:?}"
    );
    let i = finding(&d, "CPU idle driver");
    assert_eq!(i.level, Level::Advice);
    assert!(
        i.advice.as_deref().unwrap().contains("max_cstate=1"),
        "{i:?}"
    );
    assert_eq!(verdicts(&d), (Verdict::Holds, Verdict::Holds));
    // A KVM guest that halts at once, and one that polls first.
    let root = rt_machine_with(&[
        ("sys/devices/system/cpu/cpuidle/current_driver", "haltpoll"),
        ("sys/module/haltpoll/parameters/guest_halt_poll_ns", "0"),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    let i = finding(&d, "CPU idle driver");
    assert_eq!(i.level, Level::Advice);
    assert!(
        i.advice.as_deref().unwrap().contains("guest_halt_poll_ns"),
        "{i:?}"
    );
    let root = rt_machine_with(&[
        ("sys/devices/system/cpu/cpuidle/current_driver", "haltpoll"),
        (
            "sys/module/haltpoll/parameters/guest_halt_poll_ns",
            "200000",
        ),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    assert_eq!(finding(&d, "CPU idle driver").level, Level::Ok);
    // No cpufreq folders: nothing to set.
    let root = rt_machine_with(&[
        ("sys/devices/system/cpu/cpu0/cpufreq/scaling_governor", ""),
        ("sys/devices/system/cpu/cpu1/cpufreq/scaling_governor", ""),
        ("sys/devices/system/cpu/cpu2/cpufreq/scaling_governor", ""),
        ("sys/devices/system/cpu/cpu3/cpufreq/scaling_governor", ""),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    let g = finding(&d, "CPU frequency governor");
    assert_eq!(g.level, Level::Ok);
    assert!(g.observed.contains("no frequency scaling exposed"), "{g:?}");
}

#[test]
fn real_time_throttling_is_advice_and_a_zero_runtime_limits() {
    let root = rt_machine_with(&[("proc/sys/kernel/sched_rt_runtime_us", "950000")]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    let t = finding(&d, "real-time throttling");
    assert_eq!(t.level, Level::Advice);
    assert!(t.observed.contains("950 ms of every 1000 ms"), "{t:?}");
    assert!(
        t.advice
            .as_deref()
            .unwrap()
            .contains("echo -1 > /proc/sys/kernel/sched_rt_runtime_us"),
        "{t:?}"
    );
    assert_eq!(verdicts(&d), (Verdict::Holds, Verdict::Holds));
    let root = rt_machine_with(&[("proc/sys/kernel/sched_rt_runtime_us", "0")]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    assert_eq!(finding(&d, "real-time throttling").level, Level::Limits);
    assert_eq!(verdicts(&d), (Verdict::Marginal, Verdict::Marginal));
}

#[test]
fn refused_sched_fifo_or_mlockall_caps_both_ticks() {
    let root = fixture(RT_MACHINE);
    for (privileges, name, words) in [
        (
            Privileges {
                sched_fifo: Err("Operation not permitted (os error 1)".into()),
                mlockall: Ok(()),
            },
            "SCHED_FIFO",
            "rtprio",
        ),
        (
            Privileges {
                sched_fifo: Ok(()),
                mlockall: Err("Cannot allocate memory (os error 12)".into()),
            },
            "mlockall",
            "memlock unlimited",
        ),
    ] {
        let d = diagnose_at(root.path(), privileges, floor(40.0, 0, 0), no_steal());
        let f = finding(&d, name);
        assert_eq!((f.level, f.caps), (Level::Limits, Caps::Both), "{f:?}");
        assert!(f.observed.starts_with("refused: "), "{f:?}");
        assert!(f.advice.as_deref().unwrap().contains(words), "{f:?}");
        assert_eq!(verdicts(&d), (Verdict::Marginal, Verdict::Marginal));
    }
}

#[test]
fn a_cgroup_quota_anywhere_up_the_path_caps_both_ticks() {
    // cgroup v2: the parent's quota is the tighter one.
    let root = rt_machine_with(&[
        ("sys/fs/cgroup/user.slice/lab.service/cpu.max", "max 100000"),
        ("sys/fs/cgroup/user.slice/cpu.max", "150000 100000"),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    assert_eq!(d.facts.quota.cpus(), Some(1.5));
    assert_eq!(
        d.facts.quota.file.as_deref(),
        Some("/sys/fs/cgroup/user.slice/cpu.max")
    );
    let q = finding(&d, "cgroup CPU quota");
    assert_eq!((q.level, q.caps), (Level::Limits, Caps::Both));
    assert!(
        q.observed
            .starts_with("1.50 CPUs (150000 us of every 100000 us"),
        "{q:?}"
    );
    assert_eq!(verdicts(&d), (Verdict::Marginal, Verdict::Marginal));
    // cgroup v1, as on this machine: the cpu hierarchy's cfs quota.
    let root = rt_machine_with(&[
        ("proc/self/cgroup", "4:memory:/a\n1:cpu:/docker/abc\n0::/\n"),
        ("sys/fs/cgroup/cpu/docker/abc/cpu.cfs_quota_us", "50000"),
        ("sys/fs/cgroup/cpu/docker/abc/cpu.cfs_period_us", "100000"),
        ("sys/fs/cgroup/cpu/cpu.cfs_quota_us", "-1"),
        ("sys/fs/cgroup/cpu/cpu.cfs_period_us", "100000"),
    ]);
    let quota = probes::probe(root.path()).quota;
    assert_eq!(
        (quota.quota_us, quota.period_us),
        (Some(50_000), Some(100_000))
    );
    assert_eq!(quota.cgroup.as_deref(), Some("/docker/abc"));
    // v1 without a quota.
    let root = rt_machine_with(&[
        ("proc/self/cgroup", "1:cpu:/\n0::/\n"),
        ("sys/fs/cgroup/cpu/cpu.cfs_quota_us", "-1"),
        ("sys/fs/cgroup/cpu/cpu.cfs_period_us", "100000"),
    ]);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    let q = finding(&d, "cgroup CPU quota");
    assert_eq!(q.level, Level::Ok);
    assert_eq!(q.observed, "none (/sys/fs/cgroup/cpu/cpu.cfs_quota_us)");
}

#[test]
fn steal_time_over_the_measurement_is_advice_then_limits_above_one_percent() {
    let stat = |user: u64, idle: u64, steal: u64| {
        format!("cpu  {user} 0 0 {idle} 0 0 0 {steal} 7 7\ncpu0 1 0 0 1 0 0 0 0 0 0\n")
    };
    let before = CpuTimes::parse(&stat(100, 1000, 10)).unwrap();
    assert_eq!(
        before,
        CpuTimes {
            total: 1110,
            steal: 10
        }
    );
    // 2 000 ticks later over two CPUs, 10 s: 4 of them stolen (0.2 %), then 100 (5 %).
    let small = Steal::between(
        before,
        CpuTimes::parse(&stat(1000, 2096, 14)).unwrap(),
        10.0,
        2,
    );
    assert!((small.share - 0.002).abs() < 1e-12, "{small:?}");
    assert!((small.steal_s - 0.04).abs() < 1e-12, "{small:?}");
    let large = Steal::between(
        before,
        CpuTimes::parse(&stat(1000, 2000, 110)).unwrap(),
        10.0,
        2,
    );
    assert!((large.share - 0.05).abs() < 1e-12, "{large:?}");
    let root = fixture(RT_MACHINE);
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), Some(small));
    let s = finding(&d, "steal time");
    assert_eq!(s.level, Level::Advice);
    assert!(
        s.observed
            .starts_with("40 ms over the 10.0 s measured (0.20 %"),
        "{s:?}"
    );
    assert_eq!(verdicts(&d), (Verdict::Holds, Verdict::Holds));
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), Some(large));
    assert_eq!(finding(&d, "steal time").level, Level::Limits);
    assert_eq!(verdicts(&d), (Verdict::Marginal, Verdict::Marginal));
    let d = diagnose_at(root.path(), granted(), floor(40.0, 0, 0), no_steal());
    assert_eq!(
        finding(&d, "steal time").observed,
        "none over the 10.0 s measured"
    );
    // The fixture's own /proc/stat reads.
    assert_eq!(
        CpuTimes::read(root.path()),
        Some(CpuTimes {
            total: 1150,
            steal: 0
        })
    );
}

#[test]
fn a_cpu_list_reads_ranges_and_single_cpus() {
    assert_eq!(probes::cpu_list("0-2,5, 7-8"), vec![0, 1, 2, 5, 7, 8]);
    assert_eq!(probes::cpu_list(""), Vec::<usize>::new());
}

/// cyclictest's `--histogram=1100 --quiet` output for one thread.
const HISTOGRAM: &str = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n000003 000010\n000004 004000\n000150 000500\n000201 000300\n000999 000100\n001001 000050\n001099 000030\n# Total: 000004990\n# Min Latencies: 00003\n# Avg Latencies: 00009\n# Max Latencies: 02500\n# Histogram Overflows: 00010\n# Histogram Overflow at cycle number:\n# Thread 0: 01234\n";

#[test]
fn cyclictest_histogram_gives_percentiles_and_the_counts_over_each_tick() {
    let f = cyclictest::parse_histogram(HISTOGRAM).unwrap();
    assert_eq!(f.latency.samples, 5000);
    assert_eq!(f.latency.p50_us, 4.0);
    assert_eq!(f.latency.max_us, 2500.0);
    // > 200 us: the buckets 201, 999, 1001, 1099 and the overflows.
    assert_eq!(f.late_base_ticks, 300 + 100 + 50 + 30 + 10);
    assert_eq!(f.late_over_control_period, 50 + 30 + 10);
    assert_eq!(f.late_over_control_period_per_thread, vec![50 + 30 + 10]);
    assert_eq!(cyclictest::parse_histogram("no histogram here"), None);
}

/// The same for two threads (`--threads=2 --affinity=0,1`): a count column per thread, the
/// max and the overflows per thread.
const HISTOGRAM_TWO: &str = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n000003 000010\t000020\n000004 002000\t001000\n000150 000500\t000010\n000201 000300\t000001\n001001 000050\t000000\n# Total: 000002860 000001031\n# Min Latencies: 00003 00003\n# Avg Latencies: 00009 00005\n# Max Latencies: 02500 01800\n# Histogram Overflows: 00010 00002\n# Histogram Overflow at cycle number:\n# Thread 0: 01234\n# Thread 1: 00077 00078\n";

#[test]
fn cyclictest_histogram_of_two_threads_pools_them_and_keeps_each_threads_late_count() {
    let f = cyclictest::parse_histogram(HISTOGRAM_TWO).unwrap();
    let (one, two) = (2860 + 10, 1031 + 2);
    assert_eq!(f.latency.samples, one + two);
    assert_eq!(f.latency.p50_us, 4.0);
    assert_eq!(f.latency.max_us, 2500.0, "the later thread's max");
    assert_eq!(f.late_base_ticks, (300 + 50 + 10) + (1 + 2));
    assert_eq!(f.late_over_control_period_per_thread, vec![50 + 10, 2]);
    assert_eq!(f.late_over_control_period, 62);
    // A count column missing on a line, or a max without its thread's overflows: not read.
    let torn = HISTOGRAM_TWO.replace("000150 000500\t000010", "000150 000500");
    assert_eq!(cyclictest::parse_histogram(&torn), None);
    let short = HISTOGRAM_TWO.replace("Overflows: 00010 00002", "Overflows: 00010");
    assert_eq!(cyclictest::parse_histogram(&short), None);
}

/// A stand-in cyclictest in `dir` that runs `body` (a shell script).
fn stand_in(dir: &Path, body: &str) {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join("cyclictest");
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
}

// One test for every stand-in (a script written while another test's thread starts a
// process can be busy to execute).
#[test]
fn cyclictest_missing_failing_or_running_is_reported_plainly() {
    let empty = tempfile::tempdir().unwrap();
    let c = cyclictest::run(empty.path().as_os_str(), 200, 5000, &[1]);
    assert_eq!(c, Cyclictest::NotInstalled);
    let root = fixture(RT_MACHINE);
    let d = diagnose(
        probes::probe(root.path()),
        granted(),
        floor(40.0, 0, 0),
        no_steal(),
        c,
    );
    let f = finding(&d, "cyclictest");
    assert_eq!(f.level, Level::Advice, "missing is not a failure");
    assert_eq!(f.observed, "not installed (apt-get install rt-tests)");
    assert_eq!(verdicts(&d), (Verdict::Holds, Verdict::Holds));
    assert!(
        d.table()
            .contains("cyclictest               not installed (apt-get install rt-tests)"),
        "{}",
        d.table()
    );

    let bin = tempfile::tempdir().unwrap();
    stand_in(
        bin.path(),
        &format!(
            "echo \"$@\" > {}/args\ncat <<'END'\n{HISTOGRAM}END",
            bin.path().display()
        ),
    );
    let path = std::env::join_paths([empty.path(), bin.path()]).unwrap();
    match cyclictest::run(&path, 200, 5000, &[0, 1]) {
        Cyclictest::Ran {
            program, figures, ..
        } => {
            assert_eq!(program, bin.path().join("cyclictest"));
            assert_eq!(figures, cyclictest::parse_histogram(HISTOGRAM).unwrap());
        }
        other => panic!("{other:?}"),
    }
    let args = std::fs::read_to_string(bin.path().join("args")).unwrap();
    assert_eq!(
        args.trim(),
        "--mlockall --priority=80 --interval=200 --loops=5000 --threads=2 --affinity=0,1 --histogram=1100 --quiet",
        "a thread on each CPU given, as the idle floor paces"
    );

    stand_in(
        bin.path(),
        "echo 'unable to change scheduling policy' >&2\nexit 1",
    );
    match cyclictest::run(&path, 200, 5000, &[0, 1]) {
        Cyclictest::Failed { why, .. } => {
            assert!(why.contains("unable to change scheduling policy"), "{why}")
        }
        other => panic!("{other:?}"),
    }
}
