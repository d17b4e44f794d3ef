//! Gait metrics of one gait cycle, the same for a pure simulation and a HiL run.
//!
//! Input: the samples of a run and the gait cycle to report. Everything the paper reports in
//! Section 4 is here (see the table in the README, "Results against the paper").

use crate::model::Sample;
use serde::Serialize;

/// Minimum prominence of a vertical-GRF peak, % of body weight. Peaks smaller than this (noise,
/// Euler ripple) are not counted.
pub const PEAK_PROMINENCE_PCT_BW: f64 = 5.0;

/// The gait metrics of one gait cycle. Percentages are of the gait-cycle duration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GaitMetrics {
    /// Gait-cycle duration, s.
    pub gait_cycle_s: f64,
    /// Right-leg stance, % of the GC.
    pub stance_right_pct: f64,
    /// Left-leg stance, % of the GC.
    pub stance_left_pct: f64,
    /// Right single support (right stance, left swing), % of the GC.
    pub single_support_right_pct: f64,
    /// Left single support, % of the GC.
    pub single_support_left_pct: f64,
    /// Double support, % of the GC.
    pub double_support_pct: f64,
    /// Peak-to-peak vertical CoM excursion over the GC, m.
    pub com_oscillation_m: f64,
    /// Forward CoM speed at the GC start, m/s.
    pub speed_start_mps: f64,
    /// Forward CoM speed at the GC end, m/s.
    pub speed_end_mps: f64,
    /// Mean forward speed (distance / duration), m/s.
    pub speed_mean_mps: f64,
    /// Prominent maxima of the right vertical GRF during right stance, % of body weight.
    pub grf_right_y_peaks_bw: Vec<f64>,
    /// Two maxima with a minimum between them (the m-shape).
    pub grf_right_y_m_shape: bool,
    /// Minimum of the right horizontal GRF, N.
    pub grf_right_x_min_n: f64,
    /// Maximum of the right horizontal GRF, N.
    pub grf_right_x_max_n: f64,
    /// The right horizontal GRF goes from negative (braking) to positive (propulsion).
    pub grf_right_x_sign_change: bool,
    /// Sign (-1, 0, 1) of the mean right hip torque in the first half of right stance.
    pub hip_torque_right_first_half_sign: i8,
    /// Sign of the mean right hip torque in the second half of right stance.
    pub hip_torque_right_second_half_sign: i8,
    /// Energy dissipated in d_u over the GC, % of the model's mechanical energy at the GC start
    /// (kinetic + potential above the ground + leg springs; the paper's "system energy").
    pub damper_energy_pct: f64,
    /// Trunk pitch at the GC end minus at its start, rad (negative: rotated backwards).
    pub trunk_pitch_change_rad: f64,
}

/// Why metrics could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// The samples do not cover the gait cycle.
    #[error("the trace does not cover ticks {start}..={end}")]
    NotCovered {
        /// First tick needed.
        start: u64,
        /// Last tick needed.
        end: u64,
    },
    /// The right leg has no stance phase inside the gait cycle.
    #[error("the right leg has no stance phase inside the gait cycle")]
    NoRightStance,
}

fn sign(v: f64, deadband: f64) -> i8 {
    if v > deadband {
        1
    } else if v < -deadband {
        -1
    } else {
        0
    }
}

/// Local maxima of `y` with a prominence of at least `min_prominence` (the usual topographic
/// definition: height above the higher of the two lowest points reached before meeting a higher
/// sample on each side).
pub fn prominent_peaks(y: &[f64], min_prominence: f64) -> Vec<usize> {
    let mut peaks = Vec::new();
    for i in 1..y.len().saturating_sub(1) {
        if !(y[i] > y[i - 1] && y[i] >= y[i + 1]) {
            continue;
        }
        let mut left_min = y[i];
        for &v in y[..i].iter().rev() {
            if v > y[i] {
                break;
            }
            left_min = left_min.min(v);
        }
        let mut right_min = y[i];
        for &v in &y[i + 1..] {
            if v > y[i] {
                break;
            }
            right_min = right_min.min(v);
        }
        if y[i] - left_min.max(right_min) >= min_prominence {
            peaks.push(i);
        }
    }
    peaks
}

