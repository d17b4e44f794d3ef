//! From the facts and the measurement to findings (each with what to change, in plain words)
//! and a verdict per tick.
//!
//! A tick's verdict is first what the idle floor measured (the bench's way of waiting, with
//! its real-time set-up): **will miss** if any slot woke later than the tick (that tick's
//! deadline passed before its work could start), **marginal** if none did but the latest
//! wake-up took more than half the tick (less than half is left for the work itself),
//! **holds** otherwise. A finding that limits a tick caps its verdict at marginal: a short
//! idle measurement cannot show what a non-preemptible kernel, a refused real-time priority
//! or a CPU quota do under the run's load.

use serde::Serialize;

use super::cyclictest::Cyclictest;
use super::privileges::Privileges;
use super::probes::{Facts, Preemption, Steal};
use crate::perf::MachineFloor;

/// Whether a tick's deadlines hold on this machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Every deadline was met with half the tick to spare.
    Holds,
    /// Met, but with little to spare, or a finding says it may not hold under load.
    Marginal,
    /// Deadlines were missed even by a thread that does nothing else.
    WillMiss,
}

impl Verdict {
    /// Plain words.
    pub fn words(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Marginal => "marginal",
            Verdict::WillMiss => "will miss",
        }
    }
}

/// How much a finding matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Level {
    /// As a real-time machine wants it.
    Ok,
    /// Could be better; does not cap a verdict.
    Advice,
    /// Caps the verdict of the ticks it names at marginal.
    Limits,
}

/// Which ticks a finding caps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Caps {
    /// None.
    None,
    /// The 0.2 ms base tick.
    BaseTick,
    /// Both ticks.
    Both,
}

/// One finding.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// What was looked at.
    pub name: &'static str,
    /// How much it matters.
    pub level: Level,
    /// Which verdicts it caps at marginal.
    pub caps: Caps,
    /// What was found.
    pub observed: String,
    /// What to change, in plain words (None: nothing).
    pub advice: Option<String>,
}

fn ok(name: &'static str, observed: String) -> Finding {
    Finding {
        name,
        level: Level::Ok,
        caps: Caps::None,
        observed,
        advice: None,
    }
}

fn advice(name: &'static str, observed: String, advice: &str) -> Finding {
    Finding {
        name,
        level: Level::Advice,
        caps: Caps::None,
        observed,
        advice: Some(advice.to_string()),
    }
}

fn limits(name: &'static str, caps: Caps, observed: String, advice: &str) -> Finding {
    Finding {
        name,
        level: Level::Limits,
        caps,
        observed,
        advice: Some(advice.to_string()),
    }
}

/// The steal share above which the host is taken to limit the ticks (1 % of all CPU time).
pub const STEAL_LIMIT_SHARE: f64 = 0.01;

