//! Golden stride traces: one gait cycle of each model with the default config, compared with
//! the stored trace at every sample.
//!
//! The tolerance (1e-9 absolute + 1e-9 relative) leaves room only for floating-point
//! differences between machines; a gait event moved by one Euler step (0.2 ms) changes the
//! stance columns and every position by ~1e-4 and fails (see `one_step_shift_is_detected`).
//!
//! Regenerate only when the physics changed on purpose (and say why in the commit):
//!     cargo run --release -p hil-cli -- sim --model vpp --strides 1 --csv tests/golden/vpp-stride.csv
//!     cargo run --release -p hil-cli -- sim --model amputee --strides 1 --csv tests/golden/amputee-stride.csv

use hil_cli::config::HilConfig;
use hil_cli::sim::simulate;
use hil_cli::trace::{first_difference, parse, Trace};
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

fn golden(name: &str) -> Trace {
    let path = golden_path(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "cannot read {}: {e} (see this file's header to regenerate)",
            path.display()
        )
    });
    parse(&text).unwrap()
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

/// The comparison is tight enough to see a one-step shift of the whole trace, and a change of
/// a single stance flag.
#[test]
fn one_step_shift_is_detected() {
    let expected = golden("vpp-stride.csv");
    let mut shifted = expected.clone();
    shifted.rows.remove(0);
    shifted.events.remove(0);
    let mut truncated = expected.clone();
    truncated.rows.pop();
    truncated.events.pop();
    // Same length: compare the trace with itself moved by one sample.
    let a = Trace {
        columns: expected.columns.clone(),
        rows: shifted.rows.clone(),
        events: shifted.events.clone(),
    };
    assert!(first_difference(&a, &truncated, ABS_TOL, REL_TOL).is_some());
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
