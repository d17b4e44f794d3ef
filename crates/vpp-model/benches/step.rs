//! One model step (goal: < 100 ns on one core), through `Model::step_into` (the copy-free path a
//! HiL loop uses). Each iteration runs a batch of 1000 steps from the initial state, so the
//! figure is per step, walking; `Throughput::Elements` reports steps/s.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use std::hint::black_box;
use vpp_model::{default_config, AnalyticFoot, InterfaceWrench, Model, ModelKind, Sample};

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
                let mut s = Sample::default();
                for _ in 0..BATCH {
                    black_box(
                        m.step_into(black_box(&InterfaceWrench::default()), &mut s)
                            .unwrap(),
                    );
                    black_box(&s);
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
                let mut s = Sample::default();
                for _ in 0..BATCH {
                    let w = foot.wrench(&m.interface_command());
                    black_box(m.step_into(black_box(&w), &mut s).unwrap());
                    black_box(&s);
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
