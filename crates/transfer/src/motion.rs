//! The platform's moves outside the walking and the shapes they share: a time-optimal
//! rest-to-rest move of a leg ([`RestToRest`], the swing plan's and the approach's), the
//! minimum-jerk blend, and the park at the neutral pose ([`park`]).

use stewart::Pose;
use stewart::LEGS;

use crate::bench::{Bench, SensorFrame};
use crate::platform_loop::PlatformLoop;

/// A time-optimal rest-to-rest move of one leg over `distance_m`: accelerate at `accel_mps2`,
/// coast at `speed_mps` (if the distance allows reaching it), brake at `accel_mps2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestToRest {
    /// Distance to travel, m (>= 0).
    pub distance_m: f64,
    /// Speed limit, m/s (> 0).
    pub speed_mps: f64,
    /// Acceleration limit, m/s^2 (> 0).
    pub accel_mps2: f64,
}

impl RestToRest {
    /// Duration of the acceleration (and of the braking) phase, s.
    fn accel_time_s(&self) -> f64 {
        (self.speed_mps / self.accel_mps2).min((self.distance_m / self.accel_mps2).sqrt())
    }

    /// The move's duration, s: `d / v + v / a` when the speed limit is reached
    /// (`d >= v^2 / a`), else `2 sqrt(d / a)`.
    pub fn duration_s(&self) -> f64 {
        let d = self.distance_m.max(0.0);
        let (v, a) = (self.speed_mps, self.accel_mps2);
        if d >= v * v / a {
            d / v + v / a
        } else {
            2.0 * (d / a).sqrt()
        }
    }

    /// The fraction of the distance covered `t_s` after the start, in [0, 1].
    pub fn fraction(&self, t_s: f64) -> f64 {
        let d = self.distance_m;
        let total = self.duration_s();
        if d <= 0.0 || total <= 0.0 {
            return 1.0;
        }
        let t = t_s.clamp(0.0, total);
        let a = self.accel_mps2;
        let ta = self.accel_time_s();
        let s = if t < ta {
            0.5 * a * t * t
        } else if t <= total - ta {
            0.5 * a * ta * ta + a * ta * (t - ta)
        } else {
            d - 0.5 * a * (total - t) * (total - t)
        };
        (s / d).clamp(0.0, 1.0)
    }

    /// The same move `margin` times slower (speed `/ margin`, acceleration `/ margin^2`).
    pub fn slowed(self, margin: f64) -> Self {
        Self {
            speed_mps: self.speed_mps / margin,
            accel_mps2: self.accel_mps2 / (margin * margin),
            ..self
        }
    }
}

pub(crate) fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// Drives the platform to `park_pose` (through the limiter, so within its limits) until every
/// leg is within `safety.park_tolerance_m` of its park length, slower than 1 mm/s, and the foot
/// `unloaded`; or until `safety.park_timeout_s`. The bench tick it parked at, `None` if it did
/// not (timeout or a bench fault). The HiL loop parks with it after every run; a bench process
/// whose transfer process died parks with it on its own.
pub fn park<B: Bench>(
    platform: &mut PlatformLoop<B>,
    park_pose: &Pose,
    safety: &crate::supervisor::SafetyConfig,
    mut unloaded: impl FnMut(&SensorFrame) -> bool,
) -> Option<u64> {
    let dt = platform.bench().base_tick_s();
    let park_lengths = platform.controller().geometry().leg_lengths_m(park_pose);
    let timeout = (safety.park_timeout_s / dt).round() as u64;
    for _ in 0..timeout {
        if platform.step(|| *park_pose).is_err() {
            return None;
        }
        let frame = platform.frame();
        let free = unloaded(&frame);
        let at_rest = (0..LEGS).all(|i| {
            (frame.leg_length_m[i] - park_lengths[i]).abs() <= safety.park_tolerance_m
                && frame.leg_speed_mps[i].abs() <= 1e-3
        });
        if at_rest && free {
            return Some(platform.tick());
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::{min_jerk, RestToRest};

    #[test]
    fn rest_to_rest_moves() {
        // Speed limit reached: d = 0.18 m at 0.5 m/s, 10 m/s^2: 0.05 s up, 0.31 s coasting,
        // 0.05 s down.
        let m = RestToRest {
            distance_m: 0.18,
            speed_mps: 0.5,
            accel_mps2: 10.0,
        };
        assert!((m.duration_s() - 0.41).abs() < 1e-12);
        assert_eq!(m.fraction(0.0), 0.0);
        assert!((m.fraction(0.05) - 0.0125 / 0.18).abs() < 1e-12);
        assert!((m.fraction(0.205) - 0.5).abs() < 1e-12);
        assert!((m.fraction(0.41) - 1.0).abs() < 1e-12);
        assert_eq!(m.fraction(1.0), 1.0);
        // Not reached: 2 sqrt(d / a), the speed peaks at sqrt(d a) < v.
        let m = RestToRest {
            distance_m: 0.01,
            speed_mps: 0.5,
            accel_mps2: 10.0,
        };
        assert!((m.duration_s() - 2.0 * 0.001_f64.sqrt()).abs() < 1e-12);
        assert!((m.fraction(0.001_f64.sqrt()) - 0.5).abs() < 1e-12);
        // Slowed by 2: twice the time, the same path.
        let s = m.slowed(2.0);
        assert!((s.duration_s() - 2.0 * m.duration_s()).abs() < 1e-12);
        assert!((s.fraction(0.02) - m.fraction(0.01)).abs() < 1e-12);
        // The fraction never decreases, and the speed never exceeds the limit.
        let m = RestToRest {
            distance_m: 0.18,
            speed_mps: 0.5,
            accel_mps2: 10.0,
        };
        let dt = 1e-4;
        let mut last = 0.0;
        for k in 1..=4200 {
            let f = m.fraction(k as f64 * dt);
            assert!(f >= last);
            assert!((f - last) * 0.18 / dt <= 0.5 + 1e-9);
            last = f;
        }
        // Nothing to move: already there.
        let z = RestToRest {
            distance_m: 0.0,
            ..m
        };
        assert_eq!(z.duration_s(), 0.0);
        assert_eq!(z.fraction(0.0), 1.0);
    }

    #[test]
    fn min_jerk_profile() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert_eq!(min_jerk(1.0), 1.0);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-15);
        assert_eq!(min_jerk(2.0), 1.0);
    }
}
