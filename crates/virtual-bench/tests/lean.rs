//! The lean fidelity (`physics.fidelity = "lean"`: legs as force elements,
//! the pistons' masses lumped into the top plate) against the full scene (leg
//! bodies on joints): the same controller-driven motions, compared at every
//! tick; statics; a sideways step; end stops; bitwise determinism.
//!
//! Bounds. The walking model's body weight, `BW = 30 kg * 9.81 = 294.3 N`, sets
//! the force scale: the sensor's true force may differ by 2 % of it (5.9 N)
//! between the fidelities at every tick after the first 0.5 s, its torque by
//! that force on the foot's 130 mm forefoot lever (0.77 N m). The plate pose
//! may differ by 0.05 mm and 0.5 mrad: pressed flat, the C-Walk-like foot's
//! 80 kN/m turn 0.05 mm into 4 N, and on its forefoot lever (50 kN/m) 0.5 mrad
//! into 3.3 N, both inside the 5.9 N.

use std::f64::consts::PI;

use nalgebra::{UnitQuaternion, Vector3};
use stewart::{PlatformController, Pose, StewartConfig, LEGS};
use transfer::{Bench, LegCommands, PlatformLoop, Wrench, BASE_TICK_S, TICKS_PER_CONTROL_PERIOD};
use virtual_bench::{BenchConfig, Fidelity, FootConfig, VirtualBench};

/// The walking model's body weight, N.
const BODY_WEIGHT_N: f64 = 30.0 * 9.81;
/// Largest force difference lean vs full at any tick after the settle, N.
const MAX_FORCE_DIFF_N: f64 = 0.02 * BODY_WEIGHT_N;
/// The same on the 130 mm forefoot lever, N m.
const MAX_TORQUE_DIFF_NM: f64 = MAX_FORCE_DIFF_N * 0.13;
/// Largest plate position / rotation difference lean vs full, m / rad.
const MAX_POSE_DIFF_M: f64 = 0.05e-3;
const MAX_POSE_DIFF_RAD: f64 = 0.5e-3;
/// Ticks not compared at the start (0.5 s).
const SETTLE_TICKS: u64 = 2500;

fn config(fidelity: Fidelity) -> BenchConfig {
    let mut b = BenchConfig::default_config();
    b.sensor = b.sensor.ideal();
    b.physics.fidelity = fidelity;
    b
}

/// A bench driven by stewart's controller at 1 kHz, at rest at the neutral pose.
fn driven(
    stewart: &StewartConfig,
    cfg: &BenchConfig,
    foot: &FootConfig,
) -> PlatformLoop<VirtualBench> {
    let bench = VirtualBench::new(stewart, cfg, foot).unwrap();
    let ctl = PlatformController::new(stewart, &bench.neutral_pose()).unwrap();
    PlatformLoop::new(bench, ctl, TICKS_PER_CONTROL_PERIOD)
}

/// Largest differences lean vs full over the compared ticks.
#[derive(Debug, Default)]
struct Diff {
    pose_m: f64,
    pose_rad: f64,
    /// |dF|, the three force components, N.
    force_n: f64,
    /// When it was largest, s.
    force_at_s: f64,
    /// |dT|, the three torque components, N m.
    torque_nm: f64,
    /// Largest |F| of the full scene, N.
    max_force_n: f64,
}

impl Diff {
    fn add(&mut self, t_s: f64, full: &VirtualBench, lean: &VirtualBench) {
        let (dp, dr) = full.plate_pose().distance_to(&lean.plate_pose());
        let (wf, wl): (Wrench, Wrench) = (full.true_wrench(), lean.true_wrench());
        let df = (Vector3::from(wf.force_n) - Vector3::from(wl.force_n)).norm();
        let dt = (Vector3::from(wf.torque_nm) - Vector3::from(wl.torque_nm)).norm();
        self.pose_m = self.pose_m.max(dp);
        self.pose_rad = self.pose_rad.max(dr);
        if df > self.force_n {
            self.force_n = df;
            self.force_at_s = t_s;
        }
        self.torque_nm = self.torque_nm.max(dt);
        self.max_force_n = self.max_force_n.max(Vector3::from(wf.force_n).norm());
    }

    fn print(&self, what: &str) {
        eprintln!(
            "{what}: lean vs full, largest at any tick after {:.1} s: plate {:.4} mm, {:.4} mrad; \
             true force |dF| {:.3} N ({:.2} % BW, at {:.4} s), torque |dT| {:.4} N m (largest \
             |F| {:.0} N)",
            SETTLE_TICKS as f64 * BASE_TICK_S,
            self.pose_m * 1e3,
            self.pose_rad * 1e3,
            self.force_n,
            100.0 * self.force_n / BODY_WEIGHT_N,
            self.force_at_s,
            self.torque_nm,
            self.max_force_n
        );
    }

