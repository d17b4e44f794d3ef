//! One bench tick (0.2 ms of simulated time) and the real-time factor of the
//! virtual bench alone (no controller), foot in contact, noise on, in both
//! fidelities (`physics.fidelity = "full"` and `"lean"`) side by side; at the
//! end the lean / full ratio from interleaved blocks of ticks (so that a load
//! change on the machine hits both alike).
//!
//! The legs push with a constant 60 N each (no controller), so the plate
//! slowly tilts and creeps (~12 mm/s once the foot rolls onto its toe); every
//! timed block therefore starts from a fresh bench after 0.1 s of settling and
//! runs at most 0.4 s of simulated time, foot in contact throughout. (Before,
//! one bench ran through the whole measurement, tens of simulated seconds,
//! its foot walking off toward the plate's edge.)

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use transfer::{Bench, LegCommands};
use virtual_bench::{BenchConfig, Fidelity, FootConfig, VirtualBench};

/// The bench in `fidelity`, foot touching the ground, legs pushing it lightly
/// down (60 N each: the plate's weight and a light press), after 0.1 s.
fn pressed_bench(fidelity: Fidelity) -> VirtualBench {
    let stewart = stewart::StewartConfig::default();
    let mut cfg = BenchConfig::default_config();
    cfg.mount.home_sole_clearance_m = 0.0; // foot touching the ground
    cfg.physics.fidelity = fidelity;
    let mut bench = VirtualBench::new(&stewart, &cfg, &FootConfig::c_walk()).unwrap();
    let cmd = LegCommands { force_n: [60.0; 6] };
    bench.apply_leg_commands(&cmd).unwrap();
    for _ in 0..500 {
        bench.step().unwrap();
    }
    bench
}

const FIDELITIES: [(Fidelity, &str); 2] = [(Fidelity::Full, "full"), (Fidelity::Lean, "lean")];

/// Times `ticks` bench ticks in blocks of at most `block` from fresh benches
/// (building and settling are not timed).
fn timed_ticks(fidelity: Fidelity, ticks: u64, block: u64) -> Duration {
    let mut total = Duration::ZERO;
    let mut left = ticks;
    while left > 0 {
        let n = left.min(block);
        let mut bench = pressed_bench(fidelity);
        let t0 = Instant::now();
        for _ in 0..n {
            bench.step().unwrap();
            black_box(bench.read_frame());
        }
        total += t0.elapsed();
        left -= n;
    }
    total
}

fn bench_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("virtual_bench_one_tick_0.2ms");
    for (fidelity, name) in FIDELITIES {
        g.bench_function(name, |b| b.iter_custom(|n| timed_ticks(fidelity, n, 2000)));
    }
    g.finish();
    // Real-time factor: 1 s of simulated time = 5000 ticks; RTF = 1 s / measured time.
    let mut g = c.benchmark_group("real_time_factor_one_simulated_second_5000_ticks");
    g.sample_size(10);
    for (fidelity, name) in FIDELITIES {
        g.bench_function(name, |b| {
            b.iter_custom(|n| timed_ticks(fidelity, 5000 * n, 2000))
        });
    }
    g.finish();
    ratio();
}

/// Lean / full time per tick: 40 interleaved blocks of 1000 ticks each
/// (0.2 s simulated, fresh benches), medians per fidelity.
fn ratio() {
    let mut per_tick_us: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for _ in 0..40 {
        for ((fidelity, _), times) in FIDELITIES.iter().zip(per_tick_us.iter_mut()) {
            times.push(duration_us(timed_ticks(*fidelity, 1000, 1000)) / 1000.0);
        }
    }
    let [full, lean] = per_tick_us.map(|mut v| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    });
    println!(
        "one tick, median of 40 interleaved blocks of 1000 ticks: full {full:.2} us \
         ({:.1}x real time), lean {lean:.2} us ({:.1}x real time); lean / full = {:.3} \
         (full is {:.2}x slower)",
        200.0 / full,
        200.0 / lean,
        lean / full,
        full / lean
    );
}

fn duration_us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

criterion_group!(benches, bench_tick);
criterion_main!(benches);
