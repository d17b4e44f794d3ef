//! Validated hexapod geometry and leg limits.

use nalgebra::Vector3;

use crate::config::{GeometryConfig, LegLimitsConfig};
use crate::kinematics::Pose;

/// Number of legs.
pub const LEGS: usize = 6;

/// Limits of one leg (identical for all six), SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegLimits {
    /// Minimum leg length, m.
    pub stroke_min_length_m: f64,
    /// Maximum leg length, m.
    pub stroke_max_length_m: f64,
    /// Maximum absolute leg speed, m/s.
    pub max_speed_mps: f64,
    /// Maximum absolute leg acceleration, m/s^2.
    pub max_accel_mps2: f64,
    /// Maximum absolute leg force, N.
    pub max_force_n: f64,
}

/// A 6-6 hexapod geometry that passed validation.
///
/// Frames: the base frame is fixed, z up; the top-plate frame moves with the top
/// plate. A [`Pose`] is the top-plate frame expressed in the base frame. Leg `i`
/// runs from `base_anchors_m[i]` (base frame) to `top_anchors_m[i]` (top-plate
/// frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Base joint centres in the base frame, m.
    pub base_anchors_m: [Vector3<f64>; LEGS],
    /// Top joint centres in the top-plate frame, m.
    pub top_anchors_m: [Vector3<f64>; LEGS],
    /// Neutral (home) height of the top-plate origin above the base origin, m.
    pub neutral_height_m: f64,
    /// Leg limits.
    pub limits: LegLimits,
    /// Moving mass of the top plate with its payload, kg.
    pub platform_mass_kg: f64,
    /// Moving mass of one leg, kg.
    pub leg_moving_mass_kg: f64,
}

/// A geometry or leg-limit configuration that does not describe a valid hexapod.
/// Every variant names the offending config key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A value is NaN or infinite.
    #[error("`{key}` = {value} is not finite")]
    NonFinite {
        /// Config key, e.g. `geometry.base_radius_m`.
        key: String,
        /// Offending value.
        value: f64,
    },
    /// A value is outside its valid range.
    #[error("`{key}` = {value} is out of range: must be {valid}")]
    OutOfRange {
        /// Config key.
        key: String,
        /// Offending value.
        value: f64,
        /// Human-readable valid range.
        valid: &'static str,
    },
    /// Two anchors of the same plate coincide (closer than 1 mm).
    #[error("`{key}`: anchors {first} and {second} coincide (distance {distance_m} m < 1e-3 m)")]
    CoincidentAnchors {
        /// Config key(s) that were set: `geometry.*_anchors_m`, or
        /// `geometry.*_radius_m / geometry.*_half_angle_deg` for parametric input.
        key: String,
        /// Index of the first anchor.
        first: usize,
        /// Index of the second anchor.
        second: usize,
        /// Distance between them, m.
        distance_m: f64,
    },
    /// `stroke_min_length_m >= stroke_max_length_m`.
    #[error("`legs.stroke_min_length_m` = {min_m} must be < `legs.stroke_max_length_m` = {max_m}")]
    StrokeOrder {
        /// Minimum length, m.
        min_m: f64,
        /// Maximum length, m.
        max_m: f64,
    },
    /// Neither or both of the parametric and explicit anchor descriptions given.
    #[error("`{key}`: {problem}")]
    AnchorSpecification {
        /// Config key(s).
        key: &'static str,
        /// What is wrong.
        problem: &'static str,
    },
    /// The neutral pose is not inside the stroke or is singular.
    #[error("`geometry.neutral_height_m` = {neutral_height_m}: {problem}")]
    BadNeutralPose {
        /// Neutral height, m.
        neutral_height_m: f64,
        /// What is wrong (leg outside stroke, singular Jacobian).
        problem: String,
    },
}

impl Geometry {
    /// Validates the configuration and builds the geometry.
    ///
    /// Refuses non-finite values, non-positive radii/lengths/limits, half angles
    /// outside (0, 60) deg, coincident anchors, `stroke_min >= stroke_max`, and a
    /// neutral pose that is outside the stroke or singular.
    pub fn new(geometry: &GeometryConfig, legs: &LegLimitsConfig) -> Result<Self, GeometryError> {
        build(geometry, legs)
    }

