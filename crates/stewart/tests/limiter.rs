//! QP workspace limiter: pass-through, boundary + KKT, limits never violated,
//! forced solver failure -> hold.

#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3, Vector6};
use proptest::prelude::*;
use stewart::{
    ActiveLimit, Geometry, HoldReason, LimiterStatus, Pose, QpFailure, StewartConfig,
    WorkspaceLimiter, LEGS,
};

const DT: f64 = 1e-3;

fn setup(pose: &Pose) -> (Geometry, WorkspaceLimiter, StewartConfig) {
    let c = StewartConfig::default();
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let l = WorkspaceLimiter::new(&g, &c.limiter, DT, pose).unwrap();
    (g, l, c)
}

fn geometry() -> Geometry {
    let c = StewartConfig::default();
    Geometry::new(&c.geometry, &c.legs).unwrap()
}

fn pose_from(a: [f64; 6]) -> Pose {
    let g = geometry();
    Pose::new(
        Vector3::new(a[0], a[1], g.neutral_height_m + a[2]),
        UnitQuaternion::from_euler_angles(a[3], a[4], a[5]),
    )
}

/// Poses well inside the workspace (every leg >= 5 cm from its stroke ends).
fn inner_pose() -> impl Strategy<Value = Pose> {
    prop::array::uniform6(-0.06..0.06f64)
        .prop_map(|a| pose_from([a[0], a[1], a[2], a[3] * 2.0, a[4] * 2.0, a[5] * 2.0]))
        .prop_filter("inside stroke with margin", |p| {
            let g = geometry();
            g.leg_lengths_m(p).iter().all(|&l| {
                l > g.limits.stroke_min_length_m + 0.05 && l < g.limits.stroke_max_length_m - 0.05
            })
        })
}

/// Any pose, also far outside the workspace.
fn any_pose() -> impl Strategy<Value = Pose> {
    prop::array::uniform6(-0.3..0.3f64)
        .prop_map(|a| pose_from([a[0], a[1], a[2], a[3] * 2.0, a[4] * 2.0, a[5] * 2.0]))
}

/// The exact leg-length increments of `last.retract(x)`.
fn exact_increments(g: &Geometry, last: &Pose, x: &Vector6<f64>) -> [f64; LEGS] {
    let l0 = g.leg_lengths_m(last);
    let l = g.leg_lengths_m(&last.retract(x));
    std::array::from_fn(|i| l[i] - l0[i])
}

