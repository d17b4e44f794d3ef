//! Limits by phase: the platform's leg speed and acceleration bounds taken from the foot's
//! phase, switched at the measured contact (the detector's decision, with its hysteresis and
//! debounce) and blended linearly over `blend_time_s` so the command stays smooth.
//!
//! In stance the bounds stay gentle: the commanded interface point carries the 5 g interface
//! mass's response to the sensor noise, and a platform allowed to follow it (15-30 m/s^2 on the
//! default platform) feeds it back through the foot until the force limit trips. In swing, with
//! the foot unloaded, nothing feeds back and the bounds are the platform's full capability: the
//! foot must turn by 0.6-0.75 rad between take-off and touch-down within the model's swing.
//!
//! Absent `[transfer.phase_limits]`, the platform's own limits (`legs.max_speed_mps`,
//! `legs.max_accel_mps2`) hold in both phases, as before.

use serde::{Deserialize, Serialize};
use stewart::{LegLimitsConfig, MotionBounds};
use vpp_model::params::{check, Range};
use vpp_model::ParamError;

/// `[transfer.phase_limits]`: the leg bounds of each phase and the blend between them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseLimitsConfig {
    /// Leg speed bound while the foot is in contact, m/s (at most the swing's).
    pub stance_max_speed_mps: f64,
    /// Leg acceleration bound while the foot is in contact, m/s^2 (at most the swing's).
    pub stance_max_accel_mps2: f64,
    /// Leg speed bound while the foot is out of contact, m/s (at most the platform's
    /// `legs.max_speed_mps`).
    pub swing_max_speed_mps: f64,
    /// Leg acceleration bound while the foot is out of contact, m/s^2 (at most the platform's
    /// `legs.max_accel_mps2`).
    pub swing_max_accel_mps2: f64,
    /// Time over which the bounds go linearly from one phase's to the other's after the
    /// measured contact changed, s (0: at once; at most the model's minimum swing).
    pub blend_time_s: f64,
}

impl PhaseLimitsConfig {
    /// The stance bounds.
    pub fn stance(&self) -> MotionBounds {
        MotionBounds {
            max_speed_mps: self.stance_max_speed_mps,
            max_accel_mps2: self.stance_max_accel_mps2,
        }
    }

    /// The swing bounds.
    pub fn swing(&self) -> MotionBounds {
        MotionBounds {
            max_speed_mps: self.swing_max_speed_mps,
            max_accel_mps2: self.swing_max_accel_mps2,
        }
    }

    /// The checks that need nothing but this section: every value finite and positive, the
    /// stance bounds at most the swing bounds, the blend within [0, 1] s.
    pub fn validate(&self) -> Result<(), ParamError> {
        check(
            "transfer.phase_limits.swing_max_speed_mps",
            self.swing_max_speed_mps,
            Range::positive(100.0, "m/s"),
        )?;
        check(
            "transfer.phase_limits.swing_max_accel_mps2",
            self.swing_max_accel_mps2,
            Range::positive(10_000.0, "m/s^2"),
        )?;
        check(
            "transfer.phase_limits.stance_max_speed_mps",
            self.stance_max_speed_mps,
            Range::positive(self.swing_max_speed_mps, "m/s")
                .note("at most `transfer.phase_limits.swing_max_speed_mps`"),
        )?;
        check(
            "transfer.phase_limits.stance_max_accel_mps2",
            self.stance_max_accel_mps2,
            Range::positive(self.swing_max_accel_mps2, "m/s^2")
                .note("at most `transfer.phase_limits.swing_max_accel_mps2`"),
        )?;
        check(
            "transfer.phase_limits.blend_time_s",
            self.blend_time_s,
            Range::closed(0.0, 1.0, "s"),
        )
    }

    /// The checks against the platform and the model: the swing bounds within the platform's
    /// capability (`legs`), the blend no longer than the model's shortest swing
    /// (`min_swing_time_s`, `model.leg.min_swing_time_s`).
    pub fn validate_with(
        &self,
        legs: &LegLimitsConfig,
        min_swing_time_s: f64,
    ) -> Result<(), ParamError> {
        self.validate()?;
        check(
            "transfer.phase_limits.swing_max_speed_mps",
            self.swing_max_speed_mps,
            Range::positive(legs.max_speed_mps, "m/s").note("the platform's `legs.max_speed_mps`"),
        )?;
        check(
            "transfer.phase_limits.swing_max_accel_mps2",
            self.swing_max_accel_mps2,
            Range::positive(legs.max_accel_mps2, "m/s^2")
                .note("the platform's `legs.max_accel_mps2`"),
        )?;
        check(
            "transfer.phase_limits.blend_time_s",
            self.blend_time_s,
            Range::closed(0.0, min_swing_time_s, "s")
                .note("at most the model's shortest swing, `model.leg.min_swing_time_s`"),
        )
    }
}

/// The phase schedule of a run: which phase the measured contact says, and the bounds of the
/// blend toward that phase's. Allocation-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseSchedule {
    config: PhaseLimitsConfig,
    in_contact: bool,
    /// The bounds in force when the phase last changed.
    from: MotionBounds,
    /// Time since the phase last changed, s.
    elapsed_s: f64,
    current: MotionBounds,
}

impl PhaseSchedule {
    /// Starts in the phase of `in_contact`, with that phase's bounds (no blend).
    pub fn new(config: &PhaseLimitsConfig, in_contact: bool) -> Self {
        let current = if in_contact {
            config.stance()
        } else {
            config.swing()
        };
        Self {
            config: *config,
            in_contact,
            from: current,
            elapsed_s: f64::INFINITY,
            current,
        }
    }

