//! Property tests of IK / Jacobian / statics / FK over the reachable workspace.

#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};
use proptest::prelude::*;
use stewart::kinematics::{condition_number, singular_condition_number, MAX_CONDITION_NUMBER};
use stewart::{FkSettings, ForwardKinematicsError, Geometry, Pose, StewartConfig};

fn geometry() -> Geometry {
    let c = StewartConfig::default();
    Geometry::new(&c.geometry, &c.legs).unwrap()
}

/// Poses around neutral: +-0.1 m in x/y, -0.1..+0.1 m in z, +-0.3 rad per Euler
/// angle, kept only if every leg is inside the stroke (the reachable workspace).
fn reachable_pose() -> impl Strategy<Value = Pose> {
    (
        -0.1..0.1f64,
        -0.1..0.1f64,
        -0.1..0.1f64,
        -0.3..0.3f64,
        -0.3..0.3f64,
        -0.3..0.3f64,
    )
        .prop_map(|(x, y, z, r, p, w)| {
            let g = geometry();
            Pose::new(
                Vector3::new(x, y, g.neutral_height_m + z),
                UnitQuaternion::from_euler_angles(r, p, w),
            )
        })
        .prop_filter("inside stroke", |pose| {
            let g = geometry();
            g.lengths_within_stroke(&g.leg_lengths_m(pose))
        })
}

fn twist() -> impl Strategy<Value = Vector6<f64>> {
    prop::array::uniform6(-1.0..1.0f64).prop_map(|a| Vector6::from_column_slice(&a))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn fk_inverts_ik(pose in reachable_pose()) {
        let g = geometry();
        let ik = g.inverse_kinematics(&pose).unwrap();
        let fk = g
            .forward_kinematics(&ik.lengths_m, &g.neutral_pose(), &FkSettings::default())
            .unwrap();
        let (dp, dr) = fk.pose.distance_to(&pose);
        prop_assert!(dp < 1e-9, "position error {dp} m");
        prop_assert!(dr < 1e-9, "rotation error {dr} rad");
    }

    #[test]
    fn jacobian_matches_finite_differences(pose in reachable_pose(), t in twist()) {
        let g = geometry();
        let ik = g.inverse_kinematics(&pose).unwrap();
        let h = 1e-6;
        let lp = g.leg_lengths_m(&pose.retract(&(t * h)));
        let lm = g.leg_lengths_m(&pose.retract(&(-t * h)));
        let rates = ik.leg_rates_mps(&t);
        for i in 0..6 {
            let fd = (lp[i] - lm[i]) / (2.0 * h);
            prop_assert!((fd - rates[i]).abs() < 1e-7, "leg {i}: fd {fd} vs J {}", rates[i]);
        }
    }

    #[test]
    fn virtual_work_holds(pose in reachable_pose(), t in twist(), forces in prop::array::uniform6(-1.0..1.0f64)) {
        let g = geometry();
        let ik = g.inverse_kinematics(&pose).unwrap();
        let f = forces.map(|x| x * 1000.0); // leg forces, N
        // Wrench of the leg forces from the geometry alone (not from J): leg i
        // pushes along u_i (base joint -> top joint) at its top anchor r_i (base
        // frame); moment about the top-plate origin p.
        let p = pose.translation_m;
        let mut force_n = Vector3::zeros();
        let mut moment_n_m = Vector3::zeros();
        let mut f_abs = 0.0;
        for i in 0..6 {
            let r = p + pose.rotation * g.top_anchors_m[i];
            let leg = r - g.base_anchors_m[i];
            let u = leg / leg.norm();
            force_n += u * f[i];
            moment_n_m += (r - p).cross(&(u * f[i]));
            f_abs += f[i].abs();
        }
        let wrench = Vector6::new(force_n.x, force_n.y, force_n.z, moment_n_m.x, moment_n_m.y, moment_n_m.z);
        let from_j = ik.wrench_from_leg_forces(&f);
        prop_assert!((from_j - wrench).norm() <= 1e-12 * f_abs,
            "J^T f = {from_j:?}, geometry: {wrench:?}");
        // statics inverse: the leg forces for that wrench are f again
        let back = ik.leg_forces_n(&wrench).unwrap();
        for i in 0..6 {
            prop_assert!((back[i] - f[i]).abs() <= 1e-9 * f_abs, "leg {i}: {} vs {}", back[i], f[i]);
        }
        // virtual work: wrench . twist = f . l_dot, the leg rates by central
        // finite differences of the IK along the twist (not from J)
        let h = 1e-6;
        let lp = g.leg_lengths_m(&pose.retract(&(t * h)));
        let lm = g.leg_lengths_m(&pose.retract(&(-t * h)));
        let p_legs: f64 = (0..6).map(|i| f[i] * (lp[i] - lm[i]) / (2.0 * h)).sum();
        let p_platform = wrench.dot(&t);
        // rate error of the differences: truncation ~h^2, rounding ~1e-16 m / h
        // (the Jacobian test bounds both by 1e-7 m/s per leg)
        prop_assert!((p_platform - p_legs).abs() <= 1e-7 * f_abs,
            "wrench . twist = {p_platform} W, f . l_dot = {p_legs} W");
    }

    /// The bound-first singularity test gives the SVD's verdict, and its exact figure when
    /// singular, on matrices whose condition number spans 1 to 1e12 about the limit of 1e6:
    /// `U diag(s) V^T` with orthogonal `U`, `V` (QR of random matrices) and singular values
    /// from 1 down to `10^-decades`, rescaled by `scale`.
    #[test]
    fn the_bound_first_singularity_test_is_the_svd_s_verdict(
        a in prop::collection::vec(-1.0..1.0f64, 36),
        b in prop::collection::vec(-1.0..1.0f64, 36),
        spread in prop::array::uniform6(0.0..1.0f64),
        decades in 0.0..12.0f64,
        scale in -3.0..3.0f64,
    ) {
        let u = Matrix6::from_column_slice(&a).qr().q();
        let v = Matrix6::from_column_slice(&b).qr().q();
        let mut s = Vector6::from_fn(|i, _| 10f64.powf(-decades * spread[i]));
        s[0] = 1.0;
        s[5] = 10f64.powf(-decades);
        let m = u * Matrix6::from_diagonal(&s) * v.transpose() * 10f64.powf(scale);
        let exact = condition_number(&m);
        match singular_condition_number(&m) {
            None => prop_assert!(exact < MAX_CONDITION_NUMBER, "passed at cond {exact:e}"),
            Some(c) => {
                prop_assert!(exact >= MAX_CONDITION_NUMBER || exact.is_nan(), "refused at cond {exact:e}");
                prop_assert_eq!(c.to_bits(), exact.to_bits());
            }
        }
    }

    #[test]
    fn reachable_workspace_is_well_conditioned(pose in reachable_pose()) {
        let g = geometry();
        let ik = g.inverse_kinematics(&pose).unwrap();
        prop_assert!(condition_number(&ik.jacobian) < 1e3);
    }
}

