//! The real-time clock's deadlines: what a run does when control ticks miss them (the
//! "overrun strategy" of HiL rigs), `[transfer.realtime]` of a run config.
//!
//! Under a real-time clock the bench steps on the wall clock and the transfer's leg commands
//! must reach it within the control period. A control tick whose commands came later, or never
//! (a newer set came first), has **missed its deadline**: the platform moved on the old
//! commands, and the coupling the paper's HiL depends on broke for that tick. With
//! [`OnOverrun::Stop`] (the default) the run stops safely and parks once
//! `max_missed_control_ticks` deadlines were missed within the last `window_control_ticks`
//! control ticks; with [`OnOverrun::Continue`] it walks on and its result is marked "not real
//! time". A lockstep run has no deadlines.

use serde::{Deserialize, Serialize};
use vpp_model::params::{check, Range};
use vpp_model::ParamError;

use crate::supervisor::StopReason;

/// What a run does when control ticks miss their deadlines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnOverrun {
    /// Stop safely (park) after `max_missed_control_ticks` misses within the window.
    #[default]
    Stop,
    /// Complete the run; its summary and table carry the count and "not real time".
    Continue,
}

impl OnOverrun {
    /// The name in a config and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            OnOverrun::Stop => "stop",
            OnOverrun::Continue => "continue",
        }
    }
}

/// `[transfer.realtime]`: the overrun strategy of a real-time run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeConfig {
    /// What to do when deadlines are missed (`--on-overrun` overrides it).
    #[serde(default)]
    pub on_overrun: OnOverrun,
    /// With `stop`: this many missed control deadlines within the window stop the run.
    #[serde(default = "default_max_missed")]
    pub max_missed_control_ticks: u32,
    /// The window the misses are counted over, control ticks (1 000 = 1 s at 1 ms).
    #[serde(default = "default_window")]
    pub window_control_ticks: u32,
}

fn default_max_missed() -> u32 {
    5
}

fn default_window() -> u32 {
    1000
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        RealtimeConfig {
            on_overrun: OnOverrun::Stop,
            max_missed_control_ticks: default_max_missed(),
            window_control_ticks: default_window(),
        }
    }
}

/// The longest window, control ticks (10 minutes at 1 ms).
pub const MAX_WINDOW_CONTROL_TICKS: u32 = 600_000;

impl RealtimeConfig {
    /// True for the default values (a config without the section writes none).
    pub fn is_default(&self) -> bool {
        *self == RealtimeConfig::default()
    }

    /// The window within range, the count within the window; errors name the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let window = self.window_control_ticks;
        check(
            "transfer.realtime.window_control_ticks",
            f64::from(window),
            Range::closed(1.0, f64::from(MAX_WINDOW_CONTROL_TICKS), "control ticks"),
        )?;
        check(
            "transfer.realtime.max_missed_control_ticks",
            f64::from(self.max_missed_control_ticks),
            Range::closed(
                1.0,
                f64::from(window),
                "control ticks (at most transfer.realtime.window_control_ticks)",
            ),
        )
    }
}

/// Counts the missed control deadlines of a real-time run's coupled part (from the first
/// control tick it is shown on: misses of the start-up before it are the bench's, not the
/// coupling's), over the whole run and within the sliding window, from the bench's running
/// count. Allocates its window once, in
/// [`OverrunMonitor::new`]; [`OverrunMonitor::control_tick`] does not allocate.
#[derive(Debug, Clone)]
pub struct OverrunMonitor {
    config: RealtimeConfig,
    /// The bench's running count at each of the last `window + 1` control ticks (a ring).
    history: Vec<u64>,
    /// Control ticks seen.
    seen: u64,
    /// The bench's running count at the first control tick shown.
    base: Option<u64>,
    /// The latest running count.
    total: u64,
    /// The most misses within one window so far.
    worst_window: u64,
}

impl OverrunMonitor {
    /// A monitor for `config` (validated).
    pub fn new(config: &RealtimeConfig) -> Self {
        Self {
            config: *config,
            history: vec![0; config.window_control_ticks as usize + 1],
            seen: 0,
            base: None,
            total: 0,
            worst_window: 0,
        }
    }

