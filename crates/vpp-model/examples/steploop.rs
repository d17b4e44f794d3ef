//! Steps a model 20 M times (for profiling one step: `perf record`).
//! `steploop` for the VPP model, `steploop amputee` for the amputee twin.
use vpp_model::{default_config, AnalyticFoot, InterfaceWrench, Model, ModelKind};
fn main() {
    let c = default_config();
    let amputee = std::env::args().nth(1).as_deref() == Some("amputee");
    let kind = if amputee {
        ModelKind::Amputee
    } else {
        ModelKind::Vpp
    };
    let foot = AnalyticFoot::from_config(&c);
    let m0 = Model::new(&c, kind).unwrap();
    let mut acc = 0.0;
    for _ in 0..20_000 {
        let mut m = m0.clone();
        for _ in 0..1000 {
            let w = if amputee {
                foot.wrench(&m.interface_command())
            } else {
                InterfaceWrench::default()
            };
            let (s, _) = m.step(&w).unwrap();
            acc += std::hint::black_box(s).com_m[0];
        }
    }
    println!("{acc}");
}
