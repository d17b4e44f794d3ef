//! The payloads the processes of a run exchange over iceoryx2: fixed size, `#[repr(C)]`, no
//! pointers, sent zero-copy.
//!
//! Every payload starts with a [`Header`] whose `layout_version` is [`LAYOUT_VERSION`]; the
//! first message of every connection (the hello exchange) is checked against it, so two builds
//! whose payloads differ refuse to talk ([`crate::IpcError::LayoutMismatch`]), and
//! iceoryx2 itself refuses to open a service whose payload type name, size or alignment
//! differs.
//!
//! The bench payloads ([`BenchRequest`], [`BenchReply`]) are made of `u32`, `u64` and `f64`
//! only ([`transfer::LegCommands`] and [`transfer::SensorFrame`] are `#[repr(C)]`): a real
//! bench's driver, in any language, can take the bench process's place. The others carry the
//! model's and the transfer system's own `Copy` types (plain `f64`, `u64`, `bool` and
//! fieldless enums, no references) and are exchanged between processes of one `hil-cli` build,
//! which the layout version pins.
#![allow(unsafe_code)]

use crate::Peer;
use iceoryx2::prelude::ZeroCopySend;
use stewart::PlatformTick;
use transfer::{Adapted, LegCommands, SagittalPose, SensorFrame, StopReason};
use transfer::{SafetyConfig, Supervisor, SupervisorState, NON_FINITE_INPUTS};
use vpp_model::{EventKind, GaitEvent, InterfaceCommand, InterfaceWrench, Leg, LegPhase};
use vpp_model::{Sample, StepError};

/// Version of the payload layouts below; raise it whenever any of them changes.
pub const LAYOUT_VERSION: u32 = 3;

/// A code on the wire that no variant of its enum has: a peer of another build, or memory
/// that is not a payload of this layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown `{field}` code {code} on the wire (valid: {valid})")]
pub struct UnknownCode {
    /// The payload field.
    pub field: &'static str,
    /// The code received.
    pub code: u32,
    /// The valid codes, as text.
    pub valid: &'static str,
}

/// A `#[repr(u32)]` enum of wire codes: the payload fields stay `u32` (any bit pattern is a
/// valid `u32`; an out-of-range enum in shared memory would not be), read through the checked
/// `TryFrom<u32>` and written with `code()`.
macro_rules! wire_code {
    ($(#[$doc:meta])* $name:ident, $field:literal, { $($(#[$vdoc:meta])* $v:ident = $c:literal,)* }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vdoc])* $v = $c,)*
        }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: &'static [$name] = &[$($name::$v),*];

            /// The code on the wire.
            pub fn code(self) -> u32 {
                self as u32
            }
        }

        impl TryFrom<u32> for $name {
            type Error = UnknownCode;

            fn try_from(code: u32) -> Result<Self, UnknownCode> {
                match code {
                    $($c => Ok($name::$v),)*
                    _ => Err(UnknownCode {
                        field: $field,
                        code,
                        valid: concat!($(stringify!($c), " (", stringify!($v), ") "),*),
                    }),
                }
            }
        }
    };
}

wire_code!(
    /// What a message is ([`Header::kind`]): a request's ask, or a plain message.
    Kind, "kind", {
        /// A message that asks for nothing: a status, a tick record, an acknowledgement.
        Message = 0,
        /// Connect: reply with the current state, start nothing.
        Hello = 1,
        /// Do one step (model: one model tick; bench: [`BenchRequest::ticks`] base ticks, a
        /// frame after each).
        Step = 2,
        /// The run is over: end the process cleanly.
        Shutdown = 3,
    }
);

/// The start of every payload.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Header {
    /// [`LAYOUT_VERSION`] of the sender's build.
    pub layout_version: u32,
    /// What the message is: a [`Kind`] code ([`Header::kind`]).
    pub kind: u32,
    /// Sequence number: a reply carries its request's.
    pub seq: u64,
}

impl Header {
    /// A header of this build's layout.
    pub fn new(kind: Kind, seq: u64) -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            kind: kind.code(),
            seq,
        }
    }

    /// The header of the reply to this message: its kind and sequence number, this build's
    /// layout (a kind this build does not know is echoed as it came).
    pub fn reply(&self) -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            kind: self.kind,
            seq: self.seq,
        }
    }

    /// What the message is.
    pub fn kind(&self) -> Result<Kind, UnknownCode> {
        Kind::try_from(self.kind)
    }
}