    fn check(&self) {
        assert!(self.pose_m < MAX_POSE_DIFF_M, "plate {} m", self.pose_m);
        assert!(
            self.pose_rad < MAX_POSE_DIFF_RAD,
            "plate {} rad",
            self.pose_rad
        );
        assert!(
            self.force_n < MAX_FORCE_DIFF_N,
            "force {} N at {} s",
            self.force_n,
            self.force_at_s
        );
        assert!(
            self.torque_nm < MAX_TORQUE_DIFF_NM,
            "torque {} N m",
            self.torque_nm
        );
    }
}

/// Runs both fidelities on `cfg` (fidelity overwritten) for `ticks`, each with
/// its own controller toward `desired(t)`; compares after the settle.
fn compare(cfg: &BenchConfig, ticks: u64, desired: impl Fn(f64) -> Pose) -> Diff {
    let stewart = StewartConfig::default();
    let foot = FootConfig::c_walk();
    let with = |fidelity| {
        let mut c = cfg.clone();
        c.physics.fidelity = fidelity;
        driven(&stewart, &c, &foot)
    };
    let (mut full, mut lean) = (with(Fidelity::Full), with(Fidelity::Lean));
    assert_eq!(lean.bench().fidelity(), Fidelity::Lean);
    let mut diff = Diff::default();
    for k in 0..ticks {
        let pose = desired(k as f64 * BASE_TICK_S);
        full.step(|| pose).unwrap();
        lean.step(|| pose).unwrap();
        if k >= SETTLE_TICKS {
            diff.add(k as f64 * BASE_TICK_S, full.bench(), lean.bench());
        }
    }
    diff
}

fn neutral() -> Pose {
    let s = StewartConfig::default();
    stewart::Geometry::new(&s.geometry, &s.legs)
        .unwrap()
        .neutral_pose()
}

#[test]
fn lean_matches_full_on_a_2hz_20mm_sine_in_the_air() {
    // Foot in the air (30 mm clearance, sine +-20 mm along z_B), 2.5 s: every
    // wrench channel is the foot's weight and inertia, no contact.
    let home = neutral();
    let diff = compare(&config(Fidelity::Full), 12_500, |t| {
        let z = 0.02 * (2.0 * PI * 2.0 * t).sin();
        Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, z))
    });
    diff.print("2 Hz sine, foot in the air");
    diff.check();
}

#[test]
fn lean_matches_full_pressing_and_rolling_the_foot() {
    // The C-Walk-like foot pressed 5 mm into the ground (~0.4 kN flat) by a
    // raised-cosine approach over 0.8 s (first contact at ~0.6 s, 0.05 m/s),
    // held, then from 1 s rolled about the interface (sensor origin) in pitch,
    // +-10 deg at 0.5 Hz, one period: toe down to ~1.2 kN on the forefoot,
    // heel down to ~0.4 kN, each lifting off the other end; inside the springs'
    // 30 mm and the midfoot's 20 mm travel.
    //
    // Two settings make the comparison one of the platform, not of contact
    // round-off (both scenes get them):
    // * Frictionless ground, as in the foot's stiffness tests. A sole stuck by
    //   friction closes a laterally stiff load path (sensor 2e8 N/m), whose
    //   shear is that stiffness times the platform's um-level tracking
    //   differences: with friction the fidelities differ by ~170 N of shear
    //   (Fy) and ~26 N in the sagittal force for ~0.014 mm of plate offset.
    // * The foot rolled 1 mrad about x (60 um across a 60 mm capsule): a
    //   capsule exactly level on the plate is a degenerate line contact, whose
    //   rapier manifold (three points, two at one end) switches its doubled
    //   end with round-off; the load jumps between the capsule's ends and the
    //   sensor sees single-tick roll spikes (Tx ~30 N m, Fy 10-50 N). Level,
    //   the full scene against itself with the desired pose moved by 1 nm
    //   differs by 35 N and 27 N m at such ticks; tilted 1 mrad, by 1.3 N and
    //   0.06 N m.
    const PRESS_M: f64 = 0.005;
    const ROLL_DEG: f64 = 10.0;
    const ROLL_HZ: f64 = 0.5;
    const LATERAL_TILT_RAD: f64 = 1e-3;
    let mut cfg = config(Fidelity::Full);
    cfg.ground.friction = 0.0;
    let home = neutral();
    let clearance_m = cfg.mount.home_sole_clearance_m;
    // The interface (sensor origin) in the top-plate frame P (z_P down).
    let interface_p = Vector3::new(0.0, 0.0, cfg.mount.sensor_offset_m);
    let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), LATERAL_TILT_RAD);
    let diff = compare(&cfg, 15_000, |t| {
        let s = (t / 0.8).min(1.0);
        let z = (clearance_m + PRESS_M) * 0.5 * (1.0 - (PI * s).cos());
        let pitch = if t > 1.0 {
            ROLL_DEG.to_radians() * (2.0 * PI * ROLL_HZ * (t - 1.0)).sin()
        } else {
            0.0
        };
        let r = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch) * tilt;
        // Rotate about the interface: it stays where it is.
        let p = home.translation_m + Vector3::new(0.0, 0.0, z) + interface_p - r * interface_p;
        Pose::new(p, r)
    });
    diff.print("pressed 5 mm and rolled +-10 deg, frictionless ground");
    diff.check();
    assert!(diff.max_force_n > 1000.0, "the roll loaded the forefoot");
}

