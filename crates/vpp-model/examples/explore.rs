use vpp_model::{sim, ModelConfig, ModelKind};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = if args.get(1).map(|s| s.as_str()) == Some("amp") {
        ModelKind::Amputee
    } else {
        ModelKind::Vpp
    };
    let mut c = if args.get(2).map(|s| s.as_str()) == Some("t1") {
        ModelConfig::insam2021_table1()
    } else {
        vpp_model::default_config()
    };
    for kv in args.iter().skip(3) {
        let (k, v) = kv.split_once('=').unwrap();
        let v: f64 = v.parse().unwrap();
        match k {
            "ku" => c.amputated_leg.upper_stiffness_n_per_m = v,
            "du" => c.amputated_leg.upper_damping_n_s_per_m = v,
            "kf" => c.analytic_foot.stiffness_n_per_m = v,
            "df" => c.analytic_foot.damping_n_s_per_m = v,
            "cop" => {
                c.cop_shift.in_vpp_model = v > 0.5;
                c.cop_shift.in_amputee_model = v > 0.5
            }
            "lh" => c.cop_shift.heel_length_m = v,
            "lff" => c.cop_shift.forefoot_length_m = v,
            "ato" => c.cop_shift.takeoff_angle_deg = v,
            "mifp" => c.amputated_leg.interface_mass_kg = v,
            _ => panic!("key {k}"),
        }
    }
    let mut samples = Vec::new();
    let out = sim::run(&c, kind, sim::StopRule::Steps(60), 2_000_000, |s, _| {
        samples.push(*s)
    })
    .unwrap();
    println!(
        "fell={} diverged={:?} steps={} ticks={} t={:.3} cycles={}",
        out.fell,
        out.diverged,
        out.steps,
        out.ticks,
        out.ticks as f64 * 2e-4,
        out.gait_cycles.len()
    );
    for e in out.events.iter().take(12) {
        println!("  {:.4} {:?} {:?}", e.tick as f64 * 2e-4, e.leg, e.kind);
    }
    if let Some(gc) = out.gait_cycles.first() {
        let m = vpp_model::metrics::gait_metrics(
            &samples,
            gc.start_tick,
            gc.end_tick,
            c.body.mass_kg * c.body.gravity_mps2,
        );
        println!("{:#?}", m);
    }
    let last = samples.last().unwrap();
    println!(
        "last: x={:.3} y={:.3} vx={:.3} phi={:.3}",
        last.com_m[0], last.com_m[1], last.com_velocity_mps[0], last.pitch_rad
    );
}
