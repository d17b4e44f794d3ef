//! Decentralised cascaded leg controller (one per leg), Insam et al. 2021 Sec. 3.2:
//! P position loop -> PI velocity loop, velocity feedforward and optional
//! acceleration feedforward, output saturation at the leg's force limit and
//! back-calculation anti-windup (K. J. Astrom, T. Hagglund, *Advanced PID
//! Control*, ISA 2006, Sec. 3.5).
//!
//! Discrete law at sample time `dT` (forward Euler integral, one update per tick):
//!
//! ```text
//! v_ref = clamp(k_ff_v v_sp + K_p (x_sp - x), -v_max, v_max)   v_max >= |v_sp|
//! e_v   = v_ref - v
//! u     = k_ff_a m a_sp + K_v e_v + I
//! F     = clamp(u, -F_max, F_max)                       (the command)
//! I    += dT (c K_v / T_i e_v + (F - u) / T_t),  |I| <= F_max
//! ```
//!
//! where `c = 0` while the output is saturated and `e_v` pushes further into
//! saturation (conditional integration), else `c = 1`; `(F - u) / T_t` is the
//! back-calculation term (Astrom & Hagglund 2006, Sec. 3.5). Together the
//! integrator keeps roughly the value it had when saturation began (the load it
//! was carrying) instead of running to the limit.
//!
//! with `K_p = 2 pi f_pos` (1/s), `K_v = m 2 pi f_vel` (N s/m) and `m` the
//! effective leg mass ([`crate::Geometry::effective_leg_mass_kg`]).
//!
//! The law splits in two halves so that a caller can couple the legs through a
//! mass matrix (the [`crate::PlatformController`] does, see
//! [`crate::LegControllerConfig`]): [`LegController::demand`] runs the position
//! loop and returns the velocity error `e_v` and the acceleration demand
//! `alpha = k_ff_a a_sp + 2 pi f_vel e_v` (m/s^2); [`LegController::apply`] takes
//! the mixed force `u_mix` (`m alpha` for one leg alone, `(M_q alpha)_i` coupled)
//! and the mixed velocity error `p` (`m e_v`, resp. `(M_q e_v)_i`, kg m/s) and
//! finishes the law with the leg's own integrator:
//!
//! ```text
//! u = u_mix + I,   F = clamp(u, -F_max, F_max)
//! I += dT (c 2 pi f_vel / T_i p + (F - u) / T_t),  |I| <= F_max
//! ```
//!
//! (`c = 0` while saturated with `p` pushing further). With `u_mix = m alpha`,
//! `p = m e_v` this is exactly the law above ([`LegController::update`]).

use crate::config::LegControllerConfig;
use crate::geometry::LegLimits;
use vpp_model::params::{self, ParamError, Range};

/// Position, velocity and acceleration reference of one leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegSetpoint {
    /// Leg length reference, m.
    pub position_m: f64,
    /// Leg speed feedforward, m/s.
    pub velocity_mps: f64,
    /// Leg acceleration feedforward, m/s^2.
    pub acceleration_mps2: f64,
}

/// Measured state of one leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegMeasurement {
    /// Measured leg length, m.
    pub position_m: f64,
    /// Measured leg speed, m/s.
    pub velocity_mps: f64,
}

/// Output of one controller tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegCommand {
    /// Leg force command (drive output), N, within +-max_force_n.
    pub force_n: f64,
    /// The unsaturated command exceeded the force limit.
    pub saturated: bool,
}

/// The outer half of one leg's law ([`LegController::demand`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegDemand {
    /// Velocity error `v_ref - v`, m/s.
    pub velocity_error_mps: f64,
    /// Acceleration demand `k_ff_a a_sp + 2 pi f_vel e_v`, m/s^2.
    pub acceleration_mps2: f64,
}

/// A controller configuration value out of range. Names the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A key is non-finite or out of range (the key in full, `controller.*`; the workspace's
    /// one message: "is not a finite number" or "is out of range", and the valid range).
    #[error(transparent)]
    Invalid(ParamError),
    /// The effective mass is not positive/finite.
    #[error("effective leg mass {mass_kg} kg must be finite and > 0")]
    Mass {
        /// Mass, kg.
        mass_kg: f64,
    },
}

