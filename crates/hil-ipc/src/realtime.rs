//! `--clock realtime`: the bench process steps on the wall clock, one base tick (0.2 ms) per
//! slot, whatever the others do, as a real bench's drives and sensor do; the transfer and
//! model processes react to its frames, and the commands of a control tick are applied at the
//! first slot after they arrive. The processes lock their memory, take a real-time priority
//! and a core where the system lets them, and say plainly where it does not.
//!
//! Measured per tick, and recorded ([`super::wire::TickTiming`]): the bench's own lateness
//! (how long after the start of its slot it could begin the step; a base tick misses its
//! deadline when that is more than one base tick) and its step time; per control tick, the
//! command latency: from the start of the control tick's slot to the start of the step that
//! applied its commands. A control tick misses its deadline when that is more than the 1 ms
//! control period, or when its commands were never applied (a newer set came first); it is
//! counted in the slot its deadline passes, whether its commands come later or never, so the
//! count the bench sends with each frame is up to date while the transfer process is stalled.
//! Commands that came in time are applied at their own tick, so a run without a late command computes
//! what lockstep computes; each late one shifts the physics by the ticks it was late.
#![allow(unsafe_code)]

use std::time::{Duration, Instant};

use crate::Peer;
use serde::Serialize;

use super::WaitStrategy;
use crate::latency::Latency;

/// Which clock drives the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clock {
    /// As fast as the processes go; deterministic, the in-process run's messages bit for bit.
    Lockstep,
    /// The bench paced by the wall clock at the base tick.
    Realtime,
}

impl Clock {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Clock::Lockstep => "lockstep",
            Clock::Realtime => "realtime",
        }
    }
}

/// Ticks whose timing the pacer holds without growing its vectors: two minutes of base
/// ticks. Allocated (and, under `mlockall`, faulted in) before the run, so no tick of a run
/// this long waits for the allocator or a page fault.
const PRESIZED_TICKS: usize = 600_000;

/// The bench's pacing and its record of lateness.
#[derive(Debug)]
pub struct Pacer {
    dt: Duration,
    wait: WaitStrategy,
    ticks_per_control: u64,
    start: Option<(Instant, u64)>,
    lateness_s: Vec<f64>,
    service_s: Vec<f64>,
    command_latency_s: Vec<f64>,
    missed_ticks: u64,
    missed_control_ticks: u64,
    slot_start: Option<Instant>,
    /// The next control tick whose commands have not been applied (after the first set).
    awaited: Option<u64>,
    /// Control ticks up to this one were counted as missed already (`None`: none).
    counted_through: Option<u64>,
}

/// What the pacing measured.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    /// Ticks paced.
    pub ticks: u64,
    /// The bench's own lateness at the start of each step, µs.
    pub lateness: Latency,
    /// The bench's time per step (commands in to frame out), µs.
    pub service: Latency,
    /// Per control tick: from the start of its slot to the step that applied its commands, µs.
    pub command_latency: Latency,
    /// Base ticks the bench began later than one base tick.
    pub missed_ticks: u64,
    /// Control ticks whose commands came later than the control period, or never.
    pub missed_control_ticks: u64,
    /// Every tick's lateness, whole µs (for `bench ipc`'s totals over several runs).
    pub lateness_us: Vec<u32>,
    /// Every control tick's command latency, whole µs (likewise).
    pub command_latency_us: Vec<u32>,
}

impl Pacer {
    /// Pacing at `dt_s` per tick, a control tick every `ticks_per_control`, waiting for the
    /// slot with `wait`.
    pub fn new(dt_s: f64, ticks_per_control: u64, wait: WaitStrategy) -> Self {
        let ticks_per_control = ticks_per_control.max(1);
        Self {
            dt: Duration::from_secs_f64(dt_s),
            wait,
            ticks_per_control,
            start: None,
            lateness_s: Vec::with_capacity(PRESIZED_TICKS),
            service_s: Vec::with_capacity(PRESIZED_TICKS),
            command_latency_s: Vec::with_capacity(PRESIZED_TICKS / ticks_per_control as usize + 1),
            missed_ticks: 0,
            missed_control_ticks: 0,
            slot_start: None,
            awaited: None,
            counted_through: None,
        }
    }

