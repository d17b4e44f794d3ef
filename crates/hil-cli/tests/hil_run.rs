//! The HiL loop end to end on the virtual bench: the default stride, determinism, and each
//! safety stop (force, tracking, limiter hold, NaN from the bench) ending with its reason.

use hil_run::run::run_hil;
use hil_run::run_config::RunConfig;
use transfer::{
    Bench, BenchError, HilLoop, HilOutcome, LegCommands, SensorFrame, StopReason, SupervisorState,
};
use virtual_bench::VirtualBench;
use vpp_model::sim::StopRule;

fn default_config() -> RunConfig {
    RunConfig::load(None).expect("the embedded run config is valid")
}

/// A bench whose sensor returns NaN from a given tick on (a broken cable).
struct NanSensorAfter<B> {
    inner: B,
    from_tick: u64,
}

impl<B: Bench> Bench for NanSensorAfter<B> {
    fn apply_leg_commands(&mut self, c: &LegCommands) -> Result<(), BenchError> {
        self.inner.apply_leg_commands(c)
    }
    fn step(&mut self) -> Result<(), BenchError> {
        self.inner.step()
    }
    fn read_frame(&self) -> SensorFrame {
        let mut f = self.inner.read_frame();
        if f.tick >= self.from_tick {
            f.wrench.force_n[2] = f64::NAN;
        }
        f
    }
}

fn hil_loop<B: Bench>(config: &RunConfig, wrap: impl FnOnce(VirtualBench) -> B) -> HilLoop<B> {
    hil_run::run::hil_loop(config, wrap).unwrap()
}

fn run_one_stride<B: Bench>(hil: &mut HilLoop<B>) -> HilOutcome {
    hil.start().unwrap();
    hil.run(StopRule::Strides(1), 20_000, |_| {})
}

#[test]
fn default_stride_completes_without_a_safety_stop() {
    let config = default_config();
    let r = run_hil(&config, StopRule::Strides(1), |_| {}).unwrap();
    assert!(r.sim.outcome.completed && !r.sim.outcome.fell);
    assert!(
        matches!(r.hil.supervisor, SupervisorState::Safe { reason: None, .. }),
        "{:?}",
        r.hil.supervisor
    );
    assert!(!r.safety_stop());
    let m = r.sim.metrics.as_ref().unwrap();
    let bw = r.body_weight_n;
    // The bands around the paper's HiL stride.
    assert!((m.gait_cycle_s - 0.67).abs() <= 0.07, "{}", m.gait_cycle_s);
    assert!(
        (m.stance_right_pct - 85.0).abs() <= 7.0,
        "{}",
        m.stance_right_pct
    );
    assert!(
        (m.com_oscillation_m - 0.04).abs() <= 0.015,
        "{}",
        m.com_oscillation_m
    );
    assert!(m.grf_right_y_m_shape, "{:?}", m.grf_right_y_peaks_bw);
    assert_eq!(
        m.grf_right_y_peaks_bw.len(),
        2,
        "{:?}",
        m.grf_right_y_peaks_bw
    );
    for p in &m.grf_right_y_peaks_bw {
        assert!((75.0..=130.0).contains(p), "{:?}", m.grf_right_y_peaks_bw);
    }
    assert!(m.grf_right_x_sign_change && m.grf_right_x_min_n < 0.0);
    assert!(m.grf_right_x_min_n.abs().max(m.grf_right_x_max_n) < 0.25 * bw);
    assert_eq!(
        (
            m.hip_torque_right_first_half_sign,
            m.hip_torque_right_second_half_sign
        ),
        (1, -1)
    );
    // The foot was unloaded and the platform parked at the end.
    assert!(r.hil.park_ticks > 0);
    assert_eq!(r.per_stride.len(), 1);
    assert_eq!(
        r.hil.limiter_per_stride[0].control_ticks,
        r.hil.limiter.control_ticks
    );
}

#[test]
fn two_runs_are_bitwise_identical() {
    let config = default_config();
    let trace = || {
        let mut rows = Vec::new();
        run_hil(&config, StopRule::Ticks(1500), |t| {
            let mut line = Vec::new();
            hil_run::trace::write_hil_row(&mut line, t).unwrap();
            rows.push(line);
        })
        .unwrap();
        rows
    };
    let a = trace();
    assert_eq!(a.len(), 1500);
    assert!(a == trace(), "two runs of one config differ");
}

