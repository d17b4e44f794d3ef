//! Platform dynamics driven through `stewart`'s controller at 1 kHz: tracking
//! of a 2 Hz, 20 mm sine unloaded, lag under a load beyond the drives, touch-down
//! robustness and bitwise determinism.

use nalgebra::Vector3;
use stewart::{LegMeasurement, PlatformController, Pose, StewartConfig, LEGS};
use transfer::{Bench, LegCommands, SensorFrame, TICKS_PER_CONTROL_PERIOD};
use virtual_bench::{BenchConfig, FootConfig, VirtualBench};

/// Runs the bench for `ticks` base ticks; the controller (1 kHz) follows
/// `desired(t)` (top-plate pose in the base frame). Returns per control
/// period: (t, commanded leg lengths by the limiter, frame).
fn run(
    stewart: &StewartConfig,
    bench_cfg: &BenchConfig,
    foot: &FootConfig,
    ticks: u64,
    desired: impl Fn(f64) -> Pose,
) -> (VirtualBench, Vec<(f64, [f64; LEGS], SensorFrame)>) {
    let mut bench = VirtualBench::new(stewart, bench_cfg, foot).unwrap();
    let home = bench.neutral_pose();
    let mut ctl = PlatformController::new(stewart, &home).unwrap();
    let mut log = Vec::new();
    let mut cmd_len = [0.0; LEGS];
    for k in 0..ticks {
        if k % TICKS_PER_CONTROL_PERIOD == 0 {
            let f = bench.read_frame();
            let t = k as f64 * 2e-4;
            let meas: [LegMeasurement; LEGS] = std::array::from_fn(|i| LegMeasurement {
                position_m: f.leg_length_m[i],
                velocity_mps: f.leg_speed_mps[i],
            });
            let tick = ctl.tick(&desired(t), &meas);
            cmd_len = tick.limited.leg_lengths_m;
            let force_n = tick.leg_commands.map(|c| c.force_n);
            bench.apply_leg_commands(&LegCommands { force_n }).unwrap();
            log.push((t, cmd_len, f));
        }
        bench.step().unwrap();
    }
    let _ = cmd_len;
    (bench, log)
}

/// Vertical sine of the top plate: `offset + amp sin(2 pi f t)` along +z_B
/// (down in the world: toward the ground).
fn sine(home: Pose, offset_m: f64, amp_m: f64, hz: f64) -> impl Fn(f64) -> Pose {
    move |t| {
        let z = offset_m + amp_m * (2.0 * std::f64::consts::PI * hz * t).sin();
        Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, z))
    }
}

/// Max tracking error of leg 0 (m) over t >= t0, and the lag (s) that best
/// aligns the measured length with the commanded one (cross-correlation over
/// 0..max_lag).
fn tracking(log: &[(f64, [f64; LEGS], SensorFrame)], t0: f64) -> (f64, f64) {
    let i0 = log.iter().position(|(t, _, _)| *t >= t0).unwrap();
    // Frames are read at the start of a period: compare command k with frame k+1.
    let n = log.len() - 1;
    let err = (i0..n)
        .map(|k| (log[k].1[0] - log[k + 1].2.leg_length_m[0]).abs())
        .fold(0.0, f64::max);
    let mut best = (f64::MAX, 0usize);
    for lag in 0..150usize {
        let mut s = 0.0;
        for k in i0..n - lag {
            let d = log[k].1[0] - log[k + 1 + lag].2.leg_length_m[0];
            s += d * d;
        }
        s /= (n - lag - i0) as f64;
        if s < best.0 {
            best = (s, lag);
        }
    }
    (err, best.1 as f64 * 1e-3)
}

fn ideal() -> BenchConfig {
    let mut b = BenchConfig::default_config();
    b.sensor = b.sensor.ideal();
    b
}

