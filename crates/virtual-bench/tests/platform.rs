//! Platform dynamics driven through `stewart`'s controller at 1 kHz: tracking
//! of a 2 Hz, 20 mm sine unloaded, lag under a load beyond the drives, touch-down
//! robustness and bitwise determinism.

use std::f64::consts::PI;

use nalgebra::Vector3;
use stewart::{LimiterStatus, PlatformController, Pose, StewartConfig, LEGS};
use transfer::{PlatformLoop, SensorFrame, Wrench, BASE_TICK_S, TICKS_PER_CONTROL_PERIOD};
use virtual_bench::{BenchConfig, FootConfig, VirtualBench};

/// One control period of a run.
struct Period {
    /// Time at the start of the period, s.
    t_s: f64,
    /// Leg lengths of the desired pose through IK (before the limiter), m.
    desired_m: [f64; LEGS],
    /// Leg lengths commanded by the limiter, m.
    limited_m: [f64; LEGS],
    /// The limiter passed the desired pose on unchanged.
    unlimited: bool,
    /// Leg force commands of the controller, N.
    commanded_n: [f64; LEGS],
    /// Sensor frame read at `t_s` (state at that instant): what the controller measured.
    frame: SensorFrame,
    /// True (unclamped, noiseless) sensor wrench at `t_s`.
    true_wrench: Wrench,
    /// Ground truth: top-plate pose (P in B) at `t_s`.
    plate_pose: Pose,
}

/// `bench` under stewart's controller (1 kHz), at rest at the neutral pose.
fn controlled(stewart: &StewartConfig, bench: VirtualBench) -> PlatformLoop<VirtualBench> {
    let ctl = PlatformController::new(stewart, &bench.neutral_pose()).unwrap();
    PlatformLoop::new(bench, ctl, TICKS_PER_CONTROL_PERIOD)
}

/// One base tick of `platform` toward `desired(t)` (top-plate pose in the base
/// frame); on a control tick, that period's log entry.
fn logged_step(
    platform: &mut PlatformLoop<VirtualBench>,
    desired: impl Fn(f64) -> Pose,
) -> Option<Period> {
    let t_s = platform.tick() as f64 * BASE_TICK_S;
    if !platform.is_control_tick() {
        platform.step(|| desired(t_s)).unwrap();
        return None;
    }
    // The state at `t_s`, read before the tick, as the controller reads it.
    let frame = platform.frame();
    let bench = platform.bench();
    let (true_wrench, plate_pose) = (bench.true_wrench(), bench.plate_pose());
    let pose = desired(t_s);
    let desired_m = bench.geometry().leg_lengths_m(&pose);
    let tick = platform.step(|| pose).unwrap().expect("a control tick");
    Some(Period {
        t_s,
        desired_m,
        limited_m: tick.limited.leg_lengths_m,
        unlimited: tick.limited.status == LimiterStatus::Unchanged,
        commanded_n: tick.leg_commands.map(|c| c.force_n),
        frame,
        true_wrench,
        plate_pose,
    })
}

/// Runs the bench for `ticks` base ticks; the controller (1 kHz) follows
/// `desired(t)` (top-plate pose in the base frame).
fn run(
    stewart: &StewartConfig,
    bench_cfg: &BenchConfig,
    foot: &FootConfig,
    ticks: u64,
    desired: impl Fn(f64) -> Pose,
) -> (VirtualBench, Vec<Period>) {
    let mut platform = controlled(
        stewart,
        VirtualBench::new(stewart, bench_cfg, foot).unwrap(),
    );
    let mut log = Vec::new();
    for _ in 0..ticks {
        log.extend(logged_step(&mut platform, &desired));
    }
    (platform.into_parts().0, log)
}

/// Vertical sine of the top plate: `offset + amp sin(2 pi f t)` along +z_B
/// (down in the world: toward the ground).
fn sine(home: Pose, offset_m: f64, amp_m: f64, hz: f64) -> impl Fn(f64) -> Pose {
    move |t| {
        let z = offset_m + amp_m * (2.0 * PI * hz * t).sin();
        Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, z))
    }
}

/// Phase (rad) of the fundamental at `hz` of the samples `(t, y)`: least-squares
/// fit `y = a sin(w t) + b cos(w t) + c`, phase `atan2(b, a)`; the samples must
/// span whole periods at uniform spacing (then the fit is the projection).
fn fundamental_phase_rad(samples: &[(f64, f64)], hz: f64) -> f64 {
    let w = 2.0 * PI * hz;
    let n = samples.len() as f64;
    let mean = samples.iter().map(|s| s.1).sum::<f64>() / n;
    let (mut a, mut b) = (0.0, 0.0);
    for &(t, y) in samples {
        a += (y - mean) * (w * t).sin();
        b += (y - mean) * (w * t).cos();
    }
    b.atan2(a)
}

