//! # stewart
//!
//! Kinematics, decentralised cascaded leg control and QP workspace limiting of the
//! 6-6 Stewart platform that moves the prosthetic foot in the HiL test bench
//! (Insam et al., *Hardware-in-the-Loop Test of a Prosthetic Foot*, Appl. Sci.
//! 2021, Sec. 3.2).
//!
//! * [`Geometry`]: validated anchors, leg limits and moving masses from
//!   [`StewartConfig`] (`configs/stewart-default.toml`).
//! * [`Geometry::inverse_kinematics`], [`LegKinematics`] (Jacobian, statics
//!   `f = J^-T w`), [`Geometry::forward_kinematics`] (Newton).
//! * [`LegController`]: per-leg P position / PI velocity cascade with velocity and
//!   acceleration feedforward, force saturation and anti-windup; in the
//!   [`PlatformController`] the legs' acceleration demands are mixed through the
//!   leg-space mass matrix (a documented deviation from the paper, see
//!   [`LegControllerConfig`]).
//! * [`WorkspaceLimiter`]: clarabel QP that projects a desired pose onto the
//!   stroke / speed / acceleration limits of the next `dT`; when the solve
//!   fails it holds: brakes to a stop at the acceleration limit along the last
//!   motion, then holds.
//! * [`PlatformController`]: the full 1 kHz tick.
//!
//! Pure: no I/O, no threads, no wall clock in results, f64 and SI units
//! throughout.
//!
//! ```
//! use stewart::{Geometry, FkSettings, PlatformController, StewartConfig, LegMeasurement, Pose};
//! use nalgebra::{UnitQuaternion, Vector3};
//!
//! let config = StewartConfig::default();
//! let geometry = Geometry::new(&config.geometry, &config.legs).unwrap();
//! let home = geometry.neutral_pose();
//!
//! // Inverse and forward kinematics.
//! let pose = Pose::new(
//!     home.translation_m + Vector3::new(0.02, -0.01, 0.03),
//!     UnitQuaternion::from_euler_angles(0.05, -0.02, 0.1),
//! );
//! let ik = geometry.inverse_kinematics(&pose).unwrap();
//! let fk = geometry.forward_kinematics(&ik.lengths_m, &home, &FkSettings::default()).unwrap();
//! let (dp_m, dr_rad) = fk.pose.distance_to(&pose);
//! assert!(dp_m < 1e-9 && dr_rad < 1e-9);
//!
//! // One 1 kHz control tick from rest at home, asking for a pose 5 cm up.
//! let mut control = PlatformController::new(&config, &home).unwrap();
//! let legs = geometry.leg_lengths_m(&home);
//! let measured = legs.map(|l| LegMeasurement { position_m: l, velocity_mps: 0.0 });
//! let up = Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, 0.05));
//! let tick = control.tick(&up, &measured);
//! assert!(!tick.limited.is_held());
//! for c in tick.leg_commands {
//!     assert!(c.force_n.abs() <= config.legs.max_force_n);
//! }
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// `!(a < b)` is deliberate: it is also true for NaN (refuse non-finite values).
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Fixed six-leg loops index several parallel arrays; indices read clearer.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod controller;
pub mod geometry;
pub mod kinematics;
pub mod limiter;
pub mod platform;
mod qp;

pub use config::{
    ConfigError, GeometryConfig, LegControllerConfig, LegLimitsConfig, LimiterConfig, QpSolver,
    StewartConfig,
};
pub use controller::{
    ControllerError, LegCommand, LegController, LegDemand, LegMeasurement, LegSetpoint,
};
pub use geometry::{Geometry, GeometryError, LegLimits, LEGS};
pub use kinematics::{
    FkSettings, FkSolution, ForwardKinematicsError, InverseKinematicsError, LegKinematics, Pose,
    SingularJacobian, Twist, Wrench,
};
pub use limiter::{
    ActiveLimit, HoldReason, LegBounds, LimiterError, LimiterOutput, LimiterStatus, MotionBounds,
    QpFailure, QpSetupError, WorkspaceLimiter,
};
pub use platform::{PlatformController, PlatformError, PlatformTick};
