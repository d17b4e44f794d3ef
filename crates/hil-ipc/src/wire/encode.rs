//! The payloads' encoding of the workspace's types: events, supervisor states and stop
//! reasons, the model's and the bench's step errors, the processes' codes, the tick record.

use super::{BenchErrorCode, BenchReply, Header, Kind, ModelState, State, Status, TickRecord};
use super::{TickTiming, UnknownCode, WireEvent, WireSupervisor, WireSupervisorTick};
use crate::Peer;
use transfer::{Adapted, SensorFrame, StopReason};
use transfer::{Supervisor, SupervisorState, NON_FINITE_INPUTS};
use vpp_model::{EventKind, GaitEvent, Leg, LegPhase};
use vpp_model::{Sample, StepError};

impl WireSupervisorTick {
    /// Encodes `s`.
    pub fn encode(s: &Supervisor) -> Self {
        Self {
            config: *s.config(),
            force_limit_n: s.force_limit_n(),
            held_control_ticks: s.held_control_ticks(),
            reserved: 0,
            tracking_error_m: s.tracking_error_m(),
            state: WireSupervisor::encode(&s.state()),
        }
    }

    /// Decodes it.
    pub fn decode(&self) -> Supervisor {
        Supervisor::restore(
            self.config,
            self.force_limit_n,
            self.held_control_ticks,
            self.tracking_error_m,
            self.state.decode(),
        )
    }
}

impl Status {
    /// Where the sender is.
    pub fn state(&self) -> Result<State, UnknownCode> {
        State::try_from(self.state)
    }
}

impl BenchReply {
    /// Writes the step's result: the error's code and what the wire carries of it (the leg
    /// and value of a refused command). The texts of `Diverged` and `Hardware` stay in the
    /// bench process, which reports them on its own stderr.
    pub fn set_error(&mut self, stepped: Result<(), &transfer::BenchError>) {
        use transfer::BenchError as E;
        let (code, leg, value) = match stepped {
            Ok(()) => (BenchErrorCode::None, 0, 0.0),
            Err(E::NonFiniteCommand { leg, value }) => {
                (BenchErrorCode::NonFiniteCommand, *leg as u32, *value)
            }
            Err(E::Diverged { .. }) => (BenchErrorCode::Diverged, 0, 0.0),
            Err(E::Hardware(_) | E::Lost(_)) => (BenchErrorCode::Hardware, 0, 0.0),
        };
        self.error = code.code();
        self.error_leg = leg;
        self.error_value = value;
    }

    /// The step's result as the bench process reported it (a `Diverged` at this frame's tick;
    /// an unknown code is a hardware fault that names it).
    pub fn bench_error(&self) -> Result<(), transfer::BenchError> {
        use transfer::BenchError as E;
        let from_bench = || "reported by the bench process".to_string();
        match BenchErrorCode::try_from(self.error) {
            Ok(BenchErrorCode::None) => Ok(()),
            Ok(BenchErrorCode::NonFiniteCommand) => Err(E::NonFiniteCommand {
                leg: self.error_leg as usize,
                value: self.error_value,
            }),
            Ok(BenchErrorCode::Diverged) => Err(E::Diverged {
                tick: self.frame.tick,
                what: from_bench(),
            }),
            Ok(BenchErrorCode::Hardware) => Err(E::Hardware(from_bench())),
            Err(e) => Err(E::Hardware(format!("{} ({e})", from_bench()))),
        }
    }
}

/// Encodes the events of a step.
pub fn encode_events(events: &[Option<GaitEvent>; 4]) -> [WireEvent; 4] {
    events.map(|e| match e {
        None => WireEvent::default(),
        Some(e) => WireEvent {
            tick: e.tick,
            leg: match e.leg {
                Leg::Left => 1,
                Leg::Right => 2,
            },
            kind: match e.kind {
                EventKind::TouchDown => 1,
                EventKind::TakeOff => 2,
            },
        },
    })
}

/// Decodes the events of a step.
pub fn decode_events(events: &[WireEvent; 4]) -> [Option<GaitEvent>; 4] {
    events.map(|e| {
        let leg = match e.leg {
            1 => Leg::Left,
            2 => Leg::Right,
            _ => return None,
        };
        let kind = match e.kind {
            1 => EventKind::TouchDown,
            _ => EventKind::TakeOff,
        };
        Some(GaitEvent {
            tick: e.tick,
            leg,
            kind,
        })
    })
}