/// Phase lag (rad, positive = measured behind) of the measured leg length of
/// `leg` against `commanded` over `t0 .. t0 + periods / hz`.
fn phase_lag_rad(
    log: &[Period],
    leg: usize,
    hz: f64,
    t0: f64,
    periods: f64,
    commanded: impl Fn(&Period) -> f64,
) -> f64 {
    let t1 = t0 + periods / hz;
    let win: Vec<&Period> = log
        .iter()
        .filter(|p| p.t_s >= t0 - 1e-9 && p.t_s < t1 - 1e-9)
        .collect();
    let cmd: Vec<(f64, f64)> = win.iter().map(|p| (p.t_s, commanded(p))).collect();
    let meas: Vec<(f64, f64)> = win
        .iter()
        .map(|p| (p.t_s, p.frame.leg_length_m[leg]))
        .collect();
    let d = fundamental_phase_rad(&cmd, hz) - fundamental_phase_rad(&meas, hz);
    (d + PI).rem_euclid(2.0 * PI) - PI
}

fn ideal() -> BenchConfig {
    let mut b = BenchConfig::default_config();
    b.sensor = b.sensor.ideal();
    b
}

/// Force the six drives at `f_max_n` each (extending) push on the top plate
/// along -z_W (toward the ground) at `pose`, plus the weight of the top plate
/// and the pistons: what the platform can press on the foot quasi-statically, N.
fn press_capacity_n(bench: &VirtualBench, pose: &Pose, f_max_n: f64, moving_mass_kg: f64) -> f64 {
    let ik = bench.geometry().inverse_kinematics(pose).unwrap();
    // Unit vectors base -> top in B; z_B points down in the world.
    let down: f64 = ik.unit_vectors.iter().map(|u| f_max_n * u.z).sum();
    down + moving_mass_kg * 9.81
}

/// Top plate + six pistons (stewart defaults, as the bench config leaves them
/// absent), kg.
fn moving_mass_kg(stewart: &StewartConfig) -> f64 {
    stewart.legs.platform_mass_kg + 6.0 * stewart.legs.leg_moving_mass_kg
}

const SINE_HZ: f64 = 2.0;
const SINE_AMP_M: f64 = 0.02;

#[test]
fn unloaded_platform_tracks_2hz_20mm_sine_in_all_legs() {
    let stewart = StewartConfig::default();
    let home = VirtualBench::new(&stewart, &ideal(), &FootConfig::c_walk())
        .unwrap()
        .neutral_pose();
    // Unloaded: foot in the air (30 mm clearance, sine +-20 mm).
    let (_, log) = run(
        &stewart,
        &ideal(),
        &FootConfig::c_walk(),
        12_500,
        sine(home, 0.0, SINE_AMP_M, SINE_HZ),
    );
    // Stated bound (ARCHITECTURE.md): 0.5 mm on every leg against the desired
    // sine through IK, at the same instant, after 1 s of settling, where the
    // limiter passes the desired pose on unchanged.
    const MAX_ERR_M: f64 = 0.5e-3;
    let mut err_m = [0.0f64; LEGS];
    let mut compared = 0;
    for p in log.iter().filter(|p| p.t_s >= 1.0 && p.unlimited) {
        compared += 1;
        for (i, e) in err_m.iter_mut().enumerate() {
            *e = e.max((p.desired_m[i] - p.frame.leg_length_m[i]).abs());
        }
    }
    assert!(compared > 1000, "only {compared} unlimited periods");
    // Stated bound: phase lag of the fundamental below 1 deg (1.4 ms at 2 Hz).
    const MAX_LAG_FREE_RAD: f64 = 1.0 * PI / 180.0;
    for (leg, &err) in err_m.iter().enumerate() {
        let lag = phase_lag_rad(&log, leg, SINE_HZ, 1.0, 3.0, |p| p.desired_m[leg]);
        eprintln!(
            "unloaded leg {leg}: max error {:.3} mm, phase lag {:.3} deg ({:.2} ms)",
            err * 1e3,
            lag.to_degrees(),
            lag / (2.0 * PI * SINE_HZ) * 1e3
        );
        assert!(err < MAX_ERR_M, "leg {leg}: error {err} m");
        assert!(lag.abs() < MAX_LAG_FREE_RAD, "leg {leg}: lag {lag} rad");
    }
}

