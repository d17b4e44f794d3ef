//! The safety supervisor: limits on the interface force, the tracking error and the limiter's
//! holds, NaN guards on every input, and the state machine running -> stopping -> safe.
//!
//! Stopping means: the model is no longer stepped, the foot is lifted off the ground and the
//! platform is driven (through the workspace limiter, so within its limits) to its park pose;
//! safe means it got there, at rest, with the foot unloaded. Every stop records its reason and
//! tick.

use serde::{Deserialize, Serialize};

/// Limits the supervisor enforces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// Largest measured interface force, as a multiple of the model's body weight.
    pub max_force_bw: f64,
    /// Largest leg tracking error, commanded (limited) minus measured leg length, m.
    pub max_tracking_error_m: f64,
    /// Largest number of consecutive control ticks the limiter may hold.
    pub max_hold_control_ticks: u32,
    /// Time allowed to reach the park pose after a stop, s.
    pub park_timeout_s: f64,
    /// Park pose reached: every leg within this of its park length, m.
    pub park_tolerance_m: f64,
}

/// Why a run stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum StopReason {
    /// The measured interface force exceeded `safety.max_force_bw`.
    ForceLimit {
        /// The measured force magnitude, N.
        force_n: f64,
        /// The limit, N.
        limit_n: f64,
    },
    /// A leg's tracking error exceeded `safety.max_tracking_error_m`.
    TrackingError {
        /// Leg index.
        leg: usize,
        /// The error, m.
        error_m: f64,
        /// The limit, m.
        limit_m: f64,
    },
    /// The workspace limiter held for more than `safety.max_hold_control_ticks`.
    LimiterHeld {
        /// Consecutive control ticks held.
        control_ticks: u32,
    },
    /// A bench input (sensor wrench, leg length or speed, drive force) is NaN or infinite.
    NonFiniteInput {
        /// Which input.
        what: &'static str,
    },
    /// The bench reported an error (diverged, hardware fault, refused a command).
    BenchFault,
    /// The forward kinematics of the measured leg lengths failed (no pose, singular, wrong
    /// assembly mode).
    ForwardKinematics,
    /// The walking model fell (hip too low, trunk pitched too far, not walking forward).
    ModelFell,
    /// The walking model's state became non-finite.
    ModelDiverged,
    /// A process of a multi-process run died or stopped answering.
    PeerLost {
        /// Which one: the process's name, as the run that started it names it.
        process: &'static str,
    },
    /// The user interrupted the run (Ctrl-C).
    Interrupted,
    /// The recorder fell so far behind the real-time loop that its buffer had no room left
    /// for the next ticks: the run stops rather than lose them.
    RecordingFellBehind {
        /// Ticks sent and not yet taken by the recorder.
        backlog_ticks: u64,
        /// The buffer's capacity, ticks.
        capacity_ticks: u64,
    },
    /// Control ticks missed their real-time deadlines (`transfer.realtime`, `--on-overrun
    /// stop`).
    Overrun {
        /// Missed control deadlines within the window.
        missed_control_ticks: u32,
        /// The window, control ticks.
        window_control_ticks: u32,
    },
}

/// The name the bench's process goes by in [`StopReason::PeerLost`] when a bench behind a
/// link is lost ([`crate::BenchError::Lost`]); the processes themselves are the binary's
/// (`hil_ipc::Peer`, whose `Bench` has this name).
pub const BENCH_PROCESS: &str = "bench";

/// The bench inputs [`non_finite`] names (index = wire code).
pub const NON_FINITE_INPUTS: [&str; 4] =
    ["sensor wrench", "leg length", "leg speed", "drive force"];

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::ForceLimit { force_n, limit_n } => write!(
                f,
                "interface force {force_n:.1} N above the limit {limit_n:.1} N (safety.max_force_bw)"
            ),
            StopReason::TrackingError {
                leg,
                error_m,
                limit_m,
            } => write!(
                f,
                "leg {leg} tracking error {:.2} mm above {:.2} mm (safety.max_tracking_error_m)",
                error_m * 1e3,
                limit_m * 1e3
            ),
            StopReason::LimiterHeld { control_ticks } => write!(
                f,
                "workspace limiter held for {control_ticks} control ticks (safety.max_hold_control_ticks)"
            ),
            StopReason::NonFiniteInput { what } => write!(f, "bench input {what} is not finite"),
            StopReason::BenchFault => write!(f, "the bench reported a fault"),
            StopReason::ForwardKinematics => {
                write!(f, "forward kinematics of the measured leg lengths failed")
            }
            StopReason::ModelFell => write!(f, "the walking model fell"),
            StopReason::ModelDiverged => write!(f, "the walking model diverged"),
            StopReason::PeerLost { process } => {
                write!(f, "the {process} process died or stopped answering")
            }
            StopReason::Interrupted => write!(f, "interrupted by the user"),
            StopReason::RecordingFellBehind {
                backlog_ticks,
                capacity_ticks,
            } => write!(
                f,
                "recording fell behind: {backlog_ticks} ticks waiting for the recorder, its \
                 buffer holds {capacity_ticks}"
            ),
            StopReason::Overrun {
                missed_control_ticks,
                window_control_ticks,
            } => write!(
                f,
                "overrun: {missed_control_ticks} control ticks missed their real-time deadline \
                 within {window_control_ticks} (transfer.realtime, --on-overrun stop)"
            ),
        }
    }
}

