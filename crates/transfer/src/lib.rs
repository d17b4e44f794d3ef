//! # transfer
//!
//! The transfer system of the HiL bench (Insam et al. 2021, Sec. 2.1 and 3.2): everything
//! between the numerical amputee model (`vpp-model`) and the prosthetic foot on a bench. It owns
//! the **bench interface** [`Bench`], which the virtual bench (`virtual-bench`, rapier) and a
//! real Stewart platform with a force-torque sensor both implement, and the one loop that
//! couples them ([`HilLoop`], built on [`PlatformLoop`]).
//!
//! * [`frames`]: the model's sagittal plane -> the bench frame anchored at the foot point ->
//!   the platform pose ([`Mounting`]); the sensor wrench -> the leg frame.
//! * [`delay`]: polynomial extrapolation of the pose command over the transfer delay.
//! * [`adapt`], [`contact`]: tare, low-pass, leg frame, contact with hysteresis and debounce.
//! * [`supervisor`]: force, tracking and hold limits, NaN guards; running -> stopping -> safe.
//! * [`hil`]: the loop of Figure 2, one base tick (0.2 ms) at a time; the leg controller every
//!   `control_period_ticks` (1 ms).
//!
//! ## Timing
//!
//! A bench advances in base ticks of [`BASE_TICK_S`] = 0.2 ms (the paper's `dT_hat`). The leg
//! controller runs at 1 ms (`dT`), every [`TICKS_PER_CONTROL_PERIOD`] base ticks by default;
//! between two controller updates the bench holds the last leg command (zero-order hold).
//!
//! ```text
//! bench.apply_leg_commands(&cmd)?;  // drive force per leg, held until replaced
//! bench.step()?;                    // advance one base tick (0.2 ms)
//! let frame = bench.read_frame();   // sensors sampled at the end of that tick
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]
// `!(a <= b)` is deliberate: it is also true for NaN (a NaN input trips a limit).
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![allow(clippy::needless_range_loop)]

pub mod adapt;
pub mod bench;
pub mod config;
pub mod contact;
pub mod delay;
pub mod frames;
pub mod hil;
pub mod model_port;
pub mod motion;
pub mod path;
pub mod phase;
pub mod platform_loop;
pub mod realtime;
pub mod supervisor;

pub use adapt::{Adapted, Biquad, FilterConfig, ForceAdaptation};
pub use bench::{
    Bench, BenchError, LegCommands, SensorFrame, Wrench, BASE_TICK_S, LEGS,
    TICKS_PER_CONTROL_PERIOD,
};
pub use config::{
    ForceCorrection, Rollover, StartConfig, SwingConfig, SwingPlan, TouchdownAnchor,
    TrackingErrorMeasure, TransferConfig,
};
pub use contact::{ContactConfig, ContactDetector};
pub use delay::{estimate_delay_ticks, DelayCompensator, DelayConfig};
pub use frames::{interface_wrench, FootGeometry, Mounting, SagittalPose};
pub use hil::{start_reachable, HilError, HilLoop, HilOutcome, HilSetup, HilTick, LimiterCounts};
pub use model_port::{ModelFault, NumericalModel};
pub use motion::{park, RestToRest};
pub use path::{touchdown_allowed, FootPath, PathInput};
pub use phase::{PhaseLimitsConfig, PhaseSchedule};
pub use platform_loop::{measured_legs, PartTimes, PlatformLoop};
pub use realtime::{OnOverrun, OverrunMonitor, RealtimeConfig};
pub use supervisor::{
    SafetyConfig, StopReason, Supervisor, SupervisorState, BENCH_PROCESS, NON_FINITE_INPUTS,
};