#[test]
fn load_beyond_the_drives_makes_the_platform_lag_and_the_force_plateau() {
    let stewart = StewartConfig::default();
    let foot = FootConfig::c_walk();
    // A heavy payload (150 kg test weight clamped under the adapter, on the
    // pylon axis: all six legs share it) and drives of 400 N per leg. Lifting
    // the plate + payload (~190 kg, ~1.87 kN) leaves ~0.3 kN of the drives'
    // ~2.2 kN: ~1.7 m/s^2 of upward acceleration, where the 2 Hz, 20 mm sine
    // needs 3.2 m/s^2 (and the back-EMF limit takes a quarter more at 0.25 m/s).
    // The foot stays in the air (sine about 60 mm above home).
    const F_MAX_N: f64 = 400.0;
    const PAYLOAD_KG: f64 = 150.0;
    let mut cfg = ideal();
    cfg.drives.max_force_n = Some(F_MAX_N);
    let home = VirtualBench::new(&stewart, &cfg, &foot)
        .unwrap()
        .neutral_pose();
    let desired = sine(home, -0.06, SINE_AMP_M, SINE_HZ);
    let mut bench = VirtualBench::new(&stewart, &cfg, &foot).unwrap();
    let load_kg = bench.add_payload(PAYLOAD_KG, [0.0, 0.0, -0.08]).unwrap();
    let mut platform = controlled(&stewart, bench);
    let mut log = Vec::new();
    for _ in 0..12_500u64 {
        log.extend(logged_step(&mut platform, &desired));
        let (g, _) = platform.bench().ground_contact();
        assert_eq!(g.z, 0.0, "the foot must stay in the air");
    }
    let bench = platform.bench();
    let after: Vec<&Period> = log.iter().filter(|p| p.t_s >= 1.0).collect();
    // 1. The drives saturate: lifting (retracting) at the force they can deliver
    // at their speed, F_max (1 - |v| / v_0) (back-EMF limit), within 1 %.
    let v0_mps = cfg.drives.no_load_speed_mps.unwrap();
    let avail_n = |v_mps: f64| F_MAX_N * (1.0 - v_mps.abs() / v0_mps).max(0.0);
    let saturated: Vec<&&Period> = after
        .iter()
        .filter(|p| {
            (0..LEGS).all(|i| {
                let a = avail_n(p.frame.leg_speed_mps[i]);
                p.frame.drive_force_n[i] <= -0.99 * a
            })
        })
        .collect();
    // 2. Phase lag of the fundamental, every leg, against the desired sine (IK).
    // Stated bound: at least 10 deg (14 ms at 2 Hz); unloaded < 1 deg.
    const MIN_LAG_LOADED_RAD: f64 = 10.0 * PI / 180.0;
    let mut min_lag = f64::MAX;
    for leg in 0..LEGS {
        let lag = phase_lag_rad(&log, leg, SINE_HZ, 1.0, 3.0, |p| p.desired_m[leg]);
        eprintln!(
            "loaded leg {leg}: phase lag {:.2} deg ({:.1} ms)",
            lag.to_degrees(),
            lag / (2.0 * PI * SINE_HZ) * 1e3
        );
        min_lag = min_lag.min(lag);
    }
    // 3. The force plateaus at what the drives can deliver: while all six
    // drives lift at their limit, the lift on plate + pistons + load is
    // L = sum_i (a_i + c v_i) u_z,i (available force a_i, viscous friction c, leg
    // axis u_i, z_B down); plate, pistons (heave share m_p u_z^2) and load
    // accelerate together, so the sensor reads -m_load L / m_total (the foot
    // pulls the platform down). Stated tolerance: 5 %.
    let c_n_s_per_m = cfg.drives.viscous_damping_n_s_per_m;
    let m_piston = stewart.legs.leg_moving_mass_kg;
    let (mut meas_sum, mut pred_sum) = (0.0, 0.0);
    for p in &saturated {
        let ik = bench.geometry().inverse_kinematics(&p.plate_pose).unwrap();
        let mut lift_n = 0.0;
        let mut m_total = stewart.legs.platform_mass_kg + load_kg;
        for (i, u) in ik.unit_vectors.iter().enumerate() {
            let v = p.frame.leg_speed_mps[i];
            // retracting force (negative) pulls the plate up (-z_B)
            lift_n += (avail_n(v) + c_n_s_per_m * v) * u.z;
            m_total += m_piston * u.z * u.z;
        }
        pred_sum += -load_kg * lift_n / m_total;
        meas_sum += p.true_wrench.force_n[2];
    }
    let n = saturated.len().max(1) as f64;
    let (plateau_n, pred_n) = (meas_sum / n, pred_sum / n);
    eprintln!(
        "loaded: {} of {} periods all six drives at their available force; plateau Fz \
         {plateau_n:.1} N, predicted {pred_n:.1} N ({:+.2} %), min lag {:.2} deg",
        saturated.len(),
        after.len(),
        100.0 * (plateau_n / pred_n - 1.0),
        min_lag.to_degrees()
    );
    assert!(
        saturated.len() > 100,
        "drives saturated in only {} periods",
        saturated.len()
    );
    assert!(
        min_lag >= MIN_LAG_LOADED_RAD,
        "loaded lag {} deg",
        min_lag.to_degrees()
    );
    assert!(
        (plateau_n / pred_n - 1.0).abs() < 0.05,
        "plateau {plateau_n} N vs predicted {pred_n} N"
    );
}

/// Nominal interface-point (ankle) velocity at right touch-down of the amputee
/// twin: `tests/golden/amputee-stride.csv`, row with `events = right_touch_down`
/// (tick 237, t = 47.4 ms), columns `ifp_vx` = 0.2548 m/s (forward) and
/// `ifp_vy` = -0.3996 m/s (down), rounded. In the bench's world frame W
/// (x forward, z up): (0.25, 0, -0.40) m/s.
const TOUCH_DOWN_VELOCITY_MPS: [f64; 3] = [0.25, 0.0, -0.40];

