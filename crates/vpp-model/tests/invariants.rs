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

/// The GRF of every stance leg points from its CoP to the VPP (NOTES 1), with the CoP shift on
/// and off, in both models.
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
            for leg in [&x.left, &x.right] {
                if !leg.stance || leg.axial_force_n <= 1.0 {
                    continue;
                }
                let to_vpp = [x.vpp_m[0] - leg.cop_x_m, x.vpp_m[1]];
                let n = to_vpp[0].hypot(to_vpp[1]);
                let g = leg.grf_n;
                let gn = g[0].hypot(g[1]);
                let sin = (to_vpp[0] * g[1] - to_vpp[1] * g[0]) / (n * gn);
                let cos = (to_vpp[0] * g[0] + to_vpp[1] * g[1]) / (n * gn);
                assert!(
                    sin.abs() < 1e-12 && cos > 0.0,
                    "{kind:?} cop={cop} tick {}: sin {sin} cos {cos}",
                    x.tick
                );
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

/// The reported GRFs are the forces that move the VPP model: Eq. (5)-(7) recovered from
/// consecutive samples (explicit Euler: v_{k+1} = v_k + dT a_k).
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
                // Eq. (7): moment about the CoM of the GRF through the VPP.
                let r = [a.vpp_m[0] - a.com_m[0], a.vpp_m[1] - a.com_m[1]];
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

/// The dissipated-energy account equals the integral of d_u (dl_u/dt)^2 over the trace
/// (trapezoidal quadrature of the logged rate), and it closes the energy balance of a
/// configuration whose only loss is d_u.
#[test]
fn damper_energy_is_the_integral_of_its_power_and_closes_the_balance() {
    let mut c = default_config();
    // Only d_u dissipates: no hip torque (VPP = hip = CoM), no CoP shift, an undamped foot.
    c.body.vpp_distance_m = 0.0;
    c.body.hip_distance_m = 0.0;
    c.initial.y_m -= 0.1;
    c.cop_shift.in_amputee_model = false;
    c.analytic_foot.damping_n_s_per_m = 0.0;
    let du = c.amputated_leg.upper_damping_n_s_per_m;
    let dt = c.integration.time_step_s;
    let (out, s) = collect(&c, ModelKind::Amputee, StopRule::Ticks(5000));
    assert!(out.completed && !out.fell);
    let mut integral = 0.0;
    for w in s.windows(2) {
        integral += 0.5 * dt * du * (w[0].upper_rate_mps.powi(2) + w[1].upper_rate_mps.powi(2));
    }
    let logged = s.last().unwrap().energy.damper_dissipated_j;
    assert!(logged > 0.05, "too little dissipation to test: {logged} J");
    assert!(
        (integral - logged).abs() < 0.01 * logged,
        "integral {integral} J vs logged {logged} J"
    );
    // Energy balance, including the analytic foot's spring.
    let foot = vpp_model::AnalyticFoot::from_config(&c);
    let total = |x: &Sample| {
        x.energy.mechanical_j() + foot.spring_energy_j(&x.command) + x.energy.damper_dissipated_j
    };
    let e0 = total(&s[0]);
    let worst = s.iter().map(|x| (total(x) - e0).abs()).fold(0.0, f64::max);
    eprintln!(
        "damper: logged {logged:.5} J, trapezoid {integral:.5} J, balance residual {worst:.3e} J"
    );
    assert!(
        worst < 0.1 * logged,
        "balance off by {worst} J with {logged} J dissipated"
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
