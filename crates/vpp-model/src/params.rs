//! Model configuration: the values of Table 1 and the choices the paper leaves open.
//!
//! Every value is validated by [`ModelConfig::validate`]: finite, in its range, and consistent
//! with the others. An error names the TOML key (as written under `[model.*]`), the value, and
//! what would be valid.

use serde::{Deserialize, Serialize};

/// Why a configuration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A value is NaN or infinite.
    #[error("`{key}` = {value} is not a finite number; valid: {valid}")]
    NotFinite {
        /// Full TOML key, e.g. `model.body.mass_kg`.
        key: String,
        /// The value found.
        value: f64,
        /// The valid range, in words.
        valid: String,
    },
    /// A finite value outside its range.
    #[error("`{key}` = {value} is out of range; valid: {valid}")]
    OutOfRange {
        /// Full TOML key.
        key: String,
        /// The value found.
        value: f64,
        /// The valid range, in words.
        valid: String,
    },
    /// Values that are each valid but not together.
    #[error("`{keys}` are inconsistent: {reason}")]
    Inconsistent {
        /// The keys involved.
        keys: &'static str,
        /// What is wrong and what would be valid.
        reason: String,
    },
}

/// Trunk (the whole body mass) and the points on it. Table 1: m_VPP, J_VPP, r_VPP, r_h.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyConfig {
    /// m_VPP: body mass in kg, lumped in the trunk.
    pub mass_kg: f64,
    /// J_VPP: trunk moment of inertia about the CoM, kg m^2.
    pub inertia_kg_m2: f64,
    /// r_VPP: distance CoM -> virtual pivot point along the trunk axis (upwards), m.
    pub vpp_distance_m: f64,
    /// r_h: distance CoM -> hip along the trunk axis (downwards), m.
    pub hip_distance_m: f64,
    /// g: gravitational acceleration, m/s^2 (not in Table 1; 9.81).
    pub gravity_mps2: f64,
}

/// The intact, massless spring leg(s). Table 1: l_0,L = l_0,R, k_L, alpha_0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegConfig {
    /// l_0: rest length of an intact leg, m.
    pub rest_length_m: f64,
    /// k_L: stiffness of an intact leg, N/m.
    pub stiffness_n_per_m: f64,
    /// alpha_0: touch-down angle between leg and ground, degrees, in (0, 90).
    pub touchdown_angle_deg: f64,
    /// Minimum swing: a leg that took off may not touch down again before this time, s
    /// (absent: 0, no minimum). Without it a leg can take off and touch down again within one
    /// tick, when its spring is back at rest length while its foot is still at the ground.
    #[serde(default)]
    pub min_swing_time_s: f64,
}

/// The right leg of the amputee model (Section 3.1.1, Eq. (8)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmputatedLegConfig {
    /// l_0,u: rest length of the residual (upper) leg spring, hip -> interface point, m.
    pub upper_rest_length_m: f64,
    /// k_u: stiffness of the residual leg spring, N/m.
    pub upper_stiffness_n_per_m: f64,
    /// d_u: damping of the residual leg, N s/m (= kg/s).
    pub upper_damping_n_s_per_m: f64,
    /// m_IFP: interface point mass at the ankle, kg.
    pub interface_mass_kg: f64,
    /// h_f: height of the prosthetic foot (interface point above the ground), m.
    pub foot_height_m: f64,
}

/// Centre-of-pressure shift of Eq. (9) and the foot geometry it needs (not given in the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CopShiftConfig {
    /// Apply the CoP shift to both legs of the original VPP model (`--model vpp`).
    pub in_vpp_model: bool,
    /// Apply the CoP shift to both legs of the amputee model (`--model amputee`).
    pub in_amputee_model: bool,
    /// l_h: heel length, distance from the foot point back to the heel, m.
    pub heel_length_m: f64,
    /// l_ff: forefoot length, distance from the foot point forward to the toe, m.
    pub forefoot_length_m: f64,
    /// alpha_TO: leg angle at which the CoP reaches the toe, degrees, in (90, 180).
    pub takeoff_angle_deg: f64,
}

