//! Signal chain of the force-torque sensor, sampled every base tick (0.2 ms).
//!
//! Per channel (Fx, Fy, Fz, Tx, Ty, Tz):
//!
//! ```text
//! y = quantise(saturate(lowpass(x) + bias + noise))
//! ```
//!
//! * `lowpass`: first-order, exact discretisation at the tick:
//!   `s += (1 - exp(-2 pi f_c dt)) (x - s)` (off when `cutoff_hz = 0`).
//! * `noise`: white Gaussian, standard deviation per channel group, from a
//!   ChaCha8 generator seeded by `seed` (reproducible bit for bit).
//! * `saturate`: clamp to `+-range`.
//! * `quantise`: round to a multiple of the resolution (off when 0).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use transfer::{Wrench, BASE_TICK_S};

use crate::config::SensorConfig;

/// The sensor's signal chain with its state (filter, noise generator).
#[derive(Debug, Clone)]
pub struct SensorModel {
    alpha: f64,
    noise_std: [f64; 6],
    bias: [f64; 6],
    range: [f64; 6],
    resolution: [f64; 6],
    state: [f64; 6],
    primed: bool,
    rng: ChaCha8Rng,
}

impl SensorModel {
    /// A signal chain from a (validated) sensor config.
    pub fn new(cfg: &SensorConfig) -> Self {
        let alpha = if cfg.cutoff_hz > 0.0 {
            1.0 - (-2.0 * std::f64::consts::PI * cfg.cutoff_hz * BASE_TICK_S).exp()
        } else {
            1.0
        };
        let b = cfg.bias_force_n;
        let bt = cfg.bias_torque_nm;
        let r = cfg.range_force_n;
        let rt = cfg.range_torque_nm;
        Self {
            alpha,
            noise_std: [
                cfg.noise_force_std_n,
                cfg.noise_force_std_n,
                cfg.noise_force_std_n,
                cfg.noise_torque_std_nm,
                cfg.noise_torque_std_nm,
                cfg.noise_torque_std_nm,
            ],
            bias: [b[0], b[1], b[2], bt[0], bt[1], bt[2]],
            range: [r[0], r[1], r[2], rt[0], rt[1], rt[2]],
            resolution: [
                cfg.resolution_force_n,
                cfg.resolution_force_n,
                cfg.resolution_force_n,
                cfg.resolution_torque_nm,
                cfg.resolution_torque_nm,
                cfg.resolution_torque_nm,
            ],
            state: [0.0; 6],
            primed: false,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
        }
    }

    /// Filter factor per tick (1 = no filter).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Samples the true wrench `x` once (one base tick) and returns the reading.
    /// The filter starts at the first sample (no start-up transient from zero).
    pub fn sample(&mut self, x: &Wrench) -> Wrench {
        let x = x.to_array();
        if !self.primed {
            self.state = x;
            self.primed = true;
        }
        let mut y = [0.0; 6];
        for i in 0..6 {
            self.state[i] += self.alpha * (x[i] - self.state[i]);
            let n: f64 = if self.noise_std[i] > 0.0 {
                let z: f64 = StandardNormal.sample(&mut self.rng);
                z * self.noise_std[i]
            } else {
                0.0
            };
            let v = (self.state[i] + self.bias[i] + n).clamp(-self.range[i], self.range[i]);
            y[i] = if self.resolution[i] > 0.0 {
                (v / self.resolution[i]).round() * self.resolution[i]
            } else {
                v
            };
        }
        Wrench::from_array(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BenchConfig;

    fn cfg() -> SensorConfig {
        BenchConfig::default_config().sensor
    }

    fn w(fz: f64) -> Wrench {
        Wrench::from_array([0.0, 0.0, fz, 0.0, 0.0, 0.0])
    }

    #[test]
    fn ideal_chain_is_identity() {
        let mut s = SensorModel::new(&cfg().ideal());
        let x = Wrench::from_array([1.25, -3.5, 700.125, 0.5, -0.25, 0.125]);
        assert_eq!(s.sample(&x), x);
        assert_eq!(s.sample(&x), x);
    }

    #[test]
    fn bias_is_added() {
        let mut c = cfg().ideal();
        c.bias_force_n = [1.0, 2.0, 3.0];
        c.bias_torque_nm = [0.1, 0.2, 0.3];
        let y = SensorModel::new(&c).sample(&Wrench::default());
        assert_eq!(y.to_array(), [1.0, 2.0, 3.0, 0.1, 0.2, 0.3]);
    }

    #[test]
    fn quantisation_rounds_to_resolution() {
        let mut c = cfg().ideal();
        c.resolution_force_n = 0.5;
        let y = SensorModel::new(&c).sample(&w(10.26));
        assert_eq!(y.force_n[2], 10.5);
    }

    #[test]
    fn range_saturates() {
        let mut c = cfg().ideal();
        c.range_force_n = [100.0, 100.0, 200.0];
        let mut s = SensorModel::new(&c);
        assert_eq!(s.sample(&w(1e5)).force_n[2], 200.0);
        assert_eq!(s.sample(&w(-1e5)).force_n[2], -200.0);
    }

    #[test]
    fn lowpass_reaches_63_percent_after_one_time_constant() {
        let mut c = cfg().ideal();
        c.cutoff_hz = 100.0; // tau = 1.59 ms = 7.96 ticks
        let mut s = SensorModel::new(&c);
        s.sample(&w(0.0));
        let tau_ticks = 1.0 / (2.0 * std::f64::consts::PI * 100.0) / BASE_TICK_S;
        let n = tau_ticks.round() as usize; // 8 ticks
        let mut y = 0.0;
        for _ in 0..n {
            y = s.sample(&w(1.0)).force_n[2];
        }
        let expect = 1.0 - (-(n as f64) / tau_ticks).exp();
        assert!((y - expect).abs() < 1e-12, "{y} vs {expect}");
        assert!((y - 0.632).abs() < 0.02);
    }

    #[test]
    fn noise_is_seeded_and_has_the_configured_spread() {
        let mut c = cfg().ideal();
        c.noise_force_std_n = 2.0;
        let run = |seed: u64| {
            let mut c = c.clone();
            c.seed = seed;
            let mut s = SensorModel::new(&c);
            (0..20000)
                .map(|_| s.sample(&w(0.0)).force_n[2])
                .collect::<Vec<_>>()
        };
        let a = run(7);
        let b = run(7);
        assert_eq!(a, b);
        assert_ne!(a, run(8));
        let n = a.len() as f64;
        let mean = a.iter().sum::<f64>() / n;
        let sd = (a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!(mean.abs() < 0.05, "mean {mean}");
        assert!((sd - 2.0).abs() < 0.05, "sd {sd}");
    }
}
