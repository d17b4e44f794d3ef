//! Inverse kinematics, Jacobian, statics and forward kinematics of the 6-6
//! hexapod: the pure geometry of six legs between two sets of anchors, with no
//! knowledge of configs or limits ([`crate::Geometry`] builds on it, not the
//! other way round).
//!
//! References: J.-P. Merlet, *Parallel Robots*, 2nd ed., Springer 2006 (ch. 3
//! inverse kinematics, ch. 4 Newton forward kinematics, ch. 5 Jacobian and
//! statics); B. Dasgupta, T. S. Mruthyunjaya, "The Stewart platform manipulator:
//! a review", Mech. Mach. Theory 35 (2000).
//!
//! Conventions (all vectors in the base frame):
//! * a [`Twist`] is `[v; w]`: `v` the velocity of the top-plate frame origin, m/s,
//!   `w` the angular velocity, rad/s;
//! * a [`Wrench`] is `[f; m]`: force, N, and moment about the top-plate frame
//!   origin, N m, exerted *by the legs on the top plate*;
//! * leg `i` has length `l_i = |p + R a_i - b_i|` and unit vector `u_i` pointing
//!   from the base joint to the top joint; a positive leg force pushes (extends);
//! * Jacobian row `i` is `[u_i^T, (R a_i x u_i)^T]`, so `l_dot = J twist` and the
//!   legs' wrench is `J^T f` (hence `f = J^-T wrench` and virtual work
//!   `wrench . twist = f . l_dot`).

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Number of legs.
pub const LEGS: usize = 6;

/// Platform twist `[v (m/s); w (rad/s)]` in the base frame.
pub type Twist = Vector6<f64>;
/// Wrench `[force (N); moment about the top-plate origin (N m)]` in the base frame.
pub type Wrench = Vector6<f64>;

/// Above this 2-norm condition number the Jacobian is treated as singular.
pub const MAX_CONDITION_NUMBER: f64 = 1e6;

/// Pose of the top-plate frame in the base frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position of the top-plate frame origin in the base frame, m.
    pub translation_m: Vector3<f64>,
    /// Orientation of the top-plate frame relative to the base frame.
    pub rotation: UnitQuaternion<f64>,
}

impl Pose {
    /// A pose from a translation (m) and a rotation.
    pub fn new(translation_m: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        Self {
            translation_m,
            rotation,
        }
    }

    /// A pure translation, m.
    pub fn from_translation_m(translation_m: Vector3<f64>) -> Self {
        Self::new(translation_m, UnitQuaternion::identity())
    }

    /// The pose moved by an increment `delta = [dp (m); dtheta (rad)]` in base-frame
    /// coordinates: `p + dp`, `exp(dtheta) R` (rotation vector applied on the left,
    /// i.e. about base-frame axes). For small `delta` this is `pose + twist dt`.
    pub fn retract(&self, delta: &Vector6<f64>) -> Self {
        let dp = Vector3::new(delta[0], delta[1], delta[2]);
        let dth = Vector3::new(delta[3], delta[4], delta[5]);
        Self::new(
            self.translation_m + dp,
            UnitQuaternion::from_scaled_axis(dth) * self.rotation,
        )
    }

    /// The increment `delta` with `self.retract(&delta) == *other` (rotation part
    /// is the rotation vector of `R_other R_self^T`, angle in [0, pi]).
    pub fn increment_to(&self, other: &Pose) -> Vector6<f64> {
        let dp = other.translation_m - self.translation_m;
        let dth = (other.rotation * self.rotation.inverse()).scaled_axis();
        Vector6::new(dp.x, dp.y, dp.z, dth.x, dth.y, dth.z)
    }

    /// Position difference (m) and rotation angle (rad) between two poses.
    pub fn distance_to(&self, other: &Pose) -> (f64, f64) {
        (
            (other.translation_m - self.translation_m).norm(),
            self.rotation.angle_to(&other.rotation),
        )
    }