/// The analytic stand-in for the prosthetic foot: a spring-damper between the interface point
/// and the ground along the leg axis. It turns the amputee model into the numerical twin that a
/// HiL run is compared with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalyticFootConfig {
    /// Axial stiffness of the foot, N/m.
    pub stiffness_n_per_m: f64,
    /// Axial damping of the foot, N s/m.
    pub damping_n_s_per_m: f64,
}

/// Initial state, Table 1 (a left-midstance state in single support of the left leg).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// x_0: horizontal CoM position, m. The left foot point is placed under it.
    pub x_m: f64,
    /// y_0: CoM height, m.
    pub y_m: f64,
    /// dx_0: forward CoM speed, m/s.
    pub vx_mps: f64,
    /// dy_0: vertical CoM speed, m/s.
    pub vy_mps: f64,
    /// phi_VPP,0: trunk pitch, rad (positive = forward).
    pub pitch_rad: f64,
    /// dphi_VPP,0: trunk pitch rate, rad/s.
    pub pitch_rate_radps: f64,
    /// l_u,0: the residual leg's length (hip -> interface point), m; absent: at rest, l_0,u
    /// (not in Table 1; a periodic gait found by `hil-cli gait find` starts where its interface
    /// point is at the left midstance). The amputee model only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper_length_m: Option<f64>,
    /// dl_u/dt at the start, m/s; absent: 0. The amputee model only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper_rate_mps: Option<f64>,
}

/// Time integration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegrationConfig {
    /// dT_hat: explicit Euler step, s (Table 1: 0.0002 s).
    pub time_step_s: f64,
}

/// The stride-to-stride stabiliser (`[model.stabiliser]`; absent: `kind = "none"`). Not in the
/// paper, which walked one stride: the foot-placement rule of walking models, which sets each
/// leg's next angle of attack from the forward speed measured at the other leg's midstance
/// (Raibert 1986, *Legged Robots That Balance*, ch. 2, for hopping; applied to the angle of
/// attack of spring-mass and VPP walkers, e.g. Seyfarth et al. 2003, J. Biomech. 36:469, and
/// Maus et al. 2010, J. Theor. Biol. 264:152 for the VPP model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum StabiliserConfig {
    /// Every swing leg is held at alpha_0 (the paper's model).
    #[default]
    None,
    /// Foot placement from the midstance speed:
    /// `alpha_td,other = alpha_0 + k_v (v_mid,j - v_ref,j)`, limited to `alpha_0 +- max`, set
    /// when the CoM passes over the foot point of the stance leg `j` (its midstance), with
    /// `v_mid,j` the forward CoM speed there (interpolated between the two ticks around the
    /// crossing); it applies to the other leg's next touch-down (at once if it swings). At the
    /// run's start (left midstance) the right leg's angle is set from the initial speed.
    FootPlacement {
        /// k_v: change of the angle of attack per m/s of speed above the reference,
        /// deg/(m/s). Positive: a faster walker lands the next leg steeper.
        speed_gain_deg_per_mps: f64,
        /// v_ref at left midstance (sets the right leg's next angle), m/s.
        left_midstance_speed_mps: f64,
        /// v_ref at right midstance (sets the left leg's next angle), m/s.
        right_midstance_speed_mps: f64,
        /// The largest change of the angle of attack from alpha_0, deg.
        max_angle_change_deg: f64,
    },
}

impl StabiliserConfig {
    /// True for `kind = "none"` (the default, not written out when a config is serialised).
    pub fn is_none(&self) -> bool {
        matches!(self, StabiliserConfig::None)
    }

