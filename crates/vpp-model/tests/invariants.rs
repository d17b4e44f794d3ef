//! Physical invariants of the walking model.

use vpp_model::sim::{run, StopRule};
use vpp_model::{default_config, ModelConfig, ModelKind, Sample};

fn collect(
    config: &ModelConfig,
    kind: ModelKind,
    stop: StopRule,
) -> (vpp_model::sim::RunOutcome, Vec<Sample>) {
    let mut v = Vec::new();
    let out = run(config, kind, stop, 10_000_000, |s, _| v.push(*s)).unwrap();
    (out, v)
}

/// Appendix A, recomputed here from the CoM and the pitch (not taken from the model's sample):
/// hip = CoM - r_h (sin phi, cos phi), VPP = CoM + r_VPP (sin phi, cos phi).
fn hip_and_vpp(c: &ModelConfig, x: &Sample) -> ([f64; 2], [f64; 2]) {
    let (sp, cp) = x.pitch_rad.sin_cos();
    let (rh, rv) = (c.body.hip_distance_m, c.body.vpp_distance_m);
    (
        [x.com_m[0] - rh * sp, x.com_m[1] - rh * cp],
        [x.com_m[0] + rv * sp, x.com_m[1] + rv * cp],
    )
}

/// Eq. (9) recomputed from its printed form: linear in alpha from the heel (at alpha_0) to the
/// foot point (at 90 deg) to the toe (at alpha_TO), held beyond.
fn cop_eq9(c: &ModelConfig, fp: f64, alpha: f64) -> f64 {
    let (a0, ato) = (
        c.leg.touchdown_angle_deg.to_radians(),
        c.cop_shift.takeoff_angle_deg.to_radians(),
    );
    let half_pi = std::f64::consts::FRAC_PI_2;
    if alpha <= half_pi {
        let c1 = fp - c.cop_shift.heel_length_m / (half_pi - a0) * half_pi;
        c.cop_shift.heel_length_m / (half_pi - a0) * alpha.max(a0) + c1
    } else {
        let c2 = fp - c.cop_shift.forefoot_length_m / (ato - half_pi) * half_pi;
        c.cop_shift.forefoot_length_m / (ato - half_pi) * alpha.min(ato) + c2
    }
}

/// Section 3.4: with Table 1's parameters and initial conditions the original VPP model (point
/// feet, no CoP shift) walks more than 50 steps.
#[test]
fn table1_vpp_model_walks_fifty_steps() {
    let c = ModelConfig::insam2021_table1();
    assert!(!c.cop_shift.in_vpp_model);
    let (out, samples) = collect(&c, ModelKind::Vpp, StopRule::Steps(60));
    assert!(!out.fell, "fell after {} steps", out.steps);
    assert!(out.diverged.is_none());
    assert_eq!(out.steps, 60);
    // Still walking upright at the end: trunk near upright, speed near the initial one.
    let last = samples.last().unwrap();
    assert!(last.pitch_rad.abs() < 0.05, "pitch {}", last.pitch_rad);
    assert!((last.com_velocity_mps[0] - 0.976).abs() < 0.1);
    // Every touch-down alternates legs.
    let tds: Vec<_> = out
        .events
        .iter()
        .filter(|e| e.kind == vpp_model::EventKind::TouchDown)
        .collect();
    for w in tds.windows(2) {
        assert_ne!(
            w[0].leg, w[1].leg,
            "two touch-downs of the same leg in a row"
        );
    }
}

/// Spring-mass configuration: VPP and hip at the CoM, no CoP shift.
fn slip_config(dt: f64) -> ModelConfig {
    let mut c = ModelConfig::insam2021_table1();
    c.body.vpp_distance_m = 0.0;
    c.body.hip_distance_m = 0.0;
    // Same hip height as Table 1's initial state (the hip is now at the CoM).
    c.initial.y_m -= 0.1;
    c.integration.time_step_s = dt;
    c
}