/// Cascaded controller of one leg. Allocation-free; `update` is the 1 kHz call.
#[derive(Debug, Clone, PartialEq)]
pub struct LegController {
    sample_time_s: f64,
    position_gain_per_s: f64,
    velocity_bandwidth_rad_per_s: f64,
    integral_rate_per_s2: f64,
    velocity_gain_n_per_mps: f64,
    anti_windup_gain_per_s: f64,
    velocity_ff_gain: f64,
    acceleration_ff_gain: f64,
    mass_kg: f64,
    max_speed_mps: f64,
    max_force_n: f64,
    integral_n: f64,
}

/// `value` if it is finite and `ok(value)` holds; else the error names the
/// key, the value and the valid `range`.
fn check_with(
    key: &'static str,
    value: f64,
    range: Range,
    ok: impl Fn(f64) -> bool,
) -> Result<f64, ControllerError> {
    params::check_with(&format!("controller.{key}"), value, range, ok)
        .map_err(ControllerError::Invalid)?;
    Ok(value)
}

/// `value` if `range` contains it; else the error names the key, the value and
/// the range.
fn check(key: &'static str, value: f64, range: Range) -> Result<f64, ControllerError> {
    check_with(key, value, range, |v| range.contains(v))
}

impl LegController {
    /// Builds a controller for a leg with `limits` and effective moving mass
    /// `mass_kg`. Refuses non-finite or out-of-range settings, and a velocity
    /// bandwidth too high for the sample time (`2 pi f_vel dT` must be < 0.5).
    pub fn new(
        config: &LegControllerConfig,
        limits: &LegLimits,
        mass_kg: f64,
    ) -> Result<Self, ControllerError> {
        if !(mass_kg.is_finite() && mass_kg > 0.0) {
            return Err(ControllerError::Mass { mass_kg });
        }
        let dt = check(
            "sample_time_s",
            config.sample_time_s,
            Range::open_closed(0.0, 0.1, "s"),
        )?;
        // the check as it always was; the range's end is the same bound solved for f
        let fv = check_with(
            "velocity_bandwidth_hz",
            config.velocity_bandwidth_hz,
            Range::open(0.0, 0.5 / (2.0 * std::f64::consts::PI * dt), "Hz").note("2 pi f dT < 0.5"),
            |v| v > 0.0 && 2.0 * std::f64::consts::PI * v * dt < 0.5,
        )?;
        let fp = check(
            "position_bandwidth_hz",
            config.position_bandwidth_hz,
            Range::open_closed(0.0, fv / 2.0, "Hz")
                .note("at most half of `controller.velocity_bandwidth_hz`"),
        )?;
        let ti = check(
            "velocity_integral_time_s",
            config.velocity_integral_time_s,
            Range::at_least(4.0 * dt, "s").note("4 x `controller.sample_time_s`"),
        )?;
        let tt = check(
            "anti_windup_tracking_time_s",
            config.anti_windup_tracking_time_s,
            Range::at_least(dt, "s").note("1 x `controller.sample_time_s`"),
        )?;
        let gain = Range::closed(0.0, 1.5, "(dimensionless)");
        let kff_v = check(
            "velocity_feedforward_gain",
            config.velocity_feedforward_gain,
            gain,
        )?;
        let kff_a = check(
            "acceleration_feedforward_gain",
            config.acceleration_feedforward_gain,
            gain,
        )?;
        let two_pi = 2.0 * std::f64::consts::PI;
        let kv = mass_kg * two_pi * fv;
        Ok(Self {
            sample_time_s: dt,
            position_gain_per_s: two_pi * fp,
            velocity_bandwidth_rad_per_s: two_pi * fv,
            integral_rate_per_s2: two_pi * fv / ti,
            velocity_gain_n_per_mps: kv,
            anti_windup_gain_per_s: 1.0 / tt,
            velocity_ff_gain: kff_v,
            acceleration_ff_gain: kff_a,
            mass_kg,
            max_speed_mps: limits.max_speed_mps,
            max_force_n: limits.max_force_n,
            integral_n: 0.0,
        })
    }

    /// One control tick: returns the force command for the next `dT`.
    /// Non-finite inputs yield a zero force (and reset nothing else).
    pub fn update(&mut self, setpoint: &LegSetpoint, measured: &LegMeasurement) -> LegCommand {
        match self.demand(setpoint, measured) {
            Some(d) => self.apply(
                self.mass_kg * d.acceleration_mps2,
                self.mass_kg * d.velocity_error_mps,
            ),
            None => LegCommand {
                force_n: 0.0,
                saturated: true,
            },
        }
    }