/// Leg forces (N, positive extending) that hold the plate at rest at `pose`
/// against gravity and the sensor wrench `w_s` (what the foot exerts on the
/// plate, sensor frame S, torque about its origin): the statics of rigid legs
/// pivoting at the base, each piston's weight on its top joint and the
/// sideways force the weights of cylinder (CoM L/2 from the base) and piston
/// (CoM L/2 inboard of the top joint) put on the top joint (`L` = half the
/// minimum stroke, the bench's body length), plus the plate's weight.
fn static_leg_forces_n(
    bench: &VirtualBench,
    cfg: &BenchConfig,
    pose: &Pose,
    w_s: &Wrench,
) -> [f64; LEGS] {
    let stewart = StewartConfig::default();
    let g = bench.geometry();
    let ik = g.inverse_kinematics(pose).unwrap();
    let grav_b = Vector3::new(0.0, 0.0, cfg.physics.gravity_mps2); // z_B down
    let m_plate = cfg
        .drives
        .top_plate_mass_kg
        .unwrap_or(stewart.legs.platform_mass_kg);
    let m_p = cfg
        .drives
        .piston_mass_kg
        .unwrap_or(stewart.legs.leg_moving_mass_kg);
    let m_c = cfg.drives.cylinder_mass_kg;
    let half_body_m = 0.25 * g.limits.stroke_min_length_m;
    let r = pose.rotation;
    let origin = pose.translation_m;
    // External wrench on the plate, B axes, about the plate origin.
    let mut f = m_plate * grav_b;
    let mut t = Vector3::zeros();
    for i in 0..LEGS {
        let u = ik.unit_vectors[i];
        let w = (m_c - m_p) * half_body_m * grav_b;
        let at = m_p * grav_b + (w - w.dot(&u) * u) / ik.lengths_m[i];
        let arm = ik.top_anchors_in_base_m[i] - origin;
        f += at;
        t += arm.cross(&at);
    }
    // S in P: Trans(0, 0, offset) RotX(pi).
    let flip = |v: [f64; 3]| Vector3::new(v[0], -v[1], -v[2]);
    let f_s = r * flip(w_s.force_n);
    let t_s = r * flip(w_s.torque_nm);
    let arm_s = r * Vector3::new(0.0, 0.0, cfg.mount.sensor_offset_m);
    f += f_s;
    t += t_s + arm_s.cross(&f_s);
    let ext = nalgebra::Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
    ik.leg_forces_n(&(-ext)).unwrap()
}

