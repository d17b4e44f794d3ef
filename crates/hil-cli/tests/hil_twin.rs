//! HiL equals the twin on an ideal bench: with an ideal sensor (no noise, bias, quantisation or
//! band limit), fast drives (20 kN, no back-EMF limit) and a virtual foot whose axial stiffness
//! equals the analytic foot's (60 kN/m at the heel and at the toe, undamped), the HiL stride
//! reproduces the numerical twin's: every gait event within 5 ms, the gait cycle within 2 %.
//! This checks the coupling (frames, roll-over mapping, force adaptation, force correction,
//! contact detection), not only the bench. With the twin's own foot on the bench
//! (`configs/feet/twin-axial.toml`) the HiL walks ten strides with the twin.

use hil_run::config::SimConfig;
use hil_run::run::run_hil;
use hil_run::run_config::RunConfig;
use hil_run::sim::simulate;
use transfer::{ForceCorrection, TrackingErrorMeasure};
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
        error: TrackingErrorMeasure::AlongPylon,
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

/// The ideal bench on the fast platform of `run-walk.toml` with the twin's own foot
/// (`configs/feet/twin-axial.toml`: an axial spring to a frictionless sole point, the analytic
/// foot's law) at the model's interface height, the landing settings off (minimum stance,
/// landed anchor, clearance) and the contact thresholds low for the noiseless sensor.
fn twin_foot_bench_config() -> RunConfig {
    let p = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"));
    let mut c = RunConfig::load(Some(&p.join("run-walk.toml"))).unwrap();
    let ideal = ideal_bench_config();
    c.bench.sensor = ideal.bench.sensor;
    c.bench.drives = ideal.bench.drives;
    c.transfer.contact.min_stance_time_s = 0.0;
    c.transfer.contact.on_threshold_n = 3.0;
    c.transfer.contact.off_threshold_n = 1.0;
    c.transfer.contact.debounce_ticks = 1;
    c.transfer.touchdown_anchor = transfer::TouchdownAnchor::Model;
    c.transfer.anchor_blend_time_s = 0.0;
    c.transfer.swing.clearance_m = 0.0;
    c.foot = virtual_bench::FootConfig::twin_axial();
    c.transfer.rollover = transfer::Rollover::ModelHeight;
    c.transfer.force_correction = ForceCorrection::TrackingError {
        stiffness_n_per_m: None,
        error: TrackingErrorMeasure::Compression,
    };
    c
}

/// Per gait cycle (left midstance to left midstance), the largest shift of an event timed from
/// the cycle's start, ms, and the cycle's relative difference, HiL against twin; `None` for a
/// cycle whose events differ in number, leg or kind.
fn cycle_shifts(
    h: &vpp_model::sim::RunOutcome,
    t: &vpp_model::sim::RunOutcome,
) -> Vec<Option<(f64, f64)>> {
    let dt_ms = t.time_step_s * 1e3;
    let events = |o: &vpp_model::sim::RunOutcome, c: &vpp_model::sim::GaitCycle| {
        o.events
            .iter()
            .filter(|e| e.tick >= c.start_tick && e.tick < c.end_tick)
            .map(|e| (e.leg, e.kind, e.tick - c.start_tick))
            .collect::<Vec<_>>()
    };
    h.gait_cycles
        .iter()
        .zip(&t.gait_cycles)
        .map(|(a, b)| {
            let (x, y) = (events(h, a), events(t, b));
            let same =
                x.len() == y.len() && x.iter().zip(&y).all(|(p, q)| (p.0, p.1) == (q.0, q.1));
            let worst_ms = x
                .iter()
                .zip(&y)
                .map(|(p, q)| (p.2 as f64 - q.2 as f64).abs() * dt_ms)
                .fold(0.0, f64::max);
            let rel = (a.end_tick - a.start_tick) as f64 / (b.end_tick - b.start_tick) as f64 - 1.0;
            same.then_some((worst_ms, rel))
        })
        .collect()
}

