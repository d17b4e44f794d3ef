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

use iceoryx2::prelude::ZeroCopySend;
use stewart::PlatformTick;
use transfer::SafetyConfig;
use transfer::{Adapted, LegCommands, SagittalPose, SensorFrame};
use vpp_model::Sample;
use vpp_model::{InterfaceCommand, InterfaceWrench};

mod codes;
mod encode;

pub use codes::{BenchErrorCode, Kind, State, UnknownCode};
pub use encode::{decode_events, encode_events, peer_code, peer_of};

/// Version of the payload layouts below; raise it whenever any of them changes.
pub const LAYOUT_VERSION: u32 = 3;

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
