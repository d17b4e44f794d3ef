//! Step responses of the whole `PlatformController` (limiter + IK + leg
//! control) on an ideal rigid plant: the top plate as one rigid body (6 DOF),
//! driven by the six leg forces along the IK unit vectors, gravity along -z of
//! the base frame, ideal joints, the drives' viscous friction. The plant's mass
//! matrix is *not* the controller's model: it also carries a 1 kg foot 0.12 m
//! above the plate origin and the legs' rotational inertia (cylinder 3 kg,
//! piston 2.5 kg, each a 0.31 m rod turning about its base joint) reflected to
//! the top joints, like the virtual bench's rapier bodies (see
//! `virtual-bench/examples/sway_modes.rs`, whose ideal plant this follows).
//!
//! A 10 mm horizontal (x) and a 10 mm vertical (z) step of the desired pose,
//! held, 3 s run: no leg faster than its limit (+2 %), overshoot <= 10 % of the
//! step, residual error <= 5 um from 0.5 s after the step on, and no growing
//! oscillation (peak-to-peak <= 2 um over the last 0.5 s). Also the limiter's
//! own output alone must not overshoot the step in leg space, nor its pose the
//! target along the step by more than 10 nm; 1e-12 m and 1e-9 m of jitter on
//! the desired y change none of this.

use nalgebra::{Matrix3, Matrix3x6, Matrix6, UnitQuaternion, Vector3, Vector6};
use stewart::{Geometry, LegMeasurement, PlatformController, Pose, StewartConfig, LEGS};

const DT: f64 = 1e-3;
/// Plant integration substeps per control period.
const SUB: usize = 20;
const GRAVITY_MPS2: f64 = 9.81;
const DAMPING_N_S_PER_M: f64 = 100.0;
const T_STEP_S: f64 = 0.5;
const T_END_S: f64 = 3.5;
const STEP_M: f64 = 0.01;
/// Residual bound from 0.5 s after the step on, m (measured ~0.4 um).
const RESIDUAL_M: f64 = 5e-6;
/// Peak-to-peak bound over the last 0.5 s, m (measured ~0.17 um).
const TAIL_P2P_M: f64 = 2e-6;
/// The limiter's pose may pass the target along the step by at most this, m:
/// the leg-space approach is a straight line, so only the linearisation and
/// the QP's margin-level slack remain (10 margins of 1e-9 m).
const LIMITER_POSE_OVERSHOOT_M: f64 = 1e-8;

fn body_mass(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Matrix6<f64> {
    let s = c.cross_matrix();
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * m));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-m * s));
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(m * s));
    out.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(ic - m * s * s));
    out
}

/// Plant mass matrix at the neutral pose about the top-plate origin, base axes.
fn plant_mass_matrix(g: &Geometry) -> Matrix6<f64> {
    let (mp, r) = (g.platform_mass_kg, 0.35);
    let ip = Matrix3::from_diagonal(&Vector3::new(
        0.25 * mp * r * r,
        0.25 * mp * r * r,
        0.5 * mp * r * r,
    ));
    let mut m = body_mass(mp, &Vector3::zeros(), &ip);
    m += body_mass(
        1.0,
        &Vector3::new(0.0, 0.0, 0.12),
        &(Matrix3::identity() * 2e-3),
    );
    let home = g.neutral_pose();
    let ik = g.inverse_kinematics(&home).unwrap();
    let (m_cyl, m_pis) = (3.0, g.leg_moving_mass_kg);
    let half = 0.5 * g.limits.stroke_min_length_m;
    for i in 0..LEGS {
        let l = ik.lengths_m[i];
        let u = ik.unit_vectors[i];
        let rod = |mass: f64, d: f64| mass * (half * half / 12.0 + d * d);
        let i_base = rod(m_cyl, 0.5 * half) + rod(m_pis, l - 0.5 * half);
        let uu = u * u.transpose();
        let m_joint = m_pis * uu + (i_base / (l * l)) * (Matrix3::identity() - uu);
        let r_i = ik.top_anchors_in_base_m[i] - home.translation_m;
        let mut a = Matrix3x6::zeros();
        a.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        a.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-r_i.cross_matrix()));
        m += a.transpose() * m_joint * a;
    }
    m
}

