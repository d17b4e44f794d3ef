//! Why the platform sways: (1) the modes of the rigid platform under the six
//! legs' position loops, i.e. the generalised eigenproblem `J^T J v = lambda M v`
//! at the neutral pose: `1 / lambda` is the mass one leg's controller sees in
//! that mode (stewart tunes every leg for `leg_moving_mass_kg +
//! platform_mass_kg / 6`); (2) the same steps as `step_response`, but on an
//! ideal plant (rigid plate, ideal joints, legs' inertia reflected to the top
//! joints, constant mass matrix) driven by the same `PlatformController`: no
//! rapier, so no joint compliance or solver effects.
//!
//! Since then stewart's `PlatformController` mixes its legs' acceleration
//! demands through the leg-space mass matrix itself (built from
//! `legs.platform_inertia_kg_m2`, without the legs' rotation and the foot),
//! and its limiter brakes ahead of the target; the `Decoupled` emulation below
//! (with this example's fuller mass matrix) is kept for comparison.
//!
//! `cargo run --release -p virtual-bench --example sway_modes`

use nalgebra::{Matrix3, Matrix6, SymmetricEigen, UnitQuaternion, Vector3, Vector6};
use stewart::{Geometry, LegMeasurement, PlatformController, Pose, StewartConfig, LEGS};
use transfer::{
    Bench, BenchError, LegCommands, PlatformLoop, SensorFrame, BASE_TICK_S,
    TICKS_PER_CONTROL_PERIOD,
};
use virtual_bench::{BenchConfig, FootConfig, VirtualBench};

fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// Mass matrix about the top-plate origin (B axes, twist `[v; w]`) of a body of
/// mass `m` with its CoM at `c` and inertia `ic` about the CoM.
fn body_mass(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Matrix6<f64> {
    let s = skew(c);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * m));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-m * s));
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(m * s));
    out.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(ic - m * s * s));
    out
}

/// Platform mass matrix at the neutral pose: plate (disk, 25 kg, r 0.35 m),
/// the C-Walk-like foot + sensor lower half (0.93 kg, ~0.12 m below the plate
/// origin), and, with `legs`, each leg's piston (axial mass) and the rotation of
/// piston and cylinder about the base joint reflected to the top joint: the
/// bench's `rod_inertia` bodies (cylinder 3 kg, piston 2.5 kg, each 0.31 m).
fn mass_matrix(g: &Geometry, legs: bool) -> Matrix6<f64> {
    let (mp, r) = (g.platform_mass_kg, 0.35);
    let ip = Matrix3::from_diagonal(&Vector3::new(
        0.25 * mp * r * r,
        0.25 * mp * r * r,
        0.5 * mp * r * r,
    ));
    let mut m = body_mass(mp, &Vector3::zeros(), &ip);
    m += body_mass(
        0.93,
        &Vector3::new(0.0, 0.0, 0.12),
        &(Matrix3::identity() * 2e-3),
    );
    if legs {
        let ik = g.inverse_kinematics(&g.neutral_pose()).unwrap();
        let (m_cyl, m_pis) = (3.0, g.leg_moving_mass_kg);
        let half = 0.5 * g.limits.stroke_min_length_m;
        for i in 0..LEGS {
            let l = ik.lengths_m[i];
            let u = ik.unit_vectors[i];
            // Rotational inertia about the base joint, perpendicular to the leg.
            let rod = |mass: f64, d: f64| mass * (half * half / 12.0 + d * d);
            let i_base = rod(m_cyl, 0.5 * half) + rod(m_pis, l - 0.5 * half);
            let uu = u * u.transpose();
            let m_joint = m_pis * uu + (i_base / (l * l)) * (Matrix3::identity() - uu);
            // Anchor velocity = v + w x r = [I, -[r]x] twist.
            let r_i = ik.top_anchors_in_base_m[i] - g.neutral_pose().translation_m;
            let mut a = nalgebra::Matrix3x6::zeros();
            a.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            a.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&r_i)));
            m += a.transpose() * m_joint * a;
        }
    }
    m
}

