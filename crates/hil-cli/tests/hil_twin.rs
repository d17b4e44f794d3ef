//! HiL equals the twin on an ideal bench: with an ideal sensor (no noise, bias, quantisation or
//! band limit), fast drives (20 kN, no back-EMF limit) and a virtual foot whose axial stiffness
//! equals the analytic foot's (60 kN/m at the heel and at the toe, undamped), the HiL stride
//! reproduces the numerical twin's: every gait event within 5 ms, the gait cycle within 2 %.
//! This checks the coupling (frames, roll-over mapping, force adaptation, force correction,
//! contact detection), not only the bench.

use hil_run::config::SimConfig;
use hil_run::run::run_hil;
use hil_run::run_config::RunConfig;
use hil_run::sim::simulate;
use transfer::ForceCorrection;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

fn ideal_bench_config() -> RunConfig {
    let mut c = RunConfig::load(None).unwrap();
    c.bench.sensor = c.bench.sensor.ideal();
    c.bench.drives.no_load_speed_mps = None;
    c.bench.drives.max_force_n = Some(20_000.0);
    let k = c.model.analytic_foot.stiffness_n_per_m;
    assert_eq!(c.model.analytic_foot.damping_n_s_per_m, 0.0);
    let f = &mut c.foot;
    f.name = "twin-axial".into();
    // Long heel and toe levers: a single contact carries the load for most of the stance.
    f.heel_length_m = 0.1;
    f.forefoot_length_m = 0.1;
    f.heel_stiffness_n_per_m = Some(k);
    f.forefoot_stiffness_n_per_m = Some(k);
    f.heel_damping_n_s_per_m = Some(5.0);
    f.forefoot_damping_n_s_per_m = Some(5.0);
    f.validate().unwrap();
    c.transfer.force_correction = ForceCorrection::TrackingError {
        stiffness_n_per_m: Some(k),
    };
    c
}

#[test]
fn hil_on_an_ideal_bench_reproduces_the_twin() {
    let config = ideal_bench_config();
    let hil = run_hil(&config, StopRule::Strides(1), |_| {}).unwrap();
    assert!(!hil.safety_stop(), "{:?}", hil.hil.supervisor);
    let twin = simulate(
        &SimConfig {
            model: config.model.clone(),
        },
        ModelKind::Amputee,
        StopRule::Strides(1),
        None,
    )
    .unwrap();
    let (h, t) = (&hil.sim.outcome, &twin.outcome);
    let dt = t.time_step_s;
    let gc = |o: &vpp_model::sim::RunOutcome| {
        let c = o.gait_cycles[0];
        (c.end_tick - c.start_tick) as f64 * dt
    };
    let in_cycle = |o: &vpp_model::sim::RunOutcome| {
        let end = o.gait_cycles[0].end_tick;
        o.events
            .iter()
            .filter(|e| e.tick <= end)
            .copied()
            .collect::<Vec<_>>()
    };
    let (he, te) = (in_cycle(h), in_cycle(t));
    assert_eq!(he.len(), te.len(), "HiL events {he:?}\ntwin events {te:?}");
    let mut worst_ms = 0.0f64;
    for (a, b) in he.iter().zip(&te) {
        assert_eq!((a.leg, a.kind), (b.leg, b.kind), "{he:?} vs {te:?}");
        let shift_ms = (a.tick as f64 - b.tick as f64).abs() * dt * 1e3;
        worst_ms = worst_ms.max(shift_ms);
        assert!(
            shift_ms <= 5.0,
            "{:?} {:?} shifted by {shift_ms} ms",
            a.leg,
            a.kind
        );
    }
    let rel = (gc(h) - gc(t)).abs() / gc(t);
    eprintln!(
        "ideal bench vs twin: worst event shift {worst_ms:.1} ms, gait cycle {:.4} vs {:.4} s ({:.2} %)",
        gc(h),
        gc(t),
        100.0 * rel
    );
    assert!(rel <= 0.02, "gait cycle {} vs {}", gc(h), gc(t));
}

/// The same bench without the force correction does not reproduce the twin: the correction is
/// what takes the platform's lag out of the loop.
#[test]
fn without_the_force_correction_the_ideal_bench_departs_from_the_twin() {
    let mut config = ideal_bench_config();
    config.transfer.force_correction = ForceCorrection::None;
    let hil = run_hil(&config, StopRule::Strides(1), |_| {}).unwrap();
    let m = hil.sim.metrics.as_ref();
    let clean = m.is_ok_and(|m| m.grf_right_y_m_shape && m.grf_right_y_peaks_bw.len() == 2);
    assert!(
        hil.safety_stop() || !clean,
        "without correction: {:?}",
        m.map(|m| m.grf_right_y_peaks_bw.clone())
    );
}