struct StepResult {
    /// Largest measured leg speed, m/s.
    peak_leg_speed_mps: f64,
    /// Largest excursion beyond the target along the step, m.
    overshoot_m: f64,
    /// Largest translation error from 0.5 s after the step on, m.
    residual_m: f64,
    /// Peak-to-peak of the stepped coordinate over the last 0.5 s, m.
    tail_p2p_m: f64,
    /// Largest excursion of the limiter's leg lengths beyond their targets, m.
    limiter_leg_overshoot_m: f64,
    /// Largest excursion of the limiter's pose beyond the target along the step, m.
    limiter_pose_overshoot_m: f64,
}

fn ideal_step(step: Vector3<f64>) -> StepResult {
    ideal_step_jittered(step, 0.0)
}

/// Deterministic jitter in [-1, 1] for tick `k` (a fixed pseudo-random sequence).
fn jitter(k: usize) -> f64 {
    let x = (k as u64)
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// As [`ideal_step`], with `jitter_y_m` times a deterministic sequence in [-1, 1]
/// added to the desired y every tick (sensor-like noise on the desired pose).
fn ideal_step_jittered(step: Vector3<f64>, jitter_y_m: f64) -> StepResult {
    let cfg = StewartConfig::default();
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let m = plant_mass_matrix(&g);
    let m_inv = m.try_inverse().unwrap();
    let home = g.neutral_pose();
    let target = Pose::from_translation_m(home.translation_m + step);
    let l_home = g.leg_lengths_m(&home);
    let l_target = g.leg_lengths_m(&target);
    let mut ctl = PlatformController::new(&cfg, &home).unwrap();
    let grav = Vector6::new(0.0, 0.0, -m[(0, 0)] * GRAVITY_MPS2, 0.0, 0.0, 0.0);
    let h = DT / SUB as f64;
    let mut pose = home;
    let mut twist = Vector6::<f64>::zeros();
    let axis = step.normalize();
    let mut out = StepResult {
        peak_leg_speed_mps: 0.0,
        overshoot_m: 0.0,
        residual_m: 0.0,
        tail_p2p_m: 0.0,
        limiter_leg_overshoot_m: 0.0,
        limiter_pose_overshoot_m: 0.0,
    };
    let (mut tail_lo, mut tail_hi) = (f64::MAX, f64::MIN);
    let n = (T_END_S / DT).round() as usize;
    for k in 0..n {
        let t = k as f64 * DT;
        let ik = g.inverse_kinematics(&pose).unwrap();
        let rates = ik.jacobian * twist;
        let meas: [LegMeasurement; LEGS] = std::array::from_fn(|i| LegMeasurement {
            // 1 um encoders
            position_m: (ik.lengths_m[i] * 1e6).round() * 1e-6,
            velocity_mps: rates[i],
        });
        let mut desired = if t >= T_STEP_S { target } else { home };
        desired.translation_m.y += jitter_y_m * jitter(k);
        let tick = ctl.tick(&desired, &meas);
        assert!(
            !tick.limited.is_held(),
            "t = {t}: {:?}",
            tick.limited.status
        );
        if t >= T_STEP_S {
            for i in 0..LEGS {
                let dir = (l_target[i] - l_home[i]).signum();
                let beyond = dir * (tick.limited.leg_lengths_m[i] - l_target[i]);
                out.limiter_leg_overshoot_m = out.limiter_leg_overshoot_m.max(beyond);
            }
            let e = (tick.limited.pose.translation_m - target.translation_m).dot(&axis);
            out.limiter_pose_overshoot_m = out.limiter_pose_overshoot_m.max(e);
        }
        let force = tick.leg_commands.map(|c| c.force_n);
        for _ in 0..SUB {
            let ik = g.inverse_kinematics(&pose).unwrap();
            let rates = ik.jacobian * twist;
            let f = Vector6::from_fn(|i, _| force[i] - DAMPING_N_S_PER_M * rates[i]);
            let acc = m_inv * (ik.jacobian.transpose() * f + grav);
            twist += acc * h;
            let dp = Vector3::new(twist[0], twist[1], twist[2]) * h;
            let dth = Vector3::new(twist[3], twist[4], twist[5]) * h;
            pose = Pose::new(
                pose.translation_m + dp,
                UnitQuaternion::from_scaled_axis(dth) * pose.rotation,
            );
        }
        let t_next = t + DT;
        let ik = g.inverse_kinematics(&pose).unwrap();
        let rates = ik.jacobian * twist;
        out.peak_leg_speed_mps = rates
            .iter()
            .fold(out.peak_leg_speed_mps, |a, r| a.max(r.abs()));
        if t_next >= T_STEP_S {
            let e = pose.translation_m - target.translation_m;
            out.overshoot_m = out.overshoot_m.max(e.dot(&axis));
            if t_next >= T_STEP_S + 0.5 {
                out.residual_m = out.residual_m.max(e.norm());
            }
            if t_next >= T_END_S - 0.5 {
                let x = e.dot(&axis);
                tail_lo = tail_lo.min(x);
                tail_hi = tail_hi.max(x);
            }
        }
    }
    out.tail_p2p_m = tail_hi - tail_lo;
    out
}

fn check(name: &str, r: &StepResult) {
    let v_max = StewartConfig::default().legs.max_speed_mps;
    eprintln!(
        "{name}: peak leg speed {:.4} m/s, overshoot {:.4} mm, residual after 0.5 s {:.5} mm, \
         p2p last 0.5 s {:.5} mm, limiter overshoot: legs {:.3e} m, pose {:.3e} m",
        r.peak_leg_speed_mps,
        r.overshoot_m * 1e3,
        r.residual_m * 1e3,
        r.tail_p2p_m * 1e3,
        r.limiter_leg_overshoot_m,
        r.limiter_pose_overshoot_m
    );
    assert!(
        r.peak_leg_speed_mps <= 1.02 * v_max,
        "{name}: leg speed {} m/s",
        r.peak_leg_speed_mps
    );
    assert!(
        r.overshoot_m <= 0.1 * STEP_M,
        "{name}: overshoot {} m",
        r.overshoot_m
    );
    assert!(
        r.residual_m <= RESIDUAL_M,
        "{name}: residual {} m",
        r.residual_m
    );
    assert!(
        r.limiter_pose_overshoot_m <= LIMITER_POSE_OVERSHOOT_M,
        "{name}: limiter pose overshoot {} m",
        r.limiter_pose_overshoot_m
    );
    assert!(
        r.tail_p2p_m <= TAIL_P2P_M,
        "{name}: peak-to-peak {} m",
        r.tail_p2p_m
    );
}

#[test]
fn ideal_plant_settles_a_10mm_horizontal_step() {
    check("x step", &ideal_step(Vector3::new(STEP_M, 0.0, 0.0)));
}

#[test]
fn ideal_plant_settles_a_10mm_vertical_step() {
    check("z step", &ideal_step(Vector3::new(0.0, 0.0, STEP_M)));
}

#[test]
fn limiter_output_does_not_overshoot_a_step_in_leg_space() {
    let margin = StewartConfig::default().limiter.margin_m;
    for step in [
        Vector3::new(STEP_M, 0.0, 0.0),
        Vector3::new(0.0, STEP_M, 0.0),
        Vector3::new(0.0, 0.0, STEP_M),
        Vector3::new(0.0, 0.0, -STEP_M),
    ] {
        let r = ideal_step(step);
        assert!(
            r.limiter_leg_overshoot_m <= margin,
            "step {step:?}: limiter leg overshoot {} m",
            r.limiter_leg_overshoot_m
        );
    }
}

/// A target counts as standing up to a tolerance: 1e-12 m and 1e-9 m of jitter on
/// the desired y must not switch off the straight-line approach of the x step
/// (it overshot 2.33 mm with 1e-12 m of jitter when "standing" meant exactly 0).
#[test]
fn jitter_on_the_desired_pose_keeps_the_step_response() {
    let margin = StewartConfig::default().limiter.margin_m;
    for j in [1e-12, 1e-9] {
        let r = ideal_step_jittered(Vector3::new(STEP_M, 0.0, 0.0), j);
        check(&format!("x step, {j:e} m jitter on y"), &r);
        assert!(
            r.limiter_pose_overshoot_m <= LIMITER_POSE_OVERSHOOT_M,
            "jitter {j:e}: limiter pose overshoot {} m",
            r.limiter_pose_overshoot_m
        );
        assert!(
            r.limiter_leg_overshoot_m <= margin + 2.0 * j,
            "jitter {j:e}: limiter leg overshoot {} m",
            r.limiter_leg_overshoot_m
        );
    }
}
