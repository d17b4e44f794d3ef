//! The forces of one state and the accelerations they cause.
//!
//! Each leg contributes a force on the trunk, its moment about the CoM and its spring energy:
//! an intact stance leg its spring force redirected into the VPP (Eq. (1), Eq. (2), with the
//! CoP of Eq. (9)), the prosthetic leg the residual-leg force and the redirected perpendicular
//! force at the hip with the total hip torque (Eq. (8), Eq. (10), Eq. (11), Eq. (12)). Their
//! sums give the accelerations, Eq. (5), Eq. (6), Eq. (7) for the VPP model and Eq. (13),
//! Eq. (14), Eq. (15) for the amputee, and the sample of the state is filled on the way.

use super::kinematics::{ground_angle_rad, Kinematics};
use super::stabiliser::SwingAngle;
use super::state::Accelerations;
use super::step_params::StepParams;
use super::vec2::{cross, dot, norm, perp, scale, sub};
use super::{
    Energy, InterfaceCommand, InterfaceWrench, Leg, LegPhase, LegSample, Model, ModelKind, Sample,
};
use core::f64::consts::FRAC_PI_2;

/// Eq. (9): the CoP shift from the heel to the toe as a function of the leg angle alpha.
///
/// `x_CoP = l_h / (pi/2 - alpha_0) * alpha + c_1` for `alpha <= pi/2` and
/// `x_CoP = l_ff / (alpha_TO - pi/2) * alpha + c_2` above, with `c_1, c_2` such that
/// `x_CoP = x_FP` at `alpha = pi/2`. The CoP is held at the heel before alpha_0 and at the toe
/// beyond alpha_TO (the printed equation would extrapolate past the foot).
///
/// alpha_TO only shapes the CoP shift; it is not a take-off rule. A leg takes off when its
/// spring is back at rest length (the prosthetic leg: when the measured contact ends), and
/// once in the air it may not touch down again before `model.leg.min_swing_time_s` (the
/// minimum swing, 0.05 s in the shipped configs), nor unless the hip descends and the other
/// foot is behind the hip (README, "How the paper's gaps are resolved", item 4).
pub fn cop_shift_x_m(
    foot_point_x_m: f64,
    alpha_rad: f64,
    touchdown_angle_rad: f64,
    takeoff_angle_rad: f64,
    heel_length_m: f64,
    forefoot_length_m: f64,
) -> f64 {
    if alpha_rad <= FRAC_PI_2 {
        let a = alpha_rad.max(touchdown_angle_rad);
        foot_point_x_m + heel_length_m / (FRAC_PI_2 - touchdown_angle_rad) * (a - FRAC_PI_2)
    } else {
        let a = alpha_rad.min(takeoff_angle_rad);
        foot_point_x_m + forefoot_length_m / (takeoff_angle_rad - FRAC_PI_2) * (a - FRAC_PI_2)
    }
}

/// Geometry and forces of one stance leg whose axial force is known.
struct StanceLeg {
    cop_x: f64,
    length: f64,
    e_up: [f64; 2],
    u_hat: [f64; 2],
    grf: [f64; 2],
    hip_torque: f64,
}

impl StanceLeg {
    fn sample(&self, foot_point_x_m: f64, axial_force_n: f64) -> LegSample {
        LegSample {
            stance: true,
            foot_point_x_m,
            cop_x_m: self.cop_x,
            length_m: self.length,
            axis_up: self.e_up,
            cop_to_vpp: self.u_hat,
            axial_force_n,
            grf_n: self.grf,
            hip_torque_n_m: self.hip_torque,
        }
    }
}

/// What one leg contributes to the trunk's equations of motion, and its sample.
struct LegForces {
    /// Force on the trunk, N.
    force: [f64; 2],
    /// Its moment about the CoM, about +z, N m.
    torque_z: f64,
    /// Elastic energy in the leg's springs, J.
    spring_j: f64,
    sample: LegSample,
}

impl StepParams {
    /// CoP of a stance leg (Eq. (9), or the foot point when the shift is off).
    pub(super) fn cop(&self, fp: f64, alpha: f64) -> f64 {
        if self.cop_on {
            cop_shift_x_m(
                fp,
                alpha,
                self.alpha0,
                self.alpha_to,
                self.l_heel,
                self.l_ff,
            )
        } else {
            fp
        }
    }