    /// One control tick: `missed_so_far` is the bench's running count of missed control
    /// deadlines. Returns the stop with [`OnOverrun::Stop`] when the window holds
    /// `max_missed_control_ticks` misses or more.
    pub fn control_tick(&mut self, missed_so_far: u64) -> Option<StopReason> {
        let n = self.history.len() as u64;
        // The running count `window` control ticks ago (0 before the run had that many).
        let then = if self.seen + 1 >= n {
            self.history[((self.seen + 1) % n) as usize]
        } else {
            0
        };
        let base = *self.base.get_or_insert(missed_so_far);
        self.total = self.total.max(missed_so_far.saturating_sub(base));
        self.history[(self.seen % n) as usize] = self.total;
        self.seen += 1;
        let in_window = self.total - then.min(self.total);
        self.worst_window = self.worst_window.max(in_window);
        let limit = u64::from(self.config.max_missed_control_ticks);
        (self.config.on_overrun == OnOverrun::Stop && in_window >= limit).then_some(
            StopReason::Overrun {
                missed_control_ticks: in_window as u32,
                window_control_ticks: self.config.window_control_ticks,
            },
        )
    }

    /// Missed control deadlines since the first control tick shown.
    pub fn missed_control_ticks(&self) -> u64 {
        self.total
    }

    /// The most misses within one window so far.
    pub fn worst_window(&self) -> u64 {
        self.worst_window
    }

    /// The configuration.
    pub fn config(&self) -> &RealtimeConfig {
        &self.config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(max: u32, window: u32, on: OnOverrun) -> RealtimeConfig {
        RealtimeConfig {
            on_overrun: on,
            max_missed_control_ticks: max,
            window_control_ticks: window,
        }
    }

    #[test]
    fn misses_stop_the_run_only_when_enough_fall_in_one_window() {
        let mut m = OverrunMonitor::new(&config(3, 10, OnOverrun::Stop));
        // One miss every 5 control ticks: at most 2 in any window of 10.
        let mut count = 0;
        for k in 1..=100u64 {
            if k % 5 == 0 {
                count += 1;
            }
            assert_eq!(m.control_tick(count), None, "tick {k}");
        }
        assert_eq!(m.missed_control_ticks(), 20);
        assert_eq!(m.worst_window(), 2);
        // Ten quiet control ticks, then three within ten: the third stops it.
        for _ in 0..10 {
            assert_eq!(m.control_tick(count), None);
        }
        assert_eq!(m.control_tick(count + 1), None);
        assert_eq!(m.control_tick(count + 2), None);
        assert_eq!(
            m.control_tick(count + 3),
            Some(StopReason::Overrun {
                missed_control_ticks: 3,
                window_control_ticks: 10
            })
        );
    }

    #[test]
    fn a_burst_at_the_start_counts_before_the_window_is_full() {
        let mut m = OverrunMonitor::new(&config(2, 1000, OnOverrun::Stop));
        assert_eq!(m.control_tick(0), None);
        assert_eq!(m.control_tick(1), None);
        assert!(m.control_tick(2).is_some());
    }

    #[test]
    fn misses_before_the_first_control_tick_shown_are_not_the_couplings() {
        let mut m = OverrunMonitor::new(&config(2, 1000, OnOverrun::Stop));
        assert_eq!(m.control_tick(40), None);
        assert_eq!(m.control_tick(41), None);
        assert_eq!(m.missed_control_ticks(), 1);
        assert!(m.control_tick(42).is_some());
    }

    #[test]
    fn continue_counts_and_never_stops() {
        let mut m = OverrunMonitor::new(&config(1, 10, OnOverrun::Continue));
        assert_eq!(m.control_tick(0), None);
        for k in 1..=50u64 {
            assert_eq!(m.control_tick(k), None);
        }
        assert_eq!(m.missed_control_ticks(), 50);
        assert_eq!(m.worst_window(), 10);
    }

    #[test]
    fn the_window_and_the_count_are_range_checked() {
        assert!(RealtimeConfig::default().validate().is_ok());
        let e = config(5, 0, OnOverrun::Stop).validate().unwrap_err();
        assert!(
            e.to_string()
                .contains("transfer.realtime.window_control_ticks"),
            "{e}"
        );
        let e = config(11, 10, OnOverrun::Stop).validate().unwrap_err();
        let t = e.to_string();
        assert!(
            t.contains("transfer.realtime.max_missed_control_ticks") && t.contains("11"),
            "{t}"
        );
        let e = config(0, 10, OnOverrun::Stop).validate().unwrap_err();
        assert!(e.to_string().contains("max_missed_control_ticks"), "{e}");
        assert!(config(1, MAX_WINDOW_CONTROL_TICKS + 1, OnOverrun::Stop)
            .validate()
            .is_err());
    }

    #[test]
    fn a_config_without_the_section_is_the_default_and_writes_none() {
        let c: RealtimeConfig = toml::from_str("").unwrap();
        assert!(c.is_default());
        let c: RealtimeConfig = toml::from_str("on_overrun = \"continue\"").unwrap();
        assert_eq!(c.on_overrun, OnOverrun::Continue);
        assert!(toml::from_str::<RealtimeConfig>("on_overrun = \"ignore\"").is_err());
    }
}
