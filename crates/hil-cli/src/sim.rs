//! `hil-cli sim`: the walking model alone (VPP, or the amputee with the analytic foot).

use crate::config::HilConfig;
use crate::trace;
use serde_json::json;
use std::io::Write;
use vpp_model::metrics::{gait_metrics, GaitMetrics};
use vpp_model::sim::{run, RunOutcome, StopRule};
use vpp_model::{EventKind, GaitEvent, Leg, ModelKind, Sample};

/// Upper bound on a simulation's length, s of model time (a safety net, not a stop rule).
pub const MAX_MODEL_TIME_S: f64 = 600.0;

/// Everything a simulation produced.
#[derive(Debug, Clone)]
pub struct SimReport {
    /// Which model ran.
    pub kind: ModelKind,
    /// Events, fall, gait cycles.
    pub outcome: RunOutcome,
    /// Every sample with the events at its tick.
    pub samples: Vec<(Sample, [Option<GaitEvent>; 4])>,
    /// Metrics of the first complete gait cycle, if there is one.
    pub metrics: Option<GaitMetrics>,
    /// Amputee only: explicit-Euler margin of the interface mode with the analytic foot.
    pub interface_euler_margin: Option<f64>,
}

/// Runs the model of `config` until `stop`.
pub fn simulate(config: &HilConfig, kind: ModelKind, stop: StopRule) -> SimReport {
    let m = &config.model;
    let max_ticks = (MAX_MODEL_TIME_S / m.integration.time_step_s).ceil() as u64;
    let mut samples = Vec::new();
    let outcome = run(m, kind, stop, max_ticks, |s, e| samples.push((*s, *e)))
        .expect("config validated at load");
    let bw = m.body.mass_kg * m.body.gravity_mps2;
    let metrics = outcome.gait_cycles.first().and_then(|gc| {
        let only: Vec<Sample> = samples
            .iter()
            .skip(gc.start_tick as usize)
            .take((gc.end_tick - gc.start_tick + 1) as usize)
            .map(|(s, _)| *s)
            .collect();
        gait_metrics(&only, gc.start_tick, gc.end_tick, bw).ok()
    });
    SimReport {
        kind,
        outcome,
        samples,
        metrics,
        interface_euler_margin: (kind == ModelKind::Amputee)
            .then(|| m.interface_mode_euler_margin()),
    }
}

impl SimReport {
    /// The trace as CSV.
    pub fn write_csv(&self, w: &mut impl Write) -> std::io::Result<()> {
        trace::write_header(w)?;
        for (s, e) in &self.samples {
            trace::write_row(w, s, e)?;
        }
        Ok(())
    }

    /// The summary as JSON.
    pub fn summary_json(&self) -> serde_json::Value {
        let dt = self.outcome.time_step_s;
        let events: Vec<_> = self
            .outcome
            .events
            .iter()
            .map(|e| {
                json!({
                    "t_s": e.tick as f64 * dt,
                    "tick": e.tick,
                    "kind": match e.kind { EventKind::TouchDown => "touch_down", EventKind::TakeOff => "take_off" },
                    "leg": match e.leg { Leg::Left => "left", Leg::Right => "right" },
                })
            })
            .collect();
        let cycles: Vec<_> = self
            .outcome
            .gait_cycles
            .iter()
            .map(|c| json!({"start_s": c.start_tick as f64 * dt, "end_s": c.end_tick as f64 * dt}))
            .collect();
        json!({
            "model": match self.kind { ModelKind::Vpp => "vpp", ModelKind::Amputee => "amputee" },
            "fell": self.outcome.fell,
            "diverged": self.outcome.diverged.as_ref().map(|e| e.to_string()),
            "completed": self.outcome.completed,
            "steps": self.outcome.steps,
            "ticks": self.outcome.ticks,
            "time_step_s": dt,
            "duration_s": self.outcome.ticks as f64 * dt,
            "events": events,
            "gait_cycles": cycles,
            "metrics": self.metrics,
            "interface_euler_margin": self.interface_euler_margin,
        })
    }

    /// A short human summary.
    pub fn human_summary(&self) -> String {
        let o = &self.outcome;
        let dt = o.time_step_s;
        let mut s = format!(
            "{} model: {} steps in {:.3} s, {} gait cycle(s); {}\n",
            match self.kind {
                ModelKind::Vpp => "VPP",
                ModelKind::Amputee => "amputee (analytic foot)",
            },
            o.steps,
            o.ticks as f64 * dt,
            o.gait_cycles.len(),
            if let Some(d) = &o.diverged {
                format!("DIVERGED: {d}")
            } else if o.fell {
                "FELL".to_string()
            } else if o.completed {
                "did not fall".to_string()
            } else {
                "stopped at the time limit".to_string()
            }
        );
        if let Some(m) = self.interface_euler_margin.filter(|m| *m < 1.0) {
            s.push_str(&format!(
                "warning: interface-mode explicit-Euler margin {m:.2} < 1: the interface point is numerically unstable with this foot\n"
            ));
        }
        match &self.metrics {
            None => s.push_str("no complete gait cycle: no gait metrics\n"),
            Some(m) => {
                s.push_str(&format!(
                    "first gait cycle: {:.3} s; stance R {:.1} % L {:.1} %; single support R {:.1} %; double support {:.1} %\n",
                    m.gait_cycle_s, m.stance_right_pct, m.stance_left_pct, m.single_support_right_pct, m.double_support_pct
                ));
                s.push_str(&format!(
                    "CoM oscillation {:.4} m; speed {:.3} -> {:.3} m/s (mean {:.3}); trunk pitch change {:+.4} rad\n",
                    m.com_oscillation_m, m.speed_start_mps, m.speed_end_mps, m.speed_mean_mps, m.trunk_pitch_change_rad
                ));
                let peaks: Vec<String> = m
                    .grf_right_y_peaks_bw
                    .iter()
                    .map(|p| format!("{:.0} %", 100.0 * p))
                    .collect();
                s.push_str(&format!(
                    "right GRF_y peaks [{}] BW, m-shape {}; GRF_x {:.1} .. {:.1} N, sign change {}\n",
                    peaks.join(", "), m.grf_right_y_m_shape, m.grf_right_x_min_n, m.grf_right_x_max_n, m.grf_right_x_sign_change
                ));
                s.push_str(&format!(
                    "right hip torque sign: first half {:+}, second half {:+}; damper energy {:.2} % of the system energy\n",
                    m.hip_torque_right_first_half_sign, m.hip_torque_right_second_half_sign, m.damper_energy_pct
                ));
            }
        }
        s
    }
}