    /// True if all components are finite.
    pub fn is_finite(&self) -> bool {
        self.translation_m.iter().all(|v| v.is_finite())
            && self.rotation.coords.iter().all(|v| v.is_finite())
    }

    /// As a nalgebra isometry (for simulators).
    pub fn to_isometry(&self) -> nalgebra::Isometry3<f64> {
        nalgebra::Isometry3::from_parts(self.translation_m.into(), self.rotation)
    }

    /// From a nalgebra isometry.
    pub fn from_isometry(iso: &nalgebra::Isometry3<f64>) -> Self {
        Self::new(iso.translation.vector, iso.rotation)
    }
}

/// Result of the inverse kinematics at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegKinematics {
    /// Leg lengths (joint centre to joint centre), m.
    pub lengths_m: [f64; LEGS],
    /// Unit vectors along the legs, base joint to top joint, base frame.
    pub unit_vectors: [Vector3<f64>; LEGS],
    /// Top anchors in the base frame: `p + R a_i`, m.
    pub top_anchors_in_base_m: [Vector3<f64>; LEGS],
    /// 6x6 Jacobian: leg rates (m/s) = `jacobian * twist`.
    pub jacobian: Matrix6<f64>,
}

/// Inverse kinematics failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InverseKinematicsError {
    /// The pose contains NaN or infinity.
    #[error("pose is not finite")]
    NonFinitePose,
    /// A leg has (almost) zero length, so its direction is undefined.
    #[error("leg {leg} has zero length ({length_m} m)")]
    ZeroLengthLeg {
        /// Leg index.
        leg: usize,
        /// Its length, m.
        length_m: f64,
    },
}

/// The Jacobian is singular (statics cannot be solved).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("the Jacobian is singular (condition number {condition_number:e})")]
pub struct SingularJacobian {
    /// 2-norm condition number (may be infinite).
    pub condition_number: f64,
}

impl LegKinematics {
    /// Leg rates for a platform twist, m/s: `J twist`.
    pub fn leg_rates_mps(&self, twist: &Twist) -> [f64; LEGS] {
        (self.jacobian * twist).into()
    }

    /// Wrench exerted on the top plate by leg forces `f` (N): `J^T f`.
    pub fn wrench_from_leg_forces(&self, leg_forces_n: &[f64; LEGS]) -> Wrench {
        self.jacobian.transpose() * Vector6::from_column_slice(leg_forces_n)
    }

    /// Leg forces (N) that produce `wrench` on the top plate: `f = J^-T wrench`.
    pub fn leg_forces_n(&self, wrench: &Wrench) -> Result<[f64; LEGS], SingularJacobian> {
        if let Some(cond) = singular_condition_number(&self.jacobian) {
            return Err(SingularJacobian {
                condition_number: cond,
            });
        }
        self.jacobian
            .transpose()
            .lu()
            .solve(wrench)
            .map(Into::into)
            .ok_or(SingularJacobian {
                condition_number: f64::INFINITY,
            })
    }

    /// Twist (rad/s, m/s) that produces the given leg rates (m/s): `J^-1 l_dot`.
    pub fn twist_from_leg_rates(
        &self,
        leg_rates_mps: &[f64; LEGS],
    ) -> Result<Twist, SingularJacobian> {
        self.jacobian
            .lu()
            .solve(&Vector6::from_column_slice(leg_rates_mps))
            .ok_or(SingularJacobian {
                condition_number: f64::INFINITY,
            })
    }
}

/// The 2-norm condition number of `m` if it is at or above [`MAX_CONDITION_NUMBER`] (the
/// matrix is treated as singular), `None` if it is below: [`condition_number`]'s verdict,
/// reached first through the bound `cond_2(m) <= ||m||_F ||m^-1||_F` (an LU inverse, about a
/// tenth of the SVD's cost), which settles every pose the platform reaches; only when the bound
/// is not below the limit (or `m` has no inverse) does the SVD give the exact figure. The
/// verdict is the SVD's up to rounding in the inverse, relative `cond eps` (1e-10 at the limit).
/// Allocation-free.
pub fn singular_condition_number(m: &Matrix6<f64>) -> Option<f64> {
    if let Some(inverse) = m.try_inverse() {
        if m.norm() * inverse.norm() < MAX_CONDITION_NUMBER {
            return None;
        }
    }
    let cond = condition_number(m);
    (!(cond < MAX_CONDITION_NUMBER)).then_some(cond)
}

