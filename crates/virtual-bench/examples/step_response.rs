//! Step response of the platform, foot in the air: a 10 mm step of the
//! top-plate pose command at t = 0.2 s (x, y or z of the base frame; `0`: no
//! step) through stewart's `PlatformController`. Prints peak speeds, and the
//! extrema, period, logarithmic decrement and damping ratio of the plate's
//! x and z and of the foot's horizontal velocity relative to the plate origin;
//! optionally writes a CSV trace (commanded = limiter output, plate pose,
//! plate velocity by finite difference of the ground-truth pose, foot
//! interface velocity from rapier, leg lengths, speeds, drive forces).
//!
//! `cargo run --release -p virtual-bench --example step_response -- AXIS [CSV [SUBSTEPS PGS [SECONDS]]]`

use nalgebra::Vector3;
use stewart::{PlatformController, Pose, StewartConfig, LEGS};
use transfer::{Bench, PlatformLoop, SensorFrame, BASE_TICK_S, TICKS_PER_CONTROL_PERIOD};
use virtual_bench::{BenchConfig, FootConfig, VirtualBench};

/// One base tick of the trace.
struct Row {
    t_s: f64,
    /// Plate position minus home (B), m.
    plate_m: Vector3<f64>,
    /// Plate origin velocity (W), m/s.
    plate_mps: Vector3<f64>,
    /// Plate angular velocity (B), rad/s.
    plate_radps: Vector3<f64>,
    /// Foot interface velocity (W), m/s.
    foot_mps: Vector3<f64>,
    frame: SensorFrame,
}

