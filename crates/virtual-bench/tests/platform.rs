//! Platform dynamics driven through `stewart`'s controller at 1 kHz: tracking
//! of a 2 Hz, 20 mm sine unloaded, lag under a load beyond the drives, touch-down
//! robustness and bitwise determinism.

use std::f64::consts::PI;

use nalgebra::Vector3;
use stewart::{LegMeasurement, LimiterStatus, PlatformController, Pose, StewartConfig, LEGS};
use transfer::{Bench, LegCommands, SensorFrame, Wrench, BASE_TICK_S, TICKS_PER_CONTROL_PERIOD};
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
    /// Sensor frame read at `t_s` (state at that instant).
    frame: SensorFrame,
    /// True (unclamped, noiseless) sensor wrench at `t_s`.
    true_wrench: Wrench,
    /// Ground truth: top-plate pose (P in B) at `t_s`.
    plate_pose: Pose,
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
    let mut bench = VirtualBench::new(stewart, bench_cfg, foot).unwrap();
    let home = bench.neutral_pose();
    let mut ctl = PlatformController::new(stewart, &home).unwrap();
    let mut log = Vec::new();
    for k in 0..ticks {
        if k % TICKS_PER_CONTROL_PERIOD == 0 {
            let f = bench.read_frame();
            let t = k as f64 * BASE_TICK_S;
            let meas: [LegMeasurement; LEGS] = std::array::from_fn(|i| LegMeasurement {
                position_m: f.leg_length_m[i],
                velocity_mps: f.leg_speed_mps[i],
            });
            let pose = desired(t);
            let tick = ctl.tick(&pose, &meas);
            let force_n = tick.leg_commands.map(|c| c.force_n);
            bench.apply_leg_commands(&LegCommands { force_n }).unwrap();
            log.push(Period {
                t_s: t,
                desired_m: bench.geometry().leg_lengths_m(&pose),
                limited_m: tick.limited.leg_lengths_m,
                unlimited: tick.limited.status == LimiterStatus::Unchanged,
                frame: f,
                true_wrench: bench.true_wrench(),
                plate_pose: bench.plate_pose(),
            });
        }
        bench.step().unwrap();
    }
    (bench, log)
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
    let mut ctl = PlatformController::new(&stewart, &home).unwrap();
    let mut log = Vec::new();
    for k in 0..12_500u64 {
        if k % TICKS_PER_CONTROL_PERIOD == 0 {
            let f = bench.read_frame();
            let t = k as f64 * BASE_TICK_S;
            let meas: [LegMeasurement; LEGS] = std::array::from_fn(|i| LegMeasurement {
                position_m: f.leg_length_m[i],
                velocity_mps: f.leg_speed_mps[i],
            });
            let pose = desired(t);
            let tick = ctl.tick(&pose, &meas);
            bench
                .apply_leg_commands(&LegCommands {
                    force_n: tick.leg_commands.map(|c| c.force_n),
                })
                .unwrap();
            log.push(Period {
                t_s: t,
                desired_m: bench.geometry().leg_lengths_m(&pose),
                limited_m: tick.limited.leg_lengths_m,
                unlimited: tick.limited.status == LimiterStatus::Unchanged,
                frame: f,
                true_wrench: bench.true_wrench(),
                plate_pose: bench.plate_pose(),
            });
        }
        bench.step().unwrap();
        let (g, _) = bench.ground_contact();
        assert_eq!(g.z, 0.0, "the foot must stay in the air");
    }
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
        let mut b = VirtualBench::new(&stewart, &bench_cfg, &foot).unwrap();
        let home = b.neutral_pose();
        // Desired interface path. (a) 0..0.3 s: straight up by 40 mm (cosine
        // blend, no horizontal motion: the platform's horizontal sway mode is
        // lightly damped and a horizontal step excites it); (b) settle until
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
        let mut ctl = PlatformController::new(&stewart, &home).unwrap();
        let mut max_f: f64 = 0.0;
        let mut max_depth: f64 = 0.0;
        let mut v_contact: Option<Vector3<f64>> = None;
        for k in 0..5000u64 {
            if k % TICKS_PER_CONTROL_PERIOD == 0 {
                let f = b.read_frame();
                let meas: [LegMeasurement; LEGS] = std::array::from_fn(|i| LegMeasurement {
                    position_m: f.leg_length_m[i],
                    velocity_mps: f.leg_speed_mps[i],
                });
                let tick = ctl.tick(&desired(k as f64 * BASE_TICK_S), &meas);
                b.apply_leg_commands(&LegCommands {
                    force_n: tick.leg_commands.map(|c| c.force_n),
                })
                .unwrap();
            }
            let v_before = b.foot_interface_velocity_mps();
            b.step().expect("no divergence");
            let f = b.read_frame();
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
        let pose = b.plate_pose();
        let cap_n = press_capacity_n(&b, &pose, b.drive_max_force_n(), moving_mass_kg(&stewart));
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