/// 2-norm condition number of a 6x6 matrix (stack-allocated SVD).
pub fn condition_number(m: &Matrix6<f64>) -> f64 {
    let sv = m.singular_values();
    let max = sv.max();
    let min = sv.min();
    if min > 0.0 {
        max / min
    } else {
        f64::INFINITY
    }
}

/// Settings of the Newton forward kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkSettings {
    /// Maximum Newton iterations.
    pub max_iterations: u32,
    /// Convergence: every leg-length residual below this, m.
    pub tolerance_m: f64,
    /// Largest translation step per iteration, m (damping far from the solution).
    pub max_step_m: f64,
    /// Largest rotation step per iteration, rad.
    pub max_step_rad: f64,
}

impl Default for FkSettings {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            tolerance_m: 1e-12,
            max_step_m: 0.1,
            max_step_rad: 0.3,
        }
    }
}

/// A converged forward-kinematics solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkSolution {
    /// The pose whose leg lengths match the input.
    pub pose: Pose,
    /// Newton iterations used.
    pub iterations: u32,
    /// Largest leg-length residual at `pose`, m.
    pub residual_m: f64,
    /// The Jacobian at `pose` (its condition number is below [`MAX_CONDITION_NUMBER`]).
    pub jacobian: Matrix6<f64>,
}

impl FkSolution {
    /// The 2-norm condition number of the Jacobian at `pose` (an SVD: computed on asking,
    /// not in every solve).
    pub fn condition_number(&self) -> f64 {
        condition_number(&self.jacobian)
    }
}

/// Forward kinematics failure. No pose is returned on failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ForwardKinematicsError {
    /// A leg length or the initial guess is not finite or not positive.
    #[error("invalid input: {what}")]
    InvalidInput {
        /// What is wrong.
        what: &'static str,
    },
    /// Newton did not reach the tolerance.
    #[error("forward kinematics did not converge after {iterations} iterations (residual {residual_m:e} m)")]
    NotConverged {
        /// Iterations used.
        iterations: u32,
        /// Largest leg-length residual at the last iterate, m.
        residual_m: f64,
    },
    /// The Jacobian is (near-)singular along the way or at the solution.
    #[error("singular pose (condition number {condition_number:e})")]
    Singular {
        /// Condition number of the Jacobian.
        condition_number: f64,
    },
    /// Converged to a pose with the top plate at or below the base plane (the
    /// mirrored assembly mode), which the machine cannot reach.
    #[error("converged to the mirrored assembly mode (z = {z_m} m)")]
    WrongAssemblyMode {
        /// Height of the top-plate origin, m.
        z_m: f64,
    },
}

/// The joint centres the kinematics works on: leg `i` runs from `base_m[i]`
/// (base frame) to `top_m[i]` (top-plate frame). [`crate::Geometry`] lends its
/// validated anchors ([`crate::Geometry::inverse_kinematics`] and friends are
/// these functions).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Anchors<'a> {
    /// Base joint centres in the base frame, m.
    pub base_m: &'a [Vector3<f64>; LEGS],
    /// Top joint centres in the top-plate frame, m.
    pub top_m: &'a [Vector3<f64>; LEGS],
}