fn modes(g: &Geometry, legs: bool) {
    let ik0 = g.inverse_kinematics(&g.neutral_pose()).unwrap();
    let ex = ik0.jacobian * Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    println!(
        "pure x translation, 1 m/s: fastest leg {:.3} m/s (leg limit {} m/s allows {:.2} m/s)",
        ex.amax(),
        g.limits.max_speed_mps,
        g.limits.max_speed_mps / ex.amax()
    );
    let m = mass_matrix(g, legs);
    let ik = g.inverse_kinematics(&g.neutral_pose()).unwrap();
    let jtj = ik.jacobian.transpose() * ik.jacobian;
    // Generalised eigenproblem via the Cholesky factor of M.
    let l = m.cholesky().unwrap().l();
    let li = l.try_inverse().unwrap();
    let a = li * jtj * li.transpose();
    let e = SymmetricEigen::new(a);
    let mut idx: Vec<usize> = (0..6).collect();
    idx.sort_by(|&i, &j| e.eigenvalues[i].partial_cmp(&e.eigenvalues[j]).unwrap());
    println!(
        "modes ({}), per-leg design mass {:.2} kg:",
        if legs {
            "plate + foot + legs"
        } else {
            "plate + foot"
        },
        g.effective_leg_mass_kg()
    );
    for &k in &idx {
        let v = li.transpose() * e.eigenvectors.column(k);
        let v = v / v.norm();
        println!(
            "  mass per leg {:7.2} kg ({:5.2} x design); shape [x y z | rx ry rz] = [{:+.2} {:+.2} {:+.2} | {:+.2} {:+.2} {:+.2}] (rad per m: {:.2})",
            1.0 / e.eigenvalues[k],
            1.0 / e.eigenvalues[k] / g.effective_leg_mass_kg(),
            v[0], v[1], v[2], v[3], v[4], v[5],
            Vector3::new(v[3], v[4], v[5]).norm() / Vector3::new(v[0], v[1], v[2]).norm().max(1e-12)
        );
        let h = v[0].hypot(v[1]);
        if h > 0.5 {
            let rates = ik.jacobian * (v / h);
            println!(
                "    per 1 m/s of horizontal plate speed in this mode: fastest leg {:.3} m/s",
                rates.amax()
            );
        }
    }
}

/// Ideal plant: constant mass matrix `m`, exact leg kinematics, ZOH leg forces
/// minus the drives' viscous friction (100 N s/m), gravity (+z_B is down);
/// encoders: leg lengths rounded to 1 um, exact leg speeds. A [`Bench`], so
/// stewart's controller drives it through the same `PlatformLoop` as the
/// rapier bench.
struct IdealPlant<'a> {
    g: &'a Geometry,
    m_inv: Matrix6<f64>,
    grav: Vector6<f64>,
    pose: Pose,
    twist: Vector6<f64>,
    force: [f64; LEGS],
    tick: u64,
}

impl<'a> IdealPlant<'a> {
    /// At rest at the neutral pose.
    fn new(g: &'a Geometry, m: &Matrix6<f64>) -> Self {
        let total_mass = m[(0, 0)];
        Self {
            g,
            m_inv: m.try_inverse().unwrap(),
            grav: Vector6::new(0.0, 0.0, total_mass * 9.81, 0.0, 0.0, 0.0),
            pose: g.neutral_pose(),
            twist: Vector6::zeros(),
            force: [0.0; LEGS],
            tick: 0,
        }
    }

    /// Leg speeds at the current state, m/s.
    fn leg_rates_mps(&self) -> Vector6<f64> {
        self.g.inverse_kinematics(&self.pose).unwrap().jacobian * self.twist
    }
}