/// Every finding, in the report's order.
pub fn findings(
    facts: &Facts,
    privileges: &Privileges,
    steal: Option<&Steal>,
    cyclictest: &Cyclictest,
) -> Vec<Finding> {
    let mut f = vec![kernel(facts)];
    f.push(isolation(facts));
    f.push(governor(facts));
    f.push(idle(facts));
    f.push(throttle(facts));
    f.push(match &privileges.sched_fifo {
        Ok(()) => ok(
            "SCHED_FIFO",
            format!("granted (priority {})", super::privileges::BENCH_PRIORITY),
        ),
        Err(why) => limits(
            "SCHED_FIFO",
            Caps::Both,
            format!(
                "refused: {why}; the run's processes get no priority over the rest of the machine"
            ),
            "Run as root, or give the user real-time priority: a line '<user> - rtprio 95' in \
             /etc/security/limits.conf (then log in again), or `setcap cap_sys_nice+ep` on \
             hil-cli; a container needs the SYS_NICE capability.",
        ),
    });
    f.push(match &privileges.mlockall {
        Ok(()) => ok("mlockall", "granted".into()),
        Err(why) => limits(
            "mlockall",
            Caps::Both,
            format!("refused: {why}; a page fault can stall a tick by ms"),
            "Allow locking memory: a line '<user> - memlock unlimited' in \
             /etc/security/limits.conf, or the IPC_LOCK capability.",
        ),
    });
    f.push(quota(facts));
    f.push(match steal {
        None => advice(
            "steal time",
            "not readable (no /proc/stat)".into(),
            "Run the doctor on the machine itself (root /).",
        ),
        Some(s) if s.steal_s == 0.0 => ok(
            "steal time",
            format!("none over the {:.1} s measured", s.wall_s),
        ),
        Some(s) => {
            let observed = format!(
                "{:.0} ms over the {:.1} s measured ({:.2} % of all CPU time): the host ran \
                 something else on this machine's vCPUs",
                s.steal_s * 1e3,
                s.wall_s,
                s.share * 100.0
            );
            let words = "Give the virtual machine dedicated cores (vCPUs pinned to host cores, \
                         no overcommit), or run on bare metal.";
            if s.share > STEAL_LIMIT_SHARE {
                limits("steal time", Caps::Both, observed, words)
            } else {
                advice("steal time", observed, words)
            }
        }
    });
    f.push(match cyclictest {
        Cyclictest::NotInstalled => advice(
            "cyclictest",
            "not installed (apt-get install rt-tests)".into(),
            "Install it for the figure real-time users trust beside ours: apt-get install rt-tests.",
        ),
        Cyclictest::Ran { figures, .. } => ok(
            "cyclictest",
            format!(
                "ran: max {:.0} us, {} wake-ups > 0.2 ms, {} > 1 ms late",
                figures.latency.max_us, figures.late_base_ticks, figures.late_over_control_period
            ),
        ),
        Cyclictest::Failed { why, .. } => advice(
            "cyclictest",
            format!("failed: {why}"),
            "Run it by hand to see why (cyclictest --mlockall --priority=80 --interval=200).",
        ),
    });
    f
}

fn kernel(facts: &Facts) -> Finding {
    let k = &facts.kernel;
    let how = if k.dynamic {
        format!(
            "PREEMPT_DYNAMIC, mode {} ({})",
            k.preemption.name(),
            k.source
        )
    } else {
        format!("{} ({})", k.preemption.name(), k.source)
    };
    let rt = "For the 0.2 ms tick, boot a PREEMPT_RT kernel (Debian: apt-get install \
              linux-image-rt-amd64, then choose it at boot).";
    match k.preemption {
        Preemption::Rt => ok("kernel preemption", format!("{how}: interrupts run in threads, kernel code is preemptible")),
        Preemption::Full | Preemption::Lazy => limits(
            "kernel preemption",
            Caps::BaseTick,
            format!("{how}: preemptible, but not PREEMPT_RT: interrupts and softirqs can hold a real-time thread off for hundreds of us"),
            rt,
        ),
        Preemption::None | Preemption::Voluntary | Preemption::Unknown => limits(
            "kernel preemption",
            Caps::Both,
            format!("{how}: kernel code is not preempted; a long system call or driver path holds the CPU for up to ms"),
            &if k.dynamic {
                format!("This kernel chooses its model at boot: add preempt=full to its command line (the boot loader's setting) for the 1 ms tick. {rt}")
            } else {
                format!("Boot a preemptible kernel. {rt}")
            },
        ),
    }
}