impl Anchors<'_> {
    /// Leg lengths at `pose`, m (no Jacobian; the cheapest form of the IK).
    pub fn leg_lengths_m(&self, pose: &Pose) -> [f64; LEGS] {
        let r = pose.rotation.to_rotation_matrix();
        let mut out = [0.0; LEGS];
        for (i, o) in out.iter_mut().enumerate() {
            *o = (pose.translation_m + r * self.top_m[i] - self.base_m[i]).norm();
        }
        out
    }

    /// Inverse kinematics: leg lengths, unit vectors and the Jacobian at `pose`.
    pub fn inverse(&self, pose: &Pose) -> Result<LegKinematics, InverseKinematicsError> {
        if !pose.is_finite() {
            return Err(InverseKinematicsError::NonFinitePose);
        }
        let r: Matrix3<f64> = pose.rotation.to_rotation_matrix().into_inner();
        let mut out = LegKinematics {
            lengths_m: [0.0; LEGS],
            unit_vectors: [Vector3::zeros(); LEGS],
            top_anchors_in_base_m: [Vector3::zeros(); LEGS],
            jacobian: Matrix6::zeros(),
        };
        for i in 0..LEGS {
            let ra = r * self.top_m[i];
            let s = pose.translation_m + ra - self.base_m[i];
            let l = s.norm();
            if !(l > 1e-9) {
                return Err(InverseKinematicsError::ZeroLengthLeg {
                    leg: i,
                    length_m: l,
                });
            }
            let u = s / l;
            let m = ra.cross(&u);
            out.lengths_m[i] = l;
            out.unit_vectors[i] = u;
            out.top_anchors_in_base_m[i] = pose.translation_m + ra;
            for c in 0..3 {
                out.jacobian[(i, c)] = u[c];
                out.jacobian[(i, c + 3)] = m[c];
            }
        }
        Ok(out)
    }

    /// Forward kinematics by Newton iteration from `initial_guess`
    /// ([`crate::Geometry::forward_kinematics`]).
    pub fn forward(
        &self,
        lengths_m: &[f64; LEGS],
        guess: &Pose,
        settings: &FkSettings,
    ) -> Result<FkSolution, ForwardKinematicsError> {
        if !lengths_m.iter().all(|l| l.is_finite() && *l > 0.0) {
            return Err(ForwardKinematicsError::InvalidInput {
                what: "leg lengths must be finite and > 0",
            });
        }
        if !guess.is_finite() {
            return Err(ForwardKinematicsError::InvalidInput {
                what: "initial guess is not finite",
            });
        }
        let mut pose = *guess;
        let mut residual_m = f64::INFINITY;
        for it in 0..=settings.max_iterations {
            let ik = self
                .inverse(&pose)
                .map_err(|_| ForwardKinematicsError::Singular {
                    condition_number: f64::INFINITY,
                })?;
            let mut res = Vector6::zeros();
            for i in 0..LEGS {
                res[i] = lengths_m[i] - ik.lengths_m[i];
            }
            residual_m = res.amax();
            if residual_m <= settings.tolerance_m {
                if let Some(condition_number) = singular_condition_number(&ik.jacobian) {
                    return Err(ForwardKinematicsError::Singular { condition_number });
                }
                if pose.translation_m.z <= 0.0 {
                    return Err(ForwardKinematicsError::WrongAssemblyMode {
                        z_m: pose.translation_m.z,
                    });
                }
                return Ok(FkSolution {
                    pose,
                    iterations: it,
                    residual_m,
                    jacobian: ik.jacobian,
                });
            }
            if it == settings.max_iterations {
                break;
            }
            let Some(mut dx) = ik.jacobian.lu().solve(&res) else {
                return Err(ForwardKinematicsError::Singular {
                    condition_number: f64::INFINITY,
                });
            };
            if !dx.iter().all(|v| v.is_finite()) {
                return Err(ForwardKinematicsError::Singular {
                    condition_number: f64::INFINITY,
                });
            }
            let dp = dx.fixed_rows::<3>(0).norm();
            let dr = dx.fixed_rows::<3>(3).norm();
            let scale = 1f64
                .min(settings.max_step_m / dp.max(f64::MIN_POSITIVE))
                .min(settings.max_step_rad / dr.max(f64::MIN_POSITIVE));
            dx *= scale;
            pose = pose.retract(&dx);
        }
        Err(ForwardKinematicsError::NotConverged {
            iterations: settings.max_iterations,
            residual_m,
        })
    }
}