/// Transfer -> bench: the leg commands to hold from bench tick `tick` on.
///
/// The bench needs new commands only on a control tick: between two, it holds the last ones.
/// So the transfer process sends one request per control period. In lockstep the bench then
/// steps `ticks` base ticks by itself, to the next control tick, sending a frame after each,
/// while the transfer and model processes work through the frames (lockstep still: a tick's
/// only input from the transfer process is the commands, and they were sent before it). With
/// `ticks` 0 (the real-time clock) the bench steps on the wall clock until the shutdown and
/// applies each request's commands at the first slot after it arrives
/// ([`crate::realtime`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct BenchRequest {
    /// Header; `kind` is [`Kind::Hello`], [`Kind::Step`] or [`Kind::Shutdown`].
    pub header: Header,
    /// Drive force per leg, N (applied, then `ticks` base ticks, on [`Kind::Step`]).
    pub commands: LegCommands,
    /// Base ticks to step with these commands; 0: step on the wall clock.
    pub ticks: u32,
    /// On [`Kind::Shutdown`]: 1 if the transfer process parked the platform; 0: it did not
    /// (a failed park), and the bench parks it on its own before it ends. Zero otherwise.
    pub parked: u32,
    /// The bench tick the commands are for (a control tick).
    pub tick: u64,
}

wire_code!(
    /// The bench's error of a step ([`BenchReply::error`]; [`BenchReply::set_error`] and
    /// [`BenchReply::bench_error`] translate [`transfer::BenchError`]).
    BenchErrorCode, "bench_error", {
        /// No error.
        None = 0,
        /// A command was not finite (`error_leg`, `error_value`).
        NonFiniteCommand = 1,
        /// The bench diverged.
        Diverged = 2,
        /// A hardware fault (or, behind the bench process, a lost bench).
        Hardware = 3,
    }
);

/// Bench -> transfer: the sensor frame at the end of the tick (or the current one on hello).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct BenchReply {
    /// Header, `seq` of the request.
    pub header: Header,
    /// The sensor frame.
    pub frame: SensorFrame,
    /// A [`BenchErrorCode`].
    pub error: u32,
    /// Leg of a refused command.
    pub error_leg: u32,
    /// Offending value.
    pub error_value: f64,
    /// The bench's base tick, s.
    pub base_tick_s: f64,
    /// This tick's timing (zero with the lockstep clock).
    pub timing: TickTiming,
}

/// One bench tick's timing under the real-time clock (see [`crate::realtime`]): the record
/// the recording and the processes share, defined with the recording.
pub use hil_record::timing::TickTiming;

/// Transfer -> model: the interface wrench of the tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct ModelRequest {
    /// Header; `kind` is [`Kind::Hello`], [`Kind::Step`] or [`Kind::Shutdown`].
    pub header: Header,
    /// The interface wrench (Eq. (8), Eq. (12)).
    pub wrench: InterfaceWrench,
}

/// A gait event on the wire: `leg` 0 none, 1 left, 2 right; `kind` 1 touch-down, 2 take-off.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct WireEvent {
    /// Tick.
    pub tick: u64,
    /// 0 none, 1 left, 2 right.
    pub leg: u32,
    /// 1 touch-down, 2 take-off.
    pub kind: u32,
}

/// The model's state between steps, as the transfer system reads it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct ModelState {
    /// Model tick.
    pub tick: u64,
    /// Interface command of the current state.
    pub command: InterfaceCommand,
    /// Left leg: 1 in stance at `left_foot_point_x_m`, 0 in swing.
    pub left_stance: u32,
    /// Right leg: 1 in stance at `right_foot_point_x_m`, 0 in swing.
    pub right_stance: u32,
    /// Left foot point, m.
    pub left_foot_point_x_m: f64,
    /// Right foot point, m.
    pub right_foot_point_x_m: f64,
    /// 1 once fallen.
    pub fallen: u32,
    /// 0 ok; 1 diverged at (`error_tick`, `error_value` = time, s); 2 bad input
    /// (`error_what` index into the wrench components, `error_value`).
    pub error: u32,
    /// Tick of the error.
    pub error_tick: u64,
    /// Value of the error.
    pub error_value: f64,
    /// Which wrench component was bad.
    pub error_what: u32,
    /// Padding, zero.
    pub reserved: u32,
}

/// Model -> transfer: the step's sample and events, and the new state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct ModelReply {
    /// Header, `seq` of the request.
    pub header: Header,
    /// Sample of the step's start (zero on hello).
    pub sample: Sample,
    /// Events of the step.
    pub events: [WireEvent; 4],
    /// The model after the step.
    pub state: ModelState,
}

