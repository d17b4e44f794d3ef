//! The shipped periodic gait (`configs/gait-periodic.toml`, found by `hil-cli gait find` on the
//! twin) and its HiL on the default platform (`configs/run-gait-periodic.toml`): what it is and
//! why the bench does not walk it beyond its first stride (README, "The HiL beyond one stride").

mod common;

use std::path::Path;

use hil_run::config::SimConfig;
use hil_run::run::run_hil;
use hil_run::run_config::RunConfig;
use hil_run::sim::simulate_with;
use transfer::{RestToRest, StopReason, SupervisorState};
use vpp_model::sim::StopRule;
use vpp_model::{EventKind, Leg, ModelKind};

fn configs() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"))
}

/// The right leg's swings (take-off tick, touch-down tick) among `events`.
fn right_swings(events: &[vpp_model::GaitEvent]) -> Vec<(u64, u64)> {
    let mut swings = Vec::new();
    let mut off = None;
    for e in events.iter().filter(|e| e.leg == Leg::Right) {
        match e.kind {
            EventKind::TakeOff => off = Some(e.tick),
            EventKind::TouchDown => {
                if let Some(t) = off.take() {
                    swings.push((t, e.tick));
                }
            }
        }
    }
    swings
}

/// The shipped gait is the exact, stable periodic orbit its header says: 50 strides of the twin
/// without a fall, the 50th stride's section state within 1e-6 of the start.
#[test]
fn shipped_periodic_gait_is_a_stable_cycle_of_the_twin() {
    let config = SimConfig::load(Some(&configs().join("gait-periodic.toml"))).unwrap();
    let (report, d50) = common::walk_from_the_section(&config, 50);
    eprintln!("50th stride's section state {d50:.2e} from the fixed point");
    assert!(d50 < 1e-6);
    let m = report.per_stride[49].as_ref().unwrap();
    eprintln!(
        "gait cycle {:.3} s, stance R {:.1} %, CoM oscillation {:.4} m, GRF_y peaks {:?} % BW",
        m.gait_cycle_s, m.stance_right_pct, m.com_oscillation_m, m.grf_right_y_peaks_bw
    );
    // What the README says it is.
    assert!((m.gait_cycle_s - 0.909).abs() < 0.001, "{}", m.gait_cycle_s);
    assert!(
        (m.stance_right_pct - 70.1).abs() < 0.1,
        "{}",
        m.stance_right_pct
    );
}

/// The HiL of the shipped gait on the default platform: the first stride completes without a
/// safety stop, and the reason it does not walk on is the platform's: even a time-optimal
/// move of its legs (at their speed and acceleration limits) between the foot's take-off and
/// touch-down poses on the bench lasts longer than the twin's prosthetic swing, so the model
/// waits in the air for the foot while its hip descends. If a change makes the bench fast
/// enough, the second assertion fails and this test should become the ten-stride test.
#[test]
fn periodic_gait_on_the_default_platform_and_why_it_stops() {
    let run = RunConfig::load(Some(&configs().join("run-gait-periodic.toml"))).unwrap();
    // The twin's swing of the right (prosthetic) leg.
    let twin = SimConfig::load(Some(&configs().join("gait-periodic.toml"))).unwrap();
    let sim = simulate_with(
        &twin,
        ModelKind::Amputee,
        StopRule::Strides(2),
        None,
        |_, _| {},
    )
    .unwrap();
    let dt = twin.model.integration.time_step_s;
    let twin_swing_s = right_swings(&sim.outcome.events)
        .iter()
        .map(|(a, b)| (b - a) as f64 * dt)
        .fold(0.0, f64::max);

    // The HiL, with the measured leg lengths at each model tick.
    let mut legs = Vec::new();
    let r = run_hil(&run, StopRule::Strides(10), |t| {
        legs.push(t.frame.leg_length_m)
    })
    .unwrap();
    assert!(!r.sim.outcome.gait_cycles.is_empty(), "no stride completed");
    // It ended without a safety stop: the model fell (or completed).
    let reason = match r.hil.supervisor {
        SupervisorState::Safe { reason, .. } => reason,
        other => panic!("not parked: {other:?}"),
    };
    assert!(
        matches!(reason, None | Some(StopReason::ModelFell)),
        "{reason:?}"
    );
    // The bench's first prosthetic swing: the legs' travel from take-off to landing, and the
    // time-optimal move over it at the platform's limits.
    let (off, on) = right_swings(&r.sim.outcome.events)[0];
    let travel_m = (0..6)
        .map(|i| (legs[on as usize][i] - legs[off as usize][i]).abs())
        .fold(0.0, f64::max);
    let limits = &run.platform.legs;
    let optimal = RestToRest {
        distance_m: travel_m,
        speed_mps: limits.max_speed_mps,
        accel_mps2: limits.max_accel_mps2,
    };
    let hil_swing_s = (on - off) as f64 * dt;
    eprintln!(
        "{:?} after {} stride(s); twin swing {twin_swing_s:.3} s; HiL swing {hil_swing_s:.3} s; \
         leg travel {travel_m:.3} m, time-optimal at {} m/s and {} m/s^2: {:.3} s",
        reason,
        r.sim.outcome.gait_cycles.len(),
        limits.max_speed_mps,
        limits.max_accel_mps2,
        optimal.duration_s()
    );
    assert!(travel_m > 0.1, "{travel_m}");
    assert!(
        optimal.duration_s() > twin_swing_s + 0.1,
        "{} vs {twin_swing_s}",
        optimal.duration_s()
    );
    assert!(hil_swing_s >= optimal.duration_s(), "{hil_swing_s}");
}