#[test]
fn lean_holds_the_foot_in_the_air_with_the_drive_forces_of_the_statics() {
    // The controller holds the neutral pose, foot in the air, 1.5 s; over the
    // last 0.25 s the drive forces (means) must be those of the statics of the
    // full scene's rigid legs (see `static_leg_forces_n`), which the lean
    // plate's lumped masses and gravity correction reproduce by construction;
    // the full scene is held by the same forces (its joints yield by um).
    let stewart = StewartConfig::default();
    let foot = FootConfig::c_walk();
    let home = neutral();
    let mut out = Vec::new();
    for fidelity in [Fidelity::Full, Fidelity::Lean] {
        let cfg = config(fidelity);
        let mut d = driven(&stewart, &cfg, &foot);
        let (mut sum_f, mut sum_w, mut n) = ([0.0; LEGS], [0.0; 6], 0.0);
        for k in 0..7500u64 {
            d.step(|| home).unwrap();
            if k >= 6250 {
                let fr = d.frame();
                for (s, f) in sum_f.iter_mut().zip(fr.drive_force_n) {
                    *s += f;
                }
                for (s, w) in sum_w.iter_mut().zip(d.bench().true_wrench().to_array()) {
                    *s += w;
                }
                n += 1.0;
            }
        }
        let mean_f = sum_f.map(|s| s / n);
        let mean_w = Wrench::from_array(sum_w.map(|s| s / n));
        let pose = d.bench().plate_pose();
        let pred = static_leg_forces_n(d.bench(), &cfg, &pose, &mean_w);
        let err = (0..LEGS)
            .map(|i| (mean_f[i] - pred[i]).abs())
            .fold(0.0, f64::max);
        let weight_n = d.bench().load_mass_kg() * cfg.physics.gravity_mps2;
        let (dp, _) = pose.distance_to(&home);
        eprintln!(
            "{fidelity:?}, held: drive forces {:.3?} N, statics {:.3?} N, largest error {err:.4} N; \
             sensor Fz {:.4} N vs load weight {weight_n:.4} N; plate {:.2} um from neutral",
            mean_f,
            pred,
            mean_w.force_n[2],
            dp * 1e6
        );
        // The foot hangs: the sensor reads its weight (the foot pulls down).
        assert!((mean_w.force_n[2] + weight_n).abs() < 1e-3 * weight_n);
        // Stated tolerance: 0.02 N per leg (0.03 % of the ~73 N each carries):
        // both scenes are the statics up to the residual motion under the
        // controller's integrators (measured: a few mN).
        assert!(
            err < 0.02,
            "{fidelity:?}: drive forces off the statics by {err} N"
        );
        assert!(dp < 1e-5, "{fidelity:?}: plate {dp} m from neutral");
        out.push(mean_f);
    }
    let lean_vs_full = (0..LEGS)
        .map(|i| (out[0][i] - out[1][i]).abs())
        .fold(0.0, f64::max);
    eprintln!("held: drive forces lean vs full differ by {lean_vs_full:.4} N at most");
}

#[test]
fn lean_two_runs_are_bitwise_identical() {
    // Seeded sensor noise on; a sine that presses the foot into the ground.
    let stewart = StewartConfig::default();
    let mut cfg = BenchConfig::default_config();
    cfg.physics.fidelity = Fidelity::Lean;
    let home = neutral();
    let trace = || {
        let mut d = driven(&stewart, &cfg, &FootConfig::c_walk());
        let mut bits = Vec::new();
        for k in 0..3000u64 {
            let z = 0.03 + 0.02 * (2.0 * PI * 2.0 * k as f64 * BASE_TICK_S).sin();
            d.step(|| Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, z)))
                .unwrap();
            let f = d.frame();
            bits.extend(
                f.leg_length_m
                    .iter()
                    .chain(&f.leg_speed_mps)
                    .chain(&f.drive_force_n)
                    .chain(&f.wrench.to_array())
                    .chain(&d.bench().true_wrench().to_array())
                    .map(|x| x.to_bits()),
            );
            bits.push(f.tick);
        }
        bits
    };
    let (a, b) = (trace(), trace());
    assert_eq!(a.len(), b.len());
    assert!(a == b, "lean traces differ");
}

/// Open loop: all six drives commanded `force_n` (held), 1 s; the legs run
/// into their end stops. Returns the final leg lengths, the largest excursion
/// past the stroke at any tick (m) and the final largest |leg speed| (m/s).
fn run_into_stops(fidelity: Fidelity, force_n: f64) -> ([f64; LEGS], f64, f64) {
    let stewart = StewartConfig::default();
    let mut cfg = config(fidelity);
    // Sole 0.5 m above the ground: the plate can travel the whole stroke.
    cfg.mount.home_sole_clearance_m = 0.5;
    let mut b = VirtualBench::new(&stewart, &cfg, &FootConfig::c_walk()).unwrap();
    let lim = b.geometry().limits;
    b.apply_leg_commands(&LegCommands {
        force_n: [force_n; LEGS],
    })
    .unwrap();
    let mut past_m: f64 = 0.0;
    for _ in 0..5000 {
        b.step().unwrap();
        for l in b.true_leg_lengths_m() {
            past_m = past_m
                .max(lim.stroke_min_length_m - l)
                .max(l - lim.stroke_max_length_m);
        }
    }
    let speed = b
        .read_frame()
        .leg_speed_mps
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    (b.true_leg_lengths_m(), past_m, speed)
}

