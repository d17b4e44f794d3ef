//! # vpp-model
//!
//! The walking model of an amputee for the hardware-in-the-loop test of a prosthetic foot
//! (Insam, Ballat, Lorenz, Rixen, *Hardware-in-the-Loop Test of a Prosthetic Foot*,
//! Appl. Sci. 2021, 11, 9492): the Virtual Pivot Point (VPP) biped of Maus et al. (2010) and its
//! amputee variant of Section 3.1, integrated with explicit Euler at dT_hat = 0.2 ms.
//!
//! The crate is pure: no I/O, no threads, and [`Model::step`] does not allocate.
//!
//! ```
//! use vpp_model::{sim, ModelConfig, ModelKind};
//! let config: ModelConfig = vpp_model::default_config();
//! let out = sim::run(&config, ModelKind::Vpp, sim::StopRule::Steps(4), 100_000, |_, _| {}).unwrap();
//! assert!(!out.fell && out.steps == 4);
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod foot;
pub mod metrics;
pub mod model;
pub mod params;
pub mod periodic;
pub mod sim;

pub use foot::AnalyticFoot;
pub use model::{
    cop_shift_x_m, ground_angle_rad, Energy, EventKind, GaitEvent, InterfaceCommand,
    InterfaceWrench, Leg, LegPhase, LegSample, Model, ModelKind, Sample, StepError,
};
pub use params::{ModelConfig, ParamError, StabiliserConfig};

/// The default model parameters (those of `configs/default.toml`), for docs and tests.
pub fn default_config() -> ModelConfig {
    params::default_model_config()
}
