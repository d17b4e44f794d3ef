//! One model step (goal: < 100 ns on one core). Each iteration runs a batch of 1000 steps from
//! the initial state, so the figure is per step, walking; `Throughput::Elements` reports steps/s.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use std::hint::black_box;
use vpp_model::{default_config, AnalyticFoot, InterfaceWrench, Model, ModelKind};

const BATCH: u64 = 1000;

fn bench_step(c: &mut Criterion) {
    let config = default_config();
    let mut g = c.benchmark_group("model_step");
    g.throughput(Throughput::Elements(BATCH));
    let vpp = Model::new(&config, ModelKind::Vpp).unwrap();
    g.bench_function("vpp", |b| {
        b.iter_batched_ref(
            || vpp.clone(),
            |m| {
                for _ in 0..BATCH {
                    black_box(m.step(black_box(&InterfaceWrench::default())).unwrap());
                }
            },
            BatchSize::SmallInput,
        )
    });
    let amp = Model::new(&config, ModelKind::Amputee).unwrap();
    let foot = AnalyticFoot::from_config(&config);
    g.bench_function("amputee_with_analytic_foot", |b| {
        b.iter_batched_ref(
            || amp.clone(),
            |m| {
                for _ in 0..BATCH {
                    let w = foot.wrench(&m.interface_command());
                    black_box(m.step(black_box(&w)).unwrap());
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
