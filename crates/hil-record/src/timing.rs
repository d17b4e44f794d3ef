//! The bench's timing of one tick under the real-time clock, as recorded on
//! `/bench/timing` and carried on the processes' wire.

/// One bench tick's timing under the real-time clock: how late and how long the bench's step
/// was, and the command latency of a control tick. Fixed size (`#[repr(C)]`): the processes
/// carry it in their payloads (`hil_ipc::wire`), the recording writes it to `/bench/timing`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
#[repr(C)]
pub struct TickTiming {
    /// How late the step began after the start of its slot, s (zero: on time).
    pub lateness_s: f64,
    /// The bench's time for the step (commands in to frame out), s.
    pub step_s: f64,
    /// With `commands_applied`: from the start of the slot of the control tick the commands
    /// were for to this step, which applied them, s.
    pub command_latency_s: f64,
    /// 1 if this step applied a control tick's commands.
    pub commands_applied: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// Control ticks that missed their deadline so far in the run (the bench's running count:
    /// commands later than the control period, or never applied).
    pub missed_control_ticks: u64,
}
