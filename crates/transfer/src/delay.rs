//! Delay compensation: the desired foot pose extrapolated over the transfer system's delay by a
//! polynomial through the last commands (order 0-3; `none` passes the command on).
//!
//! With commands `p_0` (now), `p_1`, ... `p_n` one control period `h` apart, the Lagrange
//! polynomial through them evaluated at `t = +delay` gives
//! `p(delay) = sum_j p_j prod_{m != j} (s + m) / (m - j)` with `s = delay / h`. History is
//! cleared when the command jumps (a gait event), so the extrapolation never spans one.

use serde::{Deserialize, Serialize};

use crate::frames::SagittalPose;

/// Delay compensation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum DelayConfig {
    /// No compensation.
    None,
    /// Polynomial extrapolation over a fixed delay.
    Polynomial {
        /// Polynomial order, 0..=3 (0: hold the latest command).
        order: usize,
        /// Delay to compensate, s (0..=0.05).
        delay_s: f64,
    },
    /// Polynomial extrapolation over the delay measured while the platform moves to the start
    /// pose ([`estimate_delay_ticks`]: the lag that best aligns the measured foot position
    /// with the commanded one).
    Estimated {
        /// Polynomial order, 0..=3.
        order: usize,
    },
}

/// The lag, in samples (0..=`max_lag`), that best aligns `actual` with `command` delayed:
/// `argmin_j sum_k |actual[k] - command[k - j]|^2` over the samples both cover. Both series
/// are sampled alike (e.g. every base tick); the first of equally good lags wins.
pub fn estimate_delay_ticks(command: &[[f64; 2]], actual: &[[f64; 2]], max_lag: usize) -> usize {
    let n = command.len().min(actual.len());
    let mut best = (f64::INFINITY, 0);
    for lag in 0..=max_lag.min(n.saturating_sub(1)) {
        let cost: f64 = (lag..n)
            .map(|k| {
                let (a, c) = (actual[k], command[k - lag]);
                (a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2)
            })
            .sum::<f64>()
            / (n - lag) as f64;
        if cost < best.0 {
            best = (cost, lag);
        }
    }
    best.1
}

/// Extrapolates the sagittal pose command over a fixed delay.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayCompensator {
    weights: [f64; 4],
    order: usize,
    history: [[f64; 3]; 4],
    len: usize,
}

impl DelayCompensator {
    /// For commands every `period_s` (the control period).
    pub fn new(config: &DelayConfig, period_s: f64) -> Self {
        let (order, s) = match *config {
            // Until the delay is estimated, the estimated kind passes the command on.
            DelayConfig::None | DelayConfig::Estimated { .. } => (0, 0.0),
            DelayConfig::Polynomial { order, delay_s } => (order.min(3), delay_s / period_s),
        };
        let mut weights = [0.0; 4];
        for (j, w) in weights.iter_mut().enumerate().take(order + 1) {
            // Nodes at t = 0, -h, -2h, ...: node m sits at -m (in periods).
            let mut l = 1.0;
            for m in 0..=order {
                if m != j {
                    l *= (s + m as f64) / (m as f64 - j as f64);
                }
            }
            *w = l;
        }
        Self {
            weights,
            order,
            history: [[0.0; 3]; 4],
            len: 0,
        }
    }

    /// Forgets the history (after a jump in the command).
    pub fn reset(&mut self) {
        self.len = 0;
    }