/// The wrench components [`StepError::BadInput`] names, in wire order.
const WRENCH_COMPONENTS: [&str; 3] = ["force_parallel_n", "force_perpendicular_n", "moment_n_m"];

impl ModelState {
    /// The state of `model`, with the error of its last step.
    pub fn of(model: &vpp_model::Model, error: Option<&StepError>) -> Self {
        let phase = |leg| match model.phase(leg) {
            LegPhase::Swing => (0, 0.0),
            LegPhase::Stance { foot_point_x_m } => (1, foot_point_x_m),
        };
        let (ls, lx) = phase(Leg::Left);
        let (rs, rx) = phase(Leg::Right);
        let mut s = ModelState {
            tick: model.tick(),
            command: model.interface_command(),
            left_stance: ls,
            right_stance: rs,
            left_foot_point_x_m: lx,
            right_foot_point_x_m: rx,
            fallen: u32::from(model.has_fallen()),
            ..Default::default()
        };
        match error {
            None => {}
            Some(StepError::Diverged { tick, time_s }) => {
                s.error = 1;
                s.error_tick = *tick;
                s.error_value = *time_s;
            }
            Some(StepError::BadInput { tick, what, value }) => {
                s.error = 2;
                s.error_tick = *tick;
                s.error_value = *value;
                s.error_what = WRENCH_COMPONENTS
                    .iter()
                    .position(|w| w == what)
                    .unwrap_or(0) as u32;
            }
        }
        s
    }

    /// The phase of `leg`.
    pub fn phase(&self, leg: Leg) -> LegPhase {
        let (stance, x) = match leg {
            Leg::Left => (self.left_stance, self.left_foot_point_x_m),
            Leg::Right => (self.right_stance, self.right_foot_point_x_m),
        };
        if stance == 1 {
            LegPhase::Stance { foot_point_x_m: x }
        } else {
            LegPhase::Swing
        }
    }

    /// The error of the last step, if any.
    pub fn error(&self) -> Option<StepError> {
        match self.error {
            1 => Some(StepError::Diverged {
                tick: self.error_tick,
                time_s: self.error_value,
            }),
            2 => Some(StepError::BadInput {
                tick: self.error_tick,
                what: WRENCH_COMPONENTS[(self.error_what as usize).min(2)],
                value: self.error_value,
            }),
            _ => None,
        }
    }
}

/// The wire code of process `p` (its index in [`Peer::ALL`]).
pub fn peer_code(p: Peer) -> u32 {
    Peer::ALL.iter().position(|q| *q == p).unwrap_or(0) as u32
}

/// The process of wire code `code` (index of [`Peer::ALL`]).
pub fn peer_of(code: u32) -> Peer {
    Peer::ALL[(code as usize).min(Peer::ALL.len() - 1)]
}

/// Encodes a stop reason: (code, values, index).
fn encode_reason(r: Option<StopReason>) -> (u32, [f64; 3], u64) {
    match r {
        None => (0, [0.0; 3], 0),
        Some(StopReason::ForceLimit { force_n, limit_n }) => (1, [force_n, limit_n, 0.0], 0),
        Some(StopReason::TrackingError {
            leg,
            error_m,
            limit_m,
        }) => (2, [error_m, limit_m, 0.0], leg as u64),
        Some(StopReason::LimiterHeld { control_ticks }) => (3, [0.0; 3], control_ticks.into()),
        Some(StopReason::NonFiniteInput { what }) => (
            4,
            [0.0; 3],
            NON_FINITE_INPUTS
                .iter()
                .position(|w| *w == what)
                .unwrap_or(0) as u64,
        ),
        Some(StopReason::BenchFault) => (5, [0.0; 3], 0),
        Some(StopReason::ForwardKinematics) => (6, [0.0; 3], 0),
        Some(StopReason::ModelFell) => (7, [0.0; 3], 0),
        Some(StopReason::ModelDiverged) => (8, [0.0; 3], 0),
        Some(StopReason::PeerLost { process }) => (
            9,
            [0.0; 3],
            Peer::of_name(process).map_or(u64::from(u32::MAX), |p| u64::from(peer_code(p))),
        ),
        Some(StopReason::Interrupted) => (10, [0.0; 3], 0),
        Some(StopReason::RecordingFellBehind {
            backlog_ticks,
            capacity_ticks,
        }) => (11, [backlog_ticks as f64, 0.0, 0.0], capacity_ticks),
        Some(StopReason::Overrun {
            missed_control_ticks,
            window_control_ticks,
        }) => (
            12,
            [f64::from(missed_control_ticks), 0.0, 0.0],
            window_control_ticks.into(),
        ),
    }
}