    /// Starts the clock with `tick`'s slot at `t0` (instead of at the first
    /// [`Pacer::wait_slot`]): pacers started alike pace the same slots.
    pub fn start_at(&mut self, t0: Instant, tick: u64) {
        self.start = Some((t0, tick));
    }

    /// Counts control tick `c` as missed, once.
    fn miss(&mut self, c: u64) {
        if self.counted_through.is_none_or(|t| c > t) {
            self.missed_control_ticks += 1;
            self.counted_through = Some(c);
        }
    }

    /// At the slot of `tick`: every awaited control tick whose deadline (one control period
    /// after its own slot) has passed without its commands is missed now.
    fn count_overdue(&mut self, tick: u64) {
        let Some(mut c) = self.awaited else {
            return;
        };
        if let Some(t) = self.counted_through {
            c = c.max(t + self.ticks_per_control);
        }
        while tick > c + self.ticks_per_control {
            self.miss(c);
            c += self.ticks_per_control;
        }
    }

    /// Waits for the slot of `tick` (the first call starts the clock) and records how late
    /// the step begins; returns that lateness, s.
    pub fn wait_slot(&mut self, tick: u64) -> f64 {
        let now = Instant::now();
        let deadline = self.slot(tick, now);
        let mut late_s = 0.0;
        if now < deadline {
            self.sleep_until(deadline);
        } else {
            let late = now - deadline;
            late_s = late.as_secs_f64();
            if late > self.dt {
                self.missed_ticks += 1;
            }
        }
        self.lateness_s.push(late_s);
        self.slot_start = Some(Instant::now());
        self.count_overdue(tick);
        late_s
    }

    /// The start of `tick`'s slot (the first call starts the clock at `now`).
    fn slot(&mut self, tick: u64, now: Instant) -> Instant {
        let (t0, k0) = *self.start.get_or_insert((now, tick));
        t0 + self.dt * tick.saturating_sub(k0) as u32
    }

    /// The commands of control tick `for_tick` are applied in the step begun with
    /// [`Pacer::wait_slot`]; records and returns their latency, s.
    pub fn commands_applied(&mut self, for_tick: u64) -> f64 {
        let now = self.slot_start.unwrap_or_else(Instant::now);
        let latency_s = now
            .saturating_duration_since(self.slot(for_tick, now))
            .as_secs_f64();
        self.command_latency_s.push(latency_s);
        if latency_s > self.control_period_s() {
            self.miss(for_tick);
        }
        self.awaited = Some(for_tick + self.ticks_per_control);
        latency_s
    }

    /// The commands of control tick `for_tick` were never applied (a newer set came first).
    pub fn commands_dropped(&mut self, for_tick: u64) {
        self.miss(for_tick);
    }

    /// Control ticks that missed their deadline so far.
    pub fn missed_control_ticks(&self) -> u64 {
        self.missed_control_ticks
    }

    fn control_period_s(&self) -> f64 {
        self.dt.as_secs_f64() * self.ticks_per_control as f64
    }

    /// Marks the end of the step begun with [`Pacer::wait_slot`]; returns the step's time, s.
    pub fn step_done(&mut self) -> f64 {
        let Some(s) = self.slot_start.take() else {
            return 0.0;
        };
        let step_s = s.elapsed().as_secs_f64();
        self.service_s.push(step_s);
        step_s
    }

    fn sleep_until(&self, deadline: Instant) {
        loop {
            let now = Instant::now();
            if now >= deadline {
                return;
            }
            let left = deadline - now;
            match self.wait {
                WaitStrategy::Spin => std::hint::spin_loop(),
                _ if left > Duration::from_micros(80) => {
                    std::thread::sleep(left - Duration::from_micros(60))
                }
                _ => std::hint::spin_loop(),
            }
        }
    }