    /// Checks the values (ranges, and alpha_0 +- the largest change inside (0, 90) deg).
    fn validate(&self, touchdown_angle_deg: f64) -> Result<(), ParamError> {
        let StabiliserConfig::FootPlacement {
            speed_gain_deg_per_mps,
            left_midstance_speed_mps,
            right_midstance_speed_mps,
            max_angle_change_deg,
        } = *self
        else {
            return Ok(());
        };
        for (key, value, range) in [
            (
                "model.stabiliser.speed_gain_deg_per_mps",
                speed_gain_deg_per_mps,
                Range::closed(-200.0, 200.0, "deg/(m/s)"),
            ),
            (
                "model.stabiliser.left_midstance_speed_mps",
                left_midstance_speed_mps,
                Range::positive(5.0, "m/s"),
            ),
            (
                "model.stabiliser.right_midstance_speed_mps",
                right_midstance_speed_mps,
                Range::positive(5.0, "m/s"),
            ),
            (
                "model.stabiliser.max_angle_change_deg",
                max_angle_change_deg,
                Range::closed(0.0, 30.0, "deg"),
            ),
        ] {
            check(key, value, range)?;
        }
        let (lo, hi) = (
            touchdown_angle_deg - max_angle_change_deg,
            touchdown_angle_deg + max_angle_change_deg,
        );
        if lo <= 0.0 || hi >= 90.0 {
            return Err(ParamError::Inconsistent {
                keys: "model.stabiliser.max_angle_change_deg, model.leg.touchdown_angle_deg",
                reason: format!(
                    "the angle of attack alpha_0 +- max_angle_change_deg = [{lo}, {hi}] deg must \
                     stay inside (0, 90) deg"
                ),
            });
        }
        Ok(())
    }
}

/// When a run counts as a fall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FallConfig {
    /// The model has fallen when the hip drops below this height, m.
    pub min_hip_height_m: f64,
    /// ... or when the trunk pitches beyond this magnitude, rad.
    pub max_trunk_pitch_rad: f64,
}

/// All parameters of the walking model, as under `[model]` in a config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Trunk.
    pub body: BodyConfig,
    /// Intact leg(s).
    pub leg: LegConfig,
    /// Amputated (right) leg.
    pub amputated_leg: AmputatedLegConfig,
    /// CoP shift, Eq. (9).
    pub cop_shift: CopShiftConfig,
    /// Analytic prosthetic foot of the numerical twin.
    pub analytic_foot: AnalyticFootConfig,
    /// Initial conditions.
    pub initial: InitialConfig,
    /// Integration.
    pub integration: IntegrationConfig,
    /// Fall detection.
    pub fall: FallConfig,
    /// The stride-to-stride stabiliser (absent: none, the paper's model).
    #[serde(default, skip_serializing_if = "StabiliserConfig::is_none")]
    pub stabiliser: StabiliserConfig,
}

/// One end of a [`Range`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum End {
    /// No bound on this side (the value must still be finite).
    Unbounded,
    /// The end itself is outside.
    Open(f64),
    /// The end itself is inside.
    Closed(f64),
}

/// A valid range of finite numbers with its unit, e.g. `(0, 500] kg`, `[0, inf) s`, and an
/// optional note on where a derived end comes from: the one form of range check that every
/// config of the workspace uses ([`check`], [`check_with`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    lo: End,
    hi: End,
    unit: &'static str,
    note: &'static str,
}