/// The twin's own foot on the ideal bench walks ten strides with the twin: every event within
/// 5 ms of the twin's, every gait cycle within 2 %; the same timed from each cycle's left
/// midstance. What makes it: the force correction measuring the tracking error as the foot's
/// compression, through the force's filter (`error = "compression"`: it counts the pitch's lag
/// and the filter's); with the error along the pylon the same bench falls in its seventh
/// stride, which the tolerance catches.
#[test]
fn the_twin_s_own_foot_on_the_ideal_bench_walks_ten_strides_with_the_twin() {
    let config = twin_foot_bench_config();
    let twin = simulate(
        &SimConfig {
            model: config.model.clone(),
        },
        ModelKind::Amputee,
        StopRule::Strides(10),
        None,
    )
    .unwrap();
    assert_eq!(twin.outcome.gait_cycles.len(), 10);
    // The largest shift of an event, ms (infinite where the events differ), and per cycle.
    let run = |config: &RunConfig| {
        let r = run_hil(config, StopRule::Strides(10), |_| {}).unwrap();
        assert!(!r.safety_stop(), "{:?}", r.hil.supervisor);
        let (h, t) = (&r.sim.outcome, &twin.outcome);
        let same = h.events.len() >= t.events.len()
            && h.events
                .iter()
                .zip(&t.events)
                .all(|(a, b)| (a.leg, a.kind) == (b.leg, b.kind));
        let drift_ms = if same && h.gait_cycles.len() == 10 {
            h.events
                .iter()
                .zip(&t.events)
                .map(|(a, b)| (a.tick as f64 - b.tick as f64).abs() * t.time_step_s * 1e3)
                .fold(0.0, f64::max)
        } else {
            f64::INFINITY
        };
        (drift_ms, cycle_shifts(h, t))
    };
    let (drift_ms, shifts) = run(&config);
    assert_eq!(shifts.len(), 10);
    let (mut in_cycle_ms, mut worst_rel) = (0.0f64, 0.0f64);
    for (i, s) in shifts.iter().enumerate() {
        let (ms, rel) = s.unwrap_or_else(|| panic!("cycle {i}: other events than the twin's"));
        in_cycle_ms = in_cycle_ms.max(ms);
        worst_rel = worst_rel.max(rel.abs());
    }
    let mut along_pylon = config.clone();
    along_pylon.transfer.force_correction = ForceCorrection::TrackingError {
        stiffness_n_per_m: None,
        error: TrackingErrorMeasure::AlongPylon,
    };
    let (other_ms, _) = run(&along_pylon);
    eprintln!(
        "twin's foot on the ideal bench, 10 strides: every event within {drift_ms:.1} ms of the \
         twin's ({in_cycle_ms:.1} ms in its cycle), cycles within {:.3} %; with the error along \
         the pylon: {}",
        100.0 * worst_rel,
        if other_ms.is_finite() {
            format!("{other_ms:.1} ms")
        } else {
            "other events (a fall)".into()
        }
    );
    assert!(drift_ms <= 5.0, "events {drift_ms} ms from the twin's");
    assert!(
        in_cycle_ms <= 5.0,
        "events {in_cycle_ms} ms from the twin's in their cycle"
    );
    assert!(
        worst_rel <= 0.02,
        "a gait cycle {} % from the twin's",
        100.0 * worst_rel
    );
    assert!(other_ms > 5.0, "along the pylon: {other_ms} ms");
}

/// The twin's own foot on the ideal bench (`configs/feet/twin-axial.toml`: an axial spring to a
/// frictionless sole point, the analytic foot's law; the bench height the model's interface
/// height): over the first prosthetic stance the force the model takes follows the twin's
/// closer than with the heel-and-toe foot above, whose stiffness along the pylon changes as it
/// rolls over. On the fast platform of `run-walk.toml`, its landing settings off (minimum
/// stance, landed anchor), the contact thresholds low for the noiseless sensor.
#[test]
fn the_twin_s_own_foot_on_the_ideal_bench_takes_the_twin_s_stance_force() {
    // Both with the error along the pylon (the heel-and-toe foot's compression is not).
    let mut axial = twin_foot_bench_config();
    axial.transfer.force_correction = ForceCorrection::TrackingError {
        stiffness_n_per_m: None,
        error: TrackingErrorMeasure::AlongPylon,
    };
    let mut heel_toe = axial.clone();
    heel_toe.foot = ideal_bench_config().foot;
    heel_toe.transfer.rollover = ideal_bench_config().transfer.rollover;
    heel_toe.transfer.force_correction = ideal_bench_config().transfer.force_correction;
    let mut twin_f = Vec::new();
    let twin = hil_run::sim::simulate_with(
        &SimConfig {
            model: axial.model.clone(),
        },
        ModelKind::Amputee,
        StopRule::Strides(1),
        None,
        |s, _| twin_f.push((s.command.stance, s.interface.force_parallel_n)),
    )
    .unwrap();
    let bw = axial.model.body.mass_kg * axial.model.body.gravity_mps2;
    // The root-mean-square and the largest difference to the twin's force over the first
    // stance, N, leaving out its first and last 10 ms (the landing's transient, the take-off).
    let worst_n = |config: &RunConfig| {
        let mut hil_f = Vec::new();
        let r = run_hil(config, StopRule::Strides(1), |t| {
            hil_f.push((t.sample.command.stance, t.sample.interface.force_parallel_n))
        })
        .unwrap();
        assert!(
            !r.safety_stop(),
            "{}: {:?}",
            config.foot.name,
            r.hil.supervisor
        );
        let stance = |f: &[(bool, f64)]| {
            let a = f.iter().position(|s| s.0).unwrap();
            let n = f[a..].iter().position(|s| !s.0).unwrap();
            (a, n)
        };
        let ((ha, hn), (ta, tn)) = (stance(&hil_f), stance(&twin_f));
        let margin = 50; // ticks: 10 ms
        let d: Vec<f64> = (margin..hn.min(tn) - margin)
            .map(|k| hil_f[ha + k].1 - twin_f[ta + k].1)
            .collect();
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        (rms, d.iter().fold(0.0_f64, |m, x| m.max(x.abs())))
    };
    let ((a, a_max), (h, h_max)) = (worst_n(&axial), worst_n(&heel_toe));
    assert_eq!(twin.outcome.gait_cycles.len(), 1);
    eprintln!(
        "first stance, force against the twin's (rms, largest): axial foot {a:.2} N, {a_max:.1} N; \
         heel-and-toe foot {h:.2} N, {h_max:.1} N (BW {bw:.0} N)"
    );
    assert!(a <= 0.5 * h, "axial {a} N rms against heel-and-toe {h} N");
    assert!(
        a <= 0.01 * bw,
        "axial foot {a} N rms from the twin's stance force"
    );
}
