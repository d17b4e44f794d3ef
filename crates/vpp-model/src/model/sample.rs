//! The output of one step: the state at the step's start, every force acting then (per leg and
//! in total), the amputee's input and command, and the energies. One `Sample` a tick is what
//! the CSV traces, the metrics and the tests read.

use super::{InterfaceCommand, InterfaceWrench};

/// Kinetic, potential and elastic energy, and what the damper took, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// Translational + rotational kinetic energy of the trunk and of the interface mass, J.
    pub kinetic_j: f64,
    /// m g y, J.
    pub potential_j: f64,
    /// Energy in the leg springs (intact legs, residual leg), J.
    pub spring_j: f64,
    /// Cumulative energy dissipated in d_u: integral of d_u (dl_u/dt)^2 dt, J.
    pub damper_dissipated_j: f64,
}

impl Energy {
    /// Kinetic + potential + spring energy, J.
    pub fn mechanical_j(&self) -> f64 {
        self.kinetic_j + self.potential_j + self.spring_j
    }
}

/// Per-leg quantities at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegSample {
    /// In stance.
    pub stance: bool,
    /// x_FP (NaN in swing), m.
    pub foot_point_x_m: f64,
    /// x_CoP (NaN in swing), m.
    pub cop_x_m: f64,
    /// Hip -> foot point distance, m (swing: its swing length).
    pub length_m: f64,
    /// Unit vector of the leg axis from the foot point to the hip (swing: the held axis).
    pub axis_up: [f64; 2],
    /// Unit vector from the CoP to the VPP (NaN in swing): the GRF's direction.
    pub cop_to_vpp: [f64; 2],
    /// Axial leg force (compression positive), N: F_s for an intact leg, -F_int,par for the
    /// amputated one.
    pub axial_force_n: f64,
    /// Ground reaction force on the model, N, world frame.
    pub grf_n: [f64; 2],
    /// tau_h: hip torque on the trunk, N m, about +z (the paper's sign).
    pub hip_torque_n_m: f64,
}

impl LegSample {
    /// alpha: leg angle from the ground, rad (Appendix A: `atan(y_h / (x_FP - x_h))`).
    pub fn angle_rad(&self) -> f64 {
        self.axis_up[1].atan2(-self.axis_up[0])
    }

    /// gamma_VPP: angle between the leg axis (hip -> foot point) and CoP -> VPP, rad
    /// (Appendix A, with the CoP in place of the foot point in the VPP term:
    /// `atan(y_VPP / (x_CoP - x_VPP)) - alpha`). The GRF is `F_s / cos(gamma)` along CoP -> VPP
    /// (Eq. (2)); the hip torque is its exact moment about the hip, which equals Eq. (1) and
    /// Eq. (10), `F tan(gamma) l`, only without CoP shift. NaN in swing.
    pub fn gamma_rad(&self) -> f64 {
        self.cop_to_vpp[1].atan2(-self.cop_to_vpp[0]) - self.angle_rad()
    }
}

/// The full output of one step: the state at the step's start and every force acting then.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Integer tick.
    pub tick: u64,
    /// Time, s (= tick * dT_hat).
    pub time_s: f64,
    /// CoM position, m.
    pub com_m: [f64; 2],
    /// CoM velocity, m/s.
    pub com_velocity_mps: [f64; 2],
    /// phi_VPP, rad.
    pub pitch_rad: f64,
    /// dphi_VPP/dt, rad/s.
    pub pitch_rate_radps: f64,
    /// Hip position, m.
    pub hip_m: [f64; 2],
    /// VPP position, m.
    pub vpp_m: [f64; 2],
    /// Left leg.
    pub left: LegSample,
    /// Right leg.
    pub right: LegSample,
    /// Amputee only: l_u, m (NaN for the VPP model).
    pub upper_length_m: f64,
    /// Amputee only: dl_u/dt, m/s.
    pub upper_rate_mps: f64,
    /// Amputee only: the interface wrench used in this step.
    pub interface: InterfaceWrench,
    /// Amputee only: the interface command at this step.
    pub command: InterfaceCommand,
    /// Energies.
    pub energy: Energy,
}