impl Range {
    const fn new(lo: End, hi: End, unit: &'static str) -> Range {
        Range {
            lo,
            hi,
            unit,
            note: "",
        }
    }
    /// `[lo, hi]` in `unit`.
    pub const fn closed(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range::new(End::Closed(lo), End::Closed(hi), unit)
    }
    /// `(0, hi]` in `unit`.
    pub const fn positive(hi: f64, unit: &'static str) -> Range {
        Range::open_closed(0.0, hi, unit)
    }
    /// `(lo, hi)` in `unit`.
    pub const fn open(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range::new(End::Open(lo), End::Open(hi), unit)
    }
    /// `(lo, hi]` in `unit`.
    pub const fn open_closed(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range::new(End::Open(lo), End::Closed(hi), unit)
    }
    /// `[lo, hi)` in `unit`.
    pub const fn closed_open(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range::new(End::Closed(lo), End::Open(hi), unit)
    }
    /// `(lo, inf)` in `unit`.
    pub const fn greater_than(lo: f64, unit: &'static str) -> Range {
        Range::new(End::Open(lo), End::Unbounded, unit)
    }
    /// `[lo, inf)` in `unit`.
    pub const fn at_least(lo: f64, unit: &'static str) -> Range {
        Range::new(End::Closed(lo), End::Unbounded, unit)
    }
    /// Any finite number in `unit`.
    pub const fn finite(unit: &'static str) -> Range {
        Range::new(End::Unbounded, End::Unbounded, unit)
    }
    /// The same range with a note, e.g. where a derived end comes from.
    pub const fn note(self, note: &'static str) -> Range {
        Range { note, ..self }
    }
    /// True if `v` is finite and inside (false for NaN and infinities).
    pub fn contains(&self, v: f64) -> bool {
        let above = match self.lo {
            End::Unbounded => true,
            End::Open(lo) => v > lo,
            End::Closed(lo) => v >= lo,
        };
        let below = match self.hi {
            End::Unbounded => true,
            End::Open(hi) => v < hi,
            End::Closed(hi) => v <= hi,
        };
        v.is_finite() && above && below
    }
    /// The range in words, e.g. `a number in (0, 500] kg`, `a number > 0 m/s`,
    /// `a number in [0, 0.97) m (below the initial hip height)`.
    pub fn describe(&self) -> String {
        let range = match (self.lo, self.hi) {
            (End::Unbounded, End::Unbounded) => "a finite number".to_string(),
            (End::Open(lo), End::Unbounded) => format!("a number > {lo}"),
            (End::Closed(lo), End::Unbounded) => format!("a number >= {lo}"),
            (End::Unbounded, End::Open(hi)) => format!("a number < {hi}"),
            (End::Unbounded, End::Closed(hi)) => format!("a number <= {hi}"),
            (End::Open(lo) | End::Closed(lo), End::Open(hi) | End::Closed(hi)) => {
                let open = if matches!(self.lo, End::Open(_)) {
                    "("
                } else {
                    "["
                };
                let close = if matches!(self.hi, End::Open(_)) {
                    ")"
                } else {
                    "]"
                };
                format!("a number in {open}{lo}, {hi}{close}")
            }
        };
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let note = if self.note.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.note)
        };
        format!("{range}{unit}{note}")
    }
}

/// Checks one value: finite and inside its range; the error names the key, the value and the
/// valid range.
pub fn check(key: &str, value: f64, range: Range) -> Result<(), ParamError> {
    check_with(key, value, range, |v| range.contains(v))
}

/// [`check`] for a range whose test is not literally [`Range::contains`] (a derived end that
/// is checked the other way round): `value` must be finite and `ok(value)` hold; the error
/// gives `range` as the valid range.
pub fn check_with(
    key: &str,
    value: f64,
    range: Range,
    ok: impl Fn(f64) -> bool,
) -> Result<(), ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite {
            key: key.to_string(),
            value,
            valid: range.describe(),
        });
    }
    if !ok(value) {
        return Err(ParamError::OutOfRange {
            key: key.to_string(),
            value,
            valid: range.describe(),
        });
    }
    Ok(())
}

