//! One bench tick (0.2 ms of simulated time) and the real-time factor of the
//! virtual bench alone (no controller), foot in contact, noise on.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use transfer::{Bench, LegCommands};
use virtual_bench::{BenchConfig, FootConfig, VirtualBench};

fn bench_tick(c: &mut Criterion) {
    let stewart = stewart::StewartConfig::default();
    let mut cfg = BenchConfig::default_config();
    cfg.mount.home_sole_clearance_m = 0.0; // foot touching the ground
    let mut bench = VirtualBench::new(&stewart, &cfg, &FootConfig::c_walk()).unwrap();
    // Hold the platform roughly against gravity and a light press.
    let cmd = LegCommands { force_n: [60.0; 6] };
    bench.apply_leg_commands(&cmd).unwrap();
    for _ in 0..500 {
        bench.step().unwrap();
    }
    c.bench_function("virtual_bench_one_tick_0.2ms", |b| {
        b.iter(|| {
            bench.step().unwrap();
            black_box(bench.read_frame())
        })
    });
    // Real-time factor: 1 s of simulated time = 5000 ticks; RTF = 1 s / measured time.
    let mut bench = VirtualBench::new(&stewart, &cfg, &FootConfig::c_walk()).unwrap();
    bench.apply_leg_commands(&cmd).unwrap();
    let mut g = c.benchmark_group("real_time_factor");
    g.sample_size(10);
    g.bench_function("one_simulated_second_5000_ticks", |b| {
        b.iter(|| {
            for _ in 0..5000 {
                bench.step().unwrap();
            }
            black_box(bench.read_frame())
        })
    });
    g.finish();
}

criterion_group!(benches, bench_tick);
criterion_main!(benches);