#[test]
fn touch_down_at_the_walking_models_speed_does_not_explode() {
    let stewart = StewartConfig::default();
    let v = Vector3::from(TOUCH_DOWN_VELOCITY_MPS);
    let speed = v.norm();
    for foot in FootConfig::shipped() {
        let bench_cfg = ideal();
        let clearance_m = bench_cfg.mount.home_sole_clearance_m;
        let mut platform = controlled(
            &stewart,
            VirtualBench::new(&stewart, &bench_cfg, &foot).unwrap(),
        );
        let home = platform.bench().neutral_pose();
        // Desired interface path. (a) 0..0.3 s: straight up by 40 mm (cosine
        // blend, no horizontal motion: the platform's horizontal sway mode, x
        // with tilt about y (and y with x), is unstable under stewart's
        // decentralised leg loops, which are tuned for 6.7 kg per leg where
        // that mode puts 88 kg on each leg: a horizontal step sets it off,
        // see examples/sway_modes.rs); (b) settle until
        // 0.5 s; (c) an s-curve velocity ramp (raised-cosine acceleration, peak
        // 8 m/s^2 down, under the legs' 10 m/s^2) to the nominal velocity over
        // 0.1 s, then (d) constant nominal velocity for ~0.12 s through first
        // contact (70 mm below the start) until the foot is pressed `press_m`
        // past contact, then hold. Sprung feet 10 mm (~0.8 kN C-Walk-like,
        // ~0.3 kN soft); rigid 2 mm (drives saturate).
        let press_m = if foot.rigid_keel { 0.002 } else { 0.010 };
        let (lift_m, lift_s, start_t_s, ramp_s) = (0.04, 0.3, 0.5, 0.1);
        let travel_s = (lift_m + clearance_m + press_m) / -v.z; // at nominal speed
                                                                // Distance covered during the ramp (raised-cosine acceleration), s.
        let ramp_end_s = ramp_s / 2.0 - 2.0 * ramp_s / (PI * PI);
        let t_end = travel_s + ramp_s - ramp_end_s;
        // Time-equivalent distance along v after the start, s.
        let path = move |t: f64| -> f64 {
            let tt = (t - start_t_s).clamp(0.0, t_end);
            if tt < ramp_s {
                let w = PI / ramp_s;
                (tt * tt / 2.0 - (1.0 - (w * tt).cos()) / (w * w)) / ramp_s
            } else {
                ramp_end_s + tt - ramp_s
            }
        };
        let desired = move |t: f64| {
            let lift = lift_m * 0.5 * (1.0 - (PI * (t / lift_s).min(1.0)).cos());
            let s = path(t);
            // World -> base: x_B = x_W, z_B = -z_W.
            Pose::from_translation_m(
                home.translation_m + Vector3::new(v.x * s, 0.0, -lift - v.z * s),
            )
        };
        let mut max_f: f64 = 0.0;
        let mut max_depth: f64 = 0.0;
        let mut v_contact: Option<Vector3<f64>> = None;
        for _ in 0..5000u64 {
            let t = platform.tick() as f64 * BASE_TICK_S;
            let v_before = platform.bench().foot_interface_velocity_mps();
            platform.step(|| desired(t)).expect("no divergence");
            let (b, f) = (platform.bench(), platform.frame());
            assert!(f.wrench.is_finite() && f.leg_length_m.iter().all(|l| l.is_finite()));
            let w = b.true_wrench();
            assert!(w.is_finite());
            max_f = max_f.max(Vector3::from(w.force_n).norm());
            let (g, depth) = b.ground_contact();
            if v_contact.is_none() && g.z > 0.0 {
                // First tick with a ground reaction: the velocity it met.
                v_contact = Some(v_before);
            }
            max_depth = max_depth.max(depth);
        }
        let vc = v_contact.unwrap_or_else(|| panic!("{}: never touched down", foot.name));
        let b = platform.bench();
        let pose = b.plate_pose();
        let cap_n = press_capacity_n(b, &pose, b.drive_max_force_n(), moving_mass_kg(&stewart));
        eprintln!(
            "{}: velocity at first contact ({:.3}, {:.3}, {:.3}) m/s vs nominal ({:.2}, 0, {:.2}) \
             (error {:.1} % of |v|); max true |F| {max_f:.0} N (capacity {cap_n:.0} N); \
             max penetration {:.4} mm",
            foot.name,
            vc.x,
            vc.y,
            vc.z,
            v.x,
            v.z,
            100.0 * (vc - v).norm() / speed,
            max_depth * 1e3
        );
        // Speed at impact: within 20 % of the nominal velocity (vector error
        // relative to its magnitude, and each nonzero component on its own).
        assert!(
            (vc - v).norm() < 0.2 * speed,
            "{}: contact velocity {vc:?} vs nominal {v:?}",
            foot.name
        );
        for i in [0, 2] {
            assert!(
                (vc[i] / v[i] - 1.0).abs() < 0.2,
                "{}: contact velocity component {i} {} vs {}",
                foot.name,
                vc[i],
                v[i]
            );
        }
        // Forces bounded by what the drives can push (6 legs at their limit along
        // their axes + moving weight, at the final pose) plus the elastic impact
        // of the moving mass m (plate + pistons) at the contact speed v onto the
        // load path's stiffness k (sensor element in series with the foot's flat
        // stiffness): v sqrt(k m). Sprung feet: ~0.7 kN; rigid: ~35 kN.
        let k_sensor = bench_cfg.sensor.stiffness_force_n_per_m;
        let k_path = 1.0 / (1.0 / k_sensor + 1.0 / foot.flat_stiffness_n_per_m());
        let impact_n = vc.z.abs() * (k_path * moving_mass_kg(&stewart)).sqrt();
        let bound_n = cap_n + impact_n;
        eprintln!(
            "{}: force bound {bound_n:.0} N = capacity {cap_n:.0} N + impact {impact_n:.0} N",
            foot.name
        );
        assert!(
            max_f < bound_n,
            "{}: true force {max_f} N vs bound {bound_n} N",
            foot.name
        );
        // Penetration bounds: the contact slop rapier leaves uncorrected
        // (physics.allowed_penetration_m = 0.1 mm) plus the regularised
        // contact's give, F / (m_eff (2 pi f_c)^2): sprung feet (60 g heel segment,
        // ~1 kN) ~0.02 mm, rigid one-body foot (1.3 kg, drives' full ~20 kN)
        // ~0.02 mm. Bound 0.2 mm for every foot.
        let bound_m = 2.0 * bench_cfg.physics.allowed_penetration_m;
        assert!(
            max_depth < bound_m,
            "{}: penetration {max_depth} m vs {bound_m} m",
            foot.name
        );
    }
}

