//! Serde configuration of the platform: geometry, leg limits, leg controller and
//! QP workspace limiter.
//!
//! Every key carries its unit in its name (`_m`, `_mps`, `_mps2`, `_n`, `_kg`,
//! `_deg`, `_s`, `_hz`). All structs use `#[serde(deny_unknown_fields)]`, so a
//! misspelt key is refused by the parser. Parsing does not validate; validation
//! happens in [`crate::Geometry::new`], [`crate::LegController::new`] and
//! [`crate::WorkspaceLimiter::new`] (each error names the key, the value and
//! the valid range).
//!
//! The shipped default (`configs/stewart-default.toml`, equal to
//! [`StewartConfig::default`]) describes a laboratory hexapod sized for the stance
//! phase of a prosthetic foot. The paper (Insam et al. 2021, Sec. 3.2) gives no
//! numbers for its in-house platform, so the defaults are chosen as follows:
//!
//! * **Anchors**: base joints on a 0.50 m circle, top joints on a 0.30 m circle,
//!   each pair 2 x 15 deg (base) / 2 x 10 deg (top) apart; neutral height 0.70 m.
//!   This gives a neutral leg length of about 0.77 m and legs inclined ~23 deg from
//!   vertical: stiff vertically (the main GRF direction) while still giving
//!   horizontal authority for the foot's fore-aft shear and roll-over rotation.
//! * **Stroke** 0.62 m .. 0.92 m, i.e. about +-0.15 m around neutral: more than
//!   the ~0.1 m of vertical foot/ground excursion of a stance phase plus the
//!   roll-over tilt (~20 deg) of the ground plane.
//! * **Leg speed** 0.5 m/s and **acceleration** 10 m/s^2 (about 1 g): stance
//!   motion of the foot interface is below 0.5 m/s; the acceleration is what a
//!   ball-screw electric cylinder with a servo motor typically gives.
//! * **Leg force** 4 kN: the vertical GRF of the 30 kg VPP model peaks at about
//!   1.1 x body weight (~330 N; a full-weight subject ~900 N), shared by six
//!   inclined legs, plus the inertia of the moving mass; 4 kN leaves margin for
//!   the steep GRF rise during forefoot roll-over (where the paper's platform ran
//!   at its limits).
//! * **Moving mass**: 25 kg platform (top plate, Kistler 9129AA force plate and
//!   foot adapter) and 2.5 kg per leg (piston, nut, rod end). Platform inertia
//!   about the top-plate origin: a uniform 25 kg disk of radius 0.35 m
//!   ([`DEFAULT_PLATFORM_INERTIA_KG_M2`], consistent with the virtual bench's
//!   `mount.top_plate_radius_m`). Not modelled: the ~1 kg foot and sensor lower
//!   half hanging below, and the legs' rotation about their base joints (on the
//!   virtual bench, 3 kg cylinders and the pistons make up about 30 % of the
//!   sway-mode mass); the velocity loop tolerates that (stewart's
//!   `tests/platform_steps.rs` run an ideal plant that carries both). No payload
//!   by default (`legs.payload_mass_kg` = 0).
//! * **Controller**: velocity loop 40 Hz, position loop 8 Hz bandwidth at dT =
//!   1 ms, acceleration demands mixed through the leg-space mass matrix (see
//!   [`LegControllerConfig`] for why this deviates from the paper).

use serde::{Deserialize, Serialize};

/// Whole-platform configuration (the root of `configs/stewart-default.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StewartConfig {
    /// Anchor points and neutral height.
    pub geometry: GeometryConfig,
    /// Per-leg stroke, speed, acceleration and force limits, moving masses.
    pub legs: LegLimitsConfig,
    /// Cascaded per-leg position/velocity controller.
    pub controller: LegControllerConfig,
    /// QP workspace limiter (clarabel).
    pub limiter: LimiterConfig,
}

/// Anchor points of a 6-6 hexapod.
///
/// Either the parametric description (`base_radius_m`, `base_half_angle_deg`,
/// `top_radius_m`, `top_half_angle_deg`) or explicit points (`base_anchors_m`,
/// `top_anchors_m`, six `[x, y, z]` each) must be given, not both.
///
/// Parametric layout (the classic 6-6 arrangement): base joint pairs centred at
/// 0, 120, 240 deg about the base z axis, each member at +-`base_half_angle_deg`;
/// top pairs centred at 60, 180, 300 deg. Leg `2k` joins the base joint at
/// `120k - base_half_angle` to the top joint at `120k - 60 + top_half_angle`, leg
/// `2k+1` joins `120k + base_half_angle` to `120k + 60 - top_half_angle`. Base
/// anchors lie in the base frame's z = 0 plane, top anchors in the top-plate
/// frame's z = 0 plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryConfig {
    /// Radius of the base joint circle, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_radius_m: Option<f64>,
    /// Half of the angle between the two base joints of a pair, deg (0 < a < 60).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_half_angle_deg: Option<f64>,
    /// Radius of the top-plate joint circle, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_radius_m: Option<f64>,
    /// Half of the angle between the two top joints of a pair, deg (0 < a < 60).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_half_angle_deg: Option<f64>,
    /// Explicit base anchor points in the base frame, m (overrides the parametric form).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_anchors_m: Option<[[f64; 3]; 6]>,
    /// Explicit top anchor points in the top-plate frame, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_anchors_m: Option<[[f64; 3]; 6]>,
    /// Height of the top-plate frame origin above the base frame origin in the
    /// neutral (home) pose, m. The neutral pose has no rotation.
    pub neutral_height_m: f64,
}