#[test]
fn force_limit_stops_and_parks() {
    let mut config = default_config();
    config.transfer.safety.max_force_bw = 0.5;
    let mut hil = hil_loop(&config, |b| b);
    let out = run_one_stride(&mut hil);
    match out.supervisor {
        SupervisorState::Safe {
            reason: Some(StopReason::ForceLimit { force_n, limit_n }),
            ..
        } => {
            assert!(force_n > limit_n && (limit_n - 0.5 * 294.3).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
    assert!(!out.model.completed);
}

#[test]
fn tracking_error_limit_stops_and_parks() {
    let mut config = default_config();
    config.transfer.safety.max_tracking_error_m = 1e-4;
    let mut hil = hil_loop(&config, |b| b);
    let out = run_one_stride(&mut hil);
    assert!(
        matches!(
            out.supervisor,
            SupervisorState::Safe {
                reason: Some(StopReason::TrackingError { .. }),
                ..
            }
        ),
        "{:?}",
        out.supervisor
    );
}

#[test]
fn limiter_holding_too_long_stops_the_run() {
    let config = default_config();
    let mut hil = hil_loop(&config, |b| b);
    hil.start().unwrap();
    // No solver iterations (and clarabel alone): every limited tick fails and the limiter holds.
    let limiter = hil.platform_mut().controller_mut().limiter_mut();
    limiter.set_max_iterations(0);
    limiter.set_qp_solver(stewart::QpSolver::Clarabel);
    let out = hil.run(StopRule::Strides(1), 20_000, |_| {});
    let reason = hil.supervisor().stop_reason();
    assert_eq!(
        reason,
        Some(StopReason::LimiterHeld {
            control_ticks: config.transfer.safety.max_hold_control_ticks + 1
        }),
        "{:?}",
        out.supervisor
    );
    // Parking goes through the same limiter: with it broken, the platform is held where it
    // braked to a stop (inside its limits) and the run says the park failed.
    assert!(
        matches!(out.supervisor, SupervisorState::ParkFailed { .. }),
        "{:?}",
        out.supervisor
    );
}

#[test]
fn nan_from_the_sensor_stops_safely_and_parks() {
    let config = default_config();
    // The start takes 0.8 s (4000 ticks); the sensor breaks 100 ms into the stride.
    let mut hil = hil_loop(&config, |b| NanSensorAfter {
        inner: b,
        from_tick: 4500,
    });
    let out = run_one_stride(&mut hil);
    match out.supervisor {
        SupervisorState::Safe {
            reason: Some(StopReason::NonFiniteInput { what }),
            tick,
            ..
        } => {
            assert_eq!(what, "sensor wrench");
            assert_eq!(tick, 4500);
        }
        other => panic!("{other:?}"),
    }
    // The model never took the NaN.
    assert_eq!(out.model.ticks, 4500 - out.start_ticks - 1);
}

#[test]
fn run_default_transfer_section_is_the_documented_default() {
    assert_eq!(
        default_config().transfer,
        transfer::TransferConfig::default()
    );
}

#[test]
fn a_bad_run_config_names_the_key_value_and_range() {
    let text =
        hil_run::run_config::DEFAULT_RUN_TOML.replace("debounce_ticks = 2", "debounce_ticks = 0");
    let e = RunConfig::from_toml_str(&text, "test.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("transfer.contact.debounce_ticks")
            && e.contains("= 0")
            && e.contains("[1, 100]"),
        "{e}"
    );
    let text = hil_run::run_config::DEFAULT_RUN_TOML.replace("feet/c-walk.toml", "feet/none.toml");
    let e = RunConfig::from_toml_str(&text, "test.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("feet/none.toml") && e.contains("feet/soft.toml"),
        "{e}"
    );
}

/// The lean scene (legs as force elements) reproduces the full one in the HiL loop: every gait
/// event within 1 ms, and the interface force the model takes (`F_int,par`: tared, filtered,
/// corrected) within 2 % of body weight at 99 % of the ticks of the stride (the rest: the
/// ticks next to an event shifted by up to 0.8 ms, where the force has a step). The raw sensor
/// wrench differs more, tick by tick: with the sole stuck by friction, the shear load path is
/// as stiff as the sensor (2e8 N/m), so a micrometre of plate offset moves the shear by
/// hundreds of newtons, in either scene (printed here, not bounded).
#[test]
fn lean_scene_reproduces_the_full_one_over_a_stride() {
    let run = |fidelity| {
        let mut config = default_config();
        config.bench.physics.fidelity = fidelity;
        let mut ticks = Vec::new();
        let r = run_hil(&config, StopRule::Strides(1), |t| {
            ticks.push((t.sample.interface.force_parallel_n, t.frame.wrench.force_n));
        })
        .unwrap();
        (r, ticks)
    };
    let (full, t_full) = run(virtual_bench::Fidelity::Full);
    let (lean, t_lean) = run(virtual_bench::Fidelity::Lean);
    let bw = full.body_weight_n;
    let n = t_full.len().min(t_lean.len());
    let mut par: Vec<f64> = (0..n).map(|k| (t_full[k].0 - t_lean[k].0).abs()).collect();
    par.sort_by(f64::total_cmp);
    let raw = (0..n)
        .map(|k| {
            let (a, b) = (t_full[k].1, t_lean[k].1);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .fold(0.0f64, f64::max);
    let (ef, el) = (&full.sim.outcome.events, &lean.sim.outcome.events);
    let dt_ms = 1e3 * full.sim.outcome.time_step_s;
    let shifts: Vec<f64> = ef
        .iter()
        .zip(el)
        .map(|(a, b)| (a.tick as f64 - b.tick as f64).abs() * dt_ms)
        .collect();
    let p99 = par[(0.99 * n as f64) as usize];
    eprintln!(
        "lean vs full: F_int,par p99 {p99:.2} N ({:.2} % BW), max {:.2} N; raw sensor force max {raw:.1} N; event shifts {shifts:?} ms",
        100.0 * p99 / bw,
        par[n - 1]
    );
    assert_eq!(ef.len(), el.len(), "{ef:?} vs {el:?}");
    for (a, b) in ef.iter().zip(el) {
        assert_eq!((a.leg, a.kind), (b.leg, b.kind));
    }
    assert!(shifts.iter().all(|s| *s <= 1.0), "{shifts:?}");
    assert!(p99 <= 0.02 * bw, "p99 {p99} N");
}

/// The lean scene walks ten strides of `configs/run-walk.toml` (the fast platform, the bounds
/// by phase, the C-Walk-like foot) as the full one, within the multi-stride tolerances of today's tests: every
/// event within 5 ms and every gait cycle within 2 % (`tests/hil_twin.rs`'s HiL against the
/// twin), each stride's GRF_y peaks within 3 % BW and trunk pitch change within 0.01 rad of the
/// full scene's (`tests/walk.rs`'s periodicity bounds). The one stride's tick-by-tick bounds do
/// not carry over ten: the events drift apart by up to 3.6 ms, and a force compared tick by
/// tick next to a shifted event differs by its step (printed, not bounded).
#[test]
fn lean_scene_walks_ten_strides_as_the_full_one() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/run-walk.toml");
    let config = RunConfig::load(Some(std::path::Path::new(path))).unwrap();
    let run = |fidelity| {
        let mut config = config.clone();
        config.bench.physics.fidelity = fidelity;
        let r = run_hil(&config, StopRule::Strides(10), |_| {}).unwrap();
        assert!(r.sim.outcome.completed, "{fidelity:?}: did not complete");
        r
    };
    let (full, lean) = (
        run(virtual_bench::Fidelity::Full),
        run(virtual_bench::Fidelity::Lean),
    );
    let (ef, el) = (&full.sim.outcome.events, &lean.sim.outcome.events);
    assert_eq!(ef.len(), el.len(), "{ef:?} vs {el:?}");
    let dt_ms = 1e3 * full.sim.outcome.time_step_s;
    let mut largest_shift_ms = 0.0f64;
    for (a, b) in ef.iter().zip(el) {
        assert_eq!((a.leg, a.kind), (b.leg, b.kind));
        largest_shift_ms = largest_shift_ms.max((a.tick as f64 - b.tick as f64).abs() * dt_ms);
    }
    assert_eq!(full.per_stride.len(), 10);
    assert_eq!(lean.per_stride.len(), 10);
    let (mut cycle, mut peak, mut pitch) = (0.0f64, 0.0f64, 0.0f64);
    for (k, (f, l)) in full.per_stride.iter().zip(&lean.per_stride).enumerate() {
        cycle = cycle.max((l.gait_cycle_s / f.gait_cycle_s - 1.0).abs());
        assert_eq!(
            f.grf_right_y_peaks_bw.len(),
            l.grf_right_y_peaks_bw.len(),
            "stride {k}: GRF_y peaks {:?} vs {:?}",
            f.grf_right_y_peaks_bw,
            l.grf_right_y_peaks_bw
        );
        for (p, q) in f.grf_right_y_peaks_bw.iter().zip(&l.grf_right_y_peaks_bw) {
            peak = peak.max((p - q).abs());
        }
        pitch = pitch.max((f.trunk_pitch_change_rad - l.trunk_pitch_change_rad).abs());
    }
    eprintln!(
        "run-walk, lean vs full over 10 strides: largest event shift {largest_shift_ms:.1} ms, \
         gait cycle {:.3} %, GRF_y peak {peak:.2} % BW, trunk pitch change {pitch:.4} rad",
        100.0 * cycle
    );
    assert!(largest_shift_ms <= 5.0, "{largest_shift_ms} ms");
    assert!(cycle <= 0.02, "{cycle}");
    assert!(peak <= 3.0, "{peak} % BW");
    assert!(pitch <= 0.01, "{pitch} rad");
}

/// Every shipped foot walks the stride or stops safely with its reason, parked; the feet differ
/// in the gait (the paper's open question, one stride each). The C-Walk-like foot's GRF_y is
/// the m-shape; the soft foot's has its loading and push-off humps and a third in midstance
/// (the load passing from the heel to the forefoot spring) whose prominence sits at the metric's
/// 5 % BW threshold (4.9 % BW in the full scene, 5.05 in the lean one), so the soft foot's
/// GRF_y may be the m-shape or those three humps.
#[test]
fn each_shipped_foot_completes_or_stops_safely() {
    let mut peaks = Vec::new();
    for foot in ["c-walk", "soft", "rigid"] {
        let mut config = default_config();
        config.foot = hil_run::run_config::foot_from_arg(foot).unwrap();
        let r = run_hil(&config, StopRule::Strides(1), |_| {}).unwrap();
        // Every foot lands (a foot the platform never brought down would let the model fall).
        assert!(r.sim.outcome.steps >= 1, "{foot}: no touch-down");
        match r.hil.supervisor {
            SupervisorState::Safe { reason: None, .. } => {
                assert!(r.sim.outcome.completed, "{foot}");
                let m = r.sim.metrics.as_ref().unwrap();
                assert!(
                    m.grf_right_y_m_shape || (foot == "soft" && m.grf_right_y_peaks_bw.len() == 3),
                    "{foot}: {:?}",
                    m.grf_right_y_peaks_bw
                );
                peaks.push((foot, m.grf_right_y_peaks_bw.clone(), m.com_oscillation_m));
            }
            SupervisorState::Safe {
                reason: Some(reason),
                ..
            } => {
                // A stop names its reason and ends parked.
                assert!(!reason.to_string().is_empty());
                eprintln!("{foot}: stopped safely: {reason}");
            }
            other => panic!("{foot}: {other:?}"),
        }
    }
    eprintln!("{peaks:?}");
    // The C-Walk-like and the soft foot both walk; the soft one loads the model less and lets
    // the CoM swing more.
    assert_eq!(peaks.len(), 2, "{peaks:?}");
    let (cwalk, soft) = (&peaks[0], &peaks[1]);
    assert!(soft.1[0] < cwalk.1[0] && soft.2 > cwalk.2, "{peaks:?}");
}

/// With `delay.kind = "estimated"` the delay is measured on the way to the start pose and
/// reported; the platform follows that slow, smooth move without a tick of lag.
#[test]
fn estimated_delay_is_measured_and_reported() {
    let mut config = default_config();
    config.transfer.delay = transfer::DelayConfig::Estimated { order: 2 };
    let mut hil = hil_loop(&config, |b| b);
    let out = run_one_stride(&mut hil);
    assert!(out.model.completed);
    let d = out.estimated_delay_s.expect("the delay was estimated");
    assert!((0.0..=0.05).contains(&d), "{d}");
    assert_eq!(
        run_one_stride(&mut hil_loop(&default_config(), |b| b)).estimated_delay_s,
        None
    );
}
