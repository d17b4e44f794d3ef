//! The transfer system's settings (`[transfer]` of a run config): validated like every config
//! of the workspace, with [`vpp_model::params::check`]: the error names the key, the value and
//! the valid range.

use serde::{Deserialize, Serialize};
use vpp_model::params::{check, Range};
use vpp_model::ParamError;

use crate::adapt::FilterConfig;
use crate::contact::ContactConfig;
use crate::delay::DelayConfig;
use crate::phase::PhaseLimitsConfig;
use crate::realtime::RealtimeConfig;
use crate::supervisor::SafetyConfig;

/// The foot's path between take-off and touch-down.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwingConfig {
    /// After take-off the foot is blended (minimum jerk) from its take-off pose to the model's
    /// swing pose over this time, s.
    pub retract_time_s: f64,
    /// Extra lift during that blend, `lift_m sin(pi t / retract_time_s)`, m.
    pub lift_m: f64,
    /// Until the model may take a touch-down (its hip descends and the other foot is behind the
    /// hip), the swing foot is kept at least this far above the ground, m; then the hip's
    /// descent brings it down.
    pub clearance_m: f64,
    /// A contact in swing counts as the touch-down only with the foot at its touch-down pitch
    /// (the platform's pitch within this of the model's swing pitch), rad: a foot the platform
    /// has not yet turned back from its take-off pose (toe still dragging) does not land.
    pub touchdown_pitch_tolerance_rad: f64,
    /// How the blend from the take-off pose to the swing pose is timed (absent: `fixed`).
    #[serde(default, skip_serializing_if = "SwingPlan::is_fixed")]
    pub plan: SwingPlan,
}

/// The timing of the swing's blend from the take-off pose to the swing pose.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum SwingPlan {
    /// Minimum jerk over `retract_time_s`, whatever the platform can do (the default).
    #[default]
    Fixed,
    /// Over the time the platform needs for the move: at take-off the transfer computes the leg
    /// lengths of the take-off pose and of the swing pose held clear of the ground, and plans
    /// the blend as the time-optimal rest-to-rest move of the leg that travels farthest
    /// (accelerate at the legs' acceleration limit, coast at their speed limit, brake), slowed
    /// by `margin` (time `margin x` the optimum: speed `/ margin`, acceleration `/ margin^2`).
    /// The other legs travel less on nearly the same path, so the whole move stays within the
    /// limits the limiter enforces, and the foot arrives at its touch-down pitch as early as
    /// the platform allows instead of lagging a blend it cannot follow. At least
    /// `retract_time_s`. The foot is also kept clear of the ground until the model's minimum
    /// swing (`model.leg.min_swing_time_s`) has passed: the model takes no touch-down before,
    /// and a foot lowered to the model's (descending) swing pose would press into the ground.
    PlatformLimits {
        /// Time of the planned blend over the platform's time-optimal move, >= 1.
        margin: f64,
    },
}

impl SwingPlan {
    /// True for the default, [`SwingPlan::Fixed`].
    pub fn is_fixed(&self) -> bool {
        *self == SwingPlan::Fixed
    }
}

/// Where the bench anchors the ground of a prosthetic stance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TouchdownAnchor {
    /// The model's foot point, mapped through `ground_origin_x_m` (frames.rs): the stance
    /// starts from the model's interface pose, wherever the platform has the foot.
    #[default]
    Model,
    /// Where the foot actually is at the touch-down (forward kinematics of the encoders): the
    /// stance's pose command is offset in `x` and `z` by the measured foot's offset from the
    /// model's pose at the touch-down tick, so the command is continuous with the foot the
    /// bench has landed (treadmill-like: the bench ground is fixed again at every touch-down).
    /// Without it, the foot's load at the detection (the on-threshold's compression) and the
    /// platform's lag read as the model's foot being unloaded one tick after the touch-down,
    /// and the corrected load takes it off again.
    Actual,
}