#[test]
fn jacobian_rotation_part_uses_top_anchor_lever_arm() {
    // Pure rotation about z at neutral: every leg rate is u_i . (w x r_i).
    let g = geometry();
    let pose = g.neutral_pose();
    let ik = g.inverse_kinematics(&pose).unwrap();
    let t = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let rates = ik.leg_rates_mps(&t);
    for i in 0..6 {
        let r = ik.top_anchors_in_base_m[i] - pose.translation_m;
        let expected = ik.unit_vectors[i].dot(&Vector3::z().cross(&r));
        assert!((rates[i] - expected).abs() < 1e-15);
        assert!(expected.abs() > 0.01, "z rotation moves every leg");
    }
    // alternating sign pattern of the classic 6-6 layout
    assert!(rates[0] * rates[1] < 0.0);
}

#[test]
fn neutral_legs_are_equal_and_inside_stroke() {
    let g = geometry();
    let l = g.leg_lengths_m(&g.neutral_pose());
    for v in l {
        assert!((v - l[0]).abs() < 1e-12);
    }
    assert!(g.lengths_within_stroke(&l));
    // the stroke is at least +-0.1 m around neutral
    assert!(l[0] - g.limits.stroke_min_length_m >= 0.1);
    assert!(g.limits.stroke_max_length_m - l[0] >= 0.1);
}

#[test]
fn fk_reports_not_converged_instead_of_a_wrong_pose() {
    let g = geometry();
    let l = g.leg_lengths_m(&g.neutral_pose());
    let settings = FkSettings {
        max_iterations: 1,
        ..FkSettings::default()
    };
    let far = Pose::new(
        Vector3::new(0.05, 0.05, 0.75),
        UnitQuaternion::from_euler_angles(0.2, 0.1, 0.0),
    );
    match g.forward_kinematics(&l, &far, &settings) {
        Err(ForwardKinematicsError::NotConverged {
            iterations: 1,
            residual_m,
        }) => {
            assert!(residual_m > 1e-12)
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

#[test]
fn fk_refuses_impossible_lengths() {
    let g = geometry();
    // legs far too short to reach from the base anchors to any top-plate pose
    let r = g.forward_kinematics(&[0.01; 6], &g.neutral_pose(), &FkSettings::default());
    assert!(r.is_err(), "got {r:?}");
    let r = g.forward_kinematics(&[f64::NAN; 6], &g.neutral_pose(), &FkSettings::default());
    assert!(matches!(
        r,
        Err(ForwardKinematicsError::InvalidInput { .. })
    ));
}

#[test]
fn fk_detects_singular_pose() {
    // A degenerate geometry: top anchors all at one radius and the platform
    // rotated so legs become coplanar with the plate (z = 0) -> singular.
    let g = geometry();
    let pose = Pose::from_translation_m(Vector3::new(0.0, 0.0, 1e-7));
    let l = g.leg_lengths_m(&pose);
    let r = g.forward_kinematics(&l, &pose, &FkSettings::default());
    assert!(
        matches!(r, Err(ForwardKinematicsError::Singular { .. })),
        "got {r:?}"
    );
}

#[test]
fn ik_refuses_non_finite_pose() {
    let g = geometry();
    let p = Pose::from_translation_m(Vector3::new(f64::NAN, 0.0, 0.7));
    assert!(g.inverse_kinematics(&p).is_err());
}
