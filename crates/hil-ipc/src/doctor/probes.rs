//! What the machine says of itself, read through a root folder (`/` on the machine, a fixture
//! folder standing in for `/proc` and `/sys` in the tests): the kernel's preemption model, the
//! isolated cores, the frequency governors and the idle driver, real-time throttling, the
//! cgroup's CPU quota, and the CPU times of `/proc/stat` (for the steal time).

use std::io::Read;
use std::path::{Path, PathBuf};

use serde::Serialize;

/// The kernel's preemption model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preemption {
    /// PREEMPT_RT: the real-time kernel.
    Rt,
    /// Fully preemptible (CONFIG_PREEMPT, or a dynamic kernel in `full` mode).
    Full,
    /// Lazy preemption (a dynamic kernel in `lazy` mode): preempts at the next tick.
    Lazy,
    /// Voluntary preemption points only.
    Voluntary,
    /// No preemption of kernel code.
    None,
    /// Not known (no `/proc/version`).
    Unknown,
}

impl Preemption {
    /// The model's name as the kernel spells it.
    pub fn name(self) -> &'static str {
        match self {
            Preemption::Rt => "PREEMPT_RT",
            Preemption::Full => "full",
            Preemption::Lazy => "lazy",
            Preemption::Voluntary => "voluntary",
            Preemption::None => "none",
            Preemption::Unknown => "unknown",
        }
    }

    fn from_mode(mode: &str) -> Option<Self> {
        Some(match mode.trim() {
            "full" => Preemption::Full,
            "lazy" => Preemption::Lazy,
            "voluntary" => Preemption::Voluntary,
            "none" => Preemption::None,
            _ => return None,
        })
    }
}

/// The kernel as it runs.
#[derive(Debug, Clone, Serialize)]
pub struct Kernel {
    /// `/proc/version`, one line (empty if unreadable).
    pub version: String,
    /// The preemption model in force.
    pub preemption: Preemption,
    /// A PREEMPT_DYNAMIC kernel (its model chosen at boot with `preempt=`).
    pub dynamic: bool,
    /// Where the model was read.
    pub source: String,
}

/// Isolated cores.
#[derive(Debug, Clone, Serialize)]
pub struct Isolation {
    /// `/sys/devices/system/cpu/isolated` (a CPU list; empty: none).
    pub isolated: String,
    /// `/sys/devices/system/cpu/nohz_full` (a CPU list; empty or `(null)`: none).
    pub nohz_full: String,
    /// The `isolcpus=`, `nohz_full=` and `rcu_nocbs=` parameters of `/proc/cmdline`.
    pub cmdline: Vec<String>,
    /// CPUs present (`/sys/devices/system/cpu/present`, else this process's count).
    pub cpus: usize,
    /// The CPU the bench pins itself to (the last one).
    pub bench_cpu: usize,
    /// Whether the bench's CPU is in `isolated`.
    pub bench_cpu_isolated: bool,
}

/// CPU frequency and idle states.
#[derive(Debug, Clone, Serialize)]
pub struct Power {
    /// Each CPU's `cpufreq/scaling_governor` (none: no frequency scaling exposed).
    pub governors: Vec<(String, String)>,
    /// `/sys/devices/system/cpu/cpuidle/current_driver` (None: no cpuidle).
    pub idle_driver: Option<String>,
    /// `/sys/module/haltpoll/parameters/guest_halt_poll_ns` (a KVM guest's halt polling).
    pub guest_halt_poll_ns: Option<u64>,
}

/// Real-time throttling: SCHED_FIFO threads may run `runtime_us` of every `period_us`.
#[derive(Debug, Clone, Serialize)]
pub struct RtThrottle {
    /// `/proc/sys/kernel/sched_rt_runtime_us` (-1: no throttling).
    pub runtime_us: Option<i64>,
    /// `/proc/sys/kernel/sched_rt_period_us`.
    pub period_us: Option<i64>,
}

/// The CPU quota of this process's cgroup (the tightest on its path up to the root).
#[derive(Debug, Clone, Serialize)]
pub struct CpuQuota {
    /// The cgroup (v2 path, or v1 `cpu` hierarchy path) of `/proc/self/cgroup`.
    pub cgroup: Option<String>,
    /// The file the quota was read from.
    pub file: Option<String>,
    /// Quota, µs per period (None: no limit, `max` or -1).
    pub quota_us: Option<u64>,
    /// Period, µs.
    pub period_us: Option<u64>,
}

