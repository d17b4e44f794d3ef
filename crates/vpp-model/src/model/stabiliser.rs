//! The stride-to-stride stabiliser (not in the paper; `[model.stabiliser]`, README, "The
//! stride-to-stride stabiliser"): foot placement from the midstance speed.
//!
//! When the CoM passes over the foot point of a stance leg `j` (its midstance, the same
//! crossing that starts a gait cycle for the left leg), the forward CoM speed there, `v_mid,j`,
//! interpolated linearly between the two ticks around the crossing, sets the other leg's next
//! angle of attack:
//!
//! `alpha_td = alpha_0 + k_v (v_mid,j - v_ref,j)`, limited to `alpha_0 +- max_angle_change`
//!
//! (Raibert's foot placement for speed control, applied to the angle of attack of
//! spring-mass / VPP walkers). A swing leg is held at its angle of attack: the touch-down rule
//! `y_h <= l_0 sin(alpha_td)` and the swing command use it. Eq. (9) keeps alpha_0 as the angle
//! at which the CoP leaves the heel (a property of the foot). With `v_ref` at the speeds of a
//! periodic gait, the gait is unchanged and only its stability is.

use super::state::State;

/// A swing leg's angle of attack with its sine, cosine and cotangent (computed once per change).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SwingAngle {
    /// alpha, rad.
    pub(super) rad: f64,
    pub(super) sin: f64,
    pub(super) cos: f64,
    pub(super) cot: f64,
}

impl SwingAngle {
    pub(super) fn of(rad: f64) -> SwingAngle {
        SwingAngle {
            rad,
            sin: rad.sin(),
            cos: rad.cos(),
            cot: 1.0 / rad.tan(),
        }
    }
}

/// The foot-placement law's parameters, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FootPlacement {
    /// alpha_0, rad.
    pub(super) alpha0_rad: f64,
    /// k_v, rad/(m/s).
    pub(super) gain_rad_per_mps: f64,
    /// v_ref at the midstance of the left and of the right leg, m/s.
    pub(super) reference_mps: [f64; 2],
    /// Largest |alpha_td - alpha_0|, rad.
    pub(super) max_change_rad: f64,
}

impl FootPlacement {
    /// The angle of attack of the leg opposite `stance_leg` after `stance_leg`'s midstance at
    /// forward speed `v_mid_mps`.
    pub(super) fn angle(&self, stance_leg: usize, v_mid_mps: f64) -> SwingAngle {
        let change = self.gain_rad_per_mps * (v_mid_mps - self.reference_mps[stance_leg]);
        SwingAngle::of(self.alpha0_rad + change.clamp(-self.max_change_rad, self.max_change_rad))
    }
}

/// What the midstance detection remembers between steps: per leg `x - x_FP` at the last step's
/// start while in stance, and the forward speed then.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct MidstanceMemory {
    pub(super) last_offset_m: [Option<f64>; 2],
    pub(super) last_vx_mps: f64,
}

impl MidstanceMemory {
    /// Feeds the state at a step's start with the legs' foot points (None in swing); returns,
    /// for the leg whose midstance this is, the forward speed interpolated to the crossing.
    pub(super) fn update(&mut self, s: &State, foot_points: [Option<f64>; 2]) -> [Option<f64>; 2] {
        let mut hits = [None; 2];
        for (leg, fp) in foot_points.iter().enumerate() {
            let d = fp.map(|fp| s.x - fp);
            if let (Some(prev), Some(d)) = (self.last_offset_m[leg], d) {
                if prev < 0.0 && d >= 0.0 {
                    let theta = -prev / (d - prev);
                    hits[leg] = Some(self.last_vx_mps + theta * (s.vx - self.last_vx_mps));
                }
            }
            self.last_offset_m[leg] = d;
        }
        self.last_vx_mps = s.vx;
        hits
    }
}