#[test]
fn lean_end_stops_hold_the_legs_at_the_stroke_limits() {
    // Retracting at 150 N (the plate rises against its weight) and extending at
    // 150 N: the legs reach the stops after ~0.3 s at ~0.7 m/s (back-EMF and
    // viscous friction), the plate rattles between the six stops for ~0.3 s
    // (in both scenes) and comes to rest with all six on them. The lean
    // stops are one-sided spring-dampers (2e7 N/m, 1e4 N s/m); at rest a leg
    // sits (drive force + its share of the weight) / k, ~0.01 mm, past its
    // stop. Stated bounds: at rest within 0.05 mm of the limit, at most 1 mm
    // past it while hitting it (twice the undamped impact, v sqrt(m / k) =
    // 0.45 mm for ~0.7 m/s on ~8 kg per leg), legs at rest (< 1 mm/s). The
    // full scene's joint limits are printed for comparison.
    let stewart = StewartConfig::default();
    let g = stewart::Geometry::new(&stewart.geometry, &stewart.legs).unwrap();
    for (force_n, limit_m, what) in [
        (
            -150.0,
            g.limits.stroke_min_length_m,
            "retract to stroke_min",
        ),
        (150.0, g.limits.stroke_max_length_m, "extend to stroke_max"),
    ] {
        for fidelity in [Fidelity::Full, Fidelity::Lean] {
            let (lengths, past_m, speed) = run_into_stops(fidelity, force_n);
            let off_m = lengths
                .iter()
                .map(|l| (l - limit_m).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "{what}, {fidelity:?}: at rest {:.4} mm from the limit, at most {:.4} mm past \
                 it, final speed {:.2e} m/s",
                off_m * 1e3,
                past_m * 1e3,
                speed
            );
            if fidelity == Fidelity::Lean {
                assert!(off_m < 5e-5, "{what}: {off_m} m from the limit");
                assert!(past_m < 1e-3, "{what}: {past_m} m past the limit");
                assert!(speed < 1e-3, "{what}: still moving at {speed} m/s");
            }
        }
    }
}

#[test]
fn lean_settles_a_10mm_horizontal_step_like_the_full_scene() {
    // The sway mode (x with tilt about y) is where the fidelities differ most:
    // sideways, a lean leg carries its piston's whole 2.5 kg at the top anchor,
    // where the full leg's piston and cylinder rotating about the base joint
    // are worth ~1.8 kg there. The bounds of `tests/platform.rs` for the full
    // scene: overshoot <= 10 % of the step, residual <= 0.1 mm from 0.5 s after
    // the step, peak-to-peak <= 0.05 mm over the last 0.5 s; the difference
    // to the full scene during the transient is printed.
    const T_STEP_S: f64 = 0.5;
    const T_END_S: f64 = 3.5;
    let stewart = StewartConfig::default();
    let foot = FootConfig::c_walk();
    let home = neutral();
    let target = Pose::from_translation_m(home.translation_m + Vector3::new(0.01, 0.0, 0.0));
    let mut full = driven(&stewart, &config(Fidelity::Full), &foot);
    let mut lean = driven(&stewart, &config(Fidelity::Lean), &foot);
    let (mut overshoot, mut residual, mut diff_m) = (0.0f64, 0.0f64, 0.0f64);
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for k in 0..(T_END_S / BASE_TICK_S).round() as u64 {
        let t = k as f64 * BASE_TICK_S;
        let desired = if t >= T_STEP_S { target } else { home };
        full.step(|| desired).unwrap();
        lean.step(|| desired).unwrap();
        let p = lean.bench().plate_pose();
        diff_m = diff_m.max(p.distance_to(&full.bench().plate_pose()).0);
        if t < T_STEP_S {
            continue;
        }
        let e = p.translation_m - target.translation_m;
        overshoot = overshoot.max(e.x);
        if t >= T_STEP_S + 0.5 {
            residual = residual.max(e.norm());
        }
        if t >= T_END_S - 0.5 {
            lo = lo.min(e.x);
            hi = hi.max(e.x);
        }
    }
    eprintln!(
        "10 mm x step, lean: overshoot {:.3} mm, residual after 0.5 s {:.5} mm, p2p last 0.5 s \
         {:.5} mm; plate lean vs full at most {:.3} mm apart (transient)",
        overshoot * 1e3,
        residual * 1e3,
        (hi - lo) * 1e3,
        diff_m * 1e3
    );
    assert!(overshoot <= 1e-3, "overshoot {overshoot} m");
    assert!(residual <= 1e-4, "residual {residual} m");
    assert!(hi - lo <= 5e-5, "peak-to-peak {} m", hi - lo);
}