impl CpuQuota {
    /// The quota in CPUs (quota / period), if there is one.
    pub fn cpus(&self) -> Option<f64> {
        match (self.quota_us, self.period_us) {
            (Some(q), Some(p)) if p > 0 => Some(q as f64 / p as f64),
            _ => None,
        }
    }
}

/// Everything read from the root folder.
#[derive(Debug, Clone, Serialize)]
pub struct Facts {
    /// The root the files were read through.
    pub root: PathBuf,
    /// The kernel.
    pub kernel: Kernel,
    /// Isolated cores.
    pub isolation: Isolation,
    /// Frequency and idle.
    pub power: Power,
    /// Real-time throttling.
    pub rt_throttle: RtThrottle,
    /// The cgroup's CPU quota.
    pub quota: CpuQuota,
}

/// A file of the root, trimmed; None if it cannot be read.
fn read(root: &Path, path: &str) -> Option<String> {
    std::fs::read_to_string(root.join(path.trim_start_matches('/')))
        .ok()
        .map(|s| s.trim().to_string())
}

/// Reads the machine's facts through `root`.
pub fn probe(root: &Path) -> Facts {
    Facts {
        root: root.to_path_buf(),
        kernel: kernel(root),
        isolation: isolation(root),
        power: power(root),
        rt_throttle: RtThrottle {
            runtime_us: read(root, "proc/sys/kernel/sched_rt_runtime_us")
                .and_then(|s| s.parse().ok()),
            period_us: read(root, "proc/sys/kernel/sched_rt_period_us")
                .and_then(|s| s.parse().ok()),
        },
        quota: quota(root),
    }
}

fn kernel(root: &Path) -> Kernel {
    let version = read(root, "proc/version").unwrap_or_default();
    let words: Vec<&str> = version.split_whitespace().collect();
    let has = |w: &str| words.contains(&w);
    let dynamic = has("PREEMPT_DYNAMIC");
    let (preemption, source) = if read(root, "sys/kernel/realtime").as_deref() == Some("1") {
        (Preemption::Rt, "/sys/kernel/realtime".to_string())
    } else if has("PREEMPT_RT") {
        (Preemption::Rt, "/proc/version".to_string())
    } else if let Some(mode) = read(root, "sys/kernel/debug/sched/preempt").and_then(|s| {
        // "none voluntary (full) lazy": the mode in force is in parentheses.
        let start = s.find('(')?;
        let end = s[start..].find(')')? + start;
        Preemption::from_mode(&s[start + 1..end])
    }) {
        (mode, "/sys/kernel/debug/sched/preempt".to_string())
    } else if dynamic {
        dynamic_mode(root, &words)
    } else if has("PREEMPT") {
        (Preemption::Full, "/proc/version (PREEMPT)".to_string())
    } else if version.is_empty() {
        (Preemption::Unknown, "no /proc/version".to_string())
    } else {
        (
            Preemption::Voluntary,
            "/proc/version (no PREEMPT: none or voluntary)".to_string(),
        )
    };
    Kernel {
        version,
        preemption,
        dynamic,
        source,
    }
}

/// A PREEMPT_DYNAMIC kernel's mode: `preempt=` on the command line, else the default of its
/// build config (`/proc/config.gz`, or `/boot/config-<release>`).
fn dynamic_mode(root: &Path, version_words: &[&str]) -> (Preemption, String) {
    let cmdline = read(root, "proc/cmdline").unwrap_or_default();
    if let Some(mode) = cmdline
        .split_whitespace()
        .find_map(|p| p.strip_prefix("preempt="))
        .and_then(Preemption::from_mode)
    {
        return (mode, "preempt= on /proc/cmdline".to_string());
    }
    let release = version_words.get(2).copied().unwrap_or_default();
    let config = read_gz(&root.join("proc/config.gz"))
        .map(|c| (c, "/proc/config.gz".to_string()))
        .or_else(|| {
            let p = format!("boot/config-{release}");
            read(root, &p).map(|c| (c, format!("/{p}")))
        });
    if let Some((config, file)) = config {
        for (key, mode) in [
            ("CONFIG_PREEMPT_NONE=y", Preemption::None),
            ("CONFIG_PREEMPT_VOLUNTARY=y", Preemption::Voluntary),
            ("CONFIG_PREEMPT_LAZY=y", Preemption::Lazy),
            ("CONFIG_PREEMPT=y", Preemption::Full),
        ] {
            if config.lines().any(|l| l.trim() == key) {
                return (mode, format!("the build's default, {key} in {file}"));
            }
        }
    }
    (
        Preemption::Unknown,
        "PREEMPT_DYNAMIC, its mode not visible (no preempt= on the command line, no kernel config)"
            .to_string(),
    )
}