    /// The outer half of the law (module docs): position loop with velocity
    /// feedforward, speed clamp, velocity error and acceleration demand. `None`
    /// if an input is not finite (command zero force then).
    pub fn demand(&self, setpoint: &LegSetpoint, measured: &LegMeasurement) -> Option<LegDemand> {
        let inputs = [
            setpoint.position_m,
            setpoint.velocity_mps,
            setpoint.acceleration_mps2,
            measured.position_m,
            measured.velocity_mps,
        ];
        if !inputs.iter().all(|v| v.is_finite()) {
            return None;
        }
        // The speed clamp: the leg's speed bound, never below the setpoint's own speed (a leg
        // braking down to a lowered bound, `set_max_speed_mps`).
        let v_max = self.max_speed_mps.max(setpoint.velocity_mps.abs());
        let v_ref = (self.velocity_ff_gain * setpoint.velocity_mps
            + self.position_gain_per_s * (setpoint.position_m - measured.position_m))
            .clamp(-v_max, v_max);
        let e_v = v_ref - measured.velocity_mps;
        Some(LegDemand {
            velocity_error_mps: e_v,
            acceleration_mps2: self.acceleration_ff_gain * setpoint.acceleration_mps2
                + self.velocity_bandwidth_rad_per_s * e_v,
        })
    }

    /// The inner half of the law (module docs): `mixed_force_n` (N) plus this
    /// leg's integrator, clamped to the force limit; the integrator integrates
    /// `mixed_velocity_error_kg_mps` (kg m/s) with anti-windup. A non-finite
    /// input commands zero force and leaves the integrator alone.
    pub fn apply(&mut self, mixed_force_n: f64, mixed_velocity_error_kg_mps: f64) -> LegCommand {
        if !(mixed_force_n.is_finite() && mixed_velocity_error_kg_mps.is_finite()) {
            return LegCommand {
                force_n: 0.0,
                saturated: true,
            };
        }
        let p = mixed_velocity_error_kg_mps;
        let u = mixed_force_n + self.integral_n;
        let force_n = u.clamp(-self.max_force_n, self.max_force_n);
        // Conditional integration: no integral action while the output is
        // saturated and the error pushes further into saturation; plus slow
        // back-calculation towards the saturated output.
        let pushing_further =
            (u > self.max_force_n && p > 0.0) || (u < -self.max_force_n && p < 0.0);
        let integral_term = if pushing_further {
            0.0
        } else {
            self.integral_rate_per_s2 * p
        };
        self.integral_n +=
            self.sample_time_s * (integral_term + self.anti_windup_gain_per_s * (force_n - u));
        self.integral_n = self.integral_n.clamp(-self.max_force_n, self.max_force_n);
        LegCommand {
            force_n,
            saturated: u != force_n,
        }
    }

    /// Sets the speed clamp of the position loop's output, m/s (the phase's speed bound, see
    /// [`crate::MotionBounds`]); the caller keeps it within the leg's limit. A setpoint faster
    /// than it raises the clamp to the setpoint's speed.
    pub fn set_max_speed_mps(&mut self, max_speed_mps: f64) {
        self.max_speed_mps = max_speed_mps;
    }

    /// The speed clamp of the position loop's output, m/s.
    pub fn max_speed_mps(&self) -> f64 {
        self.max_speed_mps
    }

    /// Clears the integrator (e.g. on (re)enable).
    pub fn reset(&mut self) {
        self.integral_n = 0.0;
    }

    /// Present integrator state, N.
    pub fn integral_n(&self) -> f64 {
        self.integral_n
    }

    /// Sample time dT, s.
    pub fn sample_time_s(&self) -> f64 {
        self.sample_time_s
    }

    /// Position loop gain, 1/s.
    pub fn position_gain_per_s(&self) -> f64 {
        self.position_gain_per_s
    }

    /// Velocity loop proportional gain, N s/m.
    pub fn velocity_gain_n_per_mps(&self) -> f64 {
        self.velocity_gain_n_per_mps
    }

    /// Effective (scalar) mass the lone-leg law uses, kg.
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    /// Force limit, N.
    pub fn max_force_n(&self) -> f64 {
        self.max_force_n
    }
}