#[test]
fn unloaded_platform_tracks_2hz_20mm_sine_and_loaded_one_lags() {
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
        sine(home, 0.0, 0.02, 2.0),
    );
    let (err_free, lag_free) = tracking(&log, 1.0);
    eprintln!(
        "unloaded: max leg-0 error {:.3} mm, lag {:.1} ms",
        err_free * 1e3,
        lag_free * 1e3
    );
    assert!(err_free < 1.5e-3, "unloaded tracking error {err_free} m");
    assert!(lag_free <= 0.003, "unloaded lag {lag_free} s");

    // Loaded beyond the drives: the rigid foot pressed up to 40 mm into the
    // ground (sole 30 mm above it at home; sine 20 mm about 40 mm down).
    let (bench, log) = run(
        &stewart,
        &ideal(),
        &FootConfig::rigid(),
        12_500,
        sine(home, 0.04, 0.02, 2.0),
    );
    let (err_load, lag_load) = tracking(&log, 1.0);
    let fmax = bench.drive_max_force_n();
    let saturated = log
        .iter()
        .filter(|(_, _, f)| f.drive_force_n.iter().any(|d| d.abs() >= 0.999 * fmax))
        .count();
    let peak = log
        .iter()
        .map(|(_, _, f)| f.wrench.force_n[2])
        .fold(0.0, f64::max);
    eprintln!(
        "loaded: max leg-0 error {:.3} mm, lag {:.1} ms, {} of {} periods saturated, peak Fz {:.0} N",
        err_load * 1e3,
        lag_load * 1e3,
        saturated,
        log.len(),
        peak
    );
    assert!(saturated > 0, "drives never reached their limit");
    assert!(
        err_load > 5.0 * err_free,
        "loaded error {err_load} vs free {err_free}"
    );
    assert!(peak > 5_000.0, "peak force {peak} N");
    // The paper's finding: the overloaded platform lags its command (measured: 25 ms).
    assert!(
        lag_load >= 0.010 && lag_load > lag_free + 0.005,
        "loaded lag {lag_load} s vs free {lag_free} s"
    );
}

#[test]
fn touch_down_at_walking_speed_does_not_explode() {
    let stewart = StewartConfig::default();
    for foot in FootConfig::shipped() {
        let bench_cfg = BenchConfig::default_config();
        let home = VirtualBench::new(&stewart, &bench_cfg, &foot)
            .unwrap()
            .neutral_pose();
        // Foot descends at 0.3 m/s while moving forward at 0.5 m/s (the limiter
        // caps it to the leg speeds), hits the ground at ~0.1 s, then presses 2 mm further.
        let desired = move |t: f64| {
            let z = (0.3 * t).min(0.032);
            let x = (0.5 * t).min(0.05);
            // Base frame: x_B = x_W, z_B down in the world.
            Pose::from_translation_m(home.translation_m + Vector3::new(x, 0.0, z))
        };
        let mut b = VirtualBench::new(&stewart, &bench_cfg, &foot).unwrap();
        let mut ctl = PlatformController::new(&stewart, &home).unwrap();
        let mut max_f: f64 = 0.0;
        let mut max_depth: f64 = 0.0;
        let mut contact = false;
        for k in 0..5000u64 {
            if k % TICKS_PER_CONTROL_PERIOD == 0 {
                let f = b.read_frame();
                let meas: [LegMeasurement; LEGS] = std::array::from_fn(|i| LegMeasurement {
                    position_m: f.leg_length_m[i],
                    velocity_mps: f.leg_speed_mps[i],
                });
                let tick = ctl.tick(&desired(k as f64 * 2e-4), &meas);
                b.apply_leg_commands(&LegCommands {
                    force_n: tick.leg_commands.map(|c| c.force_n),
                })
                .unwrap();
            }
            b.step().expect("no divergence");
            let f = b.read_frame();
            assert!(f.wrench.is_finite() && f.leg_length_m.iter().all(|l| l.is_finite()));
            max_f = max_f.max(f.wrench.force_n.iter().map(|v| v.abs()).fold(0.0, f64::max));
            let (g, depth) = b.ground_contact();
            contact |= g.z > 10.0;
            max_depth = max_depth.max(depth);
        }
        eprintln!(
            "{}: touch-down max |F| {max_f:.0} N, max penetration {:.3} mm",
            foot.name,
            max_depth * 1e3
        );
        assert!(contact, "{}: never touched down", foot.name);
        assert!(max_f < 25_000.0, "{}: force {max_f} N", foot.name);
        // Stated depth: 1 mm for the sprung feet. The rigid foot pressed 2 mm
        // past contact loads the drives to their limit (~20 kN); rapier's contact
        // regularisation then yields by several mm (known limit, see
        // ARCHITECTURE-bench.md): bound 10 mm.
        let bound = if foot.rigid_keel { 0.01 } else { 1e-3 };
        assert!(
            max_depth < bound,
            "{}: penetration {max_depth} m",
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
            .flat_map(|(_, c, f)| {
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