fn decode_reason(code: u32, v: [f64; 3], index: u64) -> Option<StopReason> {
    Some(match code {
        1 => StopReason::ForceLimit {
            force_n: v[0],
            limit_n: v[1],
        },
        2 => StopReason::TrackingError {
            leg: index as usize,
            error_m: v[0],
            limit_m: v[1],
        },
        3 => StopReason::LimiterHeld {
            control_ticks: index as u32,
        },
        4 => StopReason::NonFiniteInput {
            what: NON_FINITE_INPUTS[(index as usize).min(NON_FINITE_INPUTS.len() - 1)],
        },
        5 => StopReason::BenchFault,
        6 => StopReason::ForwardKinematics,
        7 => StopReason::ModelFell,
        8 => StopReason::ModelDiverged,
        9 => StopReason::PeerLost {
            process: peer_of(index as u32).name(),
        },
        10 => StopReason::Interrupted,
        11 => StopReason::RecordingFellBehind {
            backlog_ticks: v[0] as u64,
            capacity_ticks: index,
        },
        12 => StopReason::Overrun {
            missed_control_ticks: v[0] as u32,
            window_control_ticks: index as u32,
        },
        _ => return None,
    })
}

impl WireSupervisor {
    /// Encodes a supervisor state.
    pub fn encode(s: &SupervisorState) -> Self {
        let (state, reason, tick, parked_tick) = match *s {
            SupervisorState::Running => (0, None, 0, 0),
            SupervisorState::Stopping { reason, tick } => (1, reason, tick, 0),
            SupervisorState::Safe {
                reason,
                tick,
                parked_tick,
            } => (2, reason, tick, parked_tick),
            SupervisorState::ParkFailed { reason, tick } => (3, reason, tick, 0),
        };
        let (code, values, index) = encode_reason(reason);
        Self {
            state,
            reason: code,
            tick,
            parked_tick,
            values,
            index,
        }
    }

    /// Decodes it.
    pub fn decode(&self) -> SupervisorState {
        let reason = decode_reason(self.reason, self.values, self.index);
        match self.state {
            0 => SupervisorState::Running,
            1 => SupervisorState::Stopping {
                reason,
                tick: self.tick,
            },
            2 => SupervisorState::Safe {
                reason,
                tick: self.tick,
                parked_tick: self.parked_tick,
            },
            _ => SupervisorState::ParkFailed {
                reason,
                tick: self.tick,
            },
        }
    }
}

impl TickRecord {
    /// The record of one HiL tick, timed by the bench as `timing`.
    pub fn of(t: &transfer::HilTick, seq: u64, timing: TickTiming) -> Self {
        Self {
            header: Header::new(Kind::Message, seq),
            sample: *t.sample,
            events: encode_events(t.events),
            frame: *t.frame,
            adapted: *t.adapted,
            poses: t.foot_poses(),
            force_correction_n: t.force_correction_n,
            control: t.control.copied(),
            supervisor: WireSupervisorTick::encode(t.supervisor),
            timing,
        }
    }

    /// The hello of the recorder's connection (no tick; `supervisor` the run's, at its start).
    pub fn hello(seq: u64, supervisor: &Supervisor) -> Self {
        Self {
            header: Header::new(Kind::Hello, seq),
            sample: Sample::default(),
            events: Default::default(),
            frame: SensorFrame::default(),
            adapted: Adapted::default(),
            poses: Default::default(),
            force_correction_n: 0.0,
            control: None,
            supervisor: WireSupervisorTick::encode(supervisor),
            timing: TickTiming::default(),
        }
    }

