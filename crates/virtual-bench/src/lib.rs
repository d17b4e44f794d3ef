//! # virtual-bench
//!
//! The virtual HiL bench of the prosthetic-foot test (Insam et al. 2021,
//! Sec. 3.2-3.3): an inverted 6-UPS Stewart platform with force-limited
//! prismatic drives and end stops, the force-torque sensor, a prosthetic foot
//! with heel and forefoot springs, and a fixed ground plate, simulated with
//! rapier (`rapier3d-f64`) at the base tick of 0.2 ms.
//!
//! * [`VirtualBench`] implements [`transfer::Bench`]: apply the six leg force
//!   commands (from `stewart`'s leg controllers), step one tick, read a
//!   [`transfer::SensorFrame`] (encoders, drive forces, sensor wrench).
//!   [`Fidelity`] (`physics.fidelity`): `Full` simulates every leg's bodies
//!   and joints, `Lean` makes the legs force elements on the top plate (a
//!   third of the cost per tick; see [`bench`]).
//! * [`FootRig`]: the same foot and sensor on a simple rig, for static checks
//!   and force-deflection curves.
//! * [`BenchConfig`] (`configs/bench-default.toml`), [`FootConfig`]
//!   (`configs/feet/*.toml`): serde, `deny_unknown_fields`, validated.
//! * [`SensorModel`]: noise (seeded), bias, quantisation, range, bandwidth.
//!
//! Frames are documented in [`bench`] and in `ARCHITECTURE.md` (section "virtual-bench").
//! Deterministic: the same calls give bitwise the same frames (single-threaded
//! rapier, seeded noise, no wall clock).
//!
//! ```
//! use transfer::{Bench, LegCommands};
//! use virtual_bench::{BenchConfig, FootConfig, VirtualBench};
//!
//! let stewart = stewart::StewartConfig::default();
//! let mut bench =
//!     VirtualBench::new(&stewart, &BenchConfig::default_config(), &FootConfig::c_walk()).unwrap();
//! bench.apply_leg_commands(&LegCommands::default()).unwrap();
//! bench.step().unwrap();
//! let frame = bench.read_frame();
//! assert_eq!(frame.tick, 1);
//! assert!(frame.leg_length_m.iter().all(|l| l.is_finite()));
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod bench;
pub mod config;
pub mod foot;
mod legs;
mod mount;
pub mod rig;
mod scene;
pub mod sensor;

pub use bench::VirtualBench;
pub use config::{
    AxialSole, BenchConfig, ConfigError, DriveConfig, EncoderConfig, Fidelity, FootConfig,
    FootSprings, GroundConfig, MountConfig, PhysicsConfig, SensorConfig,
};
pub use mount::mounting;
pub use rig::{FootRig, RigMode, RigModeError, RigSupport};
pub use sensor::SensorModel;
