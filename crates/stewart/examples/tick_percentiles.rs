//! Measures the full 1 kHz control tick (QP limiter + six leg controllers) over a
//! demanding trajectory and prints percentiles. Wall-clock time is only measured
//! here, never used in results.
//!
//! `cargo run --release -p stewart --example tick_percentiles [ticks]`

#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use stewart::{Geometry, LegMeasurement, LimiterStatus, PlatformController, Pose, StewartConfig};

fn main() {
    let ticks: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let cfg = StewartConfig::default();
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let home = g.neutral_pose();
    let mut ctl = PlatformController::new(&cfg, &home).unwrap();
    let dt = cfg.controller.sample_time_s;
    let mut durations_ns = Vec::with_capacity(ticks);
    let (mut unchanged, mut limited, mut relin, mut held) = (0usize, 0usize, 0usize, 0usize);
    for k in 0..ticks {
        let t = k as f64 * dt;
        // a stance-like motion at 1.5 Hz that asks for more than the legs allow
        // (0.12 m vertical, 0.06 m fore-aft, 20 deg pitch amplitude)
        let w = 2.0 * std::f64::consts::PI * 1.5;
        let desired = Pose::new(
            home.translation_m
                + Vector3::new(0.06 * (w * t).sin(), 0.0, 0.12 * (w * t).cos() - 0.06),
            UnitQuaternion::from_euler_angles(0.0, 0.35 * (w * t).sin(), 0.0),
        );
        // measured = the commanded legs (an ideal bench)
        let last = ctl.limiter_mut().last_output().leg_lengths_m;
        let speeds = ctl.limiter_mut().last_output().leg_speeds_mps;
        let measured: [LegMeasurement; 6] = std::array::from_fn(|i| LegMeasurement {
            position_m: last[i],
            velocity_mps: speeds[i],
        });
        let start = Instant::now();
        let out = ctl.tick(&desired, &measured);
        durations_ns.push(start.elapsed().as_nanos() as u64);
        match out.limited.status {
            LimiterStatus::Unchanged => unchanged += 1,
            LimiterStatus::Limited { relinearised, .. } => {
                limited += 1;
                relin += relinearised as usize;
            }
            LimiterStatus::Held(r) => {
                held += 1;
                eprintln!("tick {k}: held ({r:?})");
            }
        }
    }
    durations_ns.sort_unstable();
    let pct = |p: f64| durations_ns[((durations_ns.len() - 1) as f64 * p) as usize] as f64 / 1e3;
    println!("ticks: {ticks} (unchanged {unchanged}, QP-limited {limited} of which re-linearised {relin}, held {held})");
    println!(
        "tick time: p50 {:.1} us, p90 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
        pct(0.5),
        pct(0.9),
        pct(0.99),
        pct(0.999),
        pct(1.0)
    );
}
