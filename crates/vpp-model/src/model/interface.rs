//! What a step exchanges with the transfer system (Section 3.1.1): the measured interface
//! wrench, the amputee model's input, and the interface command, the motion of the interface
//! point the transfer system gives the prosthetic foot.

/// The measured interface wrench, the input of the amputee model (Section 3.1.1).
///
/// Components in the leg frame of the right leg: `parallel` along the leg axis pointing from the
/// hip to the foot, `perpendicular` along that axis turned by +90 deg (counter-clockwise, so
/// forward when the leg is vertical). It is the wrench the foot exerts on the interface point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InterfaceWrench {
    /// F_int,par: force along the leg axis (hip -> foot), N. Negative when the foot is loaded.
    pub force_parallel_n: f64,
    /// F_int,perp: force perpendicular to the leg axis, N. It cancels out of Eq. (13), Eq. (14),
    /// Eq. (15), as in the paper: the hip controller adds F_tau,R = F_int,perp - F_int,par
    /// tan(gamma) (Eq. (12)) so that the total perpendicular force is that of the GRF
    /// redirected into the VPP.
    pub force_perpendicular_n: f64,
    /// M_int: moment about z, N m. Logged; like the paper, Eq. (13), Eq. (14),
    /// Eq. (15) do not use it.
    pub moment_n_m: f64,
    /// Whether the foot is in contact with the ground (from the measured force).
    pub contact: bool,
}

/// What the transfer system needs to move the foot: the interface point and the leg axis.
///
/// In swing the leg is held at alpha_0 from the tick after take-off on (the VPP model's
/// instantaneous repositioning, Section 2.2), so the commanded interface point jumps forward at
/// take-off (about 0.4 m in the default twin) while `velocity_mps` is that of the held leg. The
/// transfer system has to bring the foot there within the platform's limits before touch-down;
/// stewart's workspace limiter rate-limits the jump.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InterfaceCommand {
    /// Interface point (ankle) position, m, world frame.
    pub position_m: [f64; 2],
    /// Interface point velocity, m/s.
    pub velocity_mps: [f64; 2],
    /// Unit vector of the leg axis from the hip towards the foot.
    pub axis_down: [f64; 2],
    /// alpha_R: leg-axis angle from the ground (Appendix A convention), rad.
    pub leg_angle_rad: f64,
    /// d alpha_R / dt, rad/s.
    pub leg_angle_rate_radps: f64,
    /// l_u: hip -> interface point distance, m.
    pub upper_length_m: f64,
    /// Hip -> foot point distance along the leg axis, m (in swing: l_u + h_f).
    pub leg_length_m: f64,
    /// Whether the model has the right leg in stance.
    pub stance: bool,
    /// x_FP,R in stance, m.
    pub foot_point_x_m: f64,
    /// x_CoP,R the model prescribes (Eq. (9)), m.
    pub cop_x_m: f64,
}
