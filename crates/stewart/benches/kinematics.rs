//! IK and FK benchmarks (`cargo bench -p stewart --bench kinematics`).

#![allow(clippy::needless_range_loop)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{UnitQuaternion, Vector3};
use stewart::kinematics::{condition_number, singular_condition_number, MAX_CONDITION_NUMBER};
use stewart::{FkSettings, Geometry, Pose, StewartConfig};

fn bench(c: &mut Criterion) {
    let cfg = StewartConfig::default();
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let pose = Pose::new(
        Vector3::new(0.03, -0.02, g.neutral_height_m + 0.04),
        UnitQuaternion::from_euler_angles(0.1, -0.05, 0.2),
    );
    c.bench_function("ik_lengths_only", |b| {
        b.iter(|| g.leg_lengths_m(black_box(&pose)))
    });
    c.bench_function("ik_with_jacobian", |b| {
        b.iter(|| g.inverse_kinematics(black_box(&pose)).unwrap())
    });
    let l = g.leg_lengths_m(&pose);
    let settings = FkSettings::default();
    let home = g.neutral_pose();
    c.bench_function("fk_from_neutral", |b| {
        b.iter(|| {
            g.forward_kinematics(black_box(&l), &home, &settings)
                .unwrap()
        })
    });
    // typical 1 kHz use: the guess is last tick's pose (~0.5 mm away)
    let near = pose.retract(&nalgebra::Vector6::new(3e-4, -2e-4, 2e-4, 5e-4, 0.0, -3e-4));
    c.bench_function("fk_from_last_pose", |b| {
        b.iter(|| {
            g.forward_kinematics(black_box(&l), &near, &settings)
                .unwrap()
        })
    });
    // The singularity test of every converged FK and every statics solve, side by side: the
    // SVD's condition number (before) against the bound-first test (after), at this pose.
    let jacobian = g.inverse_kinematics(&pose).unwrap().jacobian;
    let mut group = c.benchmark_group("singularity_test");
    group.bench_function("svd_condition_number", |b| {
        b.iter(|| condition_number(black_box(&jacobian)) < MAX_CONDITION_NUMBER)
    });
    group.bench_function("bound_first", |b| {
        b.iter(|| singular_condition_number(black_box(&jacobian)).is_none())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
