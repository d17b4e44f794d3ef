//! Kinematics (Appendix A): the hip and the VPP from the CoM and the trunk pitch, leg angles,
//! and the interface command, where the transfer system has to put the prosthetic foot. All of
//! it depends on the state alone, so a step computes it once, for the new state.

use super::stabiliser::SwingAngle;
use super::state::State;
use super::step_params::StepParams;
use super::vec2::{dot, norm, perp, scale, sub};
use super::{InterfaceCommand, Leg, LegPhase, Model};

/// Hip position, VPP position and hip velocity of a state.
#[derive(Debug, Clone, Copy)]
pub(super) struct Kinematics {
    pub(super) hip: [f64; 2],
    pub(super) vpp: [f64; 2],
    pub(super) hip_v: [f64; 2],
}

impl Kinematics {
    /// Appendix A: `x_h = x - r_h sin(phi)`, `y_h = y - r_h cos(phi)`; the VPP likewise above
    /// the CoM at r_VPP; the hip velocity is the time derivative of the hip position.
    pub(super) fn of(p: &StepParams, s: &State) -> Kinematics {
        let (sp, cp) = s.phi.sin_cos();
        Kinematics {
            hip: [s.x - p.r_h * sp, s.y - p.r_h * cp],
            vpp: [s.x + p.r_vpp * sp, s.y + p.r_vpp * cp],
            hip_v: [s.vx - p.r_h * cp * s.w, s.vy + p.r_h * sp * s.w],
        }
    }
}

/// Appendix A: angle of the line from a ground point `p` to a point `q` above it, measured from
/// the ground as `atan(q_y / (p_x - q_x))`, so that a foot ahead of the hip gives alpha < 90 deg.
#[inline]
pub fn ground_angle_rad(p_x_m: f64, q_m: [f64; 2]) -> f64 {
    q_m[1].atan2(p_x_m - q_m[0])
}

impl Model {
    /// The interface command of the right leg of the amputee model for the current state and
    /// phase.
    pub(super) fn compute_command(&self) -> InterfaceCommand {
        match self.right {
            LegPhase::Stance { foot_point_x_m } => self.stance_command(foot_point_x_m),
            LegPhase::Swing => self.swing_command(),
        }
    }

    /// In stance: the interface point on the axis from the hip to the foot point `fp`, at l_u
    /// from the hip, moving with the hip, along the axis at dl_u/dt and with the axis' rotation.
    fn stance_command(&self, fp: f64) -> InterfaceCommand {
        let Kinematics { hip, hip_v, .. } = self.kin;
        let d = sub(hip, [fp, 0.0]);
        let l = norm(d);
        let e_up = scale(d, 1.0 / l);
        let e_down = scale(e_up, -1.0);
        // d(e_up)/dt = (v_h - (v_h . e_up) e_up) / l
        let vt = dot(hip_v, perp(e_up));
        let e_up_rate = scale(perp(e_up), vt / l);
        let alpha = ground_angle_rad(fp, hip);
        let pos = [
            hip[0] + self.s.lu * e_down[0],
            hip[1] + self.s.lu * e_down[1],
        ];
        let vel = [
            hip_v[0] + self.s.vu * e_down[0] - self.s.lu * e_up_rate[0],
            hip_v[1] + self.s.vu * e_down[1] - self.s.lu * e_up_rate[1],
        ];
        // alpha = atan2(y_h, fp - x_h): d alpha/dt from the hip velocity.
        let dx = fp - hip[0];
        let alpha_rate = (dx * hip_v[1] + hip[1] * hip_v[0]) / (dx * dx + hip[1] * hip[1]);
        InterfaceCommand {
            position_m: pos,
            velocity_mps: vel,
            axis_down: e_down,
            leg_angle_rad: alpha,
            leg_angle_rate_radps: alpha_rate,
            upper_length_m: self.s.lu,
            leg_length_m: l,
            stance: true,
            foot_point_x_m: fp,
            cop_x_m: self.p.cop(fp, alpha),
        }
    }

    /// In swing: the leg held at its angle of attack (alpha_0, or the stabiliser's); the foot
    /// point is where that axis meets the ground.
    fn swing_command(&self) -> InterfaceCommand {
        let Kinematics { hip, hip_v, .. } = self.kin;
        let angle = self.swing_angle[Leg::Right as usize];
        let e_down = angle.axis_down();
        let pos = [
            hip[0] + self.s.lu * e_down[0],
            hip[1] + self.s.lu * e_down[1],
        ];
        let vel = [
            hip_v[0] + self.s.vu * e_down[0],
            hip_v[1] + self.s.vu * e_down[1],
        ];
        let fp = hip[0] + hip[1] * angle.cot;
        InterfaceCommand {
            position_m: pos,
            velocity_mps: vel,
            axis_down: e_down,
            leg_angle_rad: angle.rad,
            leg_angle_rate_radps: 0.0,
            upper_length_m: self.s.lu,
            leg_length_m: self.s.lu + self.p.h_f,
            stance: false,
            foot_point_x_m: fp,
            cop_x_m: self.p.cop(fp, angle.rad),
        }
    }
}

impl SwingAngle {
    /// Swing-leg axis (from the hip to the foot) held at this angle.
    pub(super) fn axis_down(&self) -> [f64; 2] {
        [self.cos, -self.sin]
    }
}