/// Transfer -> recorder: everything one model tick of a HiL run saw and did
/// ([`transfer::HilTick`], owned).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct TickRecord {
    /// Header; [`Kind::Message`], or [`Kind::Hello`] for the connection's hello.
    pub header: Header,
    /// The model's sample.
    pub sample: Sample,
    /// Gait events.
    pub events: [WireEvent; 4],
    /// Sensor frame.
    pub frame: SensorFrame,
    /// Adapted wrench.
    pub adapted: Adapted,
    /// Foot command, desired, limited, actual (bench frame).
    pub poses: [SagittalPose; 4],
    /// Force correction, N.
    pub force_correction_n: f64,
    /// The controller's output on control ticks.
    pub control: Option<PlatformTick>,
    /// The supervisor after the tick's checks.
    pub supervisor: WireSupervisorTick,
    /// The bench's timing of the tick (real-time clock; zero in lockstep).
    pub timing: TickTiming,
}

/// The supervisor of a tick on the wire ([`transfer::Supervisor`] without references).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct WireSupervisorTick {
    /// Its limits.
    pub config: SafetyConfig,
    /// The force limit, N.
    pub force_limit_n: f64,
    /// Consecutive held control ticks.
    pub held_control_ticks: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// Tracking error per leg at the last control tick, m.
    pub tracking_error_m: [f64; 6],
    /// The state.
    pub state: WireSupervisor,
}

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

/// The supervisor's end state on the wire (inside the run's end message, JSON).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[repr(C)]
pub struct WireSupervisor {
    /// 0 running, 1 stopping, 2 safe, 3 park failed.
    pub state: u32,
    /// Stop reason code (0: none), see [`encode_reason`].
    pub reason: u32,
    /// Base tick of the stop.
    pub tick: u64,
    /// Base tick parked.
    pub parked_tick: u64,
    /// Reason fields.
    pub values: [f64; 3],
    /// Reason index field (leg, input, process, control ticks).
    pub index: u64,
}

wire_code!(
    /// Where a process is ([`Status::state`]).
    State, "state", {
        /// Nothing said yet (a status that is only an acknowledgement).
        Unset = 0,
        /// Ports created, waiting for the peers.
        Ready = 1,
        /// Running.
        Running = 2,
        /// Ended normally.
        Done = 3,
        /// Went to its safe state after a fault.
        Safe = 4,
        /// A fault was detected: `fault_process` died or stopped answering.
        Fault = 5,
    }
);

/// Every process -> everyone: who it is, where it is (the heartbeat and fault channel).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Status {
    /// Header; `kind` 0.
    pub header: Header,
    /// Sender: index of [`Peer::ALL`].
    pub process: u32,
    /// A [`State`] code ([`Status::state`]).
    pub state: u32,
    /// The sender's tick (bench or model tick).
    pub tick: u64,
    /// With [`State::Fault`]: the lost process, index of [`Peer::ALL`].
    pub fault_process: u32,
    /// Sender's process id.
    pub pid: u32,
}

// SAFETY: every type below is `Copy`, `#[repr(C)]` or made only of `Copy` fields that hold no
// pointer or reference (f64, u64, u32, bool, arrays, fieldless or f64/u32-carrying enums,
// nalgebra's inline vectors and quaternions), so a byte copy in shared memory is a valid value
// in the receiving process. The Rust-layout fields (Sample, Adapted, PlatformTick, ...) are
// only exchanged between processes of the same build, which `LAYOUT_VERSION` and iceoryx2's
// type-size check pin.
macro_rules! zero_copy {
    ($($t:ty),*) => {$(
        unsafe impl ZeroCopySend for $t {}
    )*};
}
zero_copy!(
    BenchRequest,
    BenchReply,
    ModelRequest,
    ModelReply,
    TickRecord,
    Status
);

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

    /// Every code of every wire enum reads back as its variant; the codes around them are
    /// refused, naming the field.
    #[test]
    fn wire_codes_round_trip() {
        fn check<T: Copy + PartialEq + std::fmt::Debug + TryFrom<u32, Error = UnknownCode>>(
            all: &[T],
            code: impl Fn(T) -> u32,
            field: &str,
        ) {
            for v in all {
                assert_eq!(T::try_from(code(*v)), Ok(*v));
            }
            let beyond = all.iter().map(|v| code(*v)).max().unwrap() + 1;
            for bad in [beyond, u32::MAX] {
                let e = T::try_from(bad).unwrap_err();
                assert_eq!((e.field, e.code), (field, bad));
                assert!(e.to_string().contains(field), "{e}");
            }
        }
        check(Kind::ALL, Kind::code, "kind");
        check(State::ALL, State::code, "state");
        check(BenchErrorCode::ALL, BenchErrorCode::code, "bench_error");
        assert_eq!(Kind::ALL.len(), 4);
        assert_eq!(State::ALL.len(), 6);
        assert_eq!(BenchErrorCode::ALL.len(), 4);
        let h = Header::new(Kind::Step, 7);
        assert_eq!((h.kind(), h.reply()), (Ok(Kind::Step), h));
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
