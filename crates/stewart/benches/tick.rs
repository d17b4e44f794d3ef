//! Full 1 kHz control tick (limiter QP + six leg controllers),
//! `cargo bench -p stewart --bench tick`. For percentiles run
//! `cargo run --release -p stewart --example tick_percentiles`.

#![allow(clippy::needless_range_loop)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use stewart::{Geometry, LegMeasurement, PlatformController, Pose, StewartConfig};

fn bench(c: &mut Criterion) {
    let cfg = StewartConfig::default();
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let home = g.neutral_pose();
    let measured = g.leg_lengths_m(&home).map(|l| LegMeasurement {
        position_m: l,
        velocity_mps: 0.0,
    });

    // desired pose far away: every tick needs the QP (usually twice: re-linearised)
    let far_up = Pose::from_translation_m(home.translation_m + Vector3::new(0.02, 0.0, 0.08));
    let far_down = Pose::from_translation_m(home.translation_m + Vector3::new(-0.02, 0.0, -0.08));
    let mut ctl = PlatformController::new(&cfg, &home).unwrap();
    let mut k = 0u64;
    c.bench_function("tick_qp_limited", |b| {
        b.iter(|| {
            k += 1;
            // alternate the target every 200 ticks so the platform keeps moving
            let target = if (k / 200) % 2 == 0 {
                &far_up
            } else {
                &far_down
            };
            let t = ctl.tick(black_box(target), black_box(&measured));
            assert!(!t.limited.is_held());
            t
        })
    });

    // desired pose reachable within one tick: passes unchanged, no solve
    let mut ctl = PlatformController::new(&cfg, &home).unwrap();
    let near = Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, 1e-6));
    c.bench_function("tick_pass_through", |b| {
        b.iter(|| ctl.tick(black_box(&near), black_box(&measured)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