/// How the model's interface height becomes the bench foot's height.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rollover {
    /// The bench holds the interface point at the model's height: the real foot's heel and toe
    /// reach lower than the model's point foot when it is tilted, so it touches down earlier
    /// and lifts the model during roll-over (the paper's bench; the CoM lift it reports).
    ModelHeight,
    /// The model's axial foot compression is mapped onto the foot below its unloaded contact
    /// height at the same pitch ([`crate::FootGeometry::bench_height_m`]): the real foot is
    /// loaded as the model's point foot would be; its roll-over does not lift the model.
    MapCompression,
}

/// Correction of the measured force for the platform's tracking error (the force-correction
/// method of real-time hybrid simulation, Nakashima and Masaoka 1999): the force the foot would
/// exert at the commanded pose, `F_par,fed = F_par - k_hat ((p_actual - p_cmd) . e_up)`, with
/// `k_hat` an estimate of the foot's axial stiffness, applied while the foot is in contact. It
/// takes the platform's lag out of the force-position loop, whose gain `k_foot / k_u` is about
/// 13 here.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum ForceCorrection {
    /// The measured force is passed on.
    None,
    /// Correct by the tracking error along the pylon axis.
    TrackingError {
        /// Estimated axial stiffness of the foot, N/m. Absent: the foot's characterised
        /// stiffness ([`crate::FootGeometry::axial_stiffness_n_per_m`]); a foot without one
        /// (rigid) is then not corrected.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        stiffness_n_per_m: Option<f64>,
        /// How the tracking error is measured (absent: `along_pylon`).
        #[serde(default, skip_serializing_if = "TrackingErrorMeasure::is_along_pylon")]
        error: TrackingErrorMeasure,
    },
}

/// How the force correction measures the platform's tracking error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingErrorMeasure {
    /// The pose error's component along the pylon axis, `(p_actual - p_target) . e_up`: the
    /// force-correction method as real-time hybrid simulation uses it.
    #[default]
    AlongPylon,
    /// The difference of the foot's compression along the pylon between the target and the
    /// measured pose, from the foot's contact geometry
    /// ([`crate::FootGeometry::axial_compression_m`]), the measured one through the force's
    /// filter (`transfer.filter`). It counts the pitch's tracking error, which moves the
    /// contact point (at a pylon 0.4 rad from vertical, 1 mrad of pitch is 75 um of
    /// compression, 4.5 N on a 60 kN/m foot), and the filter's lag (a 150 Hz Butterworth
    /// delays the measured force by ~1.5 ms; compared with its compression delayed alike, the
    /// model takes `k_hat` times the commanded compression, undelayed). Exact for a foot that
    /// is an axial spring to a point sole (`configs/feet/twin-axial.toml`).
    Compression,
}

impl TrackingErrorMeasure {
    fn is_along_pylon(&self) -> bool {
        *self == TrackingErrorMeasure::AlongPylon
    }
}

/// Bringing the bench from its neutral pose to the model's start pose, and the tare.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartConfig {
    /// Minimum-jerk move from the neutral pose to the start pose, s.
    pub approach_time_s: f64,
    /// Rest at the start pose before the model starts, s.
    pub settle_time_s: f64,
    /// The last part of the rest over which the sensor is tared, s (<= settle).
    pub tare_time_s: f64,
}

