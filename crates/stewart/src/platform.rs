//! The full 1 kHz control tick: QP workspace limiter -> six leg controllers.

use crate::config::StewartConfig;
use crate::controller::{ControllerError, LegCommand, LegController, LegMeasurement, LegSetpoint};
use crate::geometry::{Geometry, GeometryError, LEGS};
use crate::kinematics::Pose;
use crate::limiter::{LimiterError, LimiterOutput, WorkspaceLimiter};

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
}

/// Limiter plus six decentralised leg controllers (paper Sec. 3.2).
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
        let mut leg_commands = [LegCommand::default(); LEGS];
        for i in 0..LEGS {
            let sp = LegSetpoint {
                position_m: limited.leg_lengths_m[i],
                velocity_mps: limited.leg_speeds_mps[i].clamp(-v_max, v_max),
                acceleration_mps2: limited.leg_accels_mps2[i].clamp(-a_max, a_max),
            };
            leg_commands[i] = self.legs[i].update(&sp, &measured[i]);
        }
        PlatformTick {
            limited,
            leg_commands,
        }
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