fn isolation(facts: &Facts) -> Finding {
    let i = &facts.isolation;
    let n = i.bench_cpu;
    let nohz = super::probes::cpu_list(&i.nohz_full).contains(&n);
    let observed = format!(
        "isolated: {}; nohz_full: {}; command line: {}",
        if i.isolated.is_empty() {
            "none"
        } else {
            &i.isolated
        },
        if i.nohz_full.is_empty() {
            "none"
        } else {
            &i.nohz_full
        },
        if i.cmdline.is_empty() {
            "none".to_string()
        } else {
            i.cmdline.join(" ")
        }
    );
    if i.bench_cpu_isolated && nohz {
        return ok(
            "isolated cores",
            format!("{observed}: the bench's CPU {n} is reserved"),
        );
    }
    if i.cpus < 2 {
        return advice(
            "isolated cores",
            format!("{observed}; one CPU: the run's processes and everything else share it"),
            "Use a machine with at least two cores, one of them reserved for the bench.",
        );
    }
    advice(
        "isolated cores",
        format!("{observed}: the bench's CPU {n} shares its time with every other process and takes the scheduler's tick"),
        &format!(
            "Reserve the bench's core (the last one, where it pins itself): boot with \
             isolcpus={n} nohz_full={n} rcu_nocbs={n} and keep interrupts off it (irqaffinity=0{}).",
            if n > 1 { format!("-{}", n - 1) } else { String::new() }
        ),
    )
}

fn governor(facts: &Facts) -> Finding {
    let g = &facts.power.governors;
    if g.is_empty() {
        return ok(
            "CPU frequency governor",
            "no frequency scaling exposed (a fixed clock, or a virtual machine whose host sets it)"
                .into(),
        );
    }
    let slow: Vec<String> = g
        .iter()
        .filter(|(_, gov)| gov != "performance")
        .map(|(cpu, gov)| format!("{cpu} {gov}"))
        .collect();
    if slow.is_empty() {
        ok(
            "CPU frequency governor",
            format!("performance on all {} CPUs", g.len()),
        )
    } else {
        advice(
            "CPU frequency governor",
            format!(
                "{}: a CPU that clocks down takes longer per tick and to wake",
                slow.join(", ")
            ),
            "Set the performance governor on every CPU: cpupower frequency-set -g performance \
             (Debian: linux-cpupower), or write performance into each \
             /sys/devices/system/cpu/cpu*/cpufreq/scaling_governor.",
        )
    }
}

fn idle(facts: &Facts) -> Finding {
    let p = &facts.power;
    let driver = p.idle_driver.as_deref().unwrap_or("none");
    match driver {
        "intel_idle" | "acpi_idle" => advice(
            "CPU idle driver",
            format!("{driver}: a CPU waking from a deep idle state takes up to ~100 us"),
            "Keep the CPUs out of deep idle states: boot with intel_idle.max_cstate=1 \
             processor.max_cstate=1, or hold /dev/cpu_dma_latency at 0 while running (cyclictest \
             does so for its own run).",
        ),
        "haltpoll" if p.guest_halt_poll_ns.is_some_and(|ns| ns < 50_000) => advice(
            "CPU idle driver",
            format!(
                "haltpoll with guest_halt_poll_ns {}: an idle vCPU halts at once, and waking it costs tens of us",
                p.guest_halt_poll_ns.unwrap_or(0)
            ),
            "Let an idle vCPU poll before it halts: echo 200000 > \
             /sys/module/haltpoll/parameters/guest_halt_poll_ns (as root; it spends host CPU time).",
        ),
        _ => ok("CPU idle driver", format!("{driver}{}", match p.guest_halt_poll_ns {
            Some(ns) if driver == "haltpoll" => format!(", guest_halt_poll_ns {ns}"),
            _ => String::new(),
        })),
    }
}

fn throttle(facts: &Facts) -> Finding {
    let t = &facts.rt_throttle;
    match (t.runtime_us, t.period_us) {
        (Some(-1), _) => ok("real-time throttling", "off (sched_rt_runtime_us -1)".into()),
        (Some(0), _) => limits(
            "real-time throttling",
            Caps::Both,
            "sched_rt_runtime_us 0: real-time threads get no CPU time".into(),
            "echo 950000 > /proc/sys/kernel/sched_rt_runtime_us (as root).",
        ),
        (Some(r), p) => advice(
            "real-time throttling",
            format!(
                "real-time threads may run {:.0} ms of every {:.0} ms, then are stopped for the rest \
                 (the bench sleeps between its slots, so only a real-time process that spins meets it)",
                r as f64 / 1e3,
                p.unwrap_or(1_000_000) as f64 / 1e3
            ),
            "Leave it unless a real-time process must spin: then echo -1 > \
             /proc/sys/kernel/sched_rt_runtime_us (as root) turns it off.",
        ),
        (None, _) => advice(
            "real-time throttling",
            "not readable (no /proc/sys/kernel/sched_rt_runtime_us)".into(),
            "Run the doctor on the machine itself (root /).",
        ),
    }
}

