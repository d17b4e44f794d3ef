//! What a study keeps of a run: the gait metrics of each stride and six signals over each
//! gait cycle of the prosthetic side, time-normalised to 0-100 %.

use vpp_model::metrics::GaitMetrics;
use vpp_model::Sample;

/// A gait metric: its column name with unit, a plain label, how to read it from one stride.
pub struct MetricDef {
    /// Column name with the unit, as the CSV headers give it (`gait_cycle [s]`).
    pub column: &'static str,
    /// The metric's name without unit (`gait_cycle`), for file names.
    pub key: &'static str,
    /// How to read it (None: the stride does not have it, e.g. a second GRF_y peak).
    pub get: fn(&GaitMetrics) -> Option<f64>,
}

/// The gait metrics of a stride, in column order.
pub const METRICS: &[MetricDef] = &[
    MetricDef {
        column: "gait_cycle [s]",
        key: "gait_cycle",
        get: |m| Some(m.gait_cycle_s),
    },
    MetricDef {
        column: "stance_right [%]",
        key: "stance_right",
        get: |m| Some(m.stance_right_pct),
    },
    MetricDef {
        column: "stance_left [%]",
        key: "stance_left",
        get: |m| Some(m.stance_left_pct),
    },
    MetricDef {
        column: "single_support_right [%]",
        key: "single_support_right",
        get: |m| Some(m.single_support_right_pct),
    },
    MetricDef {
        column: "double_support [%]",
        key: "double_support",
        get: |m| Some(m.double_support_pct),
    },
    MetricDef {
        column: "com_oscillation [m]",
        key: "com_oscillation",
        get: |m| Some(m.com_oscillation_m),
    },
    MetricDef {
        column: "speed_mean [m/s]",
        key: "speed_mean",
        get: |m| Some(m.speed_mean_mps),
    },
    MetricDef {
        column: "grf_y_peak_1 [% BW]",
        key: "grf_y_peak_1",
        get: |m| m.grf_right_y_peaks_bw.first().copied(),
    },
    MetricDef {
        column: "grf_y_peak_2 [% BW]",
        key: "grf_y_peak_2",
        get: |m| m.grf_right_y_peaks_bw.get(1).copied(),
    },
    MetricDef {
        column: "grf_x_min [N]",
        key: "grf_x_min",
        get: |m| Some(m.grf_right_x_min_n),
    },
    MetricDef {
        column: "grf_x_max [N]",
        key: "grf_x_max",
        get: |m| Some(m.grf_right_x_max_n),
    },
    MetricDef {
        column: "damper_energy [%]",
        key: "damper_energy",
        get: |m| Some(m.damper_energy_pct),
    },
    MetricDef {
        column: "trunk_pitch_change [rad]",
        key: "trunk_pitch_change",
        get: |m| Some(m.trunk_pitch_change_rad),
    },
];

/// A signal drawn over the gait cycle: its key, its axis label with unit, how to read it.
pub struct CurveDef {
    /// File name and JSON key.
    pub key: &'static str,
    /// The axis label with unit.
    pub label: &'static str,
    /// How to read it from one sample.
    pub get: fn(&Sample) -> f64,
}

/// The signals gait labs draw, prosthetic (right) side.
pub const CURVES: &[CurveDef] = &[
    CurveDef {
        key: "grf_y",
        label: "vertical GRF, prosthetic side [N]",
        get: |s| s.right.grf_n[1],
    },
    CurveDef {
        key: "grf_x",
        label: "horizontal GRF, prosthetic side [N]",
        get: |s| s.right.grf_n[0],
    },
    CurveDef {
        key: "hip_torque",
        label: "hip torque, prosthetic side [N m]",
        get: |s| s.right.hip_torque_n_m,
    },
    CurveDef {
        key: "com_height",
        label: "CoM height [m]",
        get: |s| s.com_m[1],
    },
    CurveDef {
        key: "trunk_pitch",
        label: "trunk pitch [rad]",
        get: |s| s.pitch_rad,
    },
    CurveDef {
        key: "interface_force",
        label: "interface force along the pylon, load positive [N]",
        get: |s| -s.interface.force_parallel_n,
    },
];

/// Points per normalised gait cycle: 0, 1, ..., 100 %.
pub const CYCLE_POINTS: usize = 101;

/// The curves of one run as it goes: each tick's signals and whether the prosthetic leg is in
/// stance; [`CurveRecorder::cycles`] cuts them at the prosthetic touch-downs.
#[derive(Debug, Default)]
pub struct CurveRecorder {
    values: Vec<[f64; 6]>,
    touch_downs: Vec<usize>,
    was_stance: Option<bool>,
}

impl CurveRecorder {
    /// One model tick.
    pub fn push(&mut self, s: &Sample) {
        let mut v = [0.0; 6];
        for (slot, c) in v.iter_mut().zip(CURVES) {
            *slot = (c.get)(s);
        }
        if self.was_stance == Some(false) && s.right.stance {
            self.touch_downs.push(self.values.len());
        }
        self.was_stance = Some(s.right.stance);
        self.values.push(v);
    }

    /// Each complete gait cycle from one prosthetic touch-down to the next, per signal
    /// ([`CURVES`] order) resampled at [`CYCLE_POINTS`] points by linear interpolation:
    /// `cycles[k][signal][point]`.
    pub fn cycles(&self) -> Vec<Vec<Vec<f64>>> {
        self.touch_downs
            .windows(2)
            .map(|w| {
                let (start, end) = (w[0], w[1]);
                (0..CURVES.len())
                    .map(|c| {
                        (0..CYCLE_POINTS)
                            .map(|p| {
                                let x = start as f64
                                    + (end - start) as f64 * p as f64 / (CYCLE_POINTS - 1) as f64;
                                let i = (x.floor() as usize).min(end - 1);
                                let f = x - i as f64;
                                self.values[i][c] * (1.0 - f) + self.values[i + 1][c] * f
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycles_cut_at_touch_downs_and_resample_linearly() {
        let mut r = CurveRecorder::default();
        // Stance from tick 2 to 5, swing, stance again from tick 12: one cycle of 10 ticks.
        for tick in 0..15u64 {
            let mut s = Sample::default();
            s.right.stance = (2..6).contains(&tick) || tick >= 12;
            s.com_m[1] = tick as f64;
            r.push(&s);
        }
        let c = r.cycles();
        assert_eq!(c.len(), 1);
        let com = &c[0][3];
        assert_eq!(com.len(), CYCLE_POINTS);
        assert_eq!(com[0], 2.0);
        assert_eq!(com[100], 12.0);
        assert!((com[50] - 7.0).abs() < 1e-12);
        assert!((com[33] - 5.3).abs() < 1e-12);
    }
}
