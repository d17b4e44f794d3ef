//! Force adaptation (paper Sec. 3.2, Fig. 2): from the raw sensor wrench to the interface
//! wrench the model takes. Tare (the bias and the foot's weight removed before contact), a
//! low-pass on each of the six channels, the transform into the leg frame
//! ([`crate::frames::interface_wrench`]), and the contact detector.

use serde::{Deserialize, Serialize};
use vpp_model::InterfaceWrench;

use crate::bench::Wrench;
use crate::contact::ContactDetector;
use crate::frames::interface_wrench;

/// The low-pass on the sensor channels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum FilterConfig {
    /// No filter: the tared wrench is passed on.
    None,
    /// Second-order Butterworth low-pass, discretised by the bilinear transform with the cut-off
    /// pre-warped, at the base tick.
    Butterworth2 {
        /// -3 dB cut-off, Hz; below half the sampling rate.
        cutoff_hz: f64,
    },
}

/// A second-order IIR section, direct form I: `y = b0 x + b1 x1 + b2 x2 - a1 y1 - a2 y2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
}

impl Biquad {
    /// A 2nd-order Butterworth low-pass at `cutoff_hz` for samples every `dt_s`: bilinear
    /// transform of `w^2 / (s^2 + sqrt(2) w s + w^2)` with `w = (2/dt) tan(pi f_c dt)`.
    pub fn butterworth_low_pass(cutoff_hz: f64, dt_s: f64) -> Biquad {
        let k = (core::f64::consts::PI * cutoff_hz * dt_s).tan();
        let q = core::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + q * k + k * k);
        let b0 = k * k * norm;
        Biquad {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - q * k + k * k) * norm],
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }

    /// Sets the state as if `value` had been applied forever (no start transient).
    pub fn reset_to(&mut self, value: f64) {
        // DC gain is 1: the steady output equals the input.
        self.x = [value; 2];
        self.y = [value; 2];
    }

    /// Filters one sample.
    pub fn filter(&mut self, x0: f64) -> f64 {
        let y0 = self.b[0] * x0 + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [x0, self.x[0]];
        self.y = [y0, self.y[0]];
        y0
    }
}

/// The adapted signals of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Adapted {
    /// Tared and filtered wrench, sensor frame.
    pub wrench: Wrench,
    /// What the model takes: leg frame, with the debounced contact flag.
    pub interface: InterfaceWrench,
}

/// Tare, filter, leg-frame transform and contact detection, one base tick at a time.
#[derive(Debug, Clone)]
pub struct ForceAdaptation {
    bias: [f64; 6],
    tare_sum: [f64; 6],
    tare_count: u32,
    filters: Option<[Biquad; 6]>,
    contact: ContactDetector,
}

impl ForceAdaptation {
    /// A new adaptation (no bias yet) with the given filter (at `dt_s`) and contact detector.
    pub fn new(filter: &FilterConfig, dt_s: f64, contact: ContactDetector) -> Self {
        let filters = match filter {
            FilterConfig::None => None,
            FilterConfig::Butterworth2 { cutoff_hz } => {
                Some([Biquad::butterworth_low_pass(*cutoff_hz, dt_s); 6])
            }
        };
        Self {
            bias: [0.0; 6],
            tare_sum: [0.0; 6],
            tare_count: 0,
            filters,
            contact,
        }
    }

    /// Adds one raw reading to the tare average (the foot unloaded, in the air).
    pub fn accumulate_tare(&mut self, raw: &Wrench) {
        for (s, v) in self.tare_sum.iter_mut().zip(raw.to_array()) {
            *s += v;
        }
        self.tare_count += 1;
    }

    /// Sets the bias to the mean of the accumulated readings and starts the filters there
    /// (so they start at zero output). Returns the bias `[Fx, Fy, Fz, Tx, Ty, Tz]`, N and N m.
    pub fn finish_tare(&mut self) -> [f64; 6] {
        if self.tare_count > 0 {
            let n = f64::from(self.tare_count);
            self.bias = self.tare_sum.map(|s| s / n);
        }
        if let Some(f) = self.filters.as_mut() {
            for b in f.iter_mut() {
                b.reset_to(0.0);
            }
        }
        self.bias
    }

    /// The bias removed from every reading, `[Fx, Fy, Fz, Tx, Ty, Tz]`.
    pub fn bias(&self) -> [f64; 6] {
        self.bias
    }

    /// One tick: tare, filter, leg frame, contact on the measured load.
    pub fn adapt(&mut self, raw: &Wrench) -> Adapted {
        let mut a = self.filter(raw);
        a.interface.contact = self.detect(-a.interface.force_parallel_n);
        a
    }