fn quota(facts: &Facts) -> Finding {
    let q = &facts.quota;
    let file = q
        .file
        .as_deref()
        .unwrap_or("no cpu.max or cpu.cfs_quota_us found");
    match q.cpus() {
        None => ok("cgroup CPU quota", format!("none ({file})")),
        Some(cpus) => limits(
            "cgroup CPU quota",
            Caps::Both,
            format!(
                "{cpus:.2} CPUs ({} us of every {} us, {file}): once used up, the cgroup's threads \
                 stop until the period ends",
                q.quota_us.unwrap_or(0),
                q.period_us.unwrap_or(0)
            ),
            "Lift the quota: write max into the cgroup's cpu.max (systemd: no CPUQuota=; a \
             container: no --cpus limit), or run outside it.",
        ),
    }
}

/// A tick's verdict and the reasons.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TickVerdict {
    /// The tick, s.
    pub tick_s: f64,
    /// The verdict: the measured one, capped by the findings.
    pub verdict: Verdict,
    /// What the idle floor alone says.
    pub measured: Verdict,
    /// Why, in plain words.
    pub why: Vec<String>,
}

/// The verdict for `tick_s` from `late` wake-ups later than the tick and the latest wake-up
/// (`max_us`) over `slots` slots, capped by the findings that limit this tick.
pub fn tick_verdict(
    tick_s: f64,
    base_tick: bool,
    late: u64,
    max_us: f64,
    slots: u64,
    findings: &[Finding],
) -> TickVerdict {
    let tick_us = tick_s * 1e6;
    let (measured, mut why) = if late > 0 {
        (
            Verdict::WillMiss,
            vec![format!(
                "{late} of {slots} idle slots woke more than {tick_us:.0} us late (latest {max_us:.0} us)"
            )],
        )
    } else if max_us > tick_us / 2.0 {
        (
            Verdict::Marginal,
            vec![format!(
                "no slot woke more than {tick_us:.0} us late, but the latest took {max_us:.0} us, \
                 more than half the tick"
            )],
        )
    } else {
        (
            Verdict::Holds,
            vec![format!(
                "the latest of {slots} idle slots woke {max_us:.0} us late, within half the tick"
            )],
        )
    };
    let mut verdict = measured;
    for f in findings {
        let capped = match f.caps {
            Caps::None => false,
            Caps::BaseTick => base_tick,
            Caps::Both => true,
        };
        if capped && f.level == Level::Limits {
            verdict = verdict.max(Verdict::Marginal);
            why.push(format!("{}: {}", f.name, f.observed));
        }
    }
    TickVerdict {
        tick_s,
        verdict,
        measured,
        why,
    }
}

/// Both ticks' verdicts from the idle floor and the findings.
pub fn verdicts(floor: &MachineFloor, findings: &[Finding]) -> (TickVerdict, TickVerdict) {
    let base_s = transfer::BASE_TICK_S;
    let control_s = base_s * transfer::TICKS_PER_CONTROL_PERIOD as f64;
    (
        tick_verdict(
            base_s,
            true,
            floor.late_base_ticks,
            floor.lateness.max_us,
            floor.ticks,
            findings,
        ),
        tick_verdict(
            control_s,
            false,
            floor.late_over_control_period,
            floor.lateness.max_us,
            floor.ticks,
            findings,
        ),
    )
}