#[test]
fn two_runs_are_bitwise_identical() {
    let stewart = StewartConfig::default();
    let cfg = BenchConfig::default_config(); // with noise (seeded)
    let home = VirtualBench::new(&stewart, &cfg, &FootConfig::c_walk())
        .unwrap()
        .neutral_pose();
    let trace = || {
        let (_, log) = run(
            &stewart,
            &cfg,
            &FootConfig::c_walk(),
            3000,
            sine(home, 0.03, 0.02, 2.0),
        );
        log.iter()
            .flat_map(|p| {
                let (c, f) = (&p.limited_m, &p.frame);
                let mut v: Vec<u64> = c.iter().map(|x| x.to_bits()).collect();
                v.extend(
                    f.leg_length_m
                        .iter()
                        .chain(&f.leg_speed_mps)
                        .chain(&f.drive_force_n)
                        .map(|x| x.to_bits()),
                );
                v.extend(f.wrench.to_array().iter().map(|x| x.to_bits()));
                v.push(f.tick);
                v
            })
            .collect::<Vec<u64>>()
    };
    let a = trace();
    let b = trace();
    assert_eq!(a.len(), b.len());
    assert!(a == b, "traces differ");
}

/// One control period of the roll-over-like run
/// (`unloading_faster_than_the_drives_keeps_the_foot_loaded_and_the_force_above_the_command`).
struct UnloadPeriod {
    /// Time at the start of the period, s.
    t_s: f64,
    /// Commanded foot compression (desired plate z_B past first contact), m.
    commanded_compression_m: f64,
    /// Desired leg lengths through IK, m.
    desired_m: [f64; LEGS],
    /// The limiter passed the desired pose on unchanged.
    unlimited: bool,
    /// Leg force commands of the controller, N.
    commanded_n: [f64; LEGS],
    /// Sensor frame read at `t_s`.
    frame: SensorFrame,
    /// Vertical ground reaction on the foot (world z, up), N, after the tick at `t_s`.
    ground_fz_n: f64,
    /// True sensor Fz (foot on the platform, S z = world up at neutral), N.
    sensor_fz_n: f64,
    /// Ground truth: top-plate z_B offset from the neutral pose, m.
    plate_dz_m: f64,
}

/// Linear-interpolated time at which `y(t)` first crosses `level` downward
/// (from above to at-or-below) at or after `t0`, s.
fn first_down_crossing_s(samples: &[(f64, f64)], level: f64, t0: f64) -> Option<f64> {
    samples
        .windows(2)
        .filter(|w| w[0].0 >= t0 - 1e-9)
        .find(|w| w[0].1 > level && w[1].1 <= level)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * (w[0].1 - level) / (w[0].1 - w[1].1))
}

