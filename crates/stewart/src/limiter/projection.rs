//! The QP adapter: the nearest feasible pose to the desired one as the box QP
//! of [`crate::qp`], linearised about the last command and re-linearised about
//! its solution while the linearisation is too coarse, so that an active bound
//! is met to ~1e-10 m and not just respected.
//!
//! ```text
//! minimise   1/2 (x - d)^T W (x - d)          x, d: increments from the last command
//! subject to lo_i <= l_i(x) - l_last,i <= hi_i  (i = 1..6), l(x) linearised
//! ```
//!
//! `x = [dp (m); dtheta (rad)]` is the increment from the last commanded pose
//! (see [`crate::Pose::retract`]), `d` the increment to the desired pose, `W =
//! diag(w_t, w_t, w_t, w_r, w_r, w_r)`, `lo`, `hi` the tick's bounds less
//! `margin_m`. The QP runs in scaled variables `z = x / scale_m` (`scale_m =
//! v_max dT`). `l(x)` is linearised with the exact Jacobian about the last
//! command and re-linearised about the solution if the linearisation error
//! there exceeds a tenth of `margin_m`: normally once, at most
//! [`MAX_RELINEARISATIONS`] times when the active set moved far. The result is
//! checked against the exact bounds with the exact inverse kinematics.

use nalgebra::{Matrix3, Vector3, Vector6};

use super::bounds::{first_violation, Bounds};
use super::hold::{HoldReason, Recent};
use crate::geometry::Geometry;
use crate::kinematics::{Pose, LEGS};
use crate::qp::{BoxQp, QpSetupError, QpSolver};

/// Most re-linearisations per tick (normally one suffices).
const MAX_RELINEARISATIONS: usize = 3;

/// Left Jacobian of SO(3): `exp(theta + eps) = exp(J_l(theta) eps) exp(theta)` to
/// first order (Barfoot, *State Estimation for Robotics*, 2017, Sec. 7.1.5).
fn so3_left_jacobian(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t = theta.norm();
    let k = theta.cross_matrix();
    let k2 = k * k;
    if t < 1e-6 {
        Matrix3::identity() + k * 0.5 + k2 * (1.0 / 6.0)
    } else {
        Matrix3::identity() + k * ((1.0 - t.cos()) / (t * t)) + k2 * ((t - t.sin()) / (t * t * t))
    }
}

/// A projected pose and how it was found.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Projected {
    pub pose: Pose,
    /// The constraints were re-linearised about the first solution.
    pub relinearised: bool,
    /// Total clarabel iterations (none for a QP the active-set step answered).
    pub iterations: u32,
}

/// One tick's problem: what every solve of it shares.
struct Problem<'a> {
    geometry: &'a Geometry,
    recent: &'a Recent<'a>,
    bounds: &'a Bounds,
    /// Linear term of the scaled objective.
    q: Vector6<f64>,
    /// Bounds on the increments less the margin, m (unscaled).
    lo: Vector6<f64>,
    hi: Vector6<f64>,
}

/// The linearised QP's solution `x` with its pose and exact leg lengths.
struct Iterate {
    x: Vector6<f64>,
    pose: Pose,
    lengths_m: [f64; LEGS],
}

/// The limiter's QP: the clarabel solver with the objective's weights and the
/// scaling, built once.
pub(crate) struct Projector {
    qp: BoxQp,
    weights: Vector6<f64>,
    margin_m: f64,
    /// Variable scaling of the QP, m: `x = scale_m z` with `scale_m = v_max dT`.
    scale_m: f64,
}

impl Projector {
    /// Builds the solver; `time_limit_s` infinite for none.
    pub(crate) fn new(
        weights: Vector6<f64>,
        margin_m: f64,
        scale_m: f64,
        max_iterations: u32,
        time_limit_s: f64,
        qp_solver: QpSolver,
    ) -> Result<Self, QpSetupError> {
        Ok(Self {
            qp: BoxQp::new(&weights, max_iterations, time_limit_s, qp_solver)?,
            weights,
            margin_m,
            scale_m,
        })
    }

    pub(crate) fn set_max_iterations(&mut self, max_iterations: u32) {
        self.qp.set_max_iter(max_iterations.max(1));
    }

    /// QP solves since construction, failed ones included.
    pub(crate) fn solves(&self) -> u64 {
        self.qp.solves()
    }

    /// Of those, the ones clarabel ran.
    pub(crate) fn clarabel_solves(&self) -> u64 {
        self.qp.clarabel_solves()
    }

    pub(crate) fn set_qp_solver(&mut self, qp_solver: QpSolver) {
        self.qp.set_qp_solver(qp_solver);
    }

    pub(crate) fn weights(&self) -> &Vector6<f64> {
        &self.weights
    }

