//! The state vector and its explicit-Euler update at dT_hat: positions with the old
//! velocities, velocities with the accelerations of the old state.

/// The state vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct State {
    /// CoM position x, y, m.
    pub(super) x: f64,
    pub(super) y: f64,
    /// phi_VPP, rad.
    pub(super) phi: f64,
    /// CoM velocity, m/s.
    pub(super) vx: f64,
    pub(super) vy: f64,
    /// dphi_VPP/dt, rad/s.
    pub(super) w: f64,
    /// l_u, m, and dl_u/dt, m/s (amputee model).
    pub(super) lu: f64,
    pub(super) vu: f64,
}

/// The accelerations of a state, from its forces: Eq. (5), Eq. (6), Eq. (7) for the VPP model,
/// Eq. (13), Eq. (14), Eq. (15) and Eq. (8) for the amputee.
#[derive(Debug, Clone, Copy)]
pub(super) struct Accelerations {
    /// CoM, m/s^2.
    pub(super) com: [f64; 2],
    /// d^2 phi_VPP / dt^2, rad/s^2.
    pub(super) pitch: f64,
    /// d^2 l_u / dt^2 of the interface point, m/s^2 (0 for the VPP model).
    pub(super) upper: f64,
}

impl State {
    pub(super) fn is_finite(&self) -> bool {
        [
            self.x, self.y, self.phi, self.vx, self.vy, self.w, self.lu, self.vu,
        ]
        .iter()
        .all(|v| v.is_finite())
    }

    /// One explicit Euler step of `dt`: positions with the old velocities, velocities with the
    /// old accelerations.
    #[inline]
    pub(super) fn euler(&self, acc: &Accelerations, dt: f64) -> State {
        let s = self;
        State {
            x: s.x + dt * s.vx,
            y: s.y + dt * s.vy,
            phi: s.phi + dt * s.w,
            vx: s.vx + dt * acc.com[0],
            vy: s.vy + dt * acc.com[1],
            w: s.w + dt * acc.pitch,
            lu: s.lu + dt * s.vu,
            vu: s.vu + dt * acc.upper,
        }
    }
}