/// Everything between the model and the bench.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransferConfig {
    /// Base ticks (0.2 ms) per leg-controller period: 5 gives the paper's dT = 1 ms.
    pub control_period_ticks: u32,
    /// Bench `x` of the model's foot point (the ground anchor), m.
    pub ground_origin_x_m: f64,
    /// Where a prosthetic stance's ground is anchored (absent: `model`).
    #[serde(default)]
    pub touchdown_anchor: TouchdownAnchor,
    /// With `touchdown_anchor = "actual"`: the largest offset accepted, m; a landing farther
    /// from the model's pose than this is anchored at the model's pose plus this (per axis).
    #[serde(default = "default_max_anchor_offset_m")]
    pub max_anchor_offset_m: f64,
    /// With `touchdown_anchor = "actual"`: the anchor's offset goes linearly to zero over this
    /// time after the touch-down, s, so the stance ends on the model's ground (absent: 0, the
    /// offset holds for the whole stance). The command starts continuous with the landed foot
    /// (no force-correction step at the landing) and the model's leg geometry is restored
    /// before roll-over.
    #[serde(default, skip_serializing_if = "is_zero_s")]
    pub anchor_blend_time_s: f64,
    /// How the interface height is mapped onto the bench foot.
    pub rollover: Rollover,
    /// Delay compensation of the pose command.
    pub delay: DelayConfig,
    /// Low-pass on the sensor channels.
    pub filter: FilterConfig,
    /// Correction of the measured force for the tracking error.
    pub force_correction: ForceCorrection,
    /// Contact detection.
    pub contact: ContactConfig,
    /// The foot's path in swing.
    pub swing: SwingConfig,
    /// Start-up and tare.
    pub start: StartConfig,
    /// Safety limits.
    pub safety: SafetyConfig,
    /// The overrun strategy of a real-time run (absent: the default, written only when set).
    #[serde(default, skip_serializing_if = "RealtimeConfig::is_default")]
    pub realtime: RealtimeConfig,
    /// The platform's leg speed and acceleration bounds by phase (stance, swing), switched at
    /// the measured contact (absent: the platform's own limits in both).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase_limits: Option<PhaseLimitsConfig>,
}

fn default_max_anchor_offset_m() -> f64 {
    0.01
}

fn is_zero_s(v: &f64) -> bool {
    *v == 0.0
}

impl Default for TransferConfig {
    /// The values of `configs/run-default.toml`'s `[transfer]` (a test checks they agree).
    fn default() -> Self {
        TransferConfig {
            control_period_ticks: 5,
            ground_origin_x_m: 0.0,
            touchdown_anchor: TouchdownAnchor::Model,
            max_anchor_offset_m: default_max_anchor_offset_m(),
            anchor_blend_time_s: 0.0,
            rollover: Rollover::MapCompression,
            delay: DelayConfig::Polynomial {
                order: 2,
                delay_s: 0.001,
            },
            filter: FilterConfig::Butterworth2 { cutoff_hz: 150.0 },
            force_correction: ForceCorrection::TrackingError {
                stiffness_n_per_m: None,
                error: TrackingErrorMeasure::AlongPylon,
            },
            contact: ContactConfig {
                on_threshold_n: 15.0,
                off_threshold_n: 8.0,
                debounce_ticks: 2,
                min_stance_time_s: 0.0,
            },
            swing: SwingConfig {
                retract_time_s: 0.06,
                lift_m: 0.01,
                clearance_m: 0.003,
                touchdown_pitch_tolerance_rad: 0.05,
                plan: SwingPlan::Fixed,
            },
            start: StartConfig {
                approach_time_s: 0.5,
                settle_time_s: 0.3,
                tare_time_s: 0.1,
            },
            safety: SafetyConfig {
                max_force_bw: 4.0,
                max_tracking_error_m: 0.01,
                max_hold_control_ticks: 20,
                park_timeout_s: 3.0,
                park_tolerance_m: 0.001,
            },
            realtime: RealtimeConfig::default(),
            phase_limits: None,
        }
    }
}