/// Extrema of `s - target` (alternating sign), then period, logarithmic
/// decrement and damping ratio from the 2nd to the 9th.
fn report(name: &str, s: &[(f64, f64)], target: f64, unit: f64, unit_name: &str) {
    let mut ext: Vec<(f64, f64)> = Vec::new();
    for w in s.windows(3) {
        let (a, b, c) = (w[0].1 - target, w[1].1 - target, w[2].1 - target);
        if b.abs() > a.abs() && b.abs() >= c.abs() && b.abs() > 1e-9 {
            match ext.last_mut() {
                Some(e) if e.1.signum() == b.signum() => {
                    if e.1.abs() < b.abs() {
                        *e = (w[1].0, b);
                    }
                }
                _ => ext.push((w[1].0, b)),
            }
        }
    }
    let show: Vec<String> = ext
        .iter()
        .take(12)
        .map(|e| format!("{:.3}s:{:+.3}", e.0, e.1 / unit))
        .collect();
    println!("{name} - target, extrema ({unit_name}): {}", show.join(" "));
    if ext.len() >= 5 {
        let last = ext.len().min(9) - 1;
        let (e1, e2) = (ext[1], ext[last]);
        let n_half = (last - 1) as f64;
        let period = 2.0 * (e2.0 - e1.0) / n_half;
        let delta = 2.0 * (e1.1.abs() / e2.1.abs()).ln() / n_half;
        let zeta = delta / (4.0 * std::f64::consts::PI.powi(2) + delta * delta).sqrt();
        println!(
            "{name}: period {period:.4} s ({:.2} Hz), log decrement {delta:.3}, damping ratio {zeta:.3}",
            1.0 / period
        );
    }
    let (lo, hi) = s
        .iter()
        .fold((f64::MAX, f64::MIN), |a, v| (a.0.min(v.1), a.1.max(v.1)));
    let t_tail = s[0].0 + 0.5;
    let (tlo, thi) = s
        .iter()
        .filter(|v| v.0 >= t_tail)
        .fold((f64::MAX, f64::MIN), |a, v| (a.0.min(v.1), a.1.max(v.1)));
    println!(
        "{name}: range {:.4}..{:.4} {unit_name}, 0.5 s after the step on {:.4}..{:.4} {unit_name}",
        lo / unit,
        hi / unit,
        tlo / unit,
        thi / unit
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let axis = args.get(1).map(String::as_str).unwrap_or("x");
    let csv = args.get(2).filter(|s| *s != "-");
    let stewart = StewartConfig::default();
    let mut cfg = BenchConfig::default_config();
    cfg.sensor = cfg.sensor.ideal();
    if let Some(n) = args.get(3) {
        cfg.physics.substeps = n.parse().unwrap();
    }
    if let Some(n) = args.get(4) {
        cfg.physics.pgs_iterations = n.parse().unwrap();
    }
    let duration_s: f64 = args.get(5).map(|s| s.parse().unwrap()).unwrap_or(1.5);
    let bench = VirtualBench::new(&stewart, &cfg, &FootConfig::c_walk()).unwrap();
    let home = bench.neutral_pose();
    let ctl = PlatformController::new(&stewart, &home).unwrap();
    let step = match axis {
        "x" => Vector3::new(0.01, 0.0, 0.0),
        "y" => Vector3::new(0.0, 0.01, 0.0),
        "z" => Vector3::new(0.0, 0.0, -0.01),
        _ => Vector3::zeros(),
    };
    let t_step = 0.2;
    let t_wb = bench.world_from_base();
    let mut out = String::from("t,cx,cz,px,py,pz,rx,ry,rz,vpx,vpy,vpz,wx,wy,wz,vfx,vfy,vfz");
    for name in ["l", "s", "f"] {
        for i in 0..LEGS {
            out.push_str(&format!(",{name}{i}"));
        }
    }
    out.push('\n');
    let mut prev = bench.plate_pose();
    let mut cmd = home;
    let mut rows = Vec::new();
    let mut platform = PlatformLoop::new(bench, ctl, TICKS_PER_CONTROL_PERIOD);
    for _ in 0..(duration_s / BASE_TICK_S) as u64 {
        let t = platform.tick() as f64 * BASE_TICK_S;
        let d = if t >= t_step { step } else { Vector3::zeros() };
        let desired = Pose::from_translation_m(home.translation_m + d);
        if let Some(tick) = platform.step(|| desired).unwrap() {
            cmd = tick.limited.pose;
        }
        let bench = platform.bench();
        let p = bench.plate_pose();
        let v_b = (p.translation_m - prev.translation_m) / BASE_TICK_S;
        let w = (p.rotation * prev.rotation.inverse()).scaled_axis() / BASE_TICK_S;
        prev = p;
        let row = Row {
            t_s: platform.tick() as f64 * BASE_TICK_S,
            plate_m: p.translation_m - home.translation_m,
            plate_mps: t_wb.rotation * v_b,
            plate_radps: w,
            foot_mps: bench.foot_interface_velocity_mps(),
            frame: bench.read_frame(),
        };
        let r = p.rotation.scaled_axis();
        let c = cmd.translation_m - home.translation_m;
        out.push_str(&format!("{:.4},{:.7},{:.7}", row.t_s, c.x, c.z));
        for v in [row.plate_m, r] {
            out.push_str(&format!(",{:.7},{:.7},{:.7}", v.x, v.y, v.z));
        }
        for v in [row.plate_mps, row.plate_radps, row.foot_mps] {
            out.push_str(&format!(",{:.5},{:.5},{:.5}", v.x, v.y, v.z));
        }
        for v in row.frame.leg_length_m {
            out.push_str(&format!(",{v:.7}"));
        }
        for v in row.frame.leg_speed_mps {
            out.push_str(&format!(",{v:.5}"));
        }
        for v in row.frame.drive_force_n {
            out.push_str(&format!(",{v:.2}"));
        }
        out.push('\n');
        rows.push(row);
    }
    if let Some(path) = csv {
        std::fs::write(path, out).unwrap();
    }
    let after: Vec<&Row> = rows.iter().filter(|r| r.t_s >= t_step).collect();
    let peak = |f: &dyn Fn(&Row) -> f64| after.iter().map(|r| f(r).abs()).fold(0.0, f64::max);
    println!(
        "step {axis}: peak plate |v_h| {:.3} m/s, peak foot |v_h| {:.3} m/s, peak foot - plate |v_h| {:.3} m/s, peak plate |w| {:.3} rad/s, peak leg speed {:.3} m/s, peak |drive force| {:.0} N",
        peak(&|r| r.plate_mps.x.hypot(r.plate_mps.y)),
        peak(&|r| r.foot_mps.x.hypot(r.foot_mps.y)),
        peak(&|r| (r.foot_mps.x - r.plate_mps.x).hypot(r.foot_mps.y - r.plate_mps.y)),
        peak(&|r| r.plate_radps.norm()),
        peak(&|r| r.frame.leg_speed_mps.iter().fold(0.0, |a, v| a.max(v.abs()))),
        peak(&|r| r.frame.drive_force_n.iter().fold(0.0, |a, v| a.max(v.abs()))),
    );
    let xs: Vec<(f64, f64)> = after.iter().map(|r| (r.t_s, r.plate_m.x)).collect();
    let zs: Vec<(f64, f64)> = after.iter().map(|r| (r.t_s, r.plate_m.z)).collect();
    let rel: Vec<(f64, f64)> = after
        .iter()
        .map(|r| (r.t_s, r.foot_mps.x - r.plate_mps.x))
        .collect();
    report("plate x_B", &xs, step.x, 1e-3, "mm");
    report("plate z_B", &zs, step.z, 1e-3, "mm");
    report("foot - plate v_x", &rel, 0.0, 1.0, "m/s");
}
