//! QP workspace limiter: pass-through, boundary + KKT, limits never violated,
//! forced solver failure -> hold.

#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3, Vector6};
use proptest::prelude::*;
use stewart::{
    ActiveLimit, Geometry, HoldReason, LimiterStatus, Pose, QpFailure, QpSolver, StewartConfig,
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
        // the bounds the limiter uses: the hard ones tightened toward the target
        let bounds = lim.increment_bounds_toward_m(&target);
        let d = last.increment_to(&target);
        let l_target = g.leg_lengths_m(&target);
        let l_last = lim.last_output().leg_lengths_m;
        let infeasible = (0..6).any(|i| {
            let inc = l_target[i] - l_last[i];
            inc < bounds[i].lo_m || inc > bounds[i].hi_m
        });
        prop_assume!(infeasible);

        let out = lim.limit(&target);
        prop_assert!(matches!(out.status, LimiterStatus::Limited { .. }), "{:?}", out.status);
        let x = last.increment_to(&out.pose);
        let inc = exact_increments(&g, &last, &x);

        // primal feasibility (exact IK) and at least one active constraint
        let mut active = Vec::new();
        for i in 0..6 {
            prop_assert!(inc[i] >= bounds[i].lo_m && inc[i] <= bounds[i].hi_m);
            let tol = 1e-8;
            if inc[i] >= bounds[i].hi_m - tol {
                active.push((i, 1.0));
                prop_assert_eq!(out.active[i], bounds[i].hi_limit);
            } else if inc[i] <= bounds[i].lo_m + tol {
                active.push((i, -1.0));
                prop_assert_eq!(out.active[i], bounds[i].lo_limit);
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
            if (0..6).all(|i| ic[i] >= bounds[i].lo_m && ic[i] <= bounds[i].hi_m) {
                prop_assert!(objective(&c, &xc, &d) >= f_star - 1e-12 * (1.0 + f_star));
            }
        }
    }

    #[test]
    fn result_never_violates_a_limit(
        start in inner_pose(),
        targets in prop::collection::vec((any_pose(), 1usize..80, prop::bool::weighted(0.3)), 1..8),
    ) {
        let (g, mut lim, _) = setup(&start);
        let lim_l = g.limits;
        let mut prev = g.leg_lengths_m(&start);
        let mut prev_inc = [0.0; 6];
        for (target, ticks, solver_fails) in targets {
            // segments with a failing solver: the limiter holds (brakes)
            // (clarabel alone: the active-set step would answer where clarabel is made to fail)
            lim.set_max_iterations(if solver_fails { 1 } else { 50 });
            lim.set_qp_solver(if solver_fails { QpSolver::Clarabel } else { QpSolver::ActiveSetFirst });
            for _ in 0..ticks {
                let bounds = lim.increment_bounds_m();
                let out = lim.limit(&target);
                // held outputs (braking) are checked like every other one
                let l = g.leg_lengths_m(&out.pose);
                prop_assert_eq!(l, out.leg_lengths_m);
                for i in 0..6 {
                    let inc = l[i] - prev[i];
                    prop_assert!(l[i] >= lim_l.stroke_min_length_m && l[i] <= lim_l.stroke_max_length_m,
                        "{:?}: leg {i} length {} outside stroke", out.status, l[i]);
                    prop_assert!(inc.abs() <= lim_l.max_speed_mps * DT + ROUNDING_M,
                        "{:?}: leg {i} speed {}", out.status, inc / DT);
                    prop_assert!((inc - prev_inc[i]).abs() <= lim_l.max_accel_mps2 * DT * DT + ROUNDING_M,
                        "{:?}: leg {i} accel {}", out.status, (inc - prev_inc[i]) / (DT * DT));
                    // and the tick's stroke bound with braking distance
                    prop_assert!(inc >= bounds[i].lo_m - ROUNDING_M && inc <= bounds[i].hi_m + ROUNDING_M,
                        "{:?}: leg {i} increment {inc} outside [{}, {}]", out.status, bounds[i].lo_m, bounds[i].hi_m);
                    prev_inc[i] = inc;
                }
                prop_assert!(out.is_feasible(), "{:?} violates a bound by {:e} m", out.status, out.limit_violation_m);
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

/// Float rounding of the test's own differences of ~0.8 m leg lengths (a few
/// ulp); far below the limiter's `margin_m` (1e-9 m), which is what it keeps
/// inside every bound.
const ROUNDING_M: f64 = 1e-15;

/// Checks every output of a braking hold against the exact limits, from the
/// reported leg lengths: stroke, speed, acceleration, speeds monotonically
/// decreasing to exactly zero, the fastest leg at `a_max`. `prev`/`prev_inc` are
/// the leg lengths and increments of the last output before the hold; `status`
/// the expected status of every tick. Also checks each increment against the
/// limiter's exact per-tick bounds (stroke with braking distance, speed,
/// acceleration), queried before the tick. Returns the number of ticks until
/// rest and the outputs.
fn check_braking(
    g: &Geometry,
    margin_m: f64,
    lim_q: &mut WorkspaceLimiter,
    target: &Pose,
    mut prev: [f64; LEGS],
    mut prev_inc: [f64; LEGS],
    status: LimiterStatus,
) -> (usize, Vec<stewart::LimiterOutput>) {
    let mut outputs = Vec::new();
    let lim = g.limits;
    let v0 = prev_inc.iter().fold(0.0f64, |m, d| m.max(d.abs())) / DT;
    // ticks to stop at a_max, plus the one that stops
    let stop_ticks = (v0 / (lim.max_accel_mps2 * DT)).ceil() as usize + 1;
    let mut at_rest = None;
    for k in 0..stop_ticks + 20 {
        let bounds = lim_q.increment_bounds_m();
        let out = lim_q.limit(target);
        outputs.push(out);
        assert_eq!(out.status, status, "tick {k}");
        let l = g.leg_lengths_m(&out.pose);
        assert_eq!(
            l, out.leg_lengths_m,
            "tick {k}: reported lengths are the exact IK"
        );
        let inc: [f64; LEGS] = std::array::from_fn(|i| l[i] - prev[i]);
        let max_prev = prev_inc.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let max_inc = inc.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        for i in 0..LEGS {
            assert!(
                l[i] >= lim.stroke_min_length_m && l[i] <= lim.stroke_max_length_m,
                "tick {k} leg {i}: length {} outside the stroke",
                l[i]
            );
            assert!(
                inc[i].abs() <= lim.max_speed_mps * DT + ROUNDING_M,
                "tick {k} leg {i}: speed {} m/s",
                inc[i] / DT
            );
            let acc = inc[i] - prev_inc[i];
            assert!(
                acc.abs() <= lim.max_accel_mps2 * DT * DT + ROUNDING_M,
                "tick {k} leg {i}: acceleration {} m/s^2",
                acc / (DT * DT)
            );
            assert!(
                out.leg_accels_mps2[i].abs() <= lim.max_accel_mps2 * (1.0 + 1e-9),
                "tick {k} leg {i}: reported acceleration {} m/s^2",
                out.leg_accels_mps2[i]
            );
            assert!(
                inc[i] >= bounds[i].lo_m - ROUNDING_M && inc[i] <= bounds[i].hi_m + ROUNDING_M,
                "tick {k} leg {i}: increment {} m outside [{}, {}] m ({:?} / {:?})",
                inc[i],
                bounds[i].lo_m,
                bounds[i].hi_m,
                bounds[i].lo_limit,
                bounds[i].hi_limit
            );
            // monotonic: no leg speeds up (to the margin over dT) nor reverses
            assert!(
                inc[i].abs() <= prev_inc[i].abs() + margin_m,
                "tick {k} leg {i}: speed {} after {} m/s",
                inc[i] / DT,
                prev_inc[i] / DT
            );
            assert!(inc[i] * prev_inc[i] >= 0.0, "tick {k} leg {i}: reverses");
        }
        assert!(
            out.is_feasible(),
            "tick {k}: reported violation {:e} m",
            out.limit_violation_m
        );
        // the fastest leg brakes at a_max, not more slowly: the limiter aims
        // `margin_m` inside the acceleration bound, and its forward kinematics
        // lands within 1e-12 m (< margin_m) of that
        assert!(
            max_inc <= (max_prev - lim.max_accel_mps2 * DT * DT).max(0.0) + 2.0 * margin_m,
            "tick {k}: fastest leg {} m/s after {} m/s",
            max_inc / DT,
            max_prev / DT
        );
        if max_inc == 0.0 {
            assert!(out.leg_speeds_mps.iter().all(|v| *v == 0.0));
            at_rest.get_or_insert(k);
        } else {
            assert!(at_rest.is_none(), "tick {k}: moves again after rest");
        }
        prev = l;
        prev_inc = inc;
    }
    let at_rest = at_rest.expect("comes to rest");
    assert!(
        at_rest < stop_ticks,
        "at rest after {at_rest} ticks, expected < {stop_ticks}"
    );
    (at_rest, outputs)
}

/// Runs the limiter along `desired(k)` for `ticks` ticks (none may be held);
/// returns the last leg lengths and increments.
fn run_along(
    lim: &mut WorkspaceLimiter,
    desired: impl Fn(usize) -> Pose,
    ticks: usize,
) -> ([f64; LEGS], [f64; LEGS]) {
    let mut prev = lim.last_output().leg_lengths_m;
    let mut inc = [0.0; LEGS];
    for k in 1..=ticks {
        let out = lim.limit(&desired(k));
        assert!(!out.is_held(), "{:?}", out.status);
        inc = std::array::from_fn(|i| out.leg_lengths_m[i] - prev[i]);
        prev = out.leg_lengths_m;
    }
    (prev, inc)
}

#[test]
fn forced_solver_failure_while_moving_brakes_within_the_limits() {
    let g = geometry();
    let home = g.neutral_pose();
    let (_, mut lim, c) = setup(&home);
    // accelerate sideways, up and yawing (legs at different speeds), then
    // ask for a pose out of reach so that the QP has to run
    let dir = Vector6::new(0.8, -0.3, 0.3, 0.0, 0.0, 1.0);
    let ramp = |k: usize| {
        let t = k as f64 * DT;
        home.retract(&(dir * (0.5 * 4.0 * t * t)))
    };
    let target = home.retract(&(dir * 0.2));
    run_along(&mut lim, ramp, 140);
    let (prev, prev_inc) = run_along(&mut lim, |_| target, 3);
    assert!(matches!(
        lim.last_output().status,
        LimiterStatus::Limited { .. }
    ));
    let v0 = prev_inc.iter().fold(0.0f64, |m, d| m.max(d.abs())) / DT;
    assert!(v0 > 0.3, "fastest leg at {v0} m/s before the failure");
    let v_min = prev_inc.iter().fold(f64::INFINITY, |m, d| m.min(d.abs())) / DT;
    assert!(
        v_min < 0.8 * v0,
        "legs at different speeds ({v_min}..{v0} m/s)"
    );

    lim.set_max_iterations(1);
    lim.set_qp_solver(QpSolver::Clarabel);
    let solves = lim.solve_count();
    let (rest, _) = check_braking(
        &g,
        c.limiter.margin_m,
        &mut lim,
        &target,
        prev,
        prev_inc,
        LimiterStatus::Held(HoldReason::SolverFailed(QpFailure::MaxIterations)),
    );
    assert!(rest >= 30, "braking from {v0} m/s took only {rest} ticks");
    assert!(lim.solve_count() > solves, "the solves were attempted");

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
fn qp_time_limit_brakes_and_reports_max_time() {
    // 1e-9 s always expires (clarabel checks it after every iteration, and the
    // first check already sees the timer past it), so every solve returns MaxTime.
    let mut c = StewartConfig::default();
    c.limiter.time_limit_s = 1e-9;
    c.limiter.qp_solver = QpSolver::Clarabel;
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let home = g.neutral_pose();
    let mut lim = WorkspaceLimiter::new(&g, &c.limiter, DT, &home).unwrap();
    // get moving with feasible poses only (no solve): straight up, the plate
    // accelerating at 4 m/s^2 (legs below that) for 60 ticks
    let mut prev = lim.last_output().leg_lengths_m;
    let mut prev_inc = [0.0; LEGS];
    for k in 1..=60 {
        let t = k as f64 * DT;
        let up = Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, 2.0 * t * t));
        let out = lim.limit(&up);
        assert_eq!(out.status, LimiterStatus::Unchanged);
        prev_inc = std::array::from_fn(|i| out.leg_lengths_m[i] - prev[i]);
        prev = out.leg_lengths_m;
    }
    assert_eq!(lim.solve_count(), 0);
    let v0 = prev_inc.iter().fold(0.0f64, |m, d| m.max(d.abs())) / DT;
    assert!(v0 > 0.2, "legs at {v0} m/s");
    // now a target out of reach: the QP runs and times out
    let target = Pose::from_translation_m(home.translation_m + Vector3::new(0.1, 0.0, 0.1));
    check_braking(
        &g,
        c.limiter.margin_m,
        &mut lim,
        &target,
        prev,
        prev_inc,
        LimiterStatus::Held(HoldReason::SolverFailed(QpFailure::MaxTime)),
    );
    assert!(lim.solve_count() > 0);
}

#[test]
fn platform_feedforward_stays_within_limits_through_a_hold() {
    // The PlatformController feeds the limiter's leg speeds and accelerations
    // forward; through a braking hold they stay within the leg limits.
    let c = StewartConfig::default();
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let home = g.neutral_pose();
    let mut ctl = stewart::PlatformController::new(&c, &home).unwrap();
    let mut reference: [stewart::LegController; LEGS] = ctl.leg_controllers().clone();
    let target = Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.2, 0.1));
    let mut held = 0;
    for k in 0..200 {
        if k == 80 {
            ctl.limiter_mut().set_max_iterations(1);
            ctl.limiter_mut().set_qp_solver(QpSolver::Clarabel);
        }
        let last = ctl.limiter().last_output().leg_lengths_m;
        let measured = last.map(|l| stewart::LegMeasurement {
            position_m: l,
            velocity_mps: 0.0,
        });
        let tick = ctl.tick(&target, &measured);
        held += tick.limited.is_held() as usize;
        for i in 0..LEGS {
            let v = tick.limited.leg_speeds_mps[i];
            let a = tick.limited.leg_accels_mps2[i];
            assert!(
                v.abs() <= g.limits.max_speed_mps * (1.0 + 1e-9),
                "tick {k} leg {i}: {v} m/s"
            );
            assert!(
                a.abs() <= g.limits.max_accel_mps2 * (1.0 + 1e-9),
                "tick {k} leg {i}: {a} m/s^2"
            );
            // exactly these were fed forward
            let sp = stewart::LegSetpoint {
                position_m: tick.limited.leg_lengths_m[i],
                velocity_mps: v,
                acceleration_mps2: a,
            };
            assert_eq!(tick.leg_setpoints[i], sp, "tick {k} leg {i}");
        }
        // and the commands are exactly the mass-matrix-mixed law on these
        // setpoints (stewart::platform docs)
        let m_q = g
            .leg_space_mass_matrix(&tick.limited.pose, ctl.limiter().last_jacobian())
            .unwrap();
        let d: [stewart::LegDemand; LEGS] = std::array::from_fn(|i| {
            reference[i]
                .demand(&tick.leg_setpoints[i], &measured[i])
                .unwrap()
        });
        let u_mix = m_q * nalgebra::Vector6::from_fn(|i, _| d[i].acceleration_mps2);
        let p = m_q * nalgebra::Vector6::from_fn(|i, _| d[i].velocity_error_mps);
        assert!(!tick.decentralised_fallback);
        for i in 0..LEGS {
            assert_eq!(
                tick.leg_commands[i],
                reference[i].apply(u_mix[i], p[i]),
                "tick {k} leg {i}"
            );
        }
    }
    assert_eq!(held, 120);
}

#[test]
fn forced_failure_through_config_max_iterations() {
    let mut c = StewartConfig::default();
    c.limiter.max_iterations = 1;
    c.limiter.qp_solver = QpSolver::Clarabel;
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

#[test]
fn hold_while_a_slow_leg_brakes_for_its_end_stop_stays_in_stroke() {
    // Towards a pose far up and sideways: some legs reach their braking curve
    // (StrokeMax/StrokeMin active, decelerating at a_max) while others are still
    // fast. A hold then must not brake the end-stop leg only proportionally
    // (it would overrun its braking distance): it is clamped to its stroke bound.
    let g = geometry();
    let home = g.neutral_pose();
    let target = Pose::new(
        Vector3::new(0.25, 0.1, 1.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
    );
    let stroke = |a: &ActiveLimit| matches!(a, ActiveLimit::StrokeMax | ActiveLimit::StrokeMin);
    // first pass: the first tick where a stroke-limited leg is slower than 80 %
    // of the fastest leg
    let (_, mut lim, c) = setup(&home);
    let mut found = None;
    for k in 1..=2000 {
        let out = lim.limit(&target);
        assert!(!out.is_held());
        let v = out.leg_speeds_mps.map(f64::abs);
        let v_max = v.iter().fold(0.0f64, |m, x| m.max(*x));
        if (0..LEGS).any(|i| stroke(&out.active[i]) && v[i] < 0.8 * v_max && v[i] > 0.05) {
            found = Some(k);
            break;
        }
    }
    let k_fail = found.expect("a slow leg on its braking curve while others move");
    // second pass (deterministic): the same motion, the solver failing from then on
    let (_, mut lim, _) = setup(&home);
    let (prev, prev_inc) = run_along(&mut lim, |_| target, k_fail);
    assert!(lim.last_output().active.iter().any(stroke));
    lim.set_max_iterations(1);
    lim.set_qp_solver(QpSolver::Clarabel);
    let (_, outputs) = check_braking(
        &g,
        c.limiter.margin_m,
        &mut lim,
        &target,
        prev,
        prev_inc,
        LimiterStatus::Held(HoldReason::SolverFailed(QpFailure::MaxIterations)),
    );
    // the end-stop leg was clamped to its stroke bound (reported as active)
    assert!(
        outputs[0].active.iter().any(stroke),
        "{:?}",
        outputs[0].active
    );
}

/// A leg that lags a moving target must not overshoot the target's stop when
/// the target decelerates within `a_max`: a z ramp that jumps from rest to
/// 0.45 m/s and decelerates at 9.9 m/s^2 to a stop (it overshot by 5.08 mm when
/// braking assumed the target keeps its speed).
#[test]
fn lagging_leg_does_not_overshoot_a_decelerating_target() {
    let g = geometry();
    let home = g.neutral_pose();
    let (_, mut lim, c) = setup(&home);
    let (v0, decel) = (0.45, 9.9);
    let mut z = home.translation_m.z;
    let mut v = v0;
    let mut desired = home;
    let mut max_z = f64::MIN;
    let mut max_leg_beyond = f64::MIN;
    let mut z_final = z;
    let mut l_final = g.leg_lengths_m(&home);
    for k in 0..600 {
        if v > 0.0 {
            z += v * DT;
            v = (v - decel * DT).max(0.0);
            desired = Pose::from_translation_m(Vector3::new(0.0, 0.0, z));
            z_final = z;
            l_final = g.leg_lengths_m(&desired);
        }
        let out = lim.limit(&desired);
        assert!(!out.is_held(), "tick {k}: {:?}", out.status);
        assert!(out.is_feasible());
        max_z = max_z.max(out.pose.translation_m.z);
        for i in 0..LEGS {
            max_leg_beyond = max_leg_beyond.max(out.leg_lengths_m[i] - l_final[i]);
        }
    }
    let out = lim.last_output();
    let overshoot = max_z - z_final;
    eprintln!(
        "decelerating ramp: target stop {:.4} mm above home, pose overshoot {overshoot:e} m, \
         legs {max_leg_beyond:e} m, final error {:e} m",
        (z_final - home.translation_m.z) * 1e3,
        out.pose.translation_m.z - z_final
    );
    // The legs' stop is planned at 99 % of a_max, i.e. at 9.9 m/s^2 like the
    // target's, so only margin-level slack remains: 10 nm.
    let bound = 10.0 * c.limiter.margin_m;
    assert!(overshoot <= bound, "pose overshoot {overshoot:e} m");
    assert!(
        max_leg_beyond <= bound,
        "leg overshoot {max_leg_beyond:e} m"
    );
    assert!((out.pose.translation_m.z - z_final).abs() <= 1e-6);
    assert!(out.leg_speeds_mps.iter().all(|s| s.abs() < 1e-9));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The bounds the limiter uses (tightened toward the target) always lie
    /// inside the hard bounds, with lo < hi, for random states and targets.
    #[test]
    fn tightened_bounds_lie_inside_the_hard_bounds(
        start in inner_pose(),
        pre in prop::array::uniform6(-1.0..1.0f64),
        ticks in 0usize..40,
        targets in prop::collection::vec(any_pose(), 1..4),
    ) {
        let (_, mut lim, _) = setup(&start);
        // get moving toward `pre` (a state with speed), then follow the targets
        let moving = pose_from([pre[0] * 0.1, pre[1] * 0.1, pre[2] * 0.1, pre[3] * 0.2, pre[4] * 0.2, pre[5] * 0.2]);
        for _ in 0..ticks {
            prop_assert!(!lim.limit(&moving).is_held());
        }
        for t in &targets {
            for _ in 0..3 {
                let hard = lim.increment_bounds_m();
                let tight = lim.increment_bounds_toward_m(t);
                for i in 0..LEGS {
                    let (hl, hh) = (hard[i].lo_m, hard[i].hi_m);
                    let (tl, th) = (tight[i].lo_m, tight[i].hi_m);
                    prop_assert!(hl < hh, "leg {i}: hard {hl:e} .. {hh:e}");
                    prop_assert!(tl < th, "leg {i}: tightened {tl:e} .. {th:e}");
                    prop_assert!(tl >= hl && th <= hh,
                        "leg {i}: tightened {tl:e} .. {th:e} outside hard {hl:e} .. {hh:e}");
                }
                prop_assert!(!lim.limit(t).is_held());
            }
        }
    }
}

/// An initial pose outside the stroke, or without inverse kinematics, is refused with a typed
/// reason (the leg lengths; the kinematics error), not a string.
#[test]
fn infeasible_initial_poses_are_refused_with_their_reason() {
    let config = stewart::StewartConfig::default();
    let geometry = stewart::Geometry::new(&config.geometry, &config.legs).unwrap();
    let mut far = geometry.neutral_pose();
    far.translation_m.z += 0.5;
    let e = stewart::WorkspaceLimiter::new(&geometry, &config.limiter, 1e-3, &far).unwrap_err();
    assert!(
        matches!(e, stewart::LimiterError::InitialPoseOutsideStroke { .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("outside the stroke"), "{e}");
    let mut nan = geometry.neutral_pose();
    nan.translation_m.x = f64::NAN;
    let e = stewart::WorkspaceLimiter::new(&geometry, &config.limiter, 1e-3, &nan).unwrap_err();
    assert!(
        matches!(e, stewart::LimiterError::InitialPoseKinematics(_)),
        "{e:?}"
    );
}

/// Motion bounds (limits by phase): a lowered speed and acceleration bound is what the
/// limiter enforces from the next tick on; a leg faster than a lowered speed bound brakes
/// at the acceleration bound down to it, without a hold; bounds beyond the platform's
/// capability are refused with both named and the present ones kept.
#[test]
fn lowered_motion_bounds_are_enforced_and_met_by_braking() {
    let mut c = StewartConfig::default();
    c.legs.max_speed_mps = 2.0;
    c.legs.max_accel_mps2 = 40.0;
    // A long stroke: the braking below happens far from the end stops.
    c.legs.stroke_min_length_m = 0.5;
    c.legs.stroke_max_length_m = 1.1;
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let home = g.neutral_pose();
    let mut lim = WorkspaceLimiter::new(&g, &c.limiter, DT, &home).unwrap();
    let full = lim.motion_bounds();
    assert_eq!((full.max_speed_mps, full.max_accel_mps2), (2.0, 40.0));
    // Refused: beyond the capability, zero, NaN; the bounds stay.
    for (v, a) in [(2.5, 10.0), (1.0, 41.0), (0.0, 10.0), (f64::NAN, 10.0)] {
        let e = lim
            .set_motion_bounds(stewart::MotionBounds {
                max_speed_mps: v,
                max_accel_mps2: a,
            })
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("legs.max_speed_mps") && e.contains("(0, 2]"),
            "{e}"
        );
        assert_eq!(lim.motion_bounds(), full);
    }
    // Drive every leg up at the full bounds toward a far target: the speed reaches ~2 m/s.
    let far = Pose::from_translation_m(Vector3::new(0.0, 0.0, g.neutral_height_m + 0.12));
    let mut last = lim.limit(&far);
    for _ in 0..45 {
        last = lim.limit(&far);
    }
    let v0 = last
        .leg_speeds_mps
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(v0 > 1.5, "{v0}");
    // Lower the bounds to 0.5 m/s, 10 m/s^2: no hold, the legs decelerate at <= 10 m/s^2
    // (plus rounding) until they are within 0.5 m/s, then stay within it.
    let slow = stewart::MotionBounds {
        max_speed_mps: 0.5,
        max_accel_mps2: 10.0,
    };
    lim.set_motion_bounds(slow).unwrap();
    let target = Pose::from_translation_m(Vector3::new(0.0, 0.0, g.neutral_height_m - 0.1));
    let mut prev = last.leg_speeds_mps;
    let mut within = false;
    for k in 0..400 {
        let out = lim.limit(&target);
        assert!(!out.is_held(), "held at tick {k}: {:?}", out.status);
        for i in 0..LEGS {
            let a = (out.leg_speeds_mps[i] - prev[i]) / DT;
            assert!(a.abs() <= 10.0 + 1e-6, "tick {k} leg {i}: {a} m/s^2");
            if within {
                assert!(
                    out.leg_speeds_mps[i].abs() <= 0.5 + 1e-9,
                    "tick {k} leg {i}"
                );
            }
        }
        within |= out.leg_speeds_mps.iter().all(|v| v.abs() <= 0.5 + 1e-9);
        prev = out.leg_speeds_mps;
    }
    assert!(within);
    // Raised again: the full bounds.
    lim.set_motion_bounds(full).unwrap();
    assert_eq!(lim.motion_bounds(), full);
}
