//! Golden stride traces: one gait cycle of each model with the default config, compared with
//! the stored trace at every sample.
//!
//! The tolerance (1e-9 absolute + 1e-9 relative) leaves room only for floating-point
//! differences between machines; a gait event moved by one Euler step (0.2 ms) changes the
//! stance columns and every position by ~1e-4 and fails (see `one_step_shift_is_detected`).
//!
//! The HiL stride (the default `hil-cli run`: amputee model, virtual bench in rapier, C-Walk-like
//! foot) is compared as tightly: rapier is bitwise deterministic for one build and one machine
//! kind, so the same bound holds; a gait event moved by one tick or a bench force changed by
//! 1e-6 N fails (see `hil_one_tick_shift_is_detected`).
//!
//! Regenerate only when the physics changed on purpose (and say why in the commit):
//!     cargo run --release -p hil-cli -- sim --model vpp --strides 1 --csv tests/golden/vpp-stride.csv
//!     cargo run --release -p hil-cli -- sim --model amputee --strides 1 --csv tests/golden/amputee-stride.csv
//!     cargo run --release -p hil-cli -- run --strides 1 --csv tests/golden/hil-c-walk-stride.csv

use hil_run::config::HilConfig;
use hil_run::run::run_hil;
use hil_run::run_config::RunConfig;
use hil_run::sim::simulate;
use hil_run::trace::{first_difference, hil_columns, parse, parse_with, Trace};
use hil_tests::golden_path;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

const ABS_TOL: f64 = 1e-9;
const REL_TOL: f64 = 1e-9;

fn fresh(kind: ModelKind) -> Trace {
    let config = HilConfig::load(None).unwrap();
    let mut csv = Vec::new();
    let report = simulate(&config, kind, StopRule::Strides(1), Some(&mut csv)).unwrap();
    assert!(report.outcome.completed, "the stride did not complete");
    parse(std::str::from_utf8(&csv).unwrap()).unwrap()
}

fn golden_text(name: &str) -> String {
    let path = golden_path(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "cannot read {}: {e} (see this file's header to regenerate)",
            path.display()
        )
    })
}

fn golden(name: &str) -> Trace {
    parse(&golden_text(name)).unwrap()
}

fn check(kind: ModelKind, name: &str) {
    let actual = fresh(kind);
    let expected = golden(name);
    assert!(expected.rows.len() > 3000, "golden trace too short");
    if let Some(diff) = first_difference(&actual, &expected, ABS_TOL, REL_TOL) {
        panic!("{name} differs from the golden trace: {diff}");
    }
}

#[test]
fn vpp_stride_matches_golden() {
    check(ModelKind::Vpp, "vpp-stride.csv");
}

#[test]
fn amputee_stride_matches_golden() {
    check(ModelKind::Amputee, "amputee-stride.csv");
}

/// A trace without its first sample and the same trace without its last: the two have equal
/// length and differ by a one-sample shift.
fn shifted_by_one(expected: &Trace) -> (Trace, Trace) {
    let mut shifted = expected.clone();
    shifted.rows.remove(0);
    shifted.events.remove(0);
    let mut truncated = expected.clone();
    truncated.rows.pop();
    truncated.events.pop();
    (shifted, truncated)
}

/// The comparison is tight enough to see a one-step shift of the whole trace, and a change of
/// a single stance flag.
#[test]
fn one_step_shift_is_detected() {
    let expected = golden("vpp-stride.csv");
    let (shifted, truncated) = shifted_by_one(&expected);
    // Same length: compare the trace with itself moved by one sample.
    assert!(first_difference(&shifted, &truncated, ABS_TOL, REL_TOL).is_some());
    // One touch-down a step late: flip the stance flag at the first right touch-down.
    let td = expected
        .events
        .iter()
        .position(|e| e.contains("right_touch_down"))
        .unwrap();
    let col = expected
        .columns
        .iter()
        .position(|c| c == "right_stance [0/1]")
        .unwrap();
    let mut late = expected.clone();
    late.rows[td][col] = 0.0;
    assert!(first_difference(&late, &expected, ABS_TOL, REL_TOL).is_some());
    assert!(first_difference(&expected, &expected, ABS_TOL, REL_TOL).is_none());
}

fn fresh_hil() -> Trace {
    let config = RunConfig::load(None).unwrap();
    let mut csv = Vec::new();
    hil_run::trace::write_hil_header(&mut csv).unwrap();
    let report = run_hil(&config, StopRule::Strides(1), |t| {
        hil_run::trace::write_hil_row(&mut csv, t).unwrap();
    })
    .unwrap();
    assert!(
        report.sim.outcome.completed,
        "the HiL stride did not complete"
    );
    parse_with(std::str::from_utf8(&csv).unwrap(), &hil_columns()).unwrap()
}

fn golden_hil() -> Trace {
    parse_with(&golden_text("hil-c-walk-stride.csv"), &hil_columns()).unwrap()
}

#[test]
fn hil_stride_matches_golden() {
    let expected = golden_hil();
    assert!(expected.rows.len() > 3000, "golden HiL trace too short");
    if let Some(diff) = first_difference(&fresh_hil(), &expected, ABS_TOL, REL_TOL) {
        panic!("the HiL stride differs from the golden trace: {diff}");
    }
}

/// The HiL golden's bound sees a trace shifted by one tick and a 1e-6 N change of one
/// measured force.
#[test]
fn hil_one_tick_shift_is_detected() {
    let expected = golden_hil();
    let (shifted, truncated) = shifted_by_one(&expected);
    assert!(first_difference(&shifted, &truncated, ABS_TOL, REL_TOL).is_some());
    let col = expected
        .columns
        .iter()
        .position(|c| c == "raw_fz [N]")
        .unwrap();
    let mut nudged = expected.clone();
    let mid = nudged.rows.len() / 2;
    nudged.rows[mid][col] += 1e-6;
    assert!(first_difference(&nudged, &expected, ABS_TOL, REL_TOL).is_some());
}