fn read_gz(path: &Path) -> Option<String> {
    let file = std::fs::File::open(path).ok()?;
    let mut text = String::new();
    flate2::read::GzDecoder::new(file)
        .read_to_string(&mut text)
        .ok()?;
    Some(text)
}

/// The CPUs of a kernel CPU list (`0-3,6`).
pub fn cpu_list(list: &str) -> Vec<usize> {
    let mut cpus = Vec::new();
    for part in list.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let mut ends = part.splitn(2, '-').map(|s| s.trim().parse::<usize>());
        match (ends.next(), ends.next()) {
            (Some(Ok(a)), None) => cpus.push(a),
            (Some(Ok(a)), Some(Ok(b))) if a <= b => cpus.extend(a..=b),
            _ => {}
        }
    }
    cpus
}

fn isolation(root: &Path) -> Isolation {
    let isolated = read(root, "sys/devices/system/cpu/isolated").unwrap_or_default();
    let nohz_full = read(root, "sys/devices/system/cpu/nohz_full")
        .filter(|s| s != "(null)")
        .unwrap_or_default();
    let cmdline = read(root, "proc/cmdline").unwrap_or_default();
    let cmdline = cmdline
        .split_whitespace()
        .filter(|p| {
            ["isolcpus=", "nohz_full=", "rcu_nocbs="]
                .iter()
                .any(|k| p.starts_with(k))
        })
        .map(str::to_string)
        .collect();
    let cpus = read(root, "sys/devices/system/cpu/present")
        .map(|s| cpu_list(&s).len())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let bench_cpu = cpus - 1;
    Isolation {
        bench_cpu_isolated: cpu_list(&isolated).contains(&bench_cpu),
        isolated,
        nohz_full,
        cmdline,
        cpus,
        bench_cpu,
    }
}

fn power(root: &Path) -> Power {
    let mut governors = Vec::new();
    if let Ok(dir) = std::fs::read_dir(root.join("sys/devices/system/cpu")) {
        for entry in dir.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            if name
                .strip_prefix("cpu")
                .is_some_and(|n| n.parse::<usize>().is_ok())
            {
                if let Some(g) = read(
                    root,
                    &format!("sys/devices/system/cpu/{name}/cpufreq/scaling_governor"),
                ) {
                    governors.push((name, g));
                }
            }
        }
    }
    governors.sort_by_key(|(cpu, _)| cpu[3..].parse::<usize>().unwrap_or(usize::MAX));
    Power {
        governors,
        idle_driver: read(root, "sys/devices/system/cpu/cpuidle/current_driver"),
        guest_halt_poll_ns: read(root, "sys/module/haltpoll/parameters/guest_halt_poll_ns")
            .and_then(|s| s.parse().ok()),
    }
}