#[test]
fn unloading_faster_than_the_drives_keeps_the_foot_loaded_and_the_force_above_the_command() {
    // The paper's finding (Insam et al. 2021, Sec. 4.1): in forefoot roll-over the
    // commanded motion needs the drives beyond their maximum motor voltage, the
    // platform cannot follow, and the measured vertical GRF exceeds what the
    // commanded motion implies. Here: the C-Walk-like foot on the ground plate,
    // pre-loaded, compressed further and then quickly unloaded (plate moved up,
    // away from the ground), (a) with the default drives (no-load speed 1 m/s),
    // (b) with drives whose no-load speed (maximum motor voltage) is
    // `WEAK_NO_LOAD_SPEED_MPS`, below the commanded unloading speed.
    //
    // Commanded profile (z_B offset from neutral, down = toward the ground; x =
    // compression past first contact at z_B = clearance): raised-cosine approach to
    // x = 5 mm (~0.4 kN) over 0.8 s, hold; at 1.2 s a raised-cosine compression to
    // x = 10 mm (~0.8 kN) over 0.15 s, then at once a raised-cosine unload to 20 mm
    // above contact over 0.15 s (peak 0.31 m/s, 6.6 m/s^2; leg limits 0.5 m/s and
    // 10 m/s^2, so the limiter passes it unchanged), then hold.
    //
    // Why the no-load speed and not the stall force: the compressed foot pushes
    // the plate up, so unloading is the direction the load helps; the drives
    // brake it (full force, not voltage limited). What the motors must deliver
    // is the lift of the plate + pistons (~0.4 kN weight) at the commanded speed
    // once the spring force falls below that weight (x < ~5 mm): at 0.1 m/s
    // they cannot, the foot stays compressed behind the command. A lower stall
    // force alone does little here (tried: 150 N per leg, default no-load speed:
    // +68 N at the commanded lift-off, 1.3 ms shift, impulse ratio 1.02). The
    // GRF falls throughout, but above what the command implies;
    // an absolute rise (as in the paper's closed HIL loop, with roll-over
    // rotation) is not what this open-loop vertical test shows.
    const PRELOAD_M: f64 = 0.005;
    const PEAK_M: f64 = 0.010;
    const LIFT_OFF_M: f64 = -0.020;
    const APPROACH_S: f64 = 0.8;
    const COMPRESS_START_S: f64 = 1.2;
    const COMPRESS_S: f64 = 0.15;
    const UNLOAD_S: f64 = 0.15;
    const UNLOAD_START_S: f64 = COMPRESS_START_S + COMPRESS_S;
    const UNLOAD_END_S: f64 = UNLOAD_START_S + UNLOAD_S;
    const WEAK_NO_LOAD_SPEED_MPS: f64 = 0.1;
    let stewart = StewartConfig::default();
    let foot = FootConfig::c_walk();
    let k_n_per_m = foot.flat_stiffness_n_per_m();
    // Raised-cosine blend from a to b over [t0, t0 + d].
    let blend = |t: f64, t0: f64, d: f64, a: f64, b: f64| {
        let s = ((t - t0) / d).clamp(0.0, 1.0);
        a + (b - a) * 0.5 * (1.0 - (PI * s).cos())
    };
    // Commanded compression past first contact, m; during the approach it starts
    // at -clearance (the neutral pose).
    let compression_m = move |t: f64, clearance_m: f64| -> f64 {
        if t < COMPRESS_START_S {
            blend(t, 0.0, APPROACH_S, -clearance_m, PRELOAD_M)
        } else if t < UNLOAD_START_S {
            blend(t, COMPRESS_START_S, COMPRESS_S, PRELOAD_M, PEAK_M)
        } else {
            blend(t, UNLOAD_START_S, UNLOAD_S, PEAK_M, LIFT_OFF_M)
        }
    };
    let run_case = |weak: bool| -> (BenchConfig, Vec<UnloadPeriod>) {
        let mut cfg = ideal();
        if weak {
            cfg.drives.no_load_speed_mps = Some(WEAK_NO_LOAD_SPEED_MPS);
        }
        let clearance_m = cfg.mount.home_sole_clearance_m;
        let mut platform = controlled(&stewart, VirtualBench::new(&stewart, &cfg, &foot).unwrap());
        let home = platform.bench().neutral_pose();
        let desired = |t: f64| {
            let x = compression_m(t, clearance_m);
            Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, clearance_m + x))
        };
        let mut log = Vec::new();
        for _ in 0..10_000u64 {
            if let Some(p) = logged_step(&mut platform, desired) {
                let bench = platform.bench();
                log.push(UnloadPeriod {
                    t_s: p.t_s,
                    commanded_compression_m: compression_m(p.t_s, clearance_m),
                    desired_m: p.desired_m,
                    unlimited: p.unlimited,
                    commanded_n: p.commanded_n,
                    frame: p.frame,
                    ground_fz_n: bench.ground_contact().0.z,
                    sensor_fz_n: bench.true_wrench().force_n[2],
                    plate_dz_m: p.plate_pose.translation_m.z - home.translation_m.z,
                });
            }
        }
        (cfg, log)
    };
    let implied_n = |p: &UnloadPeriod| k_n_per_m * p.commanded_compression_m.max(0.0);
    let peak_implied_n = k_n_per_m * PEAK_M;

    struct Figures {
        /// Max |GRF - implied| from 0.2 s after the approach to the end of the unload, N.
        max_abs_err_n: f64,
        /// Max (GRF - implied) over the unload, N.
        max_excess_n: f64,
        /// GRF when the command reaches first contact (implied force 0), N.
        grf_at_commanded_lift_off_n: f64,
        /// Impulse of the GRF / impulse of the implied force over the unload.
        impulse_ratio: f64,
        /// Min over legs of the time shift of the measured leg length behind the
        /// desired one at the commanded lift-off level, s.
        min_shift_s: f64,
        /// Periods in the unload with all six drives short of the controller's
        /// command and at their available force F_max (1 - |v| / v_0).
        saturated: usize,
        /// All periods of the unload passed unchanged by the limiter.
        all_unlimited: bool,
    }
    let figures = |cfg: &BenchConfig, log: &[UnloadPeriod], label: &str| -> Figures {
        let unload: Vec<&UnloadPeriod> = log
            .iter()
            .filter(|p| p.t_s >= UNLOAD_START_S - 1e-9 && p.t_s < UNLOAD_END_S - 1e-9)
            .collect();
        let max_abs_err_n = log
            .iter()
            .filter(|p| p.t_s >= APPROACH_S + 0.2 && p.t_s < UNLOAD_END_S)
            .map(|p| (p.ground_fz_n - implied_n(p)).abs())
            .fold(0.0, f64::max);
        let max_excess_n = unload
            .iter()
            .map(|p| p.ground_fz_n - implied_n(p))
            .fold(f64::MIN, f64::max);
        let dt = TICKS_PER_CONTROL_PERIOD as f64 * BASE_TICK_S;
        let meas_impulse: f64 = unload.iter().map(|p| p.ground_fz_n * dt).sum();
        let implied_impulse: f64 = unload.iter().map(|p| implied_n(p) * dt).sum();
        // Commanded lift-off: the first period with compression <= 0 in the unload.
        let lift_off = unload
            .iter()
            .find(|p| p.commanded_compression_m <= 0.0)
            .unwrap();
        // Leg-length level of the commanded lift-off pose per leg, and the
        // time shift of the measured length behind the desired one there.
        let mut min_shift_s = f64::MAX;
        for leg in 0..LEGS {
            let level = lift_off.desired_m[leg];
            // Legs retract when the plate rises (z_B down); crossing downward.
            let des: Vec<(f64, f64)> = log.iter().map(|p| (p.t_s, p.desired_m[leg])).collect();
            let mea: Vec<(f64, f64)> = log
                .iter()
                .map(|p| (p.t_s, p.frame.leg_length_m[leg]))
                .collect();
            let tc = first_down_crossing_s(&des, level + 1e-12, UNLOAD_START_S).unwrap();
            let tm = first_down_crossing_s(&mea, level, UNLOAD_START_S).unwrap();
            min_shift_s = min_shift_s.min(tm - tc);
        }
        let max_force_n = cfg.drives.max_force_n.unwrap_or(stewart.legs.max_force_n);
        let v0_mps = cfg.drives.no_load_speed_mps.unwrap();
        let saturated = unload
            .iter()
            .filter(|p| {
                (0..LEGS).all(|i| {
                    let v = p.frame.leg_speed_mps[i];
                    let avail = max_force_n * (1.0 - v.abs() / v0_mps).max(0.0);
                    let cmd = p.commanded_n[i];
                    let got = p.frame.drive_force_n[i];
                    // commanded in the direction of motion, beyond what is available
                    cmd * v > 0.0
                        && cmd.abs() > avail + 1.0
                        && (got.abs() - avail).abs() <= 0.01 * max_force_n
                })
            })
            .count();
        let all_unlimited = unload.iter().all(|p| p.unlimited);
        let f = Figures {
            max_abs_err_n,
            max_excess_n,
            grf_at_commanded_lift_off_n: lift_off.ground_fz_n,
            impulse_ratio: meas_impulse / implied_impulse,
            min_shift_s,
            saturated,
            all_unlimited,
        };
        eprintln!(
            "{label}: max |GRF - implied| {:.1} N (loaded phases), unload: max GRF - implied \
             {:+.1} N, GRF at commanded lift-off (t = {:.3} s, plate dz {:.2} mm vs {:.2} mm \
             commanded) {:.1} N, impulse ratio {:.3}, min leg time shift {:.2} ms, {} of {} \
             periods all six drives saturated, limiter unchanged throughout: {}",
            f.max_abs_err_n,
            f.max_excess_n,
            lift_off.t_s,
            lift_off.plate_dz_m * 1e3,
            (cfg.mount.home_sole_clearance_m + lift_off.commanded_compression_m) * 1e3,
            f.grf_at_commanded_lift_off_n,
            f.impulse_ratio,
            f.min_shift_s * 1e3,
            f.saturated,
            unload.len(),
            f.all_unlimited
        );
        for p in log
            .iter()
            .filter(|p| p.t_s >= COMPRESS_START_S - 0.05 && p.t_s < UNLOAD_END_S + 0.02)
            .step_by(10)
        {
            eprintln!(
                "{label}: t {:.3} s, implied {:7.1} N, GRF {:7.1} N, sensor Fz {:7.1} N, \
                 plate dz {:6.2} mm, leg0 speed {:+.3} m/s",
                p.t_s,
                implied_n(p),
                p.ground_fz_n,
                p.sensor_fz_n,
                p.plate_dz_m * 1e3,
                p.frame.leg_speed_mps[0]
            );
        }
        f
    };
    let (cfg_a, log_a) = run_case(false);
    let a = figures(&cfg_a, &log_a, "default drives");
    let (cfg_b, log_b) = run_case(true);
    let b = figures(&cfg_b, &log_b, "weak drives");

    // (a) Default drives follow. Stated tolerance on |GRF - k x_cmd| from 1.0 s
    // (preload held) through the compression and the unload: 5 % of the peak
    // implied force (40 N). Budget: the small-deflection stiffness error (1.6 %,
    // 13 N at the peak), the weight the ground carries below the sensor (foot +
    // sensor lower half, ~9 N), the tracking error under load (~0.1 mm, 8 N).
    const TRACK_TOL_FRACTION: f64 = 0.05;
    // Time shift at the commanded lift-off level: below 3 ms (control period
    // 1 ms, ZOH, the position loop's tracking under load).
    const MAX_SHIFT_FREE_S: f64 = 3e-3;
    assert!(
        a.all_unlimited && b.all_unlimited,
        "the limiter changed the unload"
    );
    assert!(
        a.max_abs_err_n < TRACK_TOL_FRACTION * peak_implied_n,
        "default drives: |GRF - implied| {} N",
        a.max_abs_err_n
    );
    assert!(
        a.min_shift_s.abs() < MAX_SHIFT_FREE_S,
        "default drives: shift {} s",
        a.min_shift_s
    );
    assert_eq!(a.saturated, 0, "default drives saturated");
    // (b) Drives at their maximum motor voltage. 1. They saturate: all six short
    // of the controller's command in the direction of motion, delivering their
    // available force, in at least a third of the unload's 150 periods.
    assert!(
        b.saturated >= 50,
        "weak drives saturated in only {} periods",
        b.saturated
    );
    // 2. The platform lags: every leg reaches the commanded lift-off length at
    // least 10 ms after the command (the plate rises at ~v_0 = 0.1 m/s, the
    // command at up to 0.31 m/s).
    const MIN_SHIFT_WEAK_S: f64 = 10e-3;
    assert!(
        b.min_shift_s >= MIN_SHIFT_WEAK_S,
        "weak drives: shift {} s",
        b.min_shift_s
    );
    // 3. The paper's effect: during the unload the measured GRF exceeds the
    // force the commanded motion implies by at least 20 % of the peak implied
    // force (160 N), and its impulse over the unload by at least 10 %.
    const MIN_EXCESS_FRACTION: f64 = 0.2;
    const MIN_IMPULSE_RATIO: f64 = 1.1;
    assert!(
        b.max_excess_n >= MIN_EXCESS_FRACTION * peak_implied_n,
        "weak drives: GRF exceeds the implied force by only {} N",
        b.max_excess_n
    );
    assert!(
        b.impulse_ratio >= MIN_IMPULSE_RATIO,
        "weak drives: impulse ratio {}",
        b.impulse_ratio
    );
}