/// Metrics of the gait cycle `[start_tick, end_tick]` from `samples` (one per tick, in order).
pub fn gait_metrics(
    samples: &[Sample],
    start_tick: u64,
    end_tick: u64,
    body_weight_n: f64,
) -> Result<GaitMetrics, MetricsError> {
    let first = samples.iter().position(|s| s.tick == start_tick);
    let last = samples.iter().position(|s| s.tick == end_tick);
    let (Some(a), Some(b)) = (first, last) else {
        return Err(MetricsError::NotCovered {
            start: start_tick,
            end: end_tick,
        });
    };
    let gc = &samples[a..=b];
    // Each sample stands for one step of dT_hat; the last closes the cycle.
    let body = &gc[..gc.len() - 1];
    let n = body.len() as f64;
    let pct = |f: &dyn Fn(&Sample) -> bool| 100.0 * body.iter().filter(|s| f(s)).count() as f64 / n;
    let duration = gc[gc.len() - 1].time_s - gc[0].time_s;
    let (y_min, y_max) = min_max(gc.iter().map(|s| s.com_m[1]));
    let stance = right_stance(body)?;
    let grf_y: Vec<f64> = stance
        .iter()
        .map(|s| 100.0 * s.right.grf_n[1] / body_weight_n)
        .collect();
    let peaks: Vec<f64> = prominent_peaks(&grf_y, PEAK_PROMINENCE_PCT_BW)
        .into_iter()
        .map(|i| grf_y[i])
        .collect();
    let (x_min, x_max) = min_max(stance.iter().map(|s| s.right.grf_n[0]));
    let x_min_at = stance.iter().position(|s| s.right.grf_n[0] == x_min);
    let x_max_at = stance.iter().position(|s| s.right.grf_n[0] == x_max);
    let half = stance.len() / 2;
    let mean = |v: &[Sample]| {
        v.iter().map(|s| s.right.hip_torque_n_m).sum::<f64>() / v.len().max(1) as f64
    };
    let torque_scale = stance
        .iter()
        .map(|s| s.right.hip_torque_n_m.abs())
        .fold(0.0, f64::max);
    let deadband = 0.01 * torque_scale;
    let e0 = gc[0].energy;
    let e1 = gc[gc.len() - 1].energy;
    Ok(GaitMetrics {
        gait_cycle_s: duration,
        stance_right_pct: pct(&|s| s.right.stance),
        stance_left_pct: pct(&|s| s.left.stance),
        single_support_right_pct: pct(&|s| s.right.stance && !s.left.stance),
        single_support_left_pct: pct(&|s| s.left.stance && !s.right.stance),
        double_support_pct: pct(&|s| s.left.stance && s.right.stance),
        com_oscillation_m: y_max - y_min,
        speed_start_mps: gc[0].com_velocity_mps[0],
        speed_end_mps: gc[gc.len() - 1].com_velocity_mps[0],
        speed_mean_mps: (gc[gc.len() - 1].com_m[0] - gc[0].com_m[0]) / duration,
        grf_right_y_m_shape: peaks.len() == 2,
        grf_right_y_peaks_bw: peaks,
        grf_right_x_min_n: x_min,
        grf_right_x_max_n: x_max,
        grf_right_x_sign_change: x_min < 0.0
            && x_max > 0.0
            && matches!((x_min_at, x_max_at), (Some(i), Some(j)) if i < j),
        hip_torque_right_first_half_sign: sign(mean(&stance[..half]), deadband),
        hip_torque_right_second_half_sign: sign(mean(&stance[half..]), deadband),
        damper_energy_pct: 100.0 * (e1.damper_dissipated_j - e0.damper_dissipated_j)
            / e0.mechanical_j(),
        trunk_pitch_change_rad: gc[gc.len() - 1].pitch_rad - gc[0].pitch_rad,
    })
}

/// The right stance phase inside the GC: with the GC from left midstance to left midstance,
/// right touch-down and take-off both fall inside it (the first right stance is taken).
fn right_stance(body: &[Sample]) -> Result<&[Sample], MetricsError> {
    let rs = body
        .iter()
        .position(|s| s.right.stance)
        .ok_or(MetricsError::NoRightStance)?;
    let re = body[rs..]
        .iter()
        .position(|s| !s.right.stance)
        .map_or(body.len(), |k| rs + k);
    Ok(&body[rs..re])
}

/// Smallest and largest value (infinities for none).
fn min_max(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prominence_ignores_ripple_and_finds_two_humps() {
        // Two humps of height 1.1 and 1.05 with a valley of 0.8 and a small ripple on the first.
        let y = [
            0.0, 0.5, 1.0, 0.98, 0.99, 1.1, 0.9, 0.8, 0.9, 1.05, 0.5, 0.0,
        ];
        let p = prominent_peaks(&y, 0.05);
        assert_eq!(p, vec![5, 9]);
    }

    #[test]
    fn single_hump_has_one_peak() {
        let y: Vec<f64> = (0..100)
            .map(|i| (i as f64 / 99.0 * std::f64::consts::PI).sin())
            .collect();
        assert_eq!(prominent_peaks(&y, 0.05).len(), 1);
    }
}
