//! A demanding but finite motion (the `tick_percentiles` trajectory: a stance-like 1.5 Hz
//! motion asking for more than the legs allow, so every tick goes through the QP) never makes
//! the limiter hold: every tick is solved, limited and feasible.

use nalgebra::{UnitQuaternion, Vector3};
use stewart::{Geometry, LegMeasurement, LimiterStatus, PlatformController, Pose, StewartConfig};

#[test]
fn demanding_motion_is_limited_without_holds() {
    let cfg = StewartConfig::default();
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let home = g.neutral_pose();
    let mut ctl = PlatformController::new(&cfg, &home).unwrap();
    let dt = cfg.controller.sample_time_s;
    let w = 2.0 * std::f64::consts::PI * 1.5;
    let (mut limited, mut held) = (0usize, Vec::new());
    for k in 0..20_000usize {
        let t = k as f64 * dt;
        let desired = Pose::new(
            home.translation_m
                + Vector3::new(0.06 * (w * t).sin(), 0.0, 0.12 * (w * t).cos() - 0.06),
            UnitQuaternion::from_euler_angles(0.0, 0.35 * (w * t).sin(), 0.0),
        );
        let last = ctl.limiter().last_output();
        let measured: [LegMeasurement; 6] = std::array::from_fn(|i| LegMeasurement {
            position_m: last.leg_lengths_m[i],
            velocity_mps: last.leg_speeds_mps[i],
        });
        let out = ctl.tick(&desired, &measured);
        assert!(out.limited.is_feasible(), "tick {k}: infeasible output");
        match out.limited.status {
            LimiterStatus::Limited { .. } => limited += 1,
            LimiterStatus::Held(r) => held.push((k, r)),
            LimiterStatus::Unchanged => {}
        }
    }
    assert!(
        limited > 19_000,
        "only {limited} limited ticks: the motion is not demanding"
    );
    assert!(
        held.is_empty(),
        "{} holds, first {:?}",
        held.len(),
        held.first()
    );
}