/// Where the supervisor is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "state")]
pub enum SupervisorState {
    /// The HiL loop runs.
    Running,
    /// A stop was requested at `tick`; the platform is parking.
    Stopping {
        /// Why (`None`: the run ended normally).
        reason: Option<StopReason>,
        /// Base tick of the stop.
        tick: u64,
    },
    /// Parked: foot unloaded, platform at its park pose at rest.
    Safe {
        /// Why the run stopped (`None`: it ended normally).
        reason: Option<StopReason>,
        /// Base tick of the stop.
        tick: u64,
        /// Base tick at which the platform was parked.
        parked_tick: u64,
    },
    /// The park pose was not reached within `safety.park_timeout_s`; the drives were switched
    /// off (zero force).
    ParkFailed {
        /// Why the run stopped.
        reason: Option<StopReason>,
        /// Base tick of the stop.
        tick: u64,
    },
}

/// Checks each tick's inputs against the limits and keeps the state.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SafetyConfig,
    force_limit_n: f64,
    held_run: u32,
    tracking_error_m: [f64; crate::LEGS],
    state: SupervisorState,
}

impl Supervisor {
    /// For a model of body weight `body_weight_n`.
    pub fn new(config: &SafetyConfig, body_weight_n: f64) -> Self {
        Self {
            config: *config,
            force_limit_n: config.max_force_bw * body_weight_n,
            held_run: 0,
            tracking_error_m: [0.0; crate::LEGS],
            state: SupervisorState::Running,
        }
    }

    /// A supervisor as another process reported it (its limits, counters and state): the
    /// recorder process of a multi-process run rebuilds the transfer process's supervisor of
    /// each tick with it.
    pub fn restore(
        config: SafetyConfig,
        force_limit_n: f64,
        held_control_ticks: u32,
        tracking_error_m: [f64; crate::LEGS],
        state: SupervisorState,
    ) -> Self {
        Self {
            config,
            force_limit_n,
            held_run: held_control_ticks,
            tracking_error_m,
            state,
        }
    }

    /// The limits.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// The state.
    pub fn state(&self) -> SupervisorState {
        self.state
    }

    /// The interface force limit, `safety.max_force_bw` times the body weight, N.
    pub fn force_limit_n(&self) -> f64 {
        self.force_limit_n
    }

    /// Consecutive control ticks the limiter has held, as of the last control tick (the stop
    /// comes when it exceeds `safety.max_hold_control_ticks`).
    pub fn held_control_ticks(&self) -> u32 {
        self.held_run
    }

    /// The tracking error per leg checked at the last control tick (commanded minus measured
    /// length), m; zeros before the first.
    pub fn tracking_error_m(&self) -> [f64; crate::LEGS] {
        self.tracking_error_m
    }

    /// True while running.
    pub fn is_running(&self) -> bool {
        self.state == SupervisorState::Running
    }

    /// Requests a stop at `tick` (first reason wins; later requests are ignored).
    pub fn stop(&mut self, reason: Option<StopReason>, tick: u64) {
        if self.is_running() {
            self.state = SupervisorState::Stopping { reason, tick };
        }
    }

    /// Checks a sensor frame (every base tick); the measured force is the tared one.
    pub fn check_frame(&mut self, frame: &crate::SensorFrame, force_n: &[f64; 3]) {
        if let Some(what) = non_finite(frame) {
            self.stop(Some(StopReason::NonFiniteInput { what }), frame.tick);
            return;
        }
        let f =
            (force_n[0] * force_n[0] + force_n[1] * force_n[1] + force_n[2] * force_n[2]).sqrt();
        if !(f <= self.force_limit_n) {
            self.stop(
                Some(StopReason::ForceLimit {
                    force_n: f,
                    limit_n: self.force_limit_n,
                }),
                frame.tick,
            );
        }
    }

    /// Checks a control tick: tracking error per leg (commanded minus measured length, m) and
    /// whether the limiter held.
    pub fn check_control(&mut self, tick: u64, tracking_error_m: &[f64; crate::LEGS], held: bool) {
        self.held_run = if held { self.held_run + 1 } else { 0 };
        self.tracking_error_m = *tracking_error_m;
        if self.held_run > self.config.max_hold_control_ticks {
            self.stop(
                Some(StopReason::LimiterHeld {
                    control_ticks: self.held_run,
                }),
                tick,
            );
        }
        for (leg, e) in tracking_error_m.iter().enumerate() {
            if !(e.abs() <= self.config.max_tracking_error_m) {
                self.stop(
                    Some(StopReason::TrackingError {
                        leg,
                        error_m: e.abs(),
                        limit_m: self.config.max_tracking_error_m,
                    }),
                    tick,
                );
            }
        }
    }