/// Limits of each (identical) leg and the moving masses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegLimitsConfig {
    /// Minimum leg length (joint centre to joint centre), m.
    pub stroke_min_length_m: f64,
    /// Maximum leg length, m.
    pub stroke_max_length_m: f64,
    /// Maximum absolute leg speed, m/s.
    pub max_speed_mps: f64,
    /// Maximum absolute leg acceleration, m/s^2.
    pub max_accel_mps2: f64,
    /// Maximum absolute leg force (drive output), N.
    pub max_force_n: f64,
    /// Moving mass of the top plate with everything mounted on it, kg.
    pub platform_mass_kg: f64,
    /// Moving mass of one leg (piston/nut/rod end), kg.
    pub leg_moving_mass_kg: f64,
    /// Moments of inertia `[Ixx, Iyy, Izz]` of the moving platform
    /// (`platform_mass_kg`) about the top-plate frame **origin**, along the
    /// top-plate axes (assumed principal there), kg m^2. Each > 0, and they must
    /// meet the triangle inequality (`Ixx + Iyy >= Izz` etc.). Used by the
    /// leg-space mass matrix of the velocity loop (see [`LegControllerConfig`]).
    /// About the CoM (less the parallel-axis share of `platform_com_m`) the
    /// principal moments must also meet the triangle inequality (a physical
    /// body). Absent (TOMLs older than the mass matrix):
    /// [`DEFAULT_PLATFORM_INERTIA_KG_M2`], the default 25 kg plate's; give it
    /// whenever `platform_mass_kg` or the plate differ from the default.
    #[serde(default = "default_platform_inertia_kg_m2")]
    pub platform_inertia_kg_m2: [f64; 3],
    /// Centre of mass of `platform_mass_kg` in the top-plate frame, m (within
    /// 1 m of the origin). Absent: the origin.
    #[serde(default)]
    pub platform_com_m: [f64; 3],
    /// Optional point-mass payload rigidly fixed to the top plate (e.g. a test
    /// weight), kg, 0 ..= 200 ([`crate::geometry::MAX_PAYLOAD_MASS_KG`]), not
    /// part of `platform_mass_kg`; also in the scalar effective leg mass. Absent: 0.
    #[serde(default)]
    pub payload_mass_kg: f64,
    /// Position of the payload in the top-plate frame, m (within 1 m of the
    /// origin). Absent: the origin.
    #[serde(default)]
    pub payload_com_m: [f64; 3],
}

/// Cascaded leg controller: P position loop -> PI velocity loop, with velocity
/// and (optional) acceleration feedforward, force saturation and back-calculation
/// anti-windup.
///
/// Gains are derived from bandwidths and a mass. A lone [`crate::LegController`]
/// uses the scalar effective leg mass `m = leg_moving_mass_kg +
/// (platform_mass_kg + payload_mass_kg) / 6`. The [`crate::PlatformController`]
/// instead maps the six legs'
/// acceleration demands through the leg-space mass matrix
///
/// ```text
/// M_q = J^-T M_x J^-1 + leg_moving_mass_kg I
/// ```
///
/// (`M_x` the platform's 6x6 rigid-body mass matrix about the top-plate origin
/// in base coordinates, from `legs.platform_mass_kg`, `legs.platform_inertia_kg_m2`,
/// `legs.platform_com_m` and the payload, evaluated at the commanded pose every
/// tick), so that every Cartesian mode gets the design bandwidths.
///
/// **Deviation from the paper.** The paper's leg control is purely
/// decentralised (one SISO loop per leg). That works on a real hexapod because
/// its ball-screw drives reflect a large rotor inertia (`J_rotor (2 pi /
/// pitch)^2`, typically tens to hundreds of kg per leg) that dominates the
/// plate's share, so every leg sees nearly the same mass in every mode. The
/// simulated direct drives have no reflected rotor inertia: in the sway modes
/// (x translation + tilt about y, y + tilt about x) each leg must move about
/// 88 kg, 13x the 6.67 kg of vertical motion, so a loop tuned for one scalar
/// mass crosses over at ~19 rad/s, below the position loop and the PI corner
/// (both 50 rad/s): negative phase margin and a growing 6.8 Hz sway. Hence the
/// mass-matrix mixing; the integrators stay per leg, in force units (they carry
/// the static load), each leg force is clamped to `legs.max_force_n` after the
/// mixing and a saturated leg freezes its own integrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegControllerConfig {
    /// Controller sample time dT, s (paper: 1 ms).
    pub sample_time_s: f64,
    /// Position loop bandwidth (P gain = 2 pi f), Hz.
    pub position_bandwidth_hz: f64,
    /// Velocity loop bandwidth (P gain = m 2 pi f), Hz.
    pub velocity_bandwidth_hz: f64,
    /// Integral time of the velocity PI, s.
    pub velocity_integral_time_s: f64,
    /// Back-calculation anti-windup tracking time, s.
    pub anti_windup_tracking_time_s: f64,
    /// Gain on the velocity feedforward (1 = full), dimensionless.
    pub velocity_feedforward_gain: f64,
    /// Gain on the acceleration (mass x accel) feedforward (0 = off), dimensionless.
    pub acceleration_feedforward_gain: f64,
}

