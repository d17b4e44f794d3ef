//! Validated hexapod geometry, leg limits and moving masses: what the config
//! describes, checked once (every refusal names its key), so that the control
//! path can rely on it. The kinematics proper lives in [`crate::kinematics`];
//! [`Geometry`] lends it its anchors.

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::config::{GeometryConfig, LegLimitsConfig};
use crate::kinematics::{
    condition_number, Anchors, FkSettings, FkSolution, ForwardKinematicsError,
    InverseKinematicsError, LegKinematics, Pose, MAX_CONDITION_NUMBER,
};
use vpp_model::params::{check, check_with, ParamError, Range};

pub use crate::kinematics::LEGS;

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
    /// Platform inertia about the top-plate origin, top-plate axes, kg m^2
    /// (`legs.platform_inertia_kg_m2`).
    pub platform_inertia_kg_m2: Vector3<f64>,
    /// Centre of mass of the platform in the top-plate frame, m.
    pub platform_com_m: Vector3<f64>,
    /// Point-mass payload on the plate, kg.
    pub payload_mass_kg: f64,
    /// Payload position in the top-plate frame, m.
    pub payload_com_m: Vector3<f64>,
}

/// A geometry or leg-limit configuration that does not describe a valid hexapod.
/// Every variant names the offending config key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A value is NaN or infinite ([`ParamError::NotFinite`]: the key, the value, the valid
    /// range).
    #[error(transparent)]
    NonFinite(ParamError),
    /// A value outside its valid range, or values each valid but not together (the other
    /// [`ParamError`]s).
    #[error(transparent)]
    Invalid(ParamError),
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
    #[error("`legs.stroke_min_length_m` = {min_m} is out of range; valid: {valid}")]
    StrokeOrder {
        /// Minimum length, m.
        min_m: f64,
        /// Maximum length, m.
        max_m: f64,
        /// The valid range ([`Range::describe`]: below the maximum).
        valid: String,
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
    #[error(
        "`geometry.neutral_height_m` = {neutral_height_m} is out of range; valid: a height in m \
         at which every leg is inside the stroke and the Jacobian is regular ({problem})"
    )]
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
    /// outside (0, 60) deg, coincident anchors, `stroke_min >= stroke_max`, a
    /// platform inertia that is not a physical body's (triangle inequality of
    /// the principal moments about the origin and about the CoM), a payload
    /// outside 0 ..= [`MAX_PAYLOAD_MASS_KG`], and a neutral pose that is outside
    /// the stroke or singular.
    pub fn new(geometry: &GeometryConfig, legs: &LegLimitsConfig) -> Result<Self, GeometryError> {
        build(geometry, legs)
    }

    /// The neutral (home) pose: no rotation, top-plate origin at
    /// `(0, 0, neutral_height_m)`.
    pub fn neutral_pose(&self) -> Pose {
        Pose::from_translation_m(Vector3::new(0.0, 0.0, self.neutral_height_m))
    }

    /// The anchors, for the kinematics.
    fn kinematic_anchors(&self) -> Anchors<'_> {
        Anchors {
            base_m: &self.base_anchors_m,
            top_m: &self.top_anchors_m,
        }
    }

    /// Leg lengths at `pose`, m (no Jacobian; the cheapest form of the IK).
    #[inline]
    pub fn leg_lengths_m(&self, pose: &Pose) -> [f64; LEGS] {
        self.kinematic_anchors().leg_lengths_m(pose)
    }

    /// Inverse kinematics: leg lengths, unit vectors and the Jacobian at `pose`.
    #[inline]
    pub fn inverse_kinematics(&self, pose: &Pose) -> Result<LegKinematics, InverseKinematicsError> {
        self.kinematic_anchors().inverse(pose)
    }

    /// Forward kinematics by Newton iteration (Merlet 2006, ch. 4) from
    /// `initial_guess` (use the last known pose, or [`Geometry::neutral_pose`]).
    ///
    /// Each step solves `J dx = l_target - l(x)` and moves the pose by
    /// [`Pose::retract`]. Converged when every leg residual is below
    /// `settings.tolerance_m`; then the Jacobian's condition number must be below
    /// [`MAX_CONDITION_NUMBER`] and the plate above the base (z > 0). Otherwise an
    /// error is returned, never a pose.
    #[inline]
    pub fn forward_kinematics(
        &self,
        leg_lengths_m: &[f64; LEGS],
        initial_guess: &Pose,
        settings: &FkSettings,
    ) -> Result<FkSolution, ForwardKinematicsError> {
        self.kinematic_anchors()
            .forward(leg_lengths_m, initial_guess, settings)
    }

    /// Effective moving mass seen by one leg, kg: `leg_moving_mass_kg +
    /// (platform_mass_kg + payload_mass_kg) / 6` (the platform and payload mass
    /// shared evenly; exact near the neutral pose for vertical motion, an
    /// approximation elsewhere). The scalar mass of a lone leg controller and of
    /// the decentralised fallback.
    pub fn effective_leg_mass_kg(&self) -> f64 {
        self.leg_moving_mass_kg + (self.platform_mass_kg + self.payload_mass_kg) / LEGS as f64
    }

    /// The moving platform's 6x6 rigid-body mass matrix `M_x` (platform plus
    /// payload, without the legs) about the top-plate origin in base
    /// coordinates at `pose`, for the twist `[v; w]` of [`crate::Twist`]: kinetic
    /// energy `1/2 twist^T M_x twist`,
    ///
    /// ```text
    /// M_x = [ m I       -m [c]x ]     c = R c_P (CoM offset, base axes)
    ///       [ m [c]x     R I_O R^T ]  I_O inertia about the origin (plate axes)
    /// ```
    ///
    /// (the payload adds its point-mass terms). Allocation-free.
    pub fn platform_mass_matrix(&self, pose: &Pose) -> Matrix6<f64> {
        let r = pose.rotation.to_rotation_matrix();
        let r = r.matrix();
        let mut m = Matrix6::zeros();
        let i_o = r * Matrix3::from_diagonal(&self.platform_inertia_kg_m2) * r.transpose();
        add_body(
            &mut m,
            self.platform_mass_kg,
            &(r * self.platform_com_m),
            &i_o,
        );
        if self.payload_mass_kg > 0.0 {
            let c = r * self.payload_com_m;
            let s = c.cross_matrix();
            add_body(
                &mut m,
                self.payload_mass_kg,
                &c,
                &(-self.payload_mass_kg * s * s),
            );
        }
        m
    }

    /// Leg-space mass matrix `M_q = J^-T M_x J^-1 + leg_moving_mass_kg I`, kg:
    /// leg forces `f = M_q l_ddot` accelerate the platform (at `pose`, with
    /// Jacobian `jacobian` there) and the legs' moving masses by `l_ddot`
    /// (velocity-dependent terms and gravity left out). `None` if `jacobian` is
    /// singular. Allocation-free.
    pub fn leg_space_mass_matrix(
        &self,
        pose: &Pose,
        jacobian: &Matrix6<f64>,
    ) -> Option<Matrix6<f64>> {
        let j_inv = jacobian.try_inverse()?;
        let mut m_q = j_inv.transpose() * self.platform_mass_matrix(pose) * j_inv;
        for i in 0..LEGS {
            m_q[(i, i)] += self.leg_moving_mass_kg;
        }
        // exact symmetry (rounding)
        let m_q = 0.5 * (m_q + m_q.transpose());
        m_q.iter().all(|v| v.is_finite()).then_some(m_q)
    }

    /// True if every length is within `[stroke_min_length_m, stroke_max_length_m]`.
    pub fn lengths_within_stroke(&self, leg_lengths_m: &[f64; LEGS]) -> bool {
        leg_lengths_m
            .iter()
            .all(|&l| l >= self.limits.stroke_min_length_m && l <= self.limits.stroke_max_length_m)
    }
}