/// Objective 1/2 (x - d)^T W (x - d) with the default weights.
fn objective(c: &StewartConfig, x: &Vector6<f64>, d: &Vector6<f64>) -> f64 {
    let e = x - d;
    let wt = c.limiter.translation_weight_per_m2;
    let wr = c.limiter.rotation_weight_per_rad2;
    0.5 * (wt * e.fixed_rows::<3>(0).norm_squared() + wr * e.fixed_rows::<3>(3).norm_squared())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn feasible_pose_passes_unchanged(start in inner_pose(), dir in prop::array::uniform6(-1.0..1.0f64)) {
        let (g, mut lim, _) = setup(&start);
        // a move that changes no leg by more than half of what one tick allows
        let dir = Vector6::from_column_slice(&dir);
        let ik = g.inverse_kinematics(&start).unwrap();
        let rates = ik.leg_rates_mps(&dir);
        let max_rate = rates.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        let allowed = 0.5 * (g.limits.max_accel_mps2 * DT * DT);
        let x = dir * (allowed / max_rate.max(1e-12));
        let desired = start.retract(&x);
        let out = lim.limit(&desired);
        prop_assert_eq!(out.status, LimiterStatus::Unchanged);
        prop_assert_eq!(out.pose, desired);
        prop_assert!(out.active.iter().all(|a| *a == ActiveLimit::None));
    }

    #[test]
    fn infeasible_pose_lands_on_the_boundary_with_kkt(start in inner_pose(), target in any_pose(), pre in prop::array::uniform6(-1.0..1.0f64)) {
        let (g, mut lim, c) = setup(&start);
        // give the platform some speed first: a few ticks towards a random pose
        let pre_target = start.retract(&(Vector6::from_column_slice(&pre) * 0.02));
        for _ in 0..5 {
            let o = lim.limit(&pre_target);
            prop_assert!(!o.is_held());
        }
        let last = lim.last_output().pose;
        let bounds = lim.increment_bounds_m();
        let d = last.increment_to(&target);
        let l_target = g.leg_lengths_m(&target);
        let l_last = lim.last_output().leg_lengths_m;
        let infeasible = (0..6).any(|i| {
            let inc = l_target[i] - l_last[i];
            inc < bounds[i].0 || inc > bounds[i].2
        });
        prop_assume!(infeasible);

        let out = lim.limit(&target);
        prop_assert!(matches!(out.status, LimiterStatus::Limited { .. }), "{:?}", out.status);
        let x = last.increment_to(&out.pose);
        let inc = exact_increments(&g, &last, &x);

        // primal feasibility (exact IK) and at least one active constraint
        let mut active = Vec::new();
        for i in 0..6 {
            prop_assert!(inc[i] >= bounds[i].0 && inc[i] <= bounds[i].2);
            let tol = 1e-8;
            if inc[i] >= bounds[i].2 - tol {
                active.push((i, 1.0));
                prop_assert_eq!(out.active[i], bounds[i].3);
            } else if inc[i] <= bounds[i].0 + tol {
                active.push((i, -1.0));
                prop_assert_eq!(out.active[i], bounds[i].1);
            } else {
                prop_assert_eq!(out.active[i], ActiveLimit::None);
            }
        }
        prop_assert!(!active.is_empty(), "an infeasible target must end on the boundary");

        // stationarity: W (x - d) + sum mu_i s_i grad l_i(x) = 0 with mu_i >= 0,
        // gradients by central finite differences of the exact IK (independent
        // of the limiter's own linearisation)
        let wt = c.limiter.translation_weight_per_m2;
        let wr = c.limiter.rotation_weight_per_rad2;
        let w = Vector6::new(wt, wt, wt, wr, wr, wr);
        let grad_f = w.component_mul(&(x - d));
        let h = 1e-7;
        let mut gmat = DMatrix::zeros(6, active.len());
        for (col, &(leg, sign)) in active.iter().enumerate() {
            for k in 0..6 {
                let mut e = Vector6::zeros();
                e[k] = h;
                let lp = exact_increments(&g, &last, &(x + e))[leg];
                let lm = exact_increments(&g, &last, &(x - e))[leg];
                gmat[(k, col)] = sign * (lp - lm) / (2.0 * h);
            }
        }
        let rhs = DVector::from_column_slice((-grad_f).as_slice());
        let svd = gmat.clone().svd(true, true);
        let mu = svd.solve(&rhs, 1e-12).unwrap();
        let residual = (&gmat * &mu - &rhs).norm();
        prop_assert!(residual <= 1e-5 * grad_f.norm() + 1e-12,
            "stationarity residual {residual:e} vs |grad f| {:e}", grad_f.norm());
        for m in mu.iter() {
            prop_assert!(*m >= -1e-6 * grad_f.norm() / gmat.norm().max(1e-12), "negative multiplier {m:e}");
        }

        // and no feasible point nearby is better (direct optimality check)
        let f_star = objective(&c, &x, &d);
        let mut rng = 12345u64;
        for _ in 0..200 {
            let mut dx = Vector6::zeros();
            for k in 0..6 {
                rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                dx[k] = ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-5;
            }
            let xc = x + dx;
            let ic = exact_increments(&g, &last, &xc);
            if (0..6).all(|i| ic[i] >= bounds[i].0 && ic[i] <= bounds[i].2) {
                prop_assert!(objective(&c, &xc, &d) >= f_star - 1e-12 * (1.0 + f_star));
            }
        }
    }

    #[test]
    fn result_never_violates_a_limit(start in inner_pose(), targets in prop::collection::vec((any_pose(), 1usize..80), 1..8)) {
        let (g, mut lim, _) = setup(&start);
        let lim_l = g.limits;
        let mut prev = g.leg_lengths_m(&start);
        let mut prev_inc = [0.0; 6];
        for (target, ticks) in targets {
            for _ in 0..ticks {
                let out = lim.limit(&target);
                prop_assert!(!out.is_held(), "held: {:?}", out.status);
                let l = g.leg_lengths_m(&out.pose);
                prop_assert_eq!(l, out.leg_lengths_m);
                for i in 0..6 {
                    let inc = l[i] - prev[i];
                    prop_assert!(l[i] >= lim_l.stroke_min_length_m && l[i] <= lim_l.stroke_max_length_m,
                        "leg {i} length {} outside stroke", l[i]);
                    prop_assert!(inc.abs() <= lim_l.max_speed_mps * DT + 1e-15, "leg {i} speed {}", inc / DT);
                    prop_assert!((inc - prev_inc[i]).abs() <= lim_l.max_accel_mps2 * DT * DT + 1e-15,
                        "leg {i} accel {}", (inc - prev_inc[i]) / (DT * DT));
                    prev_inc[i] = inc;
                }
                prev = l;
            }
        }
    }
}