/// Whether explicit Euler is stable on `m x'' + d x' + k x = 0` with step `dt`: the update
/// matrix `[[1, dt], [-k dt / m, 1 - d dt / m]]` has both eigenvalues inside the unit circle
/// (Jury's test on `z^2 - (2 - c) z + (1 - c + w)`, `c = d dt / m`, `w = k dt^2 / m`):
/// `0 < c - w < 2` and `4 - 2 c + w > 0`. An undamped oscillator (`d = 0`) is never stable.
pub fn explicit_euler_stable(
    mass_kg: f64,
    stiffness_n_per_m: f64,
    damping_n_s_per_m: f64,
    dt_s: f64,
) -> bool {
    let c = damping_n_s_per_m * dt_s / mass_kg;
    let w = stiffness_n_per_m * dt_s * dt_s / mass_kg;
    c - w > 0.0 && c - w < 2.0 && 4.0 - 2.0 * c + w > 0.0
}

/// The interface mass `m` on stiffness `k` and damping `d` must be stable under explicit Euler
/// ([`explicit_euler_stable`]); `what` names the mode, `keys` the config keys involved.
fn check_euler(
    keys: &'static str,
    what: &str,
    (m, k, d, dt): (f64, f64, f64, f64),
) -> Result<(), ParamError> {
    if explicit_euler_stable(m, k, d, dt) {
        return Ok(());
    }
    Err(ParamError::Inconsistent {
        keys,
        reason: format!(
            "explicit Euler is unstable for the interface mass {what} (m = {m} kg, k = {k} N/m, \
             d = {d} N s/m, dT = {dt} s): it needs 0 < c - w < 2 and 4 - 2c + w > 0 with \
             c = d dT/m = {:.3}, w = k dT^2/m = {:.3}",
            d * dt / m,
            k * dt * dt / m
        ),
    })
}

/// Checks fields of one config section in order with [`check`]; each key is
/// `<section>.<field>`, the field's name as written in the TOML.
macro_rules! check_fields {
    ($config:expr, $section:literal, { $($field:ident: $range:expr),+ $(,)? }) => {
        $(check(concat!($section, ".", stringify!($field)), $config.$field, $range)?;)+
    };
}