    /// While stopping: marks the platform parked at `tick`.
    pub fn parked(&mut self, tick: u64) {
        if let SupervisorState::Stopping { reason, tick: t } = self.state {
            self.state = SupervisorState::Safe {
                reason,
                tick: t,
                parked_tick: tick,
            };
        }
    }

    /// While stopping: the park timed out.
    pub fn park_failed(&mut self) {
        if let SupervisorState::Stopping { reason, tick } = self.state {
            self.state = SupervisorState::ParkFailed { reason, tick };
        }
    }

    /// The reason of the stop, if it was not a normal end.
    pub fn stop_reason(&self) -> Option<StopReason> {
        match self.state {
            SupervisorState::Running => None,
            SupervisorState::Stopping { reason, .. }
            | SupervisorState::Safe { reason, .. }
            | SupervisorState::ParkFailed { reason, .. } => reason,
        }
    }
}

/// The first non-finite input of a frame, named.
pub fn non_finite(frame: &crate::SensorFrame) -> Option<&'static str> {
    let all = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !all(&frame.wrench.force_n) || !all(&frame.wrench.torque_nm) {
        Some(NON_FINITE_INPUTS[0])
    } else if !all(&frame.leg_length_m) {
        Some(NON_FINITE_INPUTS[1])
    } else if !all(&frame.leg_speed_mps) {
        Some(NON_FINITE_INPUTS[2])
    } else if !all(&frame.drive_force_n) {
        Some(NON_FINITE_INPUTS[3])
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SensorFrame;

    fn config() -> SafetyConfig {
        SafetyConfig {
            max_force_bw: 3.0,
            max_tracking_error_m: 0.005,
            max_hold_control_ticks: 3,
            park_timeout_s: 1.0,
            park_tolerance_m: 1e-3,
        }
    }

    #[test]
    fn each_limit_trips_when_crossed() {
        let frame = SensorFrame::default();
        let mut s = Supervisor::new(&config(), 100.0);
        s.check_frame(&frame, &[0.0, 0.0, 299.0]);
        assert!(s.is_running());
        s.check_frame(&frame, &[0.0, 0.0, 301.0]);
        assert!(matches!(
            s.stop_reason(),
            Some(StopReason::ForceLimit { .. })
        ));

        let mut s = Supervisor::new(&config(), 100.0);
        s.check_control(5, &[0.0, 0.0, 0.0049, 0.0, 0.0, 0.0], false);
        assert!(s.is_running());
        s.check_control(10, &[0.0, 0.0, -0.0051, 0.0, 0.0, 0.0], false);
        assert_eq!(
            s.stop_reason(),
            Some(StopReason::TrackingError {
                leg: 2,
                error_m: 0.0051,
                limit_m: 0.005
            })
        );

        let mut s = Supervisor::new(&config(), 100.0);
        for k in 0..3 {
            s.check_control(k, &[0.0; 6], true);
        }
        assert_eq!(s.held_control_ticks(), 3);
        s.check_control(3, &[0.0; 6], false);
        assert_eq!(
            s.held_control_ticks(),
            0,
            "a tick that does not hold resets the count"
        );
        for k in 4..7 {
            s.check_control(k, &[0.0, 0.001, 0.0, 0.0, -0.002, 0.0], true);
        }
        assert!(s.is_running(), "three holds in a row are allowed");
        assert_eq!(s.held_control_ticks(), 3);
        assert_eq!(s.tracking_error_m(), [0.0, 0.001, 0.0, 0.0, -0.002, 0.0]);
        assert_eq!(s.force_limit_n(), 300.0);
        s.check_control(7, &[0.0; 6], true);
        assert_eq!(
            s.stop_reason(),
            Some(StopReason::LimiterHeld { control_ticks: 4 })
        );
        assert_eq!(
            s.state(),
            SupervisorState::Stopping {
                reason: s.stop_reason(),
                tick: 7
            }
        );
    }

    #[test]
    fn nan_inputs_stop_and_name_the_input() {
        for (what, frame) in [
            ("sensor wrench", {
                let mut f = SensorFrame::default();
                f.wrench.torque_nm[1] = f64::NAN;
                f
            }),
            ("leg length", {
                let mut f = SensorFrame::default();
                f.leg_length_m[4] = f64::INFINITY;
                f
            }),
        ] {
            let mut s = Supervisor::new(&config(), 100.0);
            s.check_frame(&frame, &[0.0; 3]);
            assert_eq!(s.stop_reason(), Some(StopReason::NonFiniteInput { what }));
        }
        let mut s = Supervisor::new(&config(), 100.0);
        s.check_frame(&SensorFrame::default(), &[f64::NAN, 0.0, 0.0]);
        assert!(!s.is_running(), "a NaN force trips the force limit");
    }

    #[test]
    fn first_reason_wins_and_parking_ends_safe() {
        let mut s = Supervisor::new(&config(), 100.0);
        s.stop(Some(StopReason::ModelFell), 42);
        s.stop(Some(StopReason::BenchFault), 43);
        s.parked(99);
        assert_eq!(
            s.state(),
            SupervisorState::Safe {
                reason: Some(StopReason::ModelFell),
                tick: 42,
                parked_tick: 99
            }
        );
    }
}
