//! Steps the VPP model 20 M times (for profiling one step: `perf record`).
use vpp_model::{default_config, InterfaceWrench, Model, ModelKind};
fn main() {
    let c = default_config();
    let m0 = Model::new(&c, ModelKind::Vpp).unwrap();
    let mut acc = 0.0;
    for _ in 0..20_000 {
        let mut m = m0.clone();
        for _ in 0..1000 {
            let (s, _) = m.step(&InterfaceWrench::default()).unwrap();
            acc += std::hint::black_box(s).com_m[0];
        }
    }
    println!("{acc}");
}