    /// Hands the tick to `f` as a [`transfer::HilTick`].
    pub fn with_tick<R>(&self, f: impl FnOnce(&transfer::HilTick) -> R) -> R {
        let events = decode_events(&self.events);
        let supervisor = self.supervisor.decode();
        let t = transfer::HilTick {
            sample: &self.sample,
            events: &events,
            frame: &self.frame,
            adapted: &self.adapted,
            foot_command: self.poses[0],
            foot_desired: self.poses[1],
            foot_limited: self.poses[2],
            foot_actual: self.poses[3],
            force_correction_n: self.force_correction_n,
            control: self.control.as_ref(),
            supervisor: &supervisor,
        };
        f(&t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_round_trip() {
        let e = [
            Some(GaitEvent {
                tick: 7,
                leg: Leg::Right,
                kind: EventKind::TouchDown,
            }),
            None,
            Some(GaitEvent {
                tick: 7,
                leg: Leg::Left,
                kind: EventKind::TakeOff,
            }),
            None,
        ];
        assert_eq!(decode_events(&encode_events(&e)), e);
    }

    #[test]
    fn supervisor_states_round_trip() {
        let reasons = [
            None,
            Some(StopReason::ForceLimit {
                force_n: 1.5,
                limit_n: 2.5,
            }),
            Some(StopReason::TrackingError {
                leg: 3,
                error_m: 0.01,
                limit_m: 0.005,
            }),
            Some(StopReason::LimiterHeld { control_ticks: 9 }),
            Some(StopReason::NonFiniteInput {
                what: NON_FINITE_INPUTS[2],
            }),
            Some(StopReason::BenchFault),
            Some(StopReason::ForwardKinematics),
            Some(StopReason::ModelFell),
            Some(StopReason::ModelDiverged),
            Some(StopReason::PeerLost {
                process: Peer::Recorder.name(),
            }),
            Some(StopReason::Interrupted),
            Some(StopReason::RecordingFellBehind {
                backlog_ticks: 70_000,
                capacity_ticks: 65_536,
            }),
            Some(StopReason::Overrun {
                missed_control_ticks: 5,
                window_control_ticks: 1000,
            }),
        ];
        for reason in reasons {
            for s in [
                SupervisorState::Stopping { reason, tick: 5 },
                SupervisorState::Safe {
                    reason,
                    tick: 5,
                    parked_tick: 9,
                },
                SupervisorState::ParkFailed { reason, tick: 5 },
            ] {
                assert_eq!(WireSupervisor::encode(&s).decode(), s);
            }
        }
        assert_eq!(
            WireSupervisor::encode(&SupervisorState::Running).decode(),
            SupervisorState::Running
        );
    }

    /// A bench error crosses the wire as the transfer process needs it: the refused command's
    /// leg and value exactly, a divergence at the frame's tick, a hardware fault (or a lost
    /// bench behind the bench process) as a hardware fault; no error as none.
    #[test]
    fn bench_errors_round_trip() {
        use transfer::BenchError as E;
        let mut reply = BenchReply::default();
        reply.frame.tick = 42;
        let cases = [
            (Ok(()), "ok"),
            (
                Err(E::NonFiniteCommand {
                    leg: 5,
                    value: f64::NEG_INFINITY,
                }),
                "leg 5: force command -inf N is not finite",
            ),
            (
                Err(E::Diverged {
                    tick: 42,
                    what: "plate left its bounds".into(),
                }),
                "bench diverged at tick 42: reported by the bench process",
            ),
            (
                Err(E::Hardware("link down".into())),
                "bench hardware fault: reported by the bench process",
            ),
            (
                Err(E::Lost("gone".into())),
                "bench hardware fault: reported by the bench process",
            ),
        ];
        for (sent, text) in cases {
            reply.set_error(sent.as_ref().map(|_| ()));
            let back = reply.bench_error();
            let shown = back
                .as_ref()
                .map_or_else(|e| e.to_string(), |()| "ok".into());
            assert_eq!(shown, text);
            assert_eq!(back.is_ok(), sent.is_ok());
        }
        reply.error = 9;
        let e = reply.bench_error().unwrap_err().to_string();
        assert!(e.contains("unknown `bench_error` code 9"), "{e}");
    }

    #[test]
    fn step_errors_round_trip() {
        let m = vpp_model::Model::new(&vpp_model::default_config(), vpp_model::ModelKind::Amputee)
            .unwrap();
        for e in [
            StepError::Diverged {
                tick: 4,
                time_s: 0.5,
            },
            StepError::BadInput {
                tick: 4,
                what: "moment_n_m",
                value: f64::NAN,
            },
        ] {
            let back = ModelState::of(&m, Some(&e)).error().unwrap();
            assert_eq!(format!("{back}"), format!("{e}"));
        }
    }
}