impl ModelConfig {
    /// Checks every value against its physical range and the values against each other; the
    /// first problem found is returned.
    pub fn validate(&self) -> Result<(), ParamError> {
        use Range as R;
        let b = &self.body;
        let l = &self.leg;
        let a = &self.amputated_leg;
        let c = &self.cop_shift;
        let f = &self.analytic_foot;
        let i = &self.initial;
        check_fields!(b, "model.body", {
            mass_kg: R::positive(500.0, "kg"),
            inertia_kg_m2: R::positive(100.0, "kg m^2"),
            vpp_distance_m: R::closed(0.0, 2.0, "m"),
            hip_distance_m: R::closed(0.0, 1.0, "m"),
            gravity_mps2: R::closed(1.0, 30.0, "m/s^2"),
        });
        check_fields!(l, "model.leg", {
            rest_length_m: R::positive(3.0, "m"),
            stiffness_n_per_m: R::positive(1e7, "N/m"),
            touchdown_angle_deg: R::open(0.0, 90.0, "deg"),
            min_swing_time_s: R::closed(0.0, 1.0, "s"),
        });
        check_fields!(a, "model.amputated_leg", {
            upper_rest_length_m: R::positive(3.0, "m"),
            upper_stiffness_n_per_m: R::positive(1e7, "N/m"),
            upper_damping_n_s_per_m: R::closed(0.0, 1e5, "N s/m"),
            interface_mass_kg: R::positive(10.0, "kg"),
            foot_height_m: R::positive(0.5, "m"),
        });
        check_fields!(c, "model.cop_shift", {
            heel_length_m: R::closed(0.0, 0.15, "m"),
            forefoot_length_m: R::closed(0.0, 0.3, "m"),
            takeoff_angle_deg: R::open(90.0, 180.0, "deg"),
        });
        check_fields!(f, "model.analytic_foot", {
            stiffness_n_per_m: R::positive(1e7, "N/m"),
            damping_n_s_per_m: R::closed(0.0, 1e5, "N s/m"),
        });
        check_fields!(i, "model.initial", {
            x_m: R::closed(-1e3, 1e3, "m"),
            y_m: R::positive(3.0, "m"),
            vx_mps: R::positive(5.0, "m/s (forward)"),
            vy_mps: R::closed(-5.0, 5.0, "m/s"),
            pitch_rad: R::closed(-1.0, 1.0, "rad"),
            pitch_rate_radps: R::closed(-10.0, 10.0, "rad/s"),
        });
        check_fields!(self.integration, "model.integration", {
            time_step_s: R::closed(1e-6, 1e-3, "s"),
        });
        if let Some(v) = i.upper_length_m {
            check(
                "model.initial.upper_length_m",
                v,
                Range::closed(
                    0.5 * a.upper_rest_length_m,
                    1.5 * a.upper_rest_length_m,
                    "m (within 50 % of l_0,u)",
                ),
            )?;
        }
        if let Some(v) = i.upper_rate_mps {
            check(
                "model.initial.upper_rate_mps",
                v,
                Range::closed(-5.0, 5.0, "m/s"),
            )?;
        }
        let inconsistent =
            |keys: &'static str, reason: String| Err(ParamError::Inconsistent { keys, reason });
        if b.hip_distance_m >= l.rest_length_m {
            return inconsistent(
                "model.body.hip_distance_m, model.leg.rest_length_m",
                format!("the hip ({} m below the CoM) must be closer to the CoM than a leg is long ({} m)", b.hip_distance_m, l.rest_length_m),
            );
        }
        if a.interface_mass_kg >= 0.1 * b.mass_kg {
            return inconsistent(
                "model.amputated_leg.interface_mass_kg, model.body.mass_kg",
                format!(
                    "the interface mass ({} kg) must be much smaller than the body mass ({} kg): \
                     below 10 % of it (Section 3.1.1: m_IFP << m_VPP)",
                    a.interface_mass_kg, b.mass_kg
                ),
            );
        }
        let prosthetic_leg_m = a.upper_rest_length_m + a.foot_height_m;
        if (prosthetic_leg_m - l.rest_length_m).abs() > 1e-6 {
            return inconsistent(
                "model.amputated_leg.upper_rest_length_m, model.amputated_leg.foot_height_m, model.leg.rest_length_m",
                format!(
                    "the prosthetic leg l_0,u + h_f = {prosthetic_leg_m} m must have the intact leg's rest length \
                     l_0 = {} m (Table 1: 0.84 m + 0.16 m = 1 m)",
                    l.rest_length_m
                ),
            );
        }
        let hip_y = i.y_m - b.hip_distance_m * i.pitch_rad.cos();
        if hip_y <= 0.0 || hip_y >= l.rest_length_m {
            return inconsistent(
                "model.initial.y_m, model.initial.pitch_rad, model.body.hip_distance_m, model.leg.rest_length_m",
                format!(
                    "the run starts in left stance, so the hip (y - r_h cos(pitch) = {hip_y} m) must be above \
                     the ground and below the leg rest length ({} m)",
                    l.rest_length_m
                ),
            );
        }
        check(
            "model.fall.min_hip_height_m",
            self.fall.min_hip_height_m,
            Range::closed_open(0.0, hip_y, "m").note("below the initial hip height"),
        )?;
        check(
            "model.fall.max_trunk_pitch_rad",
            self.fall.max_trunk_pitch_rad,
            Range::open_closed(i.pitch_rad.abs(), std::f64::consts::PI, "rad")
                .note("above the initial |pitch|"),
        )?;
        // The residual leg in swing (k_u, d_u on m_IFP) is integrated by every amputee run.
        check_euler(
            "model.amputated_leg.interface_mass_kg, model.amputated_leg.upper_stiffness_n_per_m, \
             model.amputated_leg.upper_damping_n_s_per_m, model.integration.time_step_s",
            "on the residual leg",
            (
                a.interface_mass_kg,
                a.upper_stiffness_n_per_m,
                a.upper_damping_n_s_per_m,
                self.integration.time_step_s,
            ),
        )?;
        self.stabiliser.validate(l.touchdown_angle_deg)?;
        Ok(())
    }

