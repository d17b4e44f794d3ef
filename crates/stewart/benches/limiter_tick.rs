//! The limiter's cost per tick with either QP solver, side by side in one run
//! (`cargo bench -p stewart --bench limiter_tick`): clarabel alone (the solver of record, the
//! cost before the active-set step) against the active-set step first (the default), on
//! - `noisy`: a target on a slow loop with 2e-5 m of white noise per tick (the interface mass's
//!   response to the sensor noise in stance, which makes the limiter solve on almost every tick);
//! - `far`: a target 8 cm away, switched every 200 ticks (every tick limited, re-linearised).
//!
//! Both limiters see the same inputs; `tests/limiter_solvers.rs` holds their commands equal.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{UnitQuaternion, Vector3};
use stewart::{Geometry, Pose, QpSolver, StewartConfig, WorkspaceLimiter};

const DT: f64 = 1e-3;

/// Tick `k`'s target of the `noisy` case: a slow loop plus a deterministic pseudo-random
/// noise of about 2e-5 m (and 2e-4 rad).
fn noisy(home: &Pose, k: u64) -> Pose {
    let t = k as f64 * DT;
    let w = 2.0 * std::f64::consts::PI * 0.7;
    // splitmix64: noise without a random-number crate in the loop
    let mut state = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut noise = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        2e-5 * ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.46
    };
    let p = Vector3::new(
        0.02 * (w * t).sin() + noise(),
        0.01 * (1.3 * w * t).cos() + noise(),
        0.02 * (0.8 * w * t).sin() + noise(),
    );
    let r = UnitQuaternion::from_euler_angles(
        0.02 * (w * t).cos() + 10.0 * noise(),
        0.05 * (w * t).sin() + 10.0 * noise(),
        10.0 * noise(),
    );
    Pose::new(home.translation_m + p, r)
}

fn bench(c: &mut Criterion) {
    let mut config = StewartConfig::default();
    let geometry = Geometry::new(&config.geometry, &config.legs).unwrap();
    let home = geometry.neutral_pose();
    let far_up = Pose::from_translation_m(home.translation_m + Vector3::new(0.02, 0.0, 0.08));
    let far_down = Pose::from_translation_m(home.translation_m + Vector3::new(-0.02, 0.0, -0.08));
    let mut group = c.benchmark_group("limiter_tick");
    for case in ["noisy", "far"] {
        for qp_solver in [QpSolver::Clarabel, QpSolver::ActiveSetFirst] {
            config.limiter.qp_solver = qp_solver;
            let mut limiter = WorkspaceLimiter::new(&geometry, &config.limiter, DT, &home).unwrap();
            let mut k = 0u64;
            let id = BenchmarkId::new(case, format!("{qp_solver:?}"));
            group.bench_function(id, |b| {
                b.iter(|| {
                    k += 1;
                    let target = match case {
                        "noisy" => noisy(&home, k),
                        _ if (k / 200) % 2 == 0 => far_up,
                        _ => far_down,
                    };
                    let out = limiter.limit(black_box(&target));
                    assert!(!out.is_held());
                    out
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