    /// The neutral (home) pose: no rotation, top-plate origin at
    /// `(0, 0, neutral_height_m)`.
    pub fn neutral_pose(&self) -> Pose {
        Pose::from_translation_m(Vector3::new(0.0, 0.0, self.neutral_height_m))
    }

    /// Effective moving mass seen by one leg, kg: `leg_moving_mass_kg +
    /// platform_mass_kg / 6` (the platform mass shared evenly; exact near the
    /// neutral pose for vertical motion, an approximation elsewhere).
    pub fn effective_leg_mass_kg(&self) -> f64 {
        self.leg_moving_mass_kg + self.platform_mass_kg / LEGS as f64
    }

    /// True if every length is within `[stroke_min_length_m, stroke_max_length_m]`.
    pub fn lengths_within_stroke(&self, leg_lengths_m: &[f64; LEGS]) -> bool {
        leg_lengths_m
            .iter()
            .all(|&l| l >= self.limits.stroke_min_length_m && l <= self.limits.stroke_max_length_m)
    }
}

fn finite(key: &str, value: f64) -> Result<f64, GeometryError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(GeometryError::NonFinite {
            key: key.to_string(),
            value,
        })
    }
}

fn positive(key: &str, value: f64) -> Result<f64, GeometryError> {
    finite(key, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(GeometryError::OutOfRange {
            key: key.to_string(),
            value,
            valid: "> 0",
        })
    }
}

fn half_angle_rad(key: &str, value_deg: f64) -> Result<f64, GeometryError> {
    finite(key, value_deg)?;
    if value_deg > 0.0 && value_deg < 60.0 {
        Ok(value_deg.to_radians())
    } else {
        Err(GeometryError::OutOfRange {
            key: key.to_string(),
            value: value_deg,
            valid: "in (0, 60) deg (0 and 60 make joints coincide)",
        })
    }
}

fn explicit_points(
    key: &str,
    points: &[[f64; 3]; LEGS],
) -> Result<[Vector3<f64>; LEGS], GeometryError> {
    let mut out = [Vector3::zeros(); LEGS];
    for (i, p) in points.iter().enumerate() {
        for (c, &v) in p.iter().enumerate() {
            finite(&format!("{key}[{i}][{c}]"), v)?;
        }
        out[i] = Vector3::new(p[0], p[1], p[2]);
    }
    Ok(out)
}

/// Base pair centres at 0/120/240 deg; see [`GeometryConfig`].
fn parametric_base(radius_m: f64, half_rad: f64) -> [Vector3<f64>; LEGS] {
    let mut out = [Vector3::zeros(); LEGS];
    for k in 0..3 {
        let c = (120.0 * k as f64).to_radians();
        for (j, a) in [c - half_rad, c + half_rad].into_iter().enumerate() {
            out[2 * k + j] = Vector3::new(radius_m * a.cos(), radius_m * a.sin(), 0.0);
        }
    }
    out
}

/// Top pair centres at 60/180/300 deg; leg 2k goes to the pair at 120k - 60.
fn parametric_top(radius_m: f64, half_rad: f64) -> [Vector3<f64>; LEGS] {
    let mut out = [Vector3::zeros(); LEGS];
    for k in 0..3 {
        let c = (120.0 * k as f64).to_radians();
        let s = 60f64.to_radians();
        for (j, a) in [c - s + half_rad, c + s - half_rad].into_iter().enumerate() {
            out[2 * k + j] = Vector3::new(radius_m * a.cos(), radius_m * a.sin(), 0.0);
        }
    }
    out
}