impl Bench for IdealPlant<'_> {
    fn apply_leg_commands(&mut self, commands: &LegCommands) -> Result<(), BenchError> {
        self.force = commands.force_n;
        Ok(())
    }

    /// Ten explicit Euler substeps.
    fn step(&mut self) -> Result<(), BenchError> {
        let sub = 10;
        let h = BASE_TICK_S / sub as f64;
        for _ in 0..sub {
            let ik = self.g.inverse_kinematics(&self.pose).unwrap();
            let rates = ik.jacobian * self.twist;
            let f = Vector6::from_fn(|i, _| self.force[i] - 100.0 * rates[i]);
            let acc = self.m_inv * (ik.jacobian.transpose() * f + self.grav);
            self.twist += acc * h;
            let dp = Vector3::new(self.twist[0], self.twist[1], self.twist[2]) * h;
            let dth = Vector3::new(self.twist[3], self.twist[4], self.twist[5]) * h;
            self.pose = Pose::new(
                self.pose.translation_m + dp,
                UnitQuaternion::from_scaled_axis(dth) * self.pose.rotation,
            );
        }
        self.tick += 1;
        Ok(())
    }

    fn read_frame(&self) -> SensorFrame {
        let ik = self.g.inverse_kinematics(&self.pose).unwrap();
        let rates = ik.jacobian * self.twist;
        SensorFrame {
            tick: self.tick,
            leg_length_m: ik.lengths_m.map(|l| (l * 1e6).round() * 1e-6),
            leg_speed_mps: std::array::from_fn(|i| rates[i]),
            drive_force_n: self.force,
            ..SensorFrame::default()
        }
    }
}

/// A step on the ideal plant with `scale_inertia` times the mass matrix.
fn ideal_step(stewart: &StewartConfig, g: &Geometry, step: Vector3<f64>, scale_inertia: f64) {
    let mut m = mass_matrix(g, true);
    m *= scale_inertia;
    let home = g.neutral_pose();
    let ctl = PlatformController::new(stewart, &home).unwrap();
    let mut platform = PlatformLoop::new(IdealPlant::new(g, &m), ctl, TICKS_PER_CONTROL_PERIOD);
    let (mut peak_v, mut peak_leg, mut peak_x, mut min_x): (f64, f64, f64, f64) =
        (0.0, 0.0, f64::MIN, f64::MAX);
    let (mut tail_min, mut tail_max) = (f64::MAX, f64::MIN);
    let t_step = 0.2;
    let comp = if step.x != 0.0 { 0 } else { 2 };
    for _ in 0..(1.5 / BASE_TICK_S) as u64 {
        let t = platform.tick() as f64 * BASE_TICK_S;
        let d = if t >= t_step { step } else { Vector3::zeros() };
        platform
            .step(|| Pose::from_translation_m(home.translation_m + d))
            .unwrap();
        let (pose, twist) = (platform.bench().pose, platform.bench().twist);
        if t >= t_step {
            let rates = platform.bench().leg_rates_mps();
            peak_leg = rates.iter().fold(peak_leg, |a, r| a.max(r.abs()));
            peak_v = peak_v.max((twist[0].powi(2) + twist[1].powi(2)).sqrt());
            let x = pose.translation_m[comp] - home.translation_m[comp];
            peak_x = peak_x.max(x);
            min_x = min_x.min(x);
            if t >= t_step + 0.5 {
                tail_min = tail_min.min(x);
                tail_max = tail_max.max(x);
            }
        }
    }
    println!(
        "ideal plant, step {:?} mm, inertia x{scale_inertia}: peak plate |v_h| {peak_v:.3} m/s, peak leg speed {peak_leg:.3} m/s, axis range {:.3}..{:.3} mm, after 0.5 s {:.4}..{:.4} mm",
        (step * 1e3).as_slice(),
        min_x * 1e3,
        peak_x * 1e3,
        tail_min * 1e3,
        tail_max * 1e3
    );
}

/// The suggested stewart change, emulated here: the same cascade (P position
/// loop with velocity feedforward -> PI velocity loop, 8 / 40 Hz, T_i 20 ms,
/// acceleration feedforward), but the velocity loop's gain is the joint-space
/// mass matrix `M_q = J^-T M_x J^-1` instead of one scalar leg mass, so every
/// Cartesian mode gets the 40 Hz design bandwidth.
struct Decoupled {
    m_x: Matrix6<f64>,
    integral: Vector6<f64>,
}