    /// The nearest pose to `desired` within `bounds` from the last command
    /// (module docs), or why the limiter has to hold.
    pub(crate) fn project(
        &mut self,
        geometry: &Geometry,
        recent: &Recent,
        desired: &Pose,
        bounds: &Bounds,
    ) -> Result<Projected, HoldReason> {
        let c = self.scale_m;
        let d = recent.last_pose.increment_to(desired);
        let mut lo = Vector6::zeros();
        let mut hi = Vector6::zeros();
        for i in 0..LEGS {
            let b = &bounds[i];
            let (mut a, mut z) = (b.lo_m + self.margin_m, b.hi_m - self.margin_m);
            if a > z {
                let mid = 0.5 * (b.lo_m + b.hi_m);
                a = mid;
                z = mid;
            }
            lo[i] = a;
            hi[i] = z;
        }
        let problem = Problem {
            geometry,
            recent,
            bounds,
            q: -self.weights.component_mul(&d) / c,
            lo,
            hi,
        };
        let g0 = *recent.last_jacobian;
        let sol = self
            .qp
            .solve(&problem.q, &g0, &(lo / c), &(hi / c))
            .map_err(HoldReason::SolverFailed)?;
        let x1 = sol.z * c;
        let pose1 = recent.last_pose.retract(&x1);
        let l1 = geometry.leg_lengths_m(&pose1);
        // Linearisation error of the first solve: the exact increments minus J0 x1.
        // It is second order in the step (~|x|^2 / l, up to ~1e-7 m at full leg
        // speed), so an active bound could be missed by that much; re-linearise
        // unless it is below a tenth of the margin.
        let g0x1 = g0 * x1;
        let last_m = recent.last_lengths_m;
        let lin_err = (0..LEGS).fold(0.0f64, |m, i| m.max((l1[i] - last_m[i] - g0x1[i]).abs()));
        if lin_err <= 0.1 * self.margin_m && first_violation(bounds, last_m, &l1).is_none() {
            return Ok(Projected {
                pose: pose1,
                relinearised: false,
                iterations: sol.iterations,
            });
        }
        let first = Iterate {
            x: x1,
            pose: pose1,
            lengths_m: l1,
        };
        self.relinearise(&problem, first, sol.iterations)
    }

    /// Re-linearises about the latest solution (normally once; up to
    /// [`MAX_RELINEARISATIONS`] times if the active set moved far), then
    /// checks the result against the exact bounds.
    fn relinearise(
        &mut self,
        problem: &Problem,
        first: Iterate,
        first_iterations: u32,
    ) -> Result<Projected, HoldReason> {
        let c = self.scale_m;
        let last_m = problem.recent.last_lengths_m;
        let Iterate {
            mut x,
            pose: mut pose_k,
            lengths_m: mut l_k,
        } = first;
        let mut iterations = first_iterations;
        for _ in 0..MAX_RELINEARISATIONS {
            let Ok(ik) = problem.geometry.inverse_kinematics(&pose_k) else {
                return Err(HoldReason::InverseKinematics);
            };
            let jl = so3_left_jacobian(&Vector3::new(x[3], x[4], x[5]));
            let mut gk = ik.jacobian;
            let rot = ik.jacobian.fixed_view::<6, 3>(0, 3) * jl;
            gk.fixed_view_mut::<6, 3>(0, 3).copy_from(&rot);
            let gkx = gk * x;
            let mut lo_k = Vector6::zeros();
            let mut hi_k = Vector6::zeros();
            for i in 0..LEGS {
                let off = l_k[i] - last_m[i] - gkx[i];
                lo_k[i] = (problem.lo[i] - off) / c;
                hi_k[i] = (problem.hi[i] - off) / c;
            }
            let sol_k = self
                .qp
                .solve(&problem.q, &gk, &lo_k, &hi_k)
                .map_err(HoldReason::SolverFailed)?;
            iterations += sol_k.iterations;
            let x_new = sol_k.z * c;
            let pose_new = problem.recent.last_pose.retract(&x_new);
            let l_new = problem.geometry.leg_lengths_m(&pose_new);
            let gx_new = gk * x_new;
            let lin_err = (0..LEGS).fold(0.0f64, |m, i| {
                let predicted = l_k[i] - last_m[i] + gx_new[i] - gkx[i];
                m.max((l_new[i] - last_m[i] - predicted).abs())
            });
            x = x_new;
            pose_k = pose_new;
            l_k = l_new;
            if lin_err <= 0.1 * self.margin_m
                && first_violation(problem.bounds, last_m, &l_k).is_none()
            {
                break;
            }
        }
        if let Some(leg) = first_violation(problem.bounds, last_m, &l_k) {
            return Err(HoldReason::ExactCheckFailed { leg });
        }
        Ok(Projected {
            pose: pose_k,
            relinearised: true,
            iterations,
        })
    }
}