impl From<ParamError> for GeometryError {
    fn from(e: ParamError) -> Self {
        match e {
            ParamError::NotFinite { .. } => GeometryError::NonFinite(e),
            _ => GeometryError::Invalid(e),
        }
    }
}

/// `value` if `range` contains it; else the error names the key, the value and
/// the range.
fn checked(key: &str, value: f64, range: Range) -> Result<f64, GeometryError> {
    check(key, value, range)?;
    Ok(value)
}

fn positive(key: &str, value: f64, unit: &'static str) -> Result<f64, GeometryError> {
    checked(key, value, Range::greater_than(0.0, unit))
}

fn half_angle_rad(key: &str, value_deg: f64) -> Result<f64, GeometryError> {
    let range = Range::open(0.0, 60.0, "deg").note("0 and 60 make joints coincide");
    Ok(checked(key, value_deg, range)?.to_radians())
}

fn explicit_points(
    key: &str,
    points: &[[f64; 3]; LEGS],
) -> Result<[Vector3<f64>; LEGS], GeometryError> {
    let mut out = [Vector3::zeros(); LEGS];
    for (i, p) in points.iter().enumerate() {
        for (c, &v) in p.iter().enumerate() {
            checked(&format!("{key}[{i}][{c}]"), v, Range::finite("m"))?;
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
            let r = positive(key_r, r, "m")?;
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

/// Adds a body of mass `m`, CoM `c` and inertia `i_o` about the origin (all in
/// base axes) to the mass matrix `out`.
fn add_body(out: &mut Matrix6<f64>, m: f64, c: &Vector3<f64>, i_o: &Matrix3<f64>) {
    let s = c.cross_matrix();
    let mut a = out.fixed_view_mut::<3, 3>(0, 0);
    a += Matrix3::identity() * m;
    let mut b = out.fixed_view_mut::<3, 3>(0, 3);
    b -= s * m;
    let mut cc = out.fixed_view_mut::<3, 3>(3, 0);
    cc += s * m;
    let mut d = out.fixed_view_mut::<3, 3>(3, 3);
    d += i_o;
}

fn vector3(key: &str, v: [f64; 3], max_norm_m: f64) -> Result<Vector3<f64>, GeometryError> {
    for (i, x) in v.iter().enumerate() {
        checked(&format!("{key}[{i}]"), *x, Range::finite("m"))?;
    }
    let out = Vector3::from(v);
    let range = Range::closed(0.0, max_norm_m, "m").note("its distance from the top-plate origin");
    check(key, out.norm(), range)?;
    Ok(out)
}

/// Largest accepted `legs.payload_mass_kg`, kg: a test weight or dummy on the
/// plate; 200 kg at 1 g already needs ~2 kN of the legs' 4 kN (default) just to
/// hold it, so anything heavier is a typo (e.g. grams) rather than a payload.
pub const MAX_PAYLOAD_MASS_KG: f64 = 200.0;

/// The keys of the two checks of the platform inertia against its CoM.
const KEYS_INERTIA_COM: &str = "legs.platform_inertia_kg_m2, legs.platform_com_m";

fn build(g: &GeometryConfig, l: &LegLimitsConfig) -> Result<Geometry, GeometryError> {
    let base = anchors(
        g.base_radius_m,
        g.base_half_angle_deg,
        &g.base_anchors_m,
        false,
    )?;
    let top = anchors(g.top_radius_m, g.top_half_angle_deg, &g.top_anchors_m, true)?;
    let neutral_height_m = positive("geometry.neutral_height_m", g.neutral_height_m, "m")?;
    let limits = leg_limits(l)?;
    let platform_mass_kg = positive("legs.platform_mass_kg", l.platform_mass_kg, "kg")?;
    let leg_moving_mass_kg = checked(
        "legs.leg_moving_mass_kg",
        l.leg_moving_mass_kg,
        Range::at_least(0.0, "kg"),
    )?;
    let inertia = principal_moments(&l.platform_inertia_kg_m2)?;
    let platform_com_m = vector3("legs.platform_com_m", l.platform_com_m, 1.0)?;
    check_physical_body(&inertia, &platform_com_m, platform_mass_kg)?;
    let payload_range = Range::closed(0.0, MAX_PAYLOAD_MASS_KG, "kg").note(
        "a test weight or a person's share on the plate; far above the 4 kN legs' useful load",
    );
    let payload_mass_kg = checked("legs.payload_mass_kg", l.payload_mass_kg, payload_range)?;
    let payload_com_m = vector3("legs.payload_com_m", l.payload_com_m, 1.0)?;
    let geometry = Geometry {
        base_anchors_m: base,
        top_anchors_m: top,
        neutral_height_m,
        limits,
        platform_mass_kg,
        leg_moving_mass_kg,
        platform_inertia_kg_m2: inertia,
        platform_com_m,
        payload_mass_kg,
        payload_com_m,
    };
    check_mass_matrix(&geometry)?;
    check_neutral_pose(&geometry)?;
    Ok(geometry)
}

fn leg_limits(l: &LegLimitsConfig) -> Result<LegLimits, GeometryError> {
    let min_m = positive("legs.stroke_min_length_m", l.stroke_min_length_m, "m")?;
    let max_m = positive("legs.stroke_max_length_m", l.stroke_max_length_m, "m")?;
    if min_m >= max_m {
        return Err(GeometryError::StrokeOrder {
            min_m,
            max_m,
            valid: Range::open(0.0, max_m, "m")
                .note("below `legs.stroke_max_length_m`")
                .describe(),
        });
    }
    Ok(LegLimits {
        stroke_min_length_m: min_m,
        stroke_max_length_m: max_m,
        max_speed_mps: positive("legs.max_speed_mps", l.max_speed_mps, "m/s")?,
        max_accel_mps2: positive("legs.max_accel_mps2", l.max_accel_mps2, "m/s^2")?,
        max_force_n: positive("legs.max_force_n", l.max_force_n, "N")?,
    })
}

/// `legs.platform_inertia_kg_m2`: each moment positive and at most the sum of
/// the other two (triangle inequality).
fn principal_moments(config: &[f64; 3]) -> Result<Vector3<f64>, GeometryError> {
    let key_i = "legs.platform_inertia_kg_m2";
    let mut inertia = [0.0; 3];
    for (k, v) in config.iter().enumerate() {
        inertia[k] = positive(&format!("{key_i}[{k}]"), *v, "kg m^2")?;
    }
    for k in 0..3 {
        let (a, b) = (inertia[(k + 1) % 3], inertia[(k + 2) % 3]);
        let range = Range::open_closed(0.0, a + b, "kg m^2")
            .note("at most the sum of the other two moments: triangle inequality");
        check_with(&format!("{key_i}[{k}]"), inertia[k], range, |v| {
            a + b >= v * (1.0 - 1e-12)
        })?;
    }
    Ok(Vector3::from(inertia))
}

/// A physical body about its CoM: the inertia there, I_C = I_O + m [c]x^2,
/// has principal moments meeting the triangle inequality, i.e. the second
/// moment S = tr(I_C) / 2 I - I_C = sum m_j r_j r_j^T is positive
/// semidefinite (which also makes I_C so). Rounding allowance 1e-12 tr(I_C)
/// (a flat disk, like the default plate, is on the boundary).
fn check_physical_body(
    inertia: &Vector3<f64>,
    com_m: &Vector3<f64>,
    mass_kg: f64,
) -> Result<(), GeometryError> {
    let i_c =
        Matrix3::from_diagonal(inertia) + com_m.cross_matrix() * com_m.cross_matrix() * mass_kg;
    let second = Matrix3::identity() * (0.5 * i_c.trace()) - i_c;
    let s_min = second.symmetric_eigenvalues().min();
    if !(s_min >= -1e-12 * i_c.trace()) {
        return Err(GeometryError::from(ParamError::Inconsistent {
            keys: KEYS_INERTIA_COM,
            reason: format!(
                "the moments {:?} kg m^2 about the origin, less the parallel-axis share of the \
                 CoM at {:?} m ({mass_kg} kg), are no physical body's: about the CoM the \
                 smallest principal second moment is {s_min} kg m^2; valid: >= 0 kg m^2 (the \
                 principal moments there meet the triangle inequality)",
                <[f64; 3]>::from(*inertia),
                <[f64; 3]>::from(*com_m),
            ),
        }));
    }
    Ok(())
}

/// The CoM offset must leave the rigid-body mass matrix positive definite (an
/// inertia about the origin smaller than the offset's parallel-axis share is
/// not a physical body).
fn check_mass_matrix(geometry: &Geometry) -> Result<(), GeometryError> {
    if geometry
        .platform_mass_matrix(&geometry.neutral_pose())
        .cholesky()
        .is_none()
    {
        return Err(GeometryError::from(ParamError::Inconsistent {
            keys: KEYS_INERTIA_COM,
            reason: format!(
                "the moments {:?} kg m^2 about the origin must include the parallel-axis share \
                 of the CoM at {:?} m (the rigid-body mass matrix is not positive definite)",
                <[f64; 3]>::from(geometry.platform_inertia_kg_m2),
                <[f64; 3]>::from(geometry.platform_com_m),
            ),
        }));
    }
    Ok(())
}

/// The neutral pose must be inside the stroke and not singular.
fn check_neutral_pose(geometry: &Geometry) -> Result<(), GeometryError> {
    let neutral_height_m = geometry.neutral_height_m;
    let ik = geometry
        .inverse_kinematics(&geometry.neutral_pose())
        .map_err(|e| GeometryError::BadNeutralPose {
            neutral_height_m,
            problem: e.to_string(),
        })?;
    if !geometry.lengths_within_stroke(&ik.lengths_m) {
        let (min_m, max_m) = (
            geometry.limits.stroke_min_length_m,
            geometry.limits.stroke_max_length_m,
        );
        return Err(GeometryError::BadNeutralPose {
            neutral_height_m,
            problem: format!(
                "neutral leg lengths {:?} m are outside the stroke [{min_m}, {max_m}] m",
                ik.lengths_m
            ),
        });
    }
    let cond = condition_number(&ik.jacobian);
    if !(cond < MAX_CONDITION_NUMBER) {
        return Err(GeometryError::BadNeutralPose {
            neutral_height_m,
            problem: format!("the Jacobian is singular there (condition number {cond:e})"),
        });
    }
    Ok(())
}