    /// Feeds the contact detector one tick's axial load, N (positive: the foot pushed toward
    /// the hip); returns its decision.
    pub fn detect(&mut self, load_n: f64) -> bool {
        self.contact.update(load_n)
    }

    /// One tick without the contact detector: tare, filter, leg frame (`contact` false).
    pub fn filter(&mut self, raw: &Wrench) -> Adapted {
        let mut w = raw.to_array();
        for (v, b) in w.iter_mut().zip(self.bias) {
            *v -= b;
        }
        if let Some(f) = self.filters.as_mut() {
            for (v, b) in w.iter_mut().zip(f.iter_mut()) {
                *v = b.filter(*v);
            }
        }
        let wrench = Wrench::from_array(w);
        Adapted {
            wrench,
            interface: interface_wrench(&wrench),
        }
    }

    /// The contact detector's current decision.
    pub fn in_contact(&self) -> bool {
        self.contact.in_contact()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::ContactConfig;

    #[test]
    fn butterworth_step_response() {
        // 2nd-order Butterworth: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 4.32 % at
        // zeta = 1/sqrt(2); the step response follows the continuous one,
        // 1 - exp(-zeta w t) (cos(w_d t) + zeta / sqrt(1 - zeta^2) sin(w_d t)).
        let fc = 100.0;
        let dt = 2e-4;
        let mut b = Biquad::butterworth_low_pass(fc, dt);
        let y: Vec<f64> = (0..2000).map(|_| b.filter(1.0)).collect();
        let peak = y.iter().cloned().fold(f64::MIN, f64::max);
        assert!((peak - 1.0432).abs() < 0.003, "overshoot {peak}");
        assert!((y[1999] - 1.0).abs() < 1e-9, "DC gain {}", y[1999]);
        let w = 2.0 * core::f64::consts::PI * fc;
        let zeta = core::f64::consts::FRAC_1_SQRT_2;
        let wd = w * (1.0 - zeta * zeta).sqrt();
        // Sample k is the response at t = k dt (the input is on from sample 0); the bilinear
        // transform's half-sample smear makes the two differ by 2.9 % at most here.
        let worst = y
            .iter()
            .enumerate()
            .map(|(k, v)| {
                let t = k as f64 * dt;
                let c = 1.0 - (-zeta * w * t).exp() * ((wd * t).cos() + (wd * t).sin());
                (v - c).abs()
            })
            .fold(0.0f64, f64::max);
        assert!(
            worst < 0.03,
            "step response off the continuous one by {worst}"
        );
        // -3 dB at the cut-off: a sine at f_c comes out with amplitude 1/sqrt(2).
        let mut b = Biquad::butterworth_low_pass(fc, dt);
        let n = 20_000;
        let out: Vec<f64> = (0..n)
            .map(|k| b.filter((2.0 * core::f64::consts::PI * fc * k as f64 * dt).sin()))
            .collect();
        let amp = out[n / 2..]
            .iter()
            .cloned()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(
            (amp - core::f64::consts::FRAC_1_SQRT_2).abs() < 0.01,
            "{amp}"
        );
    }

    #[test]
    fn tare_removes_bias_and_weight_then_contact_follows_the_load() {
        let detector = ContactDetector::new(&ContactConfig {
            min_stance_time_s: 0.0,
            on_threshold_n: 20.0,
            off_threshold_n: 10.0,
            debounce_ticks: 2,
        });
        let mut a = ForceAdaptation::new(&FilterConfig::None, 2e-4, detector);
        // Hanging foot: 0.6 kg pulls away (-z_S) plus the sensor's bias.
        let hanging = Wrench {
            force_n: [0.5, -0.3, -0.6 * 9.81 + 0.8],
            torque_nm: [0.02, -0.01, 0.01],
        };
        for _ in 0..10 {
            a.accumulate_tare(&hanging);
        }
        let bias = a.finish_tare();
        assert!((bias[2] - (-0.6 * 9.81 + 0.8)).abs() < 1e-12);
        let out = a.adapt(&hanging);
        assert!(out.wrench.to_array().iter().all(|v| v.abs() < 1e-12));
        assert!(out.interface.force_parallel_n.abs() < 1e-12);
        // 300 N up through the pylon: F_par = -300 N after removing the bias.
        let mut loaded = hanging;
        loaded.force_n[2] += 300.0;
        let first = a.adapt(&loaded);
        assert!((first.interface.force_parallel_n + 300.0).abs() < 1e-9);
        assert!(
            !first.interface.contact,
            "debounce: two ticks above the threshold"
        );
        assert!(a.adapt(&loaded).interface.contact);
    }
}