impl Decoupled {
    fn forces(
        &mut self,
        g: &Geometry,
        lim: &stewart::LimiterOutput,
        meas: &[LegMeasurement; LEGS],
    ) -> [f64; LEGS] {
        use std::f64::consts::PI;
        let (kp, wv, ti, dt) = (2.0 * PI * 8.0, 2.0 * PI * 40.0, 0.02, 1e-3);
        let v_max = g.limits.max_speed_mps;
        let j = g.inverse_kinematics(&lim.pose).unwrap().jacobian;
        let j_inv = j.try_inverse().unwrap();
        let m_q = j_inv.transpose() * self.m_x * j_inv;
        let e_v = Vector6::from_fn(|i, _| {
            let v_ref = (lim.leg_speeds_mps[i] + kp * (lim.leg_lengths_m[i] - meas[i].position_m))
                .clamp(-v_max, v_max);
            v_ref - meas[i].velocity_mps
        });
        let a_ff = Vector6::from_fn(|i, _| lim.leg_accels_mps2[i]);
        let f = m_q * (a_ff + wv * e_v) + self.integral;
        self.integral += dt * (wv / ti) * (m_q * e_v);
        std::array::from_fn(|i| f[i].clamp(-g.limits.max_force_n, g.limits.max_force_n))
    }
}

/// A step on the rapier bench, foot in the air, with stewart's controller or
/// the decoupled one above (same limiter). Plate x (or z) extrema and peak
/// horizontal speed.
fn bench_step(stewart: &StewartConfig, g: &Geometry, step: Vector3<f64>, decoupled: bool) {
    let mut cfg = BenchConfig::default_config();
    cfg.sensor = cfg.sensor.ideal();
    let bench = VirtualBench::new(stewart, &cfg, &FootConfig::c_walk()).unwrap();
    let home = bench.neutral_pose();
    let ctl = PlatformController::new(stewart, &home).unwrap();
    let mut platform = PlatformLoop::new(bench, ctl, TICKS_PER_CONTROL_PERIOD);
    let mut dec = Decoupled {
        m_x: mass_matrix(g, true),
        integral: Vector6::zeros(),
    };
    let comp = if step.x != 0.0 { 0 } else { 2 };
    let (mut peak_v, mut lo, mut hi, mut tail_lo, mut tail_hi): (f64, f64, f64, f64, f64) =
        (0.0, f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let t_step = 0.2;
    for _ in 0..(2.0 / BASE_TICK_S) as u64 {
        let t = platform.tick() as f64 * BASE_TICK_S;
        let d = if t >= t_step { step } else { Vector3::zeros() };
        let desired = || Pose::from_translation_m(home.translation_m + d);
        if decoupled {
            // Stewart's limiter, the decoupled force law.
            platform.step_with(desired, |tick, meas| dec.forces(g, &tick.limited, meas))
        } else {
            platform.step(desired)
        }
        .unwrap();
        let bench = platform.bench();
        if t >= t_step {
            let v = bench.foot_interface_velocity_mps();
            peak_v = peak_v.max(v.x.hypot(v.y));
            let x = bench.plate_pose().translation_m[comp] - home.translation_m[comp];
            lo = lo.min(x);
            hi = hi.max(x);
            if t >= t_step + 0.5 {
                tail_lo = tail_lo.min(x);
                tail_hi = tail_hi.max(x);
            }
        }
    }
    println!(
        "rapier bench, step {:?} mm, {} controller: peak foot |v_h| {peak_v:.3} m/s, axis range {:.3}..{:.3} mm, 0.5..1.8 s after the step {:.4}..{:.4} mm",
        (step * 1e3).as_slice(),
        if decoupled { "decoupled (M_q)" } else { "stewart" },
        lo * 1e3,
        hi * 1e3,
        tail_lo * 1e3,
        tail_hi * 1e3
    );
}

fn main() {
    let stewart = StewartConfig::default();
    let g = Geometry::new(&stewart.geometry, &stewart.legs).unwrap();
    modes(&g, false);
    modes(&g, true);
    for s in [1.0, 0.5, 0.25] {
        ideal_step(&stewart, &g, Vector3::new(0.01, 0.0, 0.0), s);
    }
    ideal_step(&stewart, &g, Vector3::new(0.0, 0.0, -0.01), 1.0);
    for dec in [false, true] {
        bench_step(&stewart, &g, Vector3::new(0.01, 0.0, 0.0), dec);
        bench_step(&stewart, &g, Vector3::new(0.0, 0.0, -0.01), dec);
    }
}