impl TransferConfig {
    /// Every value finite, in range and consistent; errors name the `transfer.*` key.
    pub fn validate(&self) -> Result<(), ParamError> {
        use Range as R;
        check(
            "transfer.control_period_ticks",
            f64::from(self.control_period_ticks),
            R::closed(1.0, 50.0, "base ticks"),
        )?;
        check(
            "transfer.ground_origin_x_m",
            self.ground_origin_x_m,
            R::closed(-0.3, 0.3, "m"),
        )?;
        check(
            "transfer.max_anchor_offset_m",
            self.max_anchor_offset_m,
            R::closed(0.0, 0.1, "m"),
        )?;
        check(
            "transfer.anchor_blend_time_s",
            self.anchor_blend_time_s,
            R::closed(0.0, 1.0, "s"),
        )?;
        match self.delay {
            DelayConfig::None => {}
            DelayConfig::Polynomial { order, delay_s } => {
                check(
                    "transfer.delay.order",
                    order as f64,
                    R::closed(0.0, 3.0, "(polynomial order)"),
                )?;
                check("transfer.delay.delay_s", delay_s, R::closed(0.0, 0.05, "s"))?;
            }
            DelayConfig::Estimated { order } => check(
                "transfer.delay.order",
                order as f64,
                R::closed(0.0, 3.0, "(polynomial order)"),
            )?,
        }
        if let FilterConfig::Butterworth2 { cutoff_hz } = self.filter {
            // Below a tenth of the 5 kHz sampling rate the bilinear warping stays small.
            check(
                "transfer.filter.cutoff_hz",
                cutoff_hz,
                R::closed(1.0, 2000.0, "Hz"),
            )?;
        }
        if let ForceCorrection::TrackingError {
            stiffness_n_per_m: Some(stiffness_n_per_m),
            ..
        } = self.force_correction
        {
            check(
                "transfer.force_correction.stiffness_n_per_m",
                stiffness_n_per_m,
                R::closed(0.0, 1e7, "N/m"),
            )?;
        }
        let c = &self.contact;
        check(
            "transfer.contact.on_threshold_n",
            c.on_threshold_n,
            R::positive(1000.0, "N"),
        )?;
        check(
            "transfer.contact.off_threshold_n",
            c.off_threshold_n,
            R::open(
                0.0,
                c.on_threshold_n,
                "N (below transfer.contact.on_threshold_n)",
            ),
        )?;
        check(
            "transfer.contact.debounce_ticks",
            f64::from(c.debounce_ticks),
            R::closed(1.0, 100.0, "base ticks"),
        )?;
        check(
            "transfer.contact.min_stance_time_s",
            c.min_stance_time_s,
            R::closed(0.0, 0.2, "s"),
        )?;
        let s = &self.swing;
        check(
            "transfer.swing.retract_time_s",
            s.retract_time_s,
            R::positive(1.0, "s"),
        )?;
        check("transfer.swing.lift_m", s.lift_m, R::closed(0.0, 0.1, "m"))?;
        check(
            "transfer.swing.clearance_m",
            s.clearance_m,
            R::closed(0.0, 0.1, "m"),
        )?;
        // Wider than the foot's whole pitch range in a swing would accept any landing.
        check(
            "transfer.swing.touchdown_pitch_tolerance_rad",
            s.touchdown_pitch_tolerance_rad,
            R::closed(0.0, 0.5, "rad"),
        )?;
        if let SwingPlan::PlatformLimits { margin } = s.plan {
            check(
                "transfer.swing.plan.margin",
                margin,
                R::closed(1.0, 5.0, "(times the platform's time-optimal move)"),
            )?;
        }
        let st = &self.start;
        check(
            "transfer.start.approach_time_s",
            st.approach_time_s,
            R::positive(10.0, "s"),
        )?;
        check(
            "transfer.start.settle_time_s",
            st.settle_time_s,
            R::closed(0.0, 10.0, "s"),
        )?;
        check(
            "transfer.start.tare_time_s",
            st.tare_time_s,
            R::closed(
                0.0,
                st.settle_time_s,
                "s (at most transfer.start.settle_time_s)",
            ),
        )?;
        let f = &self.safety;
        check(
            "transfer.safety.max_force_bw",
            f.max_force_bw,
            R::positive(20.0, "body weights"),
        )?;
        check(
            "transfer.safety.max_tracking_error_m",
            f.max_tracking_error_m,
            R::positive(0.1, "m"),
        )?;
        check(
            "transfer.safety.max_hold_control_ticks",
            f64::from(f.max_hold_control_ticks),
            R::closed(0.0, 10_000.0, "control ticks"),
        )?;
        check(
            "transfer.safety.park_timeout_s",
            f.park_timeout_s,
            R::positive(60.0, "s"),
        )?;
        check(
            "transfer.safety.park_tolerance_m",
            f.park_tolerance_m,
            R::positive(0.05, "m"),
        )?;
        if let Some(p) = &self.phase_limits {
            p.validate()?;
        }
        self.realtime.validate()
    }