fn anchors(
    radius: Option<f64>,
    half_deg: Option<f64>,
    explicit: &Option<[[f64; 3]; LEGS]>,
    top: bool,
) -> Result<[Vector3<f64>; LEGS], GeometryError> {
    let (key_r, key_a, key_e, key_parametric) = if top {
        (
            "geometry.top_radius_m",
            "geometry.top_half_angle_deg",
            "geometry.top_anchors_m",
            "geometry.top_radius_m / geometry.top_half_angle_deg",
        )
    } else {
        (
            "geometry.base_radius_m",
            "geometry.base_half_angle_deg",
            "geometry.base_anchors_m",
            "geometry.base_radius_m / geometry.base_half_angle_deg",
        )
    };
    // the key(s) the user set, named if the anchors coincide
    let (points, key_given) = match (radius, half_deg, explicit) {
        (None, None, Some(p)) => (explicit_points(key_e, p)?, key_e),
        (Some(r), Some(a), None) => {
            let r = positive(key_r, r)?;
            let a = half_angle_rad(key_a, a)?;
            let points = if top {
                parametric_top(r, a)
            } else {
                parametric_base(r, a)
            };
            (points, key_parametric)
        }
        (_, _, Some(_)) => {
            return Err(GeometryError::AnchorSpecification {
                key: key_e,
                problem: "give either explicit anchors or radius + half angle, not both",
            })
        }
        _ => {
            return Err(GeometryError::AnchorSpecification {
                key: key_r,
                problem: "give radius and half angle together (or explicit anchors)",
            })
        }
    };
    for i in 0..LEGS {
        for j in (i + 1)..LEGS {
            let d = (points[i] - points[j]).norm();
            if d < 1e-3 {
                return Err(GeometryError::CoincidentAnchors {
                    key: key_given.to_string(),
                    first: i,
                    second: j,
                    distance_m: d,
                });
            }
        }
    }
    Ok(points)
}

fn build(g: &GeometryConfig, l: &LegLimitsConfig) -> Result<Geometry, GeometryError> {
    let base = anchors(
        g.base_radius_m,
        g.base_half_angle_deg,
        &g.base_anchors_m,
        false,
    )?;
    let top = anchors(g.top_radius_m, g.top_half_angle_deg, &g.top_anchors_m, true)?;
    let neutral_height_m = positive("geometry.neutral_height_m", g.neutral_height_m)?;
    let min_m = positive("legs.stroke_min_length_m", l.stroke_min_length_m)?;
    let max_m = positive("legs.stroke_max_length_m", l.stroke_max_length_m)?;
    if min_m >= max_m {
        return Err(GeometryError::StrokeOrder { min_m, max_m });
    }
    let limits = LegLimits {
        stroke_min_length_m: min_m,
        stroke_max_length_m: max_m,
        max_speed_mps: positive("legs.max_speed_mps", l.max_speed_mps)?,
        max_accel_mps2: positive("legs.max_accel_mps2", l.max_accel_mps2)?,
        max_force_n: positive("legs.max_force_n", l.max_force_n)?,
    };
    let platform_mass_kg = positive("legs.platform_mass_kg", l.platform_mass_kg)?;
    let leg_moving_mass_kg = finite("legs.leg_moving_mass_kg", l.leg_moving_mass_kg)?;
    if leg_moving_mass_kg < 0.0 {
        return Err(GeometryError::OutOfRange {
            key: "legs.leg_moving_mass_kg".into(),
            value: leg_moving_mass_kg,
            valid: ">= 0",
        });
    }
    let geometry = Geometry {
        base_anchors_m: base,
        top_anchors_m: top,
        neutral_height_m,
        limits,
        platform_mass_kg,
        leg_moving_mass_kg,
    };
    let neutral = geometry.neutral_pose();
    let ik = geometry
        .inverse_kinematics(&neutral)
        .map_err(|e| GeometryError::BadNeutralPose {
            neutral_height_m,
            problem: e.to_string(),
        })?;
    if !geometry.lengths_within_stroke(&ik.lengths_m) {
        return Err(GeometryError::BadNeutralPose {
            neutral_height_m,
            problem: format!(
                "neutral leg lengths {:?} m are outside the stroke [{min_m}, {max_m}] m",
                ik.lengths_m
            ),
        });
    }
    let cond = crate::kinematics::condition_number(&ik.jacobian);
    if !(cond < crate::kinematics::MAX_CONDITION_NUMBER) {
        return Err(GeometryError::BadNeutralPose {
            neutral_height_m,
            problem: format!("the Jacobian is singular there (condition number {cond:e})"),
        });
    }
    Ok(geometry)
}