/// Largest |E(t) - E(0)| over the run, J.
fn energy_drift(dt: f64, duration_s: f64) -> (f64, f64, u32) {
    let c = slip_config(dt);
    let ticks = (duration_s / dt).round() as u64;
    let (out, s) = collect(&c, ModelKind::Vpp, StopRule::Ticks(ticks));
    assert!(!out.fell && out.completed, "the spring-mass walker fell");
    let e0 = s[0].energy.mechanical_j();
    let drift = s
        .iter()
        .map(|x| (x.energy.mechanical_j() - e0).abs())
        .fold(0.0, f64::max);
    (drift, e0, out.steps)
}

/// With r_VPP = r_h = 0 the model is the bipedal spring-mass model: no hip torque, so the
/// mechanical energy is conserved up to Euler's drift, and halving dT_hat halves the drift.
#[test]
fn spring_mass_conserves_energy_with_first_order_drift() {
    let (d1, e0, steps) = energy_drift(2e-4, 2.0);
    let (d2, _, _) = energy_drift(1e-4, 2.0);
    assert!(steps >= 4, "only {steps} steps");
    assert!(d1 / e0 < 1e-3, "drift {d1} J of {e0} J");
    let ratio = d1 / d2;
    eprintln!("spring-mass energy drift over 2 s: {d1:.3e} J at 0.2 ms, {d2:.3e} J at 0.1 ms (E0 = {e0:.2} J, ratio {ratio:.3})");
    assert!(
        (1.6..2.5).contains(&ratio),
        "drift ratio {ratio} (dT 0.2 ms: {d1} J, 0.1 ms: {d2} J)"
    );
}

