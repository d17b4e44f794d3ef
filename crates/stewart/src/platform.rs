//! The full 1 kHz control tick: QP workspace limiter -> six leg controllers,
//! their acceleration demands coupled through the leg-space mass matrix.
//!
//! Per tick: the limiter's command gives each leg its setpoint (length, speed
//! and acceleration feedforward); each [`LegController::demand`] runs its
//! position loop and returns its velocity error `e_v` and acceleration demand
//! `alpha`; the mixed forces are
//!
//! ```text
//! u_mix = M_q alpha,   p = M_q e_v,   M_q = J^-T M_x J^-1 + m_leg I
//! ```
//!
//! at the commanded pose ([`Geometry::leg_space_mass_matrix`]); each
//! [`LegController::apply`] adds its own integrator (force units, it carries
//! the static load), clamps to the leg's force limit and freezes its integrator
//! while saturated (anti-windup per leg). Why this deviates from the paper's
//! purely decentralised loops: [`crate::LegControllerConfig`]. Should `M_q` not
//! be available (singular Jacobian, not seen inside the workspace), the tick
//! falls back to the decentralised law with the scalar effective leg mass.

use crate::config::StewartConfig;
use crate::controller::{ControllerError, LegCommand, LegController, LegMeasurement, LegSetpoint};
use crate::geometry::{Geometry, GeometryError, LEGS};
use crate::kinematics::Pose;
use crate::limiter::{LimiterError, LimiterOutput, MotionBounds, WorkspaceLimiter};
use nalgebra::Vector6;

/// Error building a [`PlatformController`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlatformError {
    /// Invalid geometry / leg limits.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// Invalid controller settings.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// Invalid limiter settings or initial pose.
    #[error(transparent)]
    Limiter(#[from] LimiterError),
}

/// Output of one platform tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatformTick {
    /// The limiter's (feasible) command and what it did.
    pub limited: LimiterOutput,
    /// Force command of each leg, N.
    pub leg_commands: [LegCommand; LEGS],
    /// The setpoints fed to the leg controllers (the limiter's leg lengths,
    /// speeds and accelerations, the latter two clamped to the leg limits).
    pub leg_setpoints: [LegSetpoint; LEGS],
    /// The velocity loop's mass matrix was not available this tick and the legs
    /// ran decentralised with the scalar effective mass.
    pub decentralised_fallback: bool,
    /// The speed and acceleration bounds in force this tick
    /// ([`PlatformController::set_motion_bounds`]).
    pub motion: MotionBounds,
}

/// Limiter plus six leg controllers (paper Sec. 3.2), coupled through the
/// leg-space mass matrix (module docs).
#[derive(Debug)]
pub struct PlatformController {
    geometry: Geometry,
    limiter: WorkspaceLimiter,
    legs: [LegController; LEGS],
}

impl PlatformController {
    /// Validates `config` and builds everything, at rest at `initial_pose`.
    pub fn new(config: &StewartConfig, initial_pose: &Pose) -> Result<Self, PlatformError> {
        let geometry = Geometry::new(&config.geometry, &config.legs)?;
        let leg = LegController::new(
            &config.controller,
            &geometry.limits,
            geometry.effective_leg_mass_kg(),
        )?;
        let limiter = WorkspaceLimiter::new(
            &geometry,
            &config.limiter,
            config.controller.sample_time_s,
            initial_pose,
        )?;
        Ok(Self {
            geometry,
            limiter,
            legs: [
                leg.clone(),
                leg.clone(),
                leg.clone(),
                leg.clone(),
                leg.clone(),
                leg,
            ],
        })
    }

    /// One tick: limit `desired`, then run each leg's cascaded controller against
    /// the measured leg states (length, m; speed, m/s). Returns the force commands.
    ///
    /// The setpoints are the limiter's leg lengths with its first and second
    /// differences as velocity and acceleration feedforward. These are within
    /// `max_speed_mps` / `max_accel_mps2` for every feasible command, including a
    /// hold, which brakes at the acceleration limit; they are clamped to those
    /// limits anyway, so not even a reported infeasible fallback
    /// ([`LimiterOutput::limit_violation_m`] > 0) feeds forward more.
    pub fn tick(&mut self, desired: &Pose, measured: &[LegMeasurement; LEGS]) -> PlatformTick {
        let limited = self.limiter.limit(desired);
        let v_max = self.geometry.limits.max_speed_mps;
        let a_max = self.geometry.limits.max_accel_mps2;
        let leg_setpoints: [LegSetpoint; LEGS] = std::array::from_fn(|i| LegSetpoint {
            position_m: limited.leg_lengths_m[i],
            velocity_mps: limited.leg_speeds_mps[i].clamp(-v_max, v_max),
            acceleration_mps2: limited.leg_accels_mps2[i].clamp(-a_max, a_max),
        });
        let mut leg_commands = [LegCommand::default(); LEGS];
        let m_q = self
            .geometry
            .leg_space_mass_matrix(&limited.pose, self.limiter.last_jacobian());
        let mut alpha = Vector6::zeros();
        let mut e_v = Vector6::zeros();
        let mut valid = [false; LEGS];
        for i in 0..LEGS {
            if let Some(d) = self.legs[i].demand(&leg_setpoints[i], &measured[i]) {
                alpha[i] = d.acceleration_mps2;
                e_v[i] = d.velocity_error_mps;
                valid[i] = true;
            }
        }
        let all_valid = valid.iter().all(|v| *v);
        let (u_mix, p) = match m_q {
            Some(m_q) if all_valid => (m_q * alpha, m_q * e_v),
            _ => {
                let m: Vector6<f64> = Vector6::from_fn(|i, _| self.legs[i].mass_kg());
                (m.component_mul(&alpha), m.component_mul(&e_v))
            }
        };
        for i in 0..LEGS {
            leg_commands[i] = if valid[i] {
                self.legs[i].apply(u_mix[i], p[i])
            } else {
                LegCommand {
                    force_n: 0.0,
                    saturated: true,
                }
            };
        }
        PlatformTick {
            limited,
            leg_commands,
            leg_setpoints,
            decentralised_fallback: m_q.is_none() || !all_valid,
            motion: self.limiter.motion_bounds(),
        }
    }

    /// Sets the speed and acceleration bounds of the next ticks: the limiter's, and the leg
    /// loops' speed clamp ([`MotionBounds`]; at most the platform's capability, else refused
    /// and the present ones kept). Allocation-free.
    pub fn set_motion_bounds(&mut self, bounds: MotionBounds) -> Result<(), LimiterError> {
        self.limiter.set_motion_bounds(bounds)?;
        for leg in &mut self.legs {
            leg.set_max_speed_mps(bounds.max_speed_mps);
        }
        Ok(())
    }

    /// The speed and acceleration bounds in force.
    pub fn motion_bounds(&self) -> MotionBounds {
        self.limiter.motion_bounds()
    }

    /// The validated geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The limiter (e.g. to inspect its last output or solve count).
    pub fn limiter(&self) -> &WorkspaceLimiter {
        &self.limiter
    }

    /// The limiter (e.g. to inspect or force a failing solve).
    pub fn limiter_mut(&mut self) -> &mut WorkspaceLimiter {
        &mut self.limiter
    }

    /// The leg controllers.
    pub fn leg_controllers(&self) -> &[LegController; LEGS] {
        &self.legs
    }
}