    /// Stance geometry for a leg with axial (compressive) force `axial`, redirected to the VPP.
    fn stance(
        &self,
        fp: f64,
        hip: [f64; 2],
        vpp: [f64; 2],
        (d, length): ([f64; 2], f64),
        axial: f64,
        known_cop_x: Option<f64>,
    ) -> StanceLeg {
        let e_up = scale(d, 1.0 / length);
        // Eq. (9) needs alpha (Appendix A); without the shift the CoP is the foot point.
        let cop_x = match known_cop_x {
            Some(x) => x,
            None if self.cop_on => self.cop(fp, ground_angle_rad(fp, hip)),
            None => fp,
        };
        let cop = [cop_x, 0.0];
        let u = sub(vpp, cop);
        let u_hat = scale(u, 1.0 / norm(u));
        // gamma_VPP (Appendix A) is the angle between e_up and u_hat; LegSample::gamma_rad.
        // Eq. (2): |GRF| = F_s sqrt(1 + tan^2 gamma) = F_s / cos gamma, along CoP -> VPP.
        let cos_gamma = dot(e_up, u_hat);
        let grf = scale(u_hat, axial / cos_gamma);
        // Eq. (1) generalised: moment of the GRF (acting at the CoP) about the hip.
        let hip_torque = cross(sub(cop, hip), grf);
        StanceLeg {
            cop_x,
            length,
            e_up,
            u_hat,
            grf,
            hip_torque,
        }
    }

    /// The sample of a leg in swing, of length `length`, held at `angle`: no force.
    fn swing_sample(&self, length: f64, angle: &SwingAngle) -> LegSample {
        let nan = f64::NAN;
        LegSample {
            stance: false,
            foot_point_x_m: nan,
            cop_x_m: nan,
            length_m: length,
            axis_up: [-angle.cos, angle.sin],
            cop_to_vpp: [nan, nan],
            axial_force_n: 0.0,
            grf_n: [0.0, 0.0],
            hip_torque_n_m: 0.0,
        }
    }
}

impl Model {
    /// Forces, accelerations and the sample for the current state and input.
    #[inline]
    pub(super) fn evaluate(&self, input: &InterfaceWrench, out: &mut Sample) -> Accelerations {
        let p = &self.p;
        let left = self.intact_leg(Leg::Left);
        let (right, upper_acc) = match self.kind {
            ModelKind::Vpp => (self.intact_leg(Leg::Right), 0.0),
            ModelKind::Amputee => self.prosthetic_leg(input),
        };
        // Left, then right, onto gravity; a leg in the air adds zeros (exact: no sum here is
        // -0.0, the one value that adding +0.0 would change).
        let mut force = [0.0, -p.m * p.g];
        let mut torque_z = 0.0;
        let mut spring_j = 0.0;
        for leg in [&left, &right] {
            force[0] += leg.force[0];
            force[1] += leg.force[1];
            torque_z += leg.torque_z;
            spring_j += leg.spring_j;
        }
        self.fill_sample(input, [left.sample, right.sample], spring_j, out);
        // Eq. (5), Eq. (6), Eq. (7) / Eq. (13), Eq. (14), Eq. (15):
        // m x'' = sum F_x, m y'' = sum F_y - m g, -J phi'' = tau_z.
        Accelerations {
            com: [force[0] / p.m, force[1] / p.m],
            pitch: -torque_z / p.j,
            upper: upper_acc,
        }
    }

    /// An intact leg (either leg of the VPP model, the left one of the amputee): in stance its
    /// spring force `F_s = k (l_0 - l)` (Eq. (1)) redirected into the VPP, `|GRF| = F_s / cos
    /// gamma` (Eq. (2)).
    #[inline]
    fn intact_leg(&self, leg: Leg) -> LegForces {
        let p = &self.p;
        let LegPhase::Stance { foot_point_x_m: fp } = self.phase(leg) else {
            return LegForces {
                force: [0.0, 0.0],
                torque_z: 0.0,
                spring_j: 0.0,
                sample: p.swing_sample(p.l0, &self.swing_angle[leg as usize]),
            };
        };
        let Kinematics { hip, vpp, .. } = self.kin;
        let d = sub(hip, [fp, 0.0]);
        let l = norm(d);
        // Eq. (1): F_s = k (l_0 - l).
        let f_s = p.k * (p.l0 - l);
        let g = p.stance(fp, hip, vpp, (d, l), f_s, None);
        LegForces {
            force: g.grf,
            // Eq. (7): the GRF passes through the VPP, so its moment about the CoM is
            // r_VPP (sin(phi) GRF_y - cos(phi) GRF_x); computed at the CoP, same line.
            torque_z: cross(sub([g.cop_x, 0.0], [self.s.x, self.s.y]), g.grf),
            spring_j: 0.5 * p.k * (p.l0 - l).powi(2),
            sample: g.sample(fp, f_s),
        }
    }