    /// Advances by `dt_s` with the measured contact `in_contact` and returns the bounds of the
    /// next control period. A change of contact starts a blend from the bounds in force.
    pub fn update(&mut self, in_contact: bool, dt_s: f64) -> MotionBounds {
        if in_contact != self.in_contact {
            self.in_contact = in_contact;
            self.from = self.current;
            self.elapsed_s = 0.0;
        }
        self.elapsed_s += dt_s;
        let to = self.target();
        let blend = self.config.blend_time_s;
        let w = if blend > 0.0 {
            (self.elapsed_s / blend).min(1.0)
        } else {
            1.0
        };
        self.current = if w >= 1.0 {
            to
        } else {
            MotionBounds {
                max_speed_mps: self.from.max_speed_mps
                    + w * (to.max_speed_mps - self.from.max_speed_mps),
                max_accel_mps2: self.from.max_accel_mps2
                    + w * (to.max_accel_mps2 - self.from.max_accel_mps2),
            }
        };
        self.current
    }

    /// The bounds of the phase the contact says (the blend's end).
    pub fn target(&self) -> MotionBounds {
        if self.in_contact {
            self.config.stance()
        } else {
            self.config.swing()
        }
    }

    /// The bounds in force.
    pub fn current(&self) -> MotionBounds {
        self.current
    }

    /// True while the measured contact says stance.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// The config.
    pub fn config(&self) -> &PhaseLimitsConfig {
        &self.config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> PhaseLimitsConfig {
        PhaseLimitsConfig {
            stance_max_speed_mps: 0.5,
            stance_max_accel_mps2: 10.0,
            swing_max_speed_mps: 2.0,
            swing_max_accel_mps2: 40.0,
            blend_time_s: 0.01,
        }
    }

    /// Stance bounds in contact, swing bounds out of it, a linear blend of `blend_time_s`
    /// between them after each change, starting from the bounds in force.
    #[test]
    fn schedule_switches_at_the_contact_and_blends() {
        let c = config();
        let dt = 0.001;
        let mut s = PhaseSchedule::new(&c, false);
        assert_eq!(s.current(), c.swing());
        assert_eq!(s.update(false, dt), c.swing());
        // Touch-down: 10 control periods from the swing's bounds to the stance's.
        let mut speeds = Vec::new();
        for _ in 0..12 {
            speeds.push(s.update(true, dt).max_speed_mps);
        }
        for (k, v) in speeds.iter().enumerate().take(9) {
            let w = (k + 1) as f64 * dt / c.blend_time_s;
            assert!((v - (2.0 + w * (0.5 - 2.0))).abs() < 1e-12, "{k}: {v}");
        }
        assert_eq!(s.current(), c.stance());
        assert_eq!(speeds[11], 0.5);
        // Take-off in the middle of nothing special: back to the swing bounds.
        for _ in 0..5 {
            s.update(false, dt);
        }
        let mid = s.current();
        assert!((mid.max_accel_mps2 - 25.0).abs() < 1e-9, "{mid:?}");
        // A touch-down in mid-blend starts from the bounds in force, not from the swing's.
        let next = s.update(true, dt);
        assert!((next.max_accel_mps2 - (25.0 + 0.1 * (10.0 - 25.0))).abs() < 1e-9);
        // No blend: at once.
        let mut s = PhaseSchedule::new(
            &PhaseLimitsConfig {
                blend_time_s: 0.0,
                ..c
            },
            true,
        );
        assert_eq!(s.update(false, dt), c.swing());
    }

    #[test]
    fn every_key_is_range_checked() {
        let c = config();
        c.validate().unwrap();
        let legs = stewart::StewartConfig::default().legs;
        let fast = LegLimitsConfig {
            max_speed_mps: 2.0,
            max_accel_mps2: 40.0,
            ..legs.clone()
        };
        c.validate_with(&fast, 0.25).unwrap();
        // Beyond the platform: the key, the value and the platform's limit named.
        let e = c.validate_with(&legs, 0.25).unwrap_err().to_string();
        assert!(
            e.contains("transfer.phase_limits.swing_max_speed_mps")
                && e.contains("= 2 ")
                && e.contains("(0, 0.5] m/s")
                && e.contains("legs.max_speed_mps"),
            "{e}"
        );
        // A stance bound above the swing bound.
        let bad = PhaseLimitsConfig {
            stance_max_accel_mps2: 50.0,
            ..c
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(
            e.contains("transfer.phase_limits.stance_max_accel_mps2")
                && e.contains("50")
                && e.contains("(0, 40]"),
            "{e}"
        );
        // A blend longer than the model's shortest swing.
        let bad = PhaseLimitsConfig {
            blend_time_s: 0.3,
            ..c
        };
        let e = bad.validate_with(&fast, 0.25).unwrap_err().to_string();
        assert!(
            e.contains("transfer.phase_limits.blend_time_s")
                && e.contains("0.3")
                && e.contains("[0, 0.25] s")
                && e.contains("min_swing_time_s"),
            "{e}"
        );
        for f in [f64::NAN, -1.0, 0.0, f64::INFINITY] {
            for k in 0..5 {
                let mut b = c;
                match k {
                    0 => b.stance_max_speed_mps = f,
                    1 => b.stance_max_accel_mps2 = f,
                    2 => b.swing_max_speed_mps = f,
                    3 => b.swing_max_accel_mps2 = f,
                    _ => b.blend_time_s = if f == 0.0 { 2.0 } else { f },
                }
                let e = b.validate().unwrap_err().to_string();
                assert!(e.contains("transfer.phase_limits."), "{e}");
            }
        }
    }
}