    /// [`TransferConfig::validate`] plus the checks against the platform's legs (`legs`) and
    /// the model's shortest swing (`min_swing_time_s`): the phase limits within the platform's
    /// capability, their blend no longer than a swing.
    pub fn validate_with(
        &self,
        legs: &stewart::LegLimitsConfig,
        min_swing_time_s: f64,
    ) -> Result<(), ParamError> {
        self.validate()?;
        if let Some(p) = &self.phase_limits {
            p.validate_with(legs, min_swing_time_s)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tracking_error_is_measured_along_the_pylon_unless_compression_is_asked() {
        let parse = |extra: &str| {
            let text = format!("kind = \"tracking_error\"\n{extra}");
            toml::from_str::<ForceCorrection>(&text)
        };
        let along = ForceCorrection::TrackingError {
            stiffness_n_per_m: None,
            error: TrackingErrorMeasure::AlongPylon,
        };
        assert_eq!(parse("").unwrap(), along);
        assert_eq!(
            parse("error = \"compression\"").unwrap(),
            ForceCorrection::TrackingError {
                stiffness_n_per_m: None,
                error: TrackingErrorMeasure::Compression,
            }
        );
        let e = parse("error = \"pitch\"").unwrap_err().to_string();
        assert!(
            e.contains("along_pylon") && e.contains("compression"),
            "{e}"
        );
        // The default is written without the key (configs keep their text).
        assert!(!toml::to_string(&along).unwrap().contains("error ="));
    }

    #[test]
    fn default_is_valid_and_errors_name_the_key() {
        TransferConfig::default().validate().unwrap();
        let mut c = TransferConfig::default();
        c.contact.off_threshold_n = 20.0;
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("transfer.contact.off_threshold_n") && e.contains("20"),
            "{e}"
        );
        assert!(e.contains("(0, 15)"), "{e}");
        let c = TransferConfig {
            delay: DelayConfig::Polynomial {
                order: 4,
                delay_s: 0.001,
            },
            ..TransferConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("transfer.delay.order") && e.contains("[0, 3]"),
            "{e}"
        );
        let mut c = TransferConfig::default();
        c.safety.max_force_bw = f64::NAN;
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("transfer.safety.max_force_bw") && e.contains("NaN"),
            "{e}"
        );
        let c = TransferConfig {
            max_anchor_offset_m: 0.2,
            ..TransferConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("transfer.max_anchor_offset_m") && e.contains("[0, 0.1]"),
            "{e}"
        );
        for bad in [-0.01, 0.6, f64::NAN] {
            let mut c = TransferConfig::default();
            c.swing.touchdown_pitch_tolerance_rad = bad;
            let e = c.validate().unwrap_err().to_string();
            assert!(
                e.contains("transfer.swing.touchdown_pitch_tolerance_rad")
                    && e.contains("[0, 0.5]"),
                "{e}"
            );
        }
        // The swing plan's margin: one range check, the key named.
        for bad in [0.5, 6.0, f64::NAN] {
            let mut c = TransferConfig::default();
            c.swing.plan = SwingPlan::PlatformLimits { margin: bad };
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains("transfer.swing.plan.margin"), "{e}");
        }
        let mut c = TransferConfig::default();
        c.swing.plan = SwingPlan::PlatformLimits { margin: 1.2 };
        c.validate().unwrap();
        // Absent from a config: the fixed blend, and the default serialises without it.
        assert_eq!(TransferConfig::default().swing.plan, SwingPlan::Fixed);
        let text = toml::to_string(&TransferConfig::default().swing).unwrap();
        assert!(!text.contains("plan"), "{text}");
        let planned: SwingConfig = toml::from_str(&format!(
            "{text}\n[plan]\nkind = \"platform_limits\"\nmargin = 1.2\n"
        ))
        .unwrap();
        assert_eq!(planned.plan, SwingPlan::PlatformLimits { margin: 1.2 });
        // Absent from a config: the model's anchor, as before.
        assert_eq!(
            TransferConfig::default().touchdown_anchor,
            TouchdownAnchor::Model
        );
    }
}