    /// What was measured.
    pub fn timing(&self) -> Timing {
        Timing {
            ticks: self.lateness_s.len() as u64,
            lateness: Latency::of(&mut self.lateness_s.clone()),
            service: Latency::of(&mut self.service_s.clone()),
            command_latency: Latency::of(&mut self.command_latency_s.clone()),
            missed_ticks: self.missed_ticks,
            missed_control_ticks: self.missed_control_ticks,
            lateness_us: whole_us(&self.lateness_s),
            command_latency_us: whole_us(&self.command_latency_s),
        }
    }
}

/// Durations in whole µs.
fn whole_us(s: &[f64]) -> Vec<u32> {
    s.iter()
        .map(|l| (l * 1e6).round().min(u32::MAX as f64) as u32)
        .collect()
}

/// Locks the process's memory, gives it SCHED_FIFO (the bench 80, transfer and model 70, the
/// recorder 60: below the loop, above everything else on the machine; the threads the
/// transfer process creates start at SCHED_OTHER) and pins it to a core
/// (the bench on the last core; the others go where there is room), where the system allows. Returns one line
/// per step saying what was done or why not.
pub fn setup(me: Peer, wait: WaitStrategy) -> Vec<String> {
    let mut notes = Vec::new();
    // SAFETY: plain libc calls on this process with valid arguments; their results are
    // checked and only reported.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    notes.push(if r == 0 {
        "memory locked (mlockall)".to_string()
    } else {
        format!(
            "memory NOT locked: mlockall: {}",
            std::io::Error::last_os_error()
        )
    });
    let priority = match me {
        Peer::Bench => Some(80),
        Peer::Transfer | Peer::Model => Some(70),
        Peer::Recorder => Some(60),
        _ => None,
    };
    let priority = match (priority, wait) {
        (Some(p), WaitStrategy::Event) => Some(p),
        (Some(_), w) => {
            notes.push(format!(
                "NOT real-time: SCHED_FIFO needs --wait event (a real-time process that waits \
                 with {} would starve the run's other processes on a shared core)",
                w.name()
            ));
            None
        }
        (None, _) => None,
    };
    if let Some(p) = priority {
        let param = libc::sched_param { sched_priority: p };
        // The transfer process's own threads (the gait metrics' worker, `hil_run::cycles`)
        // start at SCHED_OTHER, below the loop: a thread at the loop's priority on its core
        // would hold it off for as long as it computes (FIFO does not preempt its equal).
        let policy = match me {
            Peer::Transfer => libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK,
            _ => libc::SCHED_FIFO,
        };
        // SAFETY: as above.
        let r = unsafe { libc::sched_setscheduler(0, policy, &param) };
        notes.push(if r == 0 {
            format!("SCHED_FIFO priority {p}")
        } else {
            format!(
                "NOT real-time: sched_setscheduler(SCHED_FIFO, {p}): {}",
                std::io::Error::last_os_error()
            )
        });
    }
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    // Only the paced process is pinned: the transfer and model processes pinned together
    // on one core were slower (a chain of wake-ups on one core), and any spinning peer on a
    // shared core starves the other.
    let core = match me {
        Peer::Bench => Some(cpus - 1),
        _ => None,
    };
    if let Some(c) = core {
        notes.push(match pin_to(c) {
            Ok(()) => format!("pinned to CPU {c} of {cpus}"),
            Err(e) => format!("NOT pinned to CPU {c}: sched_setaffinity: {e}"),
        });
    }
    notes
}