/// The tightest CPU quota on this process's cgroup path: cgroup v2 `cpu.max` (`max 100000`
/// or `50000 100000`), cgroup v1 `cpu.cfs_quota_us` / `cpu.cfs_period_us` (-1: none).
fn quota(root: &Path) -> CpuQuota {
    let text = read(root, "proc/self/cgroup").unwrap_or_default();
    let mut best = CpuQuota {
        cgroup: None,
        file: None,
        quota_us: None,
        period_us: None,
    };
    for line in text.lines() {
        let mut f = line.splitn(3, ':');
        let (Some(_), Some(controllers), Some(path)) = (f.next(), f.next(), f.next()) else {
            continue;
        };
        let v2 = controllers.is_empty();
        let v1_cpu = controllers.split(',').any(|c| c == "cpu");
        if !v2 && !v1_cpu {
            continue;
        }
        if best.cgroup.is_none() || v1_cpu {
            best.cgroup = Some(path.to_string());
        }
        let bases: Vec<String> = if v2 {
            vec!["sys/fs/cgroup".into(), "sys/fs/cgroup/unified".into()]
        } else {
            vec![
                format!("sys/fs/cgroup/{controllers}"),
                "sys/fs/cgroup/cpu".into(),
                "sys/fs/cgroup/cpu,cpuacct".into(),
            ]
        };
        // The cgroup and each of its parents up to the root.
        let mut dirs = vec![path.trim_matches('/').to_string()];
        while let Some(d) = dirs
            .last()
            .and_then(|d| d.rsplit_once('/').map(|(p, _)| p.to_string()))
        {
            dirs.push(d);
        }
        if dirs.last().is_some_and(|d| !d.is_empty()) {
            dirs.push(String::new());
        }
        for base in &bases {
            for dir in &dirs {
                let at = |file: &str| {
                    if dir.is_empty() {
                        format!("{base}/{file}")
                    } else {
                        format!("{base}/{dir}/{file}")
                    }
                };
                let found = if v2 {
                    read(root, &at("cpu.max")).map(|s| {
                        let mut w = s.split_whitespace();
                        let q = w.next().and_then(|q| q.parse::<u64>().ok());
                        let p = w.next().and_then(|p| p.parse::<u64>().ok());
                        (q, p, at("cpu.max"))
                    })
                } else {
                    read(root, &at("cpu.cfs_quota_us")).map(|q| {
                        let q = q.parse::<i64>().ok().filter(|&q| q >= 0).map(|q| q as u64);
                        let p = read(root, &at("cpu.cfs_period_us")).and_then(|p| p.parse().ok());
                        (q, p, at("cpu.cfs_quota_us"))
                    })
                };
                let Some((q, p, file)) = found else {
                    continue;
                };
                if best.file.is_none() {
                    best.file = Some(format!("/{file}"));
                }
                let cpus =
                    |q: u64, p: Option<u64>| p.filter(|&p| p > 0).map(|p| q as f64 / p as f64);
                if let Some(q) = q {
                    let tighter = match (best.quota_us, cpus(q, p)) {
                        (None, Some(_)) => true,
                        (Some(bq), Some(c)) => cpus(bq, best.period_us).is_none_or(|b| c < b),
                        _ => false,
                    };
                    if tighter {
                        best.quota_us = Some(q);
                        best.period_us = p;
                        best.file = Some(format!("/{file}"));
                    }
                }
            }
        }
    }
    best
}

/// The summed CPU times of `/proc/stat`'s first line, in its clock ticks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CpuTimes {
    /// All fields but guest and guest_nice (already counted in user and nice).
    pub total: u64,
    /// The 8th field: time a vCPU was ready to run while the host ran something else.
    pub steal: u64,
}

impl CpuTimes {
    /// The `cpu` line of a `/proc/stat` text.
    pub fn parse(stat: &str) -> Option<Self> {
        let line = stat.lines().find(|l| l.starts_with("cpu "))?;
        let v: Vec<u64> = line
            .split_whitespace()
            .skip(1)
            .take(8)
            .map(|x| x.parse().unwrap_or(0))
            .collect();
        Some(CpuTimes {
            total: v.iter().sum(),
            steal: v.get(7).copied().unwrap_or(0),
        })
    }

    /// `/proc/stat` of `root`.
    pub fn read(root: &Path) -> Option<Self> {
        Self::parse(&read(root, "proc/stat")?)
    }
}

/// The steal time between two readings of `/proc/stat`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Steal {
    /// Wall time between the readings, s.
    pub wall_s: f64,
    /// Steal time over all CPUs, s (the share of all CPU time times the CPUs' wall time).
    pub steal_s: f64,
    /// Steal time as a share of all CPU time (0 to 1).
    pub share: f64,
}

impl Steal {
    /// The steal between `before` and `after`, `wall_s` apart, on `cpus` CPUs.
    pub fn between(before: CpuTimes, after: CpuTimes, wall_s: f64, cpus: usize) -> Self {
        let total = after.total.saturating_sub(before.total);
        let steal = after.steal.saturating_sub(before.steal);
        let share = if total == 0 {
            0.0
        } else {
            steal as f64 / total as f64
        };
        Steal {
            wall_s,
            steal_s: share * wall_s * cpus as f64,
            share,
        }
    }
}