/// A 10 mm step of the desired top-plate pose at `T_STEP_S` (foot in the air),
/// 3.5 s run on the rapier bench: (peak measured leg speed (m/s), overshoot
/// along the step (m), largest translation error from 0.5 s after the step on
/// (m), peak-to-peak along the step over the last 0.5 s (m)).
fn rapier_step(step: Vector3<f64>) -> (f64, f64, f64, f64) {
    const T_STEP_S: f64 = 0.5;
    const T_END_S: f64 = 3.5;
    let stewart = StewartConfig::default();
    let home = stewart::Geometry::new(&stewart.geometry, &stewart.legs)
        .unwrap()
        .neutral_pose();
    let target = Pose::from_translation_m(home.translation_m + step);
    let ticks = (T_END_S / BASE_TICK_S).round() as u64;
    let (_, log) = run(&stewart, &ideal(), &FootConfig::c_walk(), ticks, |t| {
        if t >= T_STEP_S {
            target
        } else {
            home
        }
    });
    let axis = step.normalize();
    let (mut peak_v, mut overshoot, mut residual) = (0.0f64, 0.0f64, 0.0f64);
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for p in &log {
        peak_v = p
            .frame
            .leg_speed_mps
            .iter()
            .fold(peak_v, |a, v| a.max(v.abs()));
        if p.t_s < T_STEP_S {
            continue;
        }
        let e = p.plate_pose.translation_m - target.translation_m;
        overshoot = overshoot.max(e.dot(&axis));
        if p.t_s >= T_STEP_S + 0.5 {
            residual = residual.max(e.norm());
        }
        if p.t_s >= T_END_S - 0.5 {
            lo = lo.min(e.dot(&axis));
            hi = hi.max(e.dot(&axis));
        }
    }
    eprintln!(
        "step {:?} mm: peak leg speed {peak_v:.4} m/s, overshoot {:.4} mm, residual after 0.5 s {:.5} mm, p2p last 0.5 s {:.5} mm",
        (step * 1e3).as_slice(),
        overshoot * 1e3,
        residual * 1e3,
        (hi - lo) * 1e3
    );
    (peak_v, overshoot, residual, hi - lo)
}

/// Step bounds: legs within their speed limit + 2 %, overshoot <= 10 % of the
/// step, residual <= 0.1 mm from 0.5 s after the step on, peak-to-peak <= 0.05
/// mm over the last 0.5 s (no sustained or growing oscillation).
fn check_step(step: Vector3<f64>) {
    let v_max = StewartConfig::default().legs.max_speed_mps;
    let (v, over, res, p2p) = rapier_step(step);
    assert!(v <= 1.02 * v_max, "leg speed {v} m/s");
    assert!(over <= 0.1 * step.norm(), "overshoot {over} m");
    assert!(res <= 1e-4, "residual {res} m");
    assert!(p2p <= 5e-5, "peak-to-peak {p2p} m");
}

#[test]
fn horizontal_10mm_step_settles_without_sway() {
    check_step(Vector3::new(0.01, 0.0, 0.0));
}

#[test]
fn vertical_10mm_step_settles() {
    // -z_B: up in the world, away from the ground
    check_step(Vector3::new(0.0, 0.0, -0.01));
}