/// Pins the calling thread to CPU `core`.
pub fn pin_to(core: usize) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes inside it.
    let r = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scheduling policy of the calling thread (its SCHED_RESET_ON_FORK flag included).
    fn policy() -> i32 {
        // SAFETY: a plain query of the calling thread.
        unsafe { libc::sched_getscheduler(0) }
    }

    #[test]
    fn threads_of_a_real_time_transfer_process_start_below_the_loop_the_benchs_do_not() {
        for (me, child_policy) in [
            (Peer::Transfer, libc::SCHED_OTHER),
            (Peer::Bench, libc::SCHED_FIFO),
        ] {
            // On a thread of its own: the set-up's policy is per thread on Linux.
            std::thread::spawn(move || {
                let notes = setup(me, WaitStrategy::Event);
                if !notes.iter().any(|n| n.starts_with("SCHED_FIFO priority")) {
                    // No SCHED_FIFO here (a CPU-limited cgroup): nothing to inherit.
                    assert_eq!(policy(), libc::SCHED_OTHER, "{notes:?}");
                    return;
                }
                assert_eq!(policy() & !libc::SCHED_RESET_ON_FORK, libc::SCHED_FIFO);
                let child = std::thread::spawn(policy).join().unwrap();
                assert_eq!(child, child_policy, "{me:?}: {notes:?}");
            })
            .join()
            .unwrap();
        }
    }

    /// Paces `pacer` through the slots `from..to` (0.2 ms each, a few ms in all).
    fn pace(pacer: &mut Pacer, from: u64, to: u64) {
        for k in from..to {
            pacer.wait_slot(k);
            pacer.step_done();
        }
    }

    #[test]
    fn pacers_started_at_one_instant_pace_the_same_slots() {
        let t0 = Instant::now() + Duration::from_millis(2);
        let (mut a, mut b) = (
            Pacer::new(transfer::BASE_TICK_S, 5, WaitStrategy::Spin),
            Pacer::new(transfer::BASE_TICK_S, 5, WaitStrategy::Event),
        );
        a.start_at(t0, 0);
        b.start_at(t0, 0);
        // Asked at different moments, the slots are the same instants, one base tick apart.
        let later = Instant::now() + Duration::from_millis(7);
        for k in [0, 1, 5, 1000] {
            assert_eq!(a.slot(k, Instant::now()), b.slot(k, later));
            assert_eq!(a.slot(k, later), t0 + Duration::from_micros(200) * k as u32);
        }
        // The first wait does not restart the clock.
        a.wait_slot(3);
        assert_eq!(a.slot(3, Instant::now()), t0 + Duration::from_micros(600));
    }

    #[test]
    fn a_control_tick_is_missed_when_its_deadline_passes_and_counted_once() {
        let mut p = Pacer::new(transfer::BASE_TICK_S, 5, WaitStrategy::Spin);
        pace(&mut p, 0, 1);
        p.wait_slot(1);
        p.commands_applied(0);
        p.step_done();
        assert_eq!(p.missed_control_ticks(), 0);
        // No commands for the control ticks 5, 10, 15, 20: each is missed in the slot its
        // deadline (one control period after its own slot) passes.
        pace(&mut p, 2, 11);
        assert_eq!(p.missed_control_ticks(), 0, "tick 5 is due up to tick 10");
        pace(&mut p, 11, 12);
        assert_eq!(p.missed_control_ticks(), 1);
        pace(&mut p, 12, 31);
        assert_eq!(p.missed_control_ticks(), 4);
        // Slot 31 is past tick 25's deadline (tick 30); the late commands of tick 5, and a
        // set dropped for a newer one, count no twice.
        p.wait_slot(31);
        assert_eq!(p.missed_control_ticks(), 5);
        p.commands_applied(5);
        p.step_done();
        p.commands_dropped(10);
        assert_eq!(p.missed_control_ticks(), 5);
        // Tick 30 is due up to tick 35.
        pace(&mut p, 32, 36);
        assert_eq!(p.missed_control_ticks(), 5);
        pace(&mut p, 36, 37);
        assert_eq!(p.missed_control_ticks(), 6);
    }
}