    /// The interface mode of the amputee model with the analytic foot in stance: the interface
    /// mass between the residual leg and the foot, `k = k_u + k_foot`, `d = d_u + d_foot`. The
    /// numerical twin (`sim::run` with the amputee model) refuses a config for which explicit
    /// Euler is unstable there; a bench with a real foot has its own foot.
    pub fn check_analytic_foot_stability(&self) -> Result<(), ParamError> {
        let a = &self.amputated_leg;
        let f = &self.analytic_foot;
        check_euler(
            "model.amputated_leg.upper_stiffness_n_per_m, model.amputated_leg.upper_damping_n_s_per_m, \
             model.analytic_foot.stiffness_n_per_m, model.analytic_foot.damping_n_s_per_m, \
             model.amputated_leg.interface_mass_kg, model.integration.time_step_s",
            "between the residual leg and the analytic foot in stance (k = k_u + k_foot, d = d_u + d_foot)",
            (
                a.interface_mass_kg,
                a.upper_stiffness_n_per_m + f.stiffness_n_per_m,
                a.upper_damping_n_s_per_m + f.damping_n_s_per_m,
                self.integration.time_step_s,
            ),
        )
    }
}

impl ModelConfig {
    /// Table 1 of the paper exactly as printed, completed with the values the paper does not
    /// give (g, foot geometry, take-off angle, analytic foot, fall criteria); see
    /// `configs/insam2021-table1.toml`, which must equal this.
    pub fn insam2021_table1() -> ModelConfig {
        ModelConfig {
            body: BodyConfig {
                mass_kg: 30.0,
                inertia_kg_m2: 3.0,
                vpp_distance_m: 0.25,
                hip_distance_m: 0.1,
                gravity_mps2: 9.81,
            },
            leg: LegConfig {
                rest_length_m: 1.0,
                stiffness_n_per_m: 5.4e3,
                touchdown_angle_deg: 75.0,
                min_swing_time_s: 0.05,
            },
            amputated_leg: AmputatedLegConfig {
                upper_rest_length_m: 0.84,
                upper_stiffness_n_per_m: 1.1e3,
                upper_damping_n_s_per_m: 4.69,
                interface_mass_kg: 0.005,
                foot_height_m: 0.16,
            },
            cop_shift: CopShiftConfig {
                in_vpp_model: false,
                in_amputee_model: true,
                heel_length_m: 0.05,
                forefoot_length_m: 0.13,
                takeoff_angle_deg: 105.0,
            },
            analytic_foot: AnalyticFootConfig {
                stiffness_n_per_m: 60.0e3,
                damping_n_s_per_m: 0.0,
            },
            initial: InitialConfig {
                x_m: 0.0,
                y_m: 1.0709,
                vx_mps: 0.97633,
                vy_mps: 0.0,
                pitch_rad: 0.0,
                pitch_rate_radps: -0.0071,
                upper_length_m: None,
                upper_rate_mps: None,
            },
            integration: IntegrationConfig {
                time_step_s: 0.0002,
            },
            fall: FallConfig {
                min_hip_height_m: 0.5,
                max_trunk_pitch_rad: 1.0,
            },
            stabiliser: StabiliserConfig::None,
        }
    }
}

/// The default configuration (`configs/default.toml`): Table 1 with a residual leg that can
/// carry the body. See the README for the numbers behind it.
pub fn default_model_config() -> ModelConfig {
    let mut c = ModelConfig::insam2021_table1();
    c.amputated_leg.upper_stiffness_n_per_m = 5.934e3;
    c.amputated_leg.upper_damping_n_s_per_m = 36.3;
    c
}