/// Settings of the QP workspace limiter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimiterConfig {
    /// Weight of the translation error in the objective, 1/m^2.
    pub translation_weight_per_m2: f64,
    /// Weight of the rotation error in the objective, 1/rad^2.
    pub rotation_weight_per_rad2: f64,
    /// Margin kept inside every leg-length bound of the QP, m (absorbs solver
    /// tolerance so the exact post-check passes).
    pub margin_m: f64,
    /// Clarabel `max_iter`; a solve that needs more counts as failed (hold:
    /// brake to a stop along the last motion, then hold).
    pub max_iterations: u32,
    /// Clarabel `time_limit`, s; `0` disables it (deterministic). A solve that
    /// runs longer counts as failed (hold).
    pub time_limit_s: f64,
    /// How each QP is solved: `"active_set_first"` (default) or `"clarabel"`
    /// ([`QpSolver`]). Both give the same commands bit for bit; the first is faster.
    #[serde(default)]
    pub qp_solver: QpSolver,
}

/// How the limiter solves its QP (`limiter.qp_solver`). clarabel stays the solver of
/// record: the active-set step answers only where its answer is, by construction, the one
/// clarabel's polished solution would give bit for bit, and hands every other QP to clarabel
/// (`stewart::qp` module docs; `transfer`'s `limiter_solvers` test holds the two equal over
/// recorded HiL strides, `tests/limiter_solvers.rs` over random inputs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpSolver {
    /// A warm-started active-set step on the 6-variable QP first, certified by the KKT test
    /// of clarabel's polish with a strict-complementarity margin; clarabel where it cannot
    /// certify.
    #[default]
    ActiveSetFirst,
    /// clarabel (interior point, then the active-set polish) on every QP.
    Clarabel,
}

/// Default platform inertia about the top-plate origin, kg m^2: a uniform disk of
/// 25 kg (`platform_mass_kg`) and radius 0.35 m, `[m r^2 / 4, m r^2 / 4, m r^2 /
/// 2]`. This is exactly the top plate the virtual bench builds in rapier (its
/// `mount.top_plate_radius_m` = 0.35 m, mass `legs.platform_mass_kg`).
pub const DEFAULT_PLATFORM_INERTIA_KG_M2: [f64; 3] = [0.765625, 0.765625, 1.53125];

fn default_platform_inertia_kg_m2() -> [f64; 3] {
    DEFAULT_PLATFORM_INERTIA_KG_M2
}

impl Default for StewartConfig {
    fn default() -> Self {
        Self {
            geometry: GeometryConfig {
                base_radius_m: Some(0.50),
                base_half_angle_deg: Some(15.0),
                top_radius_m: Some(0.30),
                top_half_angle_deg: Some(10.0),
                base_anchors_m: None,
                top_anchors_m: None,
                neutral_height_m: 0.70,
            },
            legs: LegLimitsConfig {
                stroke_min_length_m: 0.62,
                stroke_max_length_m: 0.92,
                max_speed_mps: 0.5,
                max_accel_mps2: 10.0,
                max_force_n: 4000.0,
                platform_mass_kg: 25.0,
                leg_moving_mass_kg: 2.5,
                platform_inertia_kg_m2: DEFAULT_PLATFORM_INERTIA_KG_M2,
                platform_com_m: [0.0; 3],
                payload_mass_kg: 0.0,
                payload_com_m: [0.0; 3],
            },
            controller: LegControllerConfig::default(),
            limiter: LimiterConfig::default(),
        }
    }
}

impl Default for LegControllerConfig {
    fn default() -> Self {
        Self {
            sample_time_s: 1e-3,
            position_bandwidth_hz: 8.0,
            velocity_bandwidth_hz: 40.0,
            velocity_integral_time_s: 0.02,
            anti_windup_tracking_time_s: 0.005,
            velocity_feedforward_gain: 1.0,
            acceleration_feedforward_gain: 1.0,
        }
    }
}

impl Default for LimiterConfig {
    fn default() -> Self {
        Self {
            translation_weight_per_m2: 1.0,
            rotation_weight_per_rad2: 0.01,
            margin_m: 1e-9,
            max_iterations: 50,
            time_limit_s: 0.0,
            qp_solver: QpSolver::ActiveSetFirst,
        }
    }
}

/// Error parsing a TOML configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The TOML text is malformed, has an unknown key or a wrong type.
    #[error("invalid stewart config: {0}")]
    Parse(#[from] toml::de::Error),
}

impl StewartConfig {
    /// Parses a TOML document (no validation; see the module docs).
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        Ok(toml::from_str(text)?)
    }
}