    /// The prosthetic (right) leg of the amputee: the residual leg's spring-damper and the
    /// interface point (Eq. (8)); in stance the measured axial load, redirected into the VPP by
    /// the hip controller (Eq. (10), Eq. (11), Eq. (12)). Returns the leg's contribution and
    /// d^2 l_u / dt^2.
    #[inline]
    fn prosthetic_leg(&self, input: &InterfaceWrench) -> (LegForces, f64) {
        let p = &self.p;
        let s = &self.s;
        let command = self.command;
        // Eq. (8): m_IFP l_u'' = F_int,par - d_u l_u' - k_u (l_u - l_0,u) = F_int,par - F_u
        let f_u = p.du * s.vu + p.ku * (s.lu - p.l0u);
        let spring_j = 0.5 * p.ku * (s.lu - p.l0u).powi(2);
        let LegPhase::Stance { foot_point_x_m: fp } = self.right else {
            // In swing the foot is in the air: no interface force acts on the model.
            let swing = LegForces {
                force: [0.0, 0.0],
                torque_z: 0.0,
                spring_j,
                sample: p.swing_sample(s.lu + p.h_f, &self.swing_angle[Leg::Right as usize]),
            };
            return (swing, -f_u / p.m_ifp);
        };
        let upper_acc = (input.force_parallel_n - f_u) / p.m_ifp;
        // The axial load the foot carries, redirected into the VPP by the hip controller.
        let axial = -input.force_parallel_n;
        let Kinematics { hip, vpp, .. } = self.kin;
        let d = sub(hip, [fp, 0.0]);
        // The command of this state already holds the leg length and Eq. (9)'s CoP.
        let g = p.stance(
            fp,
            hip,
            vpp,
            (d, command.leg_length_m),
            axial,
            Some(command.cop_x_m),
        );
        let e_perp = perp(g.e_up);
        // Eq. (12): F_tau,R = F_int,perp - F_int,par tan(gamma) in the paper's signs; here
        // with F_perp as the force on the model: the total perpendicular force on the
        // trunk is that of the redirected GRF.
        let perp_total = dot(g.grf, e_perp);
        // Eq. (13), Eq. (14): the trunk carries the residual-leg force F_u along the axis
        // (-F_u e_up: a compressed spring pushes the hip up) and the perpendicular force.
        let f_trunk = [
            -f_u * g.e_up[0] + perp_total * e_perp[0],
            -f_u * g.e_up[1] + perp_total * e_perp[1],
        ];
        let stance = LegForces {
            force: f_trunk,
            // Eq. (15): forces at the hip plus the total hip torque tau_h,R (Eq. (10),
            // Eq. (11)).
            torque_z: cross(sub(hip, [s.x, s.y]), f_trunk) + g.hip_torque,
            spring_j,
            sample: g.sample(fp, axial),
        };
        (stance, upper_acc)
    }

    /// Writes the sample of the current state: state, kinematics, the legs, the input and
    /// command of the amputee, energies.
    #[inline]
    fn fill_sample(
        &self,
        input: &InterfaceWrench,
        [left, right]: [LegSample; 2],
        spring_j: f64,
        out: &mut Sample,
    ) {
        let p = &self.p;
        let s = &self.s;
        let nan = f64::NAN;
        let amputee = self.kind == ModelKind::Amputee;
        let kinetic_j = 0.5 * p.m * (s.vx * s.vx + s.vy * s.vy)
            + 0.5 * p.j * s.w * s.w
            + if amputee {
                0.5 * p.m_ifp * s.vu * s.vu
            } else {
                0.0
            };
        *out = Sample {
            tick: self.tick,
            time_s: self.time_s(),
            com_m: [s.x, s.y],
            com_velocity_mps: [s.vx, s.vy],
            pitch_rad: s.phi,
            pitch_rate_radps: s.w,
            hip_m: self.kin.hip,
            vpp_m: self.kin.vpp,
            left,
            right,
            upper_length_m: if amputee { s.lu } else { nan },
            upper_rate_mps: if amputee { s.vu } else { nan },
            interface: if amputee {
                *input
            } else {
                InterfaceWrench::default()
            },
            command: if amputee {
                self.command
            } else {
                InterfaceCommand::default()
            },
            energy: Energy {
                kinetic_j,
                potential_j: p.m * p.g * s.y,
                spring_j,
                damper_dissipated_j: self.dissipated_j,
            },
        };
    }
}