    /// Adds the newest command and returns it extrapolated. Until `order + 1` commands are
    /// known, the order used is what the history allows (0 after a reset).
    pub fn compensate(&mut self, command: &SagittalPose) -> SagittalPose {
        self.history.copy_within(0..3, 1);
        self.history[0] = command.to_array();
        self.len = (self.len + 1).min(4);
        if self.len < self.order + 1 {
            return *command;
        }
        let mut out = [0.0; 3];
        for (j, p) in self.history.iter().enumerate().take(self.order + 1) {
            for (o, v) in out.iter_mut().zip(p) {
                *o += self.weights[j] * v;
            }
        }
        SagittalPose::from_array(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extrapolates_polynomials_of_its_order_exactly() {
        let h = 1e-3;
        let delay = 2.5e-3;
        for order in 0..=3 {
            let mut c = DelayCompensator::new(
                &DelayConfig::Polynomial {
                    order,
                    delay_s: delay,
                },
                h,
            );
            let f = |t: f64| {
                0.1 + 0.3 * t
                    + if order >= 2 { 40.0 * t * t } else { 0.0 }
                    + if order >= 3 { 900.0 * t * t * t } else { 0.0 }
            };
            let mut last = SagittalPose::default();
            for k in 0..6 {
                let t = k as f64 * h;
                last = c.compensate(&SagittalPose {
                    x_m: f(t),
                    z_m: 0.0,
                    pitch_rad: 0.0,
                });
            }
            let want = if order == 0 {
                f(5.0 * h)
            } else {
                f(5.0 * h + delay)
            };
            assert!(
                (last.x_m - want).abs() < 1e-12,
                "order {order}: {} vs {want}",
                last.x_m
            );
        }
    }

    /// An actuator that reproduces its input 3 ms late (3 control periods): the compensator
    /// set to that delay cuts the tracking error of a 2 Hz, 20 mm sine.
    #[test]
    fn cuts_the_tracking_error_of_a_delayed_actuator() {
        let h = 1e-3;
        let lag = 3;
        let track = |config: DelayConfig| {
            let mut c = DelayCompensator::new(&config, h);
            let f = |t: f64| 0.02 * (2.0 * core::f64::consts::PI * 2.0 * t).sin();
            let mut sent = Vec::new();
            let mut worst = 0.0f64;
            for k in 0..2000 {
                let t = k as f64 * h;
                sent.push(
                    c.compensate(&SagittalPose {
                        x_m: f(t),
                        z_m: 0.0,
                        pitch_rad: 0.0,
                    })
                    .x_m,
                );
                if k >= lag + 10 {
                    let actual = sent[k - lag];
                    worst = worst.max((actual - f(t)).abs());
                }
            }
            worst
        };
        let none = track(DelayConfig::None);
        let order2 = track(DelayConfig::Polynomial {
            order: 2,
            delay_s: 3e-3,
        });
        let order3 = track(DelayConfig::Polynomial {
            order: 3,
            delay_s: 3e-3,
        });
        // Without: 0.02 * 2 pi 2 Hz * 3 ms = 0.75 mm. With order 2: the third-order remainder,
        // ~ (2 pi 2)^3 0.02 * 3 * 4 * 5 / 6 * (1 ms)^3 ~ 0.4 um.
        assert!((none - 7.5e-4).abs() < 1e-5, "without compensation {none}");
        assert!(order2 < 1e-6, "order 2: {order2}");
        assert!(order3 < order2, "order 3 {order3} vs order 2 {order2}");
        assert!(none / order2 > 500.0);
    }

    #[test]
    fn estimates_a_known_lag() {
        let command: Vec<[f64; 2]> = (0..400)
            .map(|k| {
                let t = k as f64 * 2e-4;
                [0.01 * (20.0 * t).sin(), 0.2 - 0.016 * t]
            })
            .collect();
        for lag in [0, 3, 17] {
            let actual: Vec<[f64; 2]> = (0..400usize)
                .map(|k| command[k.saturating_sub(lag)])
                .collect();
            assert_eq!(estimate_delay_ticks(&command, &actual, 50), lag);
        }
    }

    #[test]
    fn none_and_reset_pass_the_command_on() {
        let mut c = DelayCompensator::new(&DelayConfig::None, 1e-3);
        let p = SagittalPose {
            x_m: 1.0,
            z_m: 2.0,
            pitch_rad: 0.1,
        };
        assert_eq!(c.compensate(&p), p);
        let mut c = DelayCompensator::new(
            &DelayConfig::Polynomial {
                order: 2,
                delay_s: 1e-3,
            },
            1e-3,
        );
        c.compensate(&p);
        c.compensate(&p);
        c.reset();
        let q = SagittalPose { x_m: 5.0, ..p };
        assert_eq!(c.compensate(&q), q);
    }
}
