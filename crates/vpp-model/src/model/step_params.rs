//! The model parameters in the form the step uses: SI units, angles in radians, the
//! trigonometry of alpha_0 computed once, each field named after the paper's symbol. Built from
//! a validated [`ModelConfig`] when a [`Model`](super::Model) is created.

use super::stabiliser::{FootPlacement, SwingAngle};
use super::ModelKind;
use crate::params::{ModelConfig, StabiliserConfig};

/// Parameters in the form the step uses, SI units, named after the paper's symbols.
#[derive(Debug, Clone, Copy)]
pub(super) struct StepParams {
    /// m_VPP, kg.
    pub(super) m: f64,
    /// J_VPP, kg m^2.
    pub(super) j: f64,
    /// r_VPP, m.
    pub(super) r_vpp: f64,
    /// r_h, m.
    pub(super) r_h: f64,
    /// g, m/s^2.
    pub(super) g: f64,
    /// l_0 of an intact leg, m.
    pub(super) l0: f64,
    /// k_L, N/m.
    pub(super) k: f64,
    /// alpha_0, rad (Eq. (9)'s heel angle, and the swing legs' angle without the stabiliser).
    pub(super) alpha0: f64,
    /// alpha_0 with its sine, cosine and cotangent, computed once.
    pub(super) touchdown: SwingAngle,
    /// The foot-placement stabiliser, if on.
    pub(super) stabiliser: Option<FootPlacement>,
    /// l_0,u, m.
    pub(super) l0u: f64,
    /// k_u, N/m.
    pub(super) ku: f64,
    /// d_u, N s/m.
    pub(super) du: f64,
    /// m_IFP, kg.
    pub(super) m_ifp: f64,
    /// h_f, m.
    pub(super) h_f: f64,
    /// Whether Eq. (9) applies to this model.
    pub(super) cop_on: bool,
    /// l_h, m.
    pub(super) l_heel: f64,
    /// l_ff, m.
    pub(super) l_ff: f64,
    /// alpha_TO, rad.
    pub(super) alpha_to: f64,
    /// dT_hat, s.
    pub(super) dt: f64,
    /// Minimum swing, in ticks.
    pub(super) min_swing_ticks: u64,
    /// Fall criterion: minimum hip height, m.
    pub(super) min_hip: f64,
    /// Fall criterion: maximum |phi|, rad.
    pub(super) max_pitch: f64,
}

impl StepParams {
    pub(super) fn from_config(c: &ModelConfig, kind: ModelKind) -> StepParams {
        StepParams {
            m: c.body.mass_kg,
            j: c.body.inertia_kg_m2,
            r_vpp: c.body.vpp_distance_m,
            r_h: c.body.hip_distance_m,
            g: c.body.gravity_mps2,
            l0: c.leg.rest_length_m,
            k: c.leg.stiffness_n_per_m,
            alpha0: c.leg.touchdown_angle_deg.to_radians(),
            touchdown: SwingAngle::of(c.leg.touchdown_angle_deg.to_radians()),
            stabiliser: match c.stabiliser {
                StabiliserConfig::None => None,
                StabiliserConfig::FootPlacement {
                    speed_gain_deg_per_mps,
                    left_midstance_speed_mps,
                    right_midstance_speed_mps,
                    max_angle_change_deg,
                } => Some(FootPlacement {
                    alpha0_rad: c.leg.touchdown_angle_deg.to_radians(),
                    gain_rad_per_mps: speed_gain_deg_per_mps.to_radians(),
                    reference_mps: [left_midstance_speed_mps, right_midstance_speed_mps],
                    max_change_rad: max_angle_change_deg.to_radians(),
                }),
            },
            l0u: c.amputated_leg.upper_rest_length_m,
            ku: c.amputated_leg.upper_stiffness_n_per_m,
            du: c.amputated_leg.upper_damping_n_s_per_m,
            m_ifp: c.amputated_leg.interface_mass_kg,
            h_f: c.amputated_leg.foot_height_m,
            cop_on: match kind {
                ModelKind::Vpp => c.cop_shift.in_vpp_model,
                ModelKind::Amputee => c.cop_shift.in_amputee_model,
            },
            l_heel: c.cop_shift.heel_length_m,
            l_ff: c.cop_shift.forefoot_length_m,
            alpha_to: c.cop_shift.takeoff_angle_deg.to_radians(),
            dt: c.integration.time_step_s,
            min_swing_ticks: (c.leg.min_swing_time_s / c.integration.time_step_s).round() as u64,
            min_hip: c.fall.min_hip_height_m,
            max_pitch: c.fall.max_trunk_pitch_rad,
        }
    }
}
