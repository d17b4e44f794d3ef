//! The analytic stand-in for the prosthetic foot: the numerical twin of a HiL run.

use crate::model::{InterfaceCommand, InterfaceWrench};
use crate::params::ModelConfig;

/// A massless spring-damper between the interface point and the ground, along the leg axis,
/// with rest length h_f. It pushes only (no adhesion); its ground contact point is the foot
/// point of the model, and its centre of pressure is the one the model prescribes (Eq. (9)), so it
/// produces no perpendicular force and no moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalyticFoot {
    /// Axial stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// Axial damping, N s/m.
    pub damping_n_s_per_m: f64,
    /// Rest length h_f (interface point above the ground when unloaded), m.
    pub height_m: f64,
}

impl AnalyticFoot {
    /// The foot of a (validated) model config.
    pub fn from_config(config: &ModelConfig) -> AnalyticFoot {
        AnalyticFoot {
            stiffness_n_per_m: config.analytic_foot.stiffness_n_per_m,
            damping_n_s_per_m: config.analytic_foot.damping_n_s_per_m,
            height_m: config.amputated_leg.foot_height_m,
        }
    }

    /// Compression of the foot, m: h_f minus the distance from the interface point to the
    /// ground along the leg axis (positive when the foot is pressed).
    pub fn compression_m(&self, command: &InterfaceCommand) -> f64 {
        let down_y = -command.axis_down[1];
        if down_y <= 0.0 {
            return f64::NEG_INFINITY; // axis points upwards: the foot cannot reach the ground
        }
        self.height_m - command.position_m[1] / down_y
    }

    /// The wrench the foot exerts on the interface point for a given command.
    pub fn wrench(&self, command: &InterfaceCommand) -> InterfaceWrench {
        let compression = self.compression_m(command);
        if compression <= 0.0 {
            return InterfaceWrench::default();
        }
        // The distance IFP -> ground along the axis shrinks at the rate the IFP moves along it.
        let compression_rate = command.axis_down[0] * command.velocity_mps[0]
            + command.axis_down[1] * command.velocity_mps[1];
        let force =
            self.stiffness_n_per_m * compression + self.damping_n_s_per_m * compression_rate;
        if force <= 0.0 {
            return InterfaceWrench::default();
        }
        InterfaceWrench {
            // The foot pushes the interface point towards the hip: negative along hip -> foot.
            force_parallel_n: -force,
            force_perpendicular_n: 0.0,
            moment_n_m: 0.0,
            contact: true,
        }
    }

    /// Elastic energy stored in the foot, J.
    pub fn spring_energy_j(&self, command: &InterfaceCommand) -> f64 {
        let c = self.compression_m(command).max(0.0);
        0.5 * self.stiffness_n_per_m * c * c
    }
}