#[test]
fn running_into_the_end_stop_brakes_in_time() {
    let g = geometry();
    let (_, mut lim, _) = setup(&g.neutral_pose());
    let target = Pose::from_translation_m(Vector3::new(0.0, 0.0, 2.0)); // far above
    let mut saw_speed = false;
    let mut saw_accel = false;
    let mut last_inc = 0.0;
    let mut prev = g.leg_lengths_m(&g.neutral_pose());
    for _ in 0..3000 {
        let out = lim.limit(&target);
        assert!(!out.is_held(), "{:?}", out.status);
        saw_speed |= out.active.contains(&ActiveLimit::SpeedMax);
        saw_accel |= out.active.contains(&ActiveLimit::AccelMax);
        let l = out.leg_lengths_m;
        for i in 0..6 {
            assert!(l[i] <= g.limits.stroke_max_length_m);
            let inc = l[i] - prev[i];
            assert!((inc - last_inc).abs() <= g.limits.max_accel_mps2 * DT * DT + 1e-15);
        }
        last_inc = l[0] - prev[0];
        prev = l;
    }
    assert!(saw_accel && saw_speed);
    let out = lim.last_output();
    // at rest at the end stop, reported as the active limit
    assert!(
        out.leg_speeds_mps.iter().all(|v| v.abs() < 1e-6),
        "{:?}",
        out.leg_speeds_mps
    );
    for i in 0..6 {
        assert!(g.limits.stroke_max_length_m - out.leg_lengths_m[i] < 1e-4);
    }
    assert!(
        out.active.contains(&ActiveLimit::StrokeMax),
        "{:?}",
        out.active
    );
}

#[test]
fn forced_solver_failure_holds_the_last_command() {
    let g = geometry();
    let (_, mut lim, _) = setup(&g.neutral_pose());
    let target = Pose::from_translation_m(Vector3::new(0.05, 0.0, 0.75));
    for _ in 0..10 {
        assert!(matches!(
            lim.limit(&target).status,
            LimiterStatus::Limited { .. }
        ));
    }
    let before = *lim.last_output();
    lim.set_max_iterations(1);
    let out = lim.limit(&target);
    assert_eq!(
        out.status,
        LimiterStatus::Held(HoldReason::SolverFailed(QpFailure::MaxIterations))
    );
    assert_eq!(out.pose, before.pose);
    assert_eq!(out.leg_lengths_m, before.leg_lengths_m);
    assert!(out.leg_speeds_mps.iter().all(|v| *v == 0.0));
    // recovers once the solver may iterate again
    lim.set_max_iterations(50);
    let out = lim.limit(&target);
    assert!(
        matches!(out.status, LimiterStatus::Limited { .. }),
        "{:?}",
        out.status
    );
}

#[test]
fn forced_failure_through_config_max_iterations() {
    let mut c = StewartConfig::default();
    c.limiter.max_iterations = 1;
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let mut lim = WorkspaceLimiter::new(&g, &c.limiter, DT, &g.neutral_pose()).unwrap();
    let out = lim.limit(&Pose::from_translation_m(Vector3::new(0.0, 0.0, 0.9)));
    assert!(out.is_held());
    assert_eq!(out.pose, g.neutral_pose());
}

#[test]
fn non_finite_desired_is_held() {
    let g = geometry();
    let (_, mut lim, _) = setup(&g.neutral_pose());
    let out = lim.limit(&Pose::from_translation_m(Vector3::new(f64::NAN, 0.0, 0.7)));
    assert_eq!(
        out.status,
        LimiterStatus::Held(HoldReason::NonFiniteDesired)
    );
    assert_eq!(out.pose, g.neutral_pose());
}

#[test]
fn bad_limiter_config_names_the_key() {
    let c = StewartConfig::default();
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let mut lc = c.limiter.clone();
    lc.rotation_weight_per_rad2 = f64::NAN;
    let e = WorkspaceLimiter::new(&g, &lc, DT, &g.neutral_pose()).unwrap_err();
    assert!(
        e.to_string().contains("limiter.rotation_weight_per_rad2"),
        "{e}"
    );
    let mut lc = c.limiter.clone();
    lc.max_iterations = 0;
    let e = WorkspaceLimiter::new(&g, &lc, DT, &g.neutral_pose()).unwrap_err();
    assert!(e.to_string().contains("limiter.max_iterations"), "{e}");
    let far = Pose::from_translation_m(Vector3::new(0.0, 0.0, 1.5));
    assert!(WorkspaceLimiter::new(&g, &c.limiter, DT, &far).is_err());
}
