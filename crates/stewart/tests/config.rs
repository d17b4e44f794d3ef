//! Config parsing, validation and the wording of its errors.

#![allow(clippy::needless_range_loop)]

use nalgebra::Vector3;
use stewart::{Geometry, GeometryError, PlatformController, Pose, StewartConfig};

const DEFAULT_TOML: &str = include_str!("../../../configs/stewart-default.toml");

#[test]
fn shipped_default_file_equals_default() {
    let parsed = StewartConfig::from_toml_str(DEFAULT_TOML).unwrap();
    assert_eq!(parsed, StewartConfig::default());
    Geometry::new(&parsed.geometry, &parsed.legs).unwrap();
}

#[test]
fn unknown_key_is_refused() {
    let text = DEFAULT_TOML.replace("max_speed_mps", "max_sped_mps");
    let err = StewartConfig::from_toml_str(&text).unwrap_err().to_string();
    assert!(err.contains("max_sped_mps"), "{err}");
}

#[test]
fn qp_solver_names_the_valid_solvers_and_defaults_to_the_active_set_step() {
    let text = DEFAULT_TOML.replace("\"active_set_first\"", "\"fast\"");
    let err = StewartConfig::from_toml_str(&text).unwrap_err().to_string();
    for word in ["qp_solver", "fast", "active_set_first", "clarabel"] {
        assert!(err.contains(word), "`{word}` missing in: {err}");
    }
    let omitted: String = DEFAULT_TOML
        .lines()
        .filter(|l| !l.starts_with("qp_solver"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(omitted, DEFAULT_TOML);
    let parsed = StewartConfig::from_toml_str(&omitted).unwrap();
    assert_eq!(parsed.limiter.qp_solver, stewart::QpSolver::ActiveSetFirst);
}

fn check(mutate: impl FnOnce(&mut StewartConfig), key: &str) -> GeometryError {
    let mut c = StewartConfig::default();
    mutate(&mut c);
    let e = Geometry::new(&c.geometry, &c.legs).unwrap_err();
    assert!(
        e.to_string().contains(key),
        "error `{e}` does not name `{key}`"
    );
    e
}

#[test]
fn non_finite_values_are_refused_by_key() {
    check(
        |c| c.geometry.base_radius_m = Some(f64::NAN),
        "geometry.base_radius_m",
    );
    check(
        |c| c.geometry.top_half_angle_deg = Some(f64::INFINITY),
        "geometry.top_half_angle_deg",
    );
    check(
        |c| c.geometry.neutral_height_m = f64::NAN,
        "geometry.neutral_height_m",
    );
    check(|c| c.legs.max_force_n = f64::INFINITY, "legs.max_force_n");
    check(
        |c| c.legs.stroke_max_length_m = f64::NAN,
        "legs.stroke_max_length_m",
    );
}

#[test]
fn stroke_min_not_below_max_is_refused() {
    let e = check(
        |c| c.legs.stroke_min_length_m = 0.95,
        "legs.stroke_min_length_m",
    );
    assert!(matches!(e, GeometryError::StrokeOrder { .. }));
    let e = check(
        |c| {
            c.legs.stroke_min_length_m = 0.8;
            c.legs.stroke_max_length_m = 0.8;
        },
        "legs.stroke_max_length_m",
    );
    assert!(matches!(e, GeometryError::StrokeOrder { .. }));
}

#[test]
fn coincident_anchors_are_refused() {
    // half angle 60 deg on the base makes neighbouring pairs share a joint
    check(
        |c| c.geometry.base_half_angle_deg = Some(60.0),
        "geometry.base_half_angle_deg",
    );
    // explicit anchors with a duplicate
    let e = check(
        |c| {
            let g = Geometry::new(&c.geometry, &c.legs).unwrap();
            let mut pts = g.top_anchors_m.map(|v| [v.x, v.y, v.z]);
            pts[3] = pts[2];
            c.geometry.top_radius_m = None;
            c.geometry.top_half_angle_deg = None;
            c.geometry.top_anchors_m = Some(pts);
        },
        "geometry.top_anchors_m",
    );
    assert!(
        matches!(
            e,
            GeometryError::CoincidentAnchors {
                first: 2,
                second: 3,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn coincident_parametric_anchors_name_the_keys_that_were_set() {
    // a half angle of 0.05 deg puts the two joints of a pair 0.87 mm apart
    let e = check(
        |c| c.geometry.base_half_angle_deg = Some(0.05),
        "geometry.base_half_angle_deg",
    );
    assert!(
        matches!(
            e,
            GeometryError::CoincidentAnchors {
                first: 0,
                second: 1,
                ..
            }
        ),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(msg.contains("geometry.base_radius_m"), "{msg}");
    assert!(
        !msg.contains("anchors_m"),
        "names a key that was not set: {msg}"
    );
    // the same on the top plate, by a tiny radius
    let e = check(
        |c| c.geometry.top_radius_m = Some(1e-4),
        "geometry.top_radius_m",
    );
    assert!(
        matches!(e, GeometryError::CoincidentAnchors { .. }),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(msg.contains("geometry.top_half_angle_deg"), "{msg}");
    assert!(
        !msg.contains("anchors_m"),
        "names a key that was not set: {msg}"
    );
}

#[test]
fn nan_inside_explicit_anchors_is_refused_by_key() {
    let e = check(
        |c| {
            let g = Geometry::new(&c.geometry, &c.legs).unwrap();
            let mut pts = g.top_anchors_m.map(|v| [v.x, v.y, v.z]);
            pts[3][1] = f64::NAN;
            c.geometry.top_radius_m = None;
            c.geometry.top_half_angle_deg = None;
            c.geometry.top_anchors_m = Some(pts);
        },
        "geometry.top_anchors_m[3][1]",
    );
    assert!(matches!(e, GeometryError::NonFinite { .. }), "{e:?}");
    let e = check(
        |c| {
            let g = Geometry::new(&c.geometry, &c.legs).unwrap();
            let mut pts = g.base_anchors_m.map(|v| [v.x, v.y, v.z]);
            pts[0][2] = f64::INFINITY;
            c.geometry.base_radius_m = None;
            c.geometry.base_half_angle_deg = None;
            c.geometry.base_anchors_m = Some(pts);
        },
        "geometry.base_anchors_m[0][2]",
    );
    assert!(matches!(e, GeometryError::NonFinite { .. }), "{e:?}");
}

#[test]
fn nan_leg_moving_mass_is_refused_by_key() {
    let e = check(
        |c| c.legs.leg_moving_mass_kg = f64::NAN,
        "legs.leg_moving_mass_kg",
    );
    assert!(matches!(e, GeometryError::NonFinite { .. }), "{e:?}");
    check(
        |c| c.legs.leg_moving_mass_kg = -0.1,
        "legs.leg_moving_mass_kg",
    );
}

#[test]
fn explicit_anchors_equal_to_parametric_are_accepted() {
    let mut c = StewartConfig::default();
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    c.geometry.base_radius_m = None;
    c.geometry.base_half_angle_deg = None;
    c.geometry.base_anchors_m = Some(g.base_anchors_m.map(|v| [v.x, v.y, v.z]));
    let g2 = Geometry::new(&c.geometry, &c.legs).unwrap();
    assert_eq!(g.base_anchors_m, g2.base_anchors_m);
}

#[test]
fn both_or_neither_anchor_descriptions_are_refused() {
    check(
        |c| c.geometry.base_anchors_m = Some([[0.0; 3]; 6]),
        "geometry.base_anchors_m",
    );
    check(|c| c.geometry.top_radius_m = None, "geometry.top_radius_m");
}

#[test]
fn neutral_outside_stroke_is_refused() {
    check(
        |c| c.geometry.neutral_height_m = 1.5,
        "geometry.neutral_height_m",
    );
}

#[test]
fn negative_limits_are_refused() {
    check(|c| c.legs.max_speed_mps = -0.5, "legs.max_speed_mps");
    check(|c| c.legs.max_accel_mps2 = 0.0, "legs.max_accel_mps2");
    check(|c| c.legs.platform_mass_kg = -1.0, "legs.platform_mass_kg");
}

#[test]
fn bad_platform_inertia_and_payload_are_refused_by_key() {
    check(
        |c| c.legs.platform_inertia_kg_m2[1] = f64::NAN,
        "legs.platform_inertia_kg_m2[1]",
    );
    check(
        |c| c.legs.platform_inertia_kg_m2[0] = 0.0,
        "legs.platform_inertia_kg_m2[0]",
    );
    // violates the triangle inequality (not a physical body)
    check(
        |c| c.legs.platform_inertia_kg_m2 = [0.1, 0.1, 1.0],
        "legs.platform_inertia_kg_m2[2]",
    );
    check(
        |c| c.legs.platform_com_m = [0.0, f64::INFINITY, 0.0],
        "legs.platform_com_m[1]",
    );
    check(
        |c| c.legs.platform_com_m = [0.0, 0.0, 1.5],
        "legs.platform_com_m",
    );
    // a CoM offset whose parallel-axis share exceeds the inertia about the origin
    check(
        |c| c.legs.platform_com_m = [0.0, 0.0, 0.5],
        "legs.platform_inertia_kg_m2",
    );
    check(|c| c.legs.payload_mass_kg = -1.0, "legs.payload_mass_kg");
    check(
        |c| c.legs.payload_com_m = [f64::NAN, 0.0, 0.0],
        "legs.payload_com_m[0]",
    );
}

#[test]
fn default_mass_matrix_is_the_25kg_disk_and_vertical_leg_mass_matches() {
    let c = StewartConfig::default();
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let home = g.neutral_pose();
    let m_x = g.platform_mass_matrix(&home);
    let (m, r) = (25.0, 0.35);
    assert!((m_x[(0, 0)] - m).abs() < 1e-12);
    assert!((m_x[(3, 3)] - 0.25 * m * r * r).abs() < 1e-12);
    assert!((m_x[(5, 5)] - 0.5 * m * r * r).abs() < 1e-12);
    // pure vertical acceleration of the plate: every leg force is the same
    // share of the moving mass as the decentralised design assumes
    let ik = g.inverse_kinematics(&home).unwrap();
    let m_q = g.leg_space_mass_matrix(&home, &ik.jacobian).unwrap();
    let l_ddot = ik.jacobian * nalgebra::Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
    let f = m_q * l_ddot;
    let w = ik.jacobian.transpose() * (f - l_ddot * g.leg_moving_mass_kg);
    assert!((w[2] - m).abs() < 1e-9, "{w:?}");
    assert!(w.iter().enumerate().all(|(k, v)| k == 2 || v.abs() < 1e-9));
}

/// The inertia about the CoM (`platform_inertia_kg_m2` less the parallel-axis
/// share of `platform_com_m`) must be a physical body's: its principal moments
/// meet the triangle inequality. Here the inertia about the origin does, and
/// the mass matrix is positive definite, but about the CoM it is diag(0.25,
/// 0.25, 0.9): no body has that.
#[test]
fn inertia_about_the_com_must_be_physical() {
    check(
        |c| {
            c.legs.platform_inertia_kg_m2 = [0.5, 0.5, 0.9];
            c.legs.platform_com_m = [0.0, 0.0, 0.1];
        },
        "legs.platform_inertia_kg_m2",
    );
    // the same inertia without the offset is a physical body
    let mut c = StewartConfig::default();
    c.legs.platform_inertia_kg_m2 = [0.5, 0.5, 0.9];
    Geometry::new(&c.geometry, &c.legs).unwrap();
}

#[test]
fn payload_above_200kg_is_refused() {
    check(|c| c.legs.payload_mass_kg = 200.5, "legs.payload_mass_kg");
    let mut c = StewartConfig::default();
    c.legs.payload_mass_kg = 200.0;
    Geometry::new(&c.geometry, &c.legs).unwrap();
}

#[test]
fn scalar_fallback_mass_includes_the_payload() {
    let mut c = StewartConfig::default();
    c.legs.payload_mass_kg = 6.0;
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let want = c.legs.leg_moving_mass_kg + (c.legs.platform_mass_kg + 6.0) / 6.0;
    assert!((g.effective_leg_mass_kg() - want).abs() < 1e-12);
}

/// TOMLs from before the mass matrix have no `platform_inertia_kg_m2`: it
/// defaults to the documented default (the default 25 kg plate's).
#[test]
fn absent_platform_inertia_takes_the_documented_default() {
    let text: String = DEFAULT_TOML
        .lines()
        .filter(|l| !l.starts_with("platform_inertia_kg_m2"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(text.len(), DEFAULT_TOML.len());
    let parsed = StewartConfig::from_toml_str(&text).unwrap();
    assert_eq!(
        parsed.legs.platform_inertia_kg_m2,
        stewart::config::DEFAULT_PLATFORM_INERTIA_KG_M2
    );
    assert_eq!(parsed, StewartConfig::default());
}

/// `[section] key = value` in the shipped default, and the start of the valid
/// range the refusal must give.
#[rustfmt::skip]
const OUT_OF_RANGE: &[(&str, &str, f64, &str)] = &[
    // GeometryConfig
    ("geometry", "top_half_angle_deg", 75.0, "a number in (0, 60) deg"),
    ("geometry", "base_radius_m", -0.5, "a number > 0 m"),
    ("geometry", "neutral_height_m", 0.0, "a number > 0 m"),
    ("geometry", "neutral_height_m", 1.5, "a height in m at which every leg is inside the stroke"),
    // LegLimitsConfig
    ("legs", "max_speed_mps", -0.5, "a number > 0 m/s"),
    ("legs", "max_accel_mps2", 0.0, "a number > 0 m/s^2"),
    ("legs", "stroke_min_length_m", 0.95, "a number in (0, 0.92) m"),
    ("legs", "leg_moving_mass_kg", -0.1, "a number >= 0 kg"),
    ("legs", "payload_mass_kg", 250.0, "a number in [0, 200] kg"),
    // LegControllerConfig
    ("controller", "sample_time_s", 0.5, "a number in (0, 0.1] s"),
    ("controller", "velocity_bandwidth_hz", 500.0, "a number in (0, 79.57"),
    ("controller", "position_bandwidth_hz", 30.0, "a number in (0, 20] Hz"),
    ("controller", "velocity_integral_time_s", 0.001, "a number >= 0.004 s"),
    ("controller", "anti_windup_tracking_time_s", f64::NAN, "a number >= 0.001 s"),
    ("controller", "acceleration_feedforward_gain", 2.0, "a number in [0, 1.5] (dimensionless)"),
    // LimiterConfig (margin: at most 1e-3 x 0.5 m/s x 1 ms)
    ("limiter", "translation_weight_per_m2", 0.0, "a number > 0 1/m^2"),
    ("limiter", "rotation_weight_per_rad2", f64::NAN, "a number > 0 1/rad^2"),
    ("limiter", "margin_m", 1.0, "a number in [0, 0.0000005] m"),
    ("limiter", "time_limit_s", -1.0, "a number >= 0 s"),
];

/// The error building a platform from the default with `[section] key = value`.
fn refusal(section: &str, key: &str, value: toml::Value) -> String {
    let mut t: toml::Table = toml::from_str(DEFAULT_TOML).unwrap();
    t[section].as_table_mut().unwrap().insert(key.into(), value);
    let c = StewartConfig::from_toml_str(&toml::to_string(&t).unwrap()).unwrap();
    let home = Pose::from_translation_m(Vector3::new(0.0, 0.0, 0.7));
    PlatformController::new(&c, &home).unwrap_err().to_string()
}

/// Every config type's invalid values are reported in the workspace's form:
/// the key, the value and the valid range in words with the unit.
#[test]
fn out_of_range_errors_give_key_value_and_valid_range() {
    for &(section, key, value, valid) in OUT_OF_RANGE {
        let msg = refusal(section, key, value.into());
        // A NaN reads as everywhere in the workspace (issue 18): "is not a finite number".
        let what = match value.is_finite() {
            true => "is out of range",
            false => "is not a finite number",
        };
        let want = format!("`{section}.{key}` = {value} {what}; valid: {valid}");
        assert!(msg.contains(&want), "`{msg}` is not `{want}`");
    }
    let msg = refusal("limiter", "max_iterations", 0.into());
    let want = "`limiter.max_iterations` = 0 is out of range; valid: an integer >= 1";
    assert!(msg.contains(want), "{msg}");
    let inertia = toml::Value::try_from([0.1, 0.1, 1.0]).unwrap();
    let msg = refusal("legs", "platform_inertia_kg_m2", inertia);
    let want =
        "`legs.platform_inertia_kg_m2[2]` = 1 is out of range; valid: a number in (0, 0.2] kg m^2";
    assert!(msg.contains(want), "{msg}");
    // non-finite geometry values: the same, as "not a finite number"
    let msg = refusal("geometry", "base_radius_m", f64::NAN.into());
    let want = "`geometry.base_radius_m` = NaN is not a finite number; valid: a number > 0 m";
    assert!(msg.contains(want), "{msg}");
}
