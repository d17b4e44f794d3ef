//! Percentiles of a latency sample: the pacing's record (`realtime`) and the coupling's
//! benchmark (`perf`) both report them.

use serde::Serialize;

/// Percentiles of a latency sample, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Latency {
    /// Samples.
    pub samples: usize,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Largest, µs.
    pub max_us: f64,
}

impl Latency {
    /// The percentiles of `values_s` (seconds).
    pub fn of(values_s: &mut [f64]) -> Self {
        values_s.sort_by(f64::total_cmp);
        let n = values_s.len();
        let at = |q: f64| {
            if n == 0 {
                f64::NAN
            } else {
                1e6 * values_s[((q * n as f64).ceil() as usize).clamp(1, n) - 1]
            }
        };
        Latency {
            samples: n,
            p50_us: at(0.5),
            p99_us: at(0.99),
            p999_us: at(0.999),
            max_us: at(1.0),
        }
    }
}