/// The GRF of every stance leg points from its CoP to the VPP (README, "How the paper's gaps are
/// resolved", item 1), with the CoP shift on and off, in both models; its component along the
/// leg axis is the axial leg force (Eq. (2)), and for an intact leg that is k (l_0 - l)
/// (Eq. (1)). Hip, VPP and CoP are recomputed here from the CoM, the pitch and the foot point
/// (Appendix A, Eq. (9)), independently of the model.
#[test]
fn grf_points_from_cop_to_vpp() {
    for (kind, cop) in [
        (ModelKind::Vpp, false),
        (ModelKind::Vpp, true),
        (ModelKind::Amputee, true),
        (ModelKind::Amputee, false),
    ] {
        let mut c = default_config();
        c.cop_shift.in_vpp_model = cop;
        c.cop_shift.in_amputee_model = cop;
        let (_, s) = collect(&c, kind, StopRule::Strides(1));
        let mut checked = 0;
        for x in &s {
            let (hip, vpp) = hip_and_vpp(&c, x);
            for (is_right, leg) in [(false, &x.left), (true, &x.right)] {
                if !leg.stance || leg.axial_force_n <= 1.0 {
                    continue;
                }
                let fp = leg.foot_point_x_m;
                let axis = [hip[0] - fp, hip[1]];
                let l = axis[0].hypot(axis[1]);
                let alpha = hip[1].atan2(fp - hip[0]);
                let cop_x = if cop { cop_eq9(&c, fp, alpha) } else { fp };
                assert!(
                    (cop_x - leg.cop_x_m).abs() < 1e-12,
                    "CoP {} vs Eq. (9) {cop_x}",
                    leg.cop_x_m
                );
                let to_vpp = [vpp[0] - cop_x, vpp[1]];
                let n = to_vpp[0].hypot(to_vpp[1]);
                let g = leg.grf_n;
                let gn = g[0].hypot(g[1]);
                let sin = (to_vpp[0] * g[1] - to_vpp[1] * g[0]) / (n * gn);
                let cos = (to_vpp[0] * g[0] + to_vpp[1] * g[1]) / (n * gn);
                assert!(
                    sin.abs() < 1e-9 && cos > 0.0,
                    "{kind:?} cop={cop} tick {}: sin {sin} cos {cos}",
                    x.tick
                );
                // Eq. (2): the GRF's component along the leg axis is the axial force.
                let along = (g[0] * axis[0] + g[1] * axis[1]) / l;
                assert!(
                    (along - leg.axial_force_n).abs() < 1e-9 * (1.0 + leg.axial_force_n),
                    "tick {}: {along} vs {}",
                    x.tick,
                    leg.axial_force_n
                );
                if !(is_right && kind == ModelKind::Amputee) {
                    // Eq. (1): F_s = k (l_0 - l).
                    let f_s = c.leg.stiffness_n_per_m * (c.leg.rest_length_m - l);
                    assert!(
                        (f_s - leg.axial_force_n).abs() < 1e-9 * (1.0 + f_s),
                        "tick {}: F_s {f_s} vs {}",
                        x.tick,
                        leg.axial_force_n
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 1000, "{kind:?}: only {checked} stance samples");
        if cop {
            // The CoP really moves: from behind the foot point to ahead of it.
            let offsets: Vec<f64> = s
                .iter()
                .filter(|x| x.left.stance)
                .map(|x| x.left.cop_x_m - x.left.foot_point_x_m)
                .collect();
            let lo = offsets.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = offsets.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            assert!(lo < -0.01 && hi > 0.01, "CoP range {lo}..{hi}");
        }
    }
}

/// Eq. (8), Eq. (13), Eq. (14), Eq. (15): the amputee model's trunk and interface mass move
/// under the residual leg's spring-damper force along the leg axis, the redirected
/// perpendicular force and the left GRF, recovered from consecutive samples (explicit Euler)
/// with the hip recomputed here.
#[test]
fn amputee_equations_of_motion_hold_along_the_trace() {
    let c = default_config();
    let (m, j, g, dt) = (
        c.body.mass_kg,
        c.body.inertia_kg_m2,
        c.body.gravity_mps2,
        c.integration.time_step_s,
    );
    let a = &c.amputated_leg;
    let (_, s) = collect(&c, ModelKind::Amputee, StopRule::Strides(1));
    let mut worst = [0.0f64; 4];
    let mut stance_samples = 0;
    for w in s.windows(2) {
        let (x, y) = (&w[0], &w[1]);
        let (hip, vpp) = hip_and_vpp(&c, x);
        let com = x.com_m;
        let cross = |r: [f64; 2], f: [f64; 2]| r[0] * f[1] - r[1] * f[0];
        let mut f = [0.0, -m * g];
        let mut tau = 0.0;
        if x.left.stance {
            f[0] += x.left.grf_n[0];
            f[1] += x.left.grf_n[1];
            tau += cross([vpp[0] - com[0], vpp[1] - com[1]], x.left.grf_n);
        }
        // Eq. (8): F_u = k_u (l_u - l_0,u) + d_u dl_u/dt (tension positive).
        let f_u = a.upper_stiffness_n_per_m * (x.upper_length_m - a.upper_rest_length_m)
            + a.upper_damping_n_s_per_m * x.upper_rate_mps;
        let upper_acc = (y.upper_rate_mps - x.upper_rate_mps) / dt;
        if x.right.stance {
            stance_samples += 1;
            let fp = x.right.foot_point_x_m;
            let l = (hip[0] - fp).hypot(hip[1]);
            let e_up = [(hip[0] - fp) / l, hip[1] / l];
            let e_perp = [-e_up[1], e_up[0]];
            let perp = x.right.grf_n[0] * e_perp[0] + x.right.grf_n[1] * e_perp[1];
            // Eq. (13), Eq. (14): -F_u along the axis (a compressed leg pushes the hip up) and the
            // perpendicular force of the redirected GRF (Eq. (12): F_int,perp + F_tau,R).
            let f_r = [
                -f_u * e_up[0] + perp * e_perp[0],
                -f_u * e_up[1] + perp * e_perp[1],
            ];
            f[0] += f_r[0];
            f[1] += f_r[1];
            // Eq. (15): the forces at the hip plus the total hip torque (Eq. (10), Eq. (11)), the
            // moment of the redirected GRF about the hip.
            let cop = [x.right.cop_x_m, 0.0];
            tau += cross([hip[0] - com[0], hip[1] - com[1]], f_r)
                + cross([cop[0] - hip[0], cop[1] - hip[1]], x.right.grf_n);
            worst[3] = worst[3].max(
                (a.interface_mass_kg * upper_acc - (x.interface.force_parallel_n - f_u)).abs(),
            );
        } else {
            worst[3] = worst[3].max((a.interface_mass_kg * upper_acc + f_u).abs());
        }
        let acc = [
            (y.com_velocity_mps[0] - x.com_velocity_mps[0]) / dt,
            (y.com_velocity_mps[1] - x.com_velocity_mps[1]) / dt,
            (y.pitch_rate_radps - x.pitch_rate_radps) / dt,
        ];
        worst[0] = worst[0].max((m * acc[0] - f[0]).abs());
        worst[1] = worst[1].max((m * acc[1] - f[1]).abs());
        worst[2] = worst[2].max((-j * acc[2] - tau).abs());
    }
    assert!(stance_samples > 1000);
    assert!(
        worst.iter().all(|w| *w < 1e-6),
        "residuals {worst:?} (N, N, N m, N)"
    );
}

/// The reported GRFs are the forces that move the VPP model: Eq. (5), Eq. (6), Eq. (7)
/// recovered from consecutive samples (explicit Euler: v_{k+1} = v_k + dT a_k).
#[test]
fn reported_grfs_drive_the_vpp_model() {
    let mut c = default_config();
    c.cop_shift.in_vpp_model = true;
    let (m, j, g, dt) = (
        c.body.mass_kg,
        c.body.inertia_kg_m2,
        c.body.gravity_mps2,
        c.integration.time_step_s,
    );
    let (_, s) = collect(&c, ModelKind::Vpp, StopRule::Strides(1));
    let mut worst = [0.0f64; 3];
    for w in s.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let mut f = [0.0, -m * g];
        let mut tau = 0.0;
        for leg in [&a.left, &a.right] {
            if leg.stance {
                f[0] += leg.grf_n[0];
                f[1] += leg.grf_n[1];
                // Eq. (7): moment about the CoM of the GRF through the VPP (Appendix A here).
                let (_, vpp) = hip_and_vpp(&c, a);
                let r = [vpp[0] - a.com_m[0], vpp[1] - a.com_m[1]];
                tau += r[0] * leg.grf_n[1] - r[1] * leg.grf_n[0];
            }
        }
        let acc = [
            (b.com_velocity_mps[0] - a.com_velocity_mps[0]) / dt,
            (b.com_velocity_mps[1] - a.com_velocity_mps[1]) / dt,
            (b.pitch_rate_radps - a.pitch_rate_radps) / dt,
        ];
        worst[0] = worst[0].max((m * acc[0] - f[0]).abs());
        worst[1] = worst[1].max((m * acc[1] - f[1]).abs());
        worst[2] = worst[2].max((-j * acc[2] - tau).abs());
    }
    assert!(
        worst.iter().all(|w| *w < 1e-6),
        "EoM residuals {worst:?} (N, N, N m)"
    );
}

/// Damper run: only d_u dissipates (no hip torque: VPP = hip = CoM; no CoP shift; undamped
/// foot). Returns (logged dissipation, its trapezoidal integral from the logged rates, worst
/// energy-balance residual), J, over 1 s.
fn damper_run(dt: f64) -> (f64, f64, f64) {
    let mut c = default_config();
    c.body.vpp_distance_m = 0.0;
    c.body.hip_distance_m = 0.0;
    c.initial.y_m -= 0.1;
    c.cop_shift.in_amputee_model = false;
    c.analytic_foot.damping_n_s_per_m = 0.0;
    c.integration.time_step_s = dt;
    let du = c.amputated_leg.upper_damping_n_s_per_m;
    let (out, s) = collect(
        &c,
        ModelKind::Amputee,
        StopRule::Ticks((1.0 / dt).round() as u64),
    );
    assert!(out.completed && !out.fell);
    let mut integral = 0.0;
    for w in s.windows(2) {
        integral += 0.5 * dt * du * (w[0].upper_rate_mps.powi(2) + w[1].upper_rate_mps.powi(2));
    }
    let logged = s.last().unwrap().energy.damper_dissipated_j;
    // Energy balance, including the analytic foot's spring.
    let foot = vpp_model::AnalyticFoot::from_config(&c);
    let total = |x: &Sample| {
        x.energy.mechanical_j() + foot.spring_energy_j(&x.command) + x.energy.damper_dissipated_j
    };
    let e0 = total(&s[0]);
    let worst = s.iter().map(|x| (total(x) - e0).abs()).fold(0.0, f64::max);
    (logged, integral, worst)
}

/// The dissipated-energy account equals the integral of d_u (dl_u/dt)^2 over the trace, and it
/// closes the energy balance: what is left over is Euler's error, which halves with dT_hat,
/// while the dissipation does not change.
#[test]
fn damper_energy_is_the_integral_of_its_power_and_closes_the_balance() {
    let (logged, integral, worst) = damper_run(2e-4);
    let (logged_half, _, worst_half) = damper_run(1e-4);
    eprintln!(
        "damper: logged {logged:.5} J, trapezoid {integral:.5} J, balance residual {worst:.3e} J \
         at 0.2 ms, {worst_half:.3e} J at 0.1 ms (logged {logged_half:.5} J)"
    );
    assert!(logged > 0.05, "too little dissipation to test: {logged} J");
    assert!(
        (integral - logged).abs() < 0.01 * logged,
        "integral {integral} J vs logged {logged} J"
    );
    assert!(
        (logged_half - logged).abs() < 0.05 * logged,
        "dissipation depends on dT: {logged} vs {logged_half} J"
    );
    assert!(
        worst < 0.1 * logged,
        "balance off by {worst} J with {logged} J dissipated"
    );
    assert!(
        worst_half < 0.6 * worst,
        "residual does not shrink with dT: {worst} -> {worst_half} J"
    );
}

/// The model is deterministic: the same config gives bitwise the same samples.
#[test]
fn two_runs_are_bitwise_identical() {
    let c = default_config();
    let (_, a) = collect(&c, ModelKind::Amputee, StopRule::Strides(1));
    let (_, b) = collect(&c, ModelKind::Amputee, StopRule::Strides(1));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(format!("{x:?}"), format!("{y:?}"));
    }
}

/// The default amputee twin reproduces the paper's qualitative findings for one stride.
#[test]
fn default_amputee_stride_has_the_papers_gait_characteristics() {
    let c = default_config();
    let (out, s) = collect(&c, ModelKind::Amputee, StopRule::Strides(1));
    assert!(out.completed && !out.fell);
    let gc = out.gait_cycles[0];
    let m = vpp_model::metrics::gait_metrics(&s, gc.start_tick, gc.end_tick, 30.0 * 9.81).unwrap();
    assert!(m.grf_right_y_m_shape, "{:?}", m.grf_right_y_peaks_bw);
    assert!(m.grf_right_x_sign_change);
    assert_eq!(m.hip_torque_right_first_half_sign, 1);
    assert_eq!(m.hip_torque_right_second_half_sign, -1);
    assert!(
        m.speed_end_mps < m.speed_start_mps,
        "the model loses speed (paper: 0.98 -> 0.78 m/s)"
    );
    assert!(
        m.trunk_pitch_change_rad < 0.0,
        "the trunk rotates backwards"
    );
    assert!(m.stance_right_pct > 70.0 && m.stance_right_pct < 95.0);
    assert!(m.damper_energy_pct > 0.0);
}
