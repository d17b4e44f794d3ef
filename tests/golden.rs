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

use hil_run::config::SimConfig;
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
    let config = SimConfig::load(None).unwrap();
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

/// The ten-stride HiL walk (`configs/run-walk.toml`, C-Walk-like foot): every gait event (tick,
/// leg, kind) and the section state (CoM height, both velocities, trunk pitch and pitch rate) at
/// each stride's start and end, as text: `event,<tick>,<leg>,<kind>` and
/// `section,<tick>,y,vx,vy,pitch,pitch_rate` (shortest round-trip floats).
fn walk_trace() -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/run-walk.toml");
    let config = RunConfig::load(Some(&path)).unwrap();
    let mut states = std::collections::BTreeMap::new();
    let report = run_hil(&config, StopRule::Strides(10), |t| {
        let s = t.sample;
        states.insert(
            s.tick,
            [
                s.com_m[1],
                s.com_velocity_mps[0],
                s.com_velocity_mps[1],
                s.pitch_rad,
                s.pitch_rate_radps,
            ],
        );
    })
    .unwrap();
    let o = &report.sim.outcome;
    assert!(
        o.completed && o.gait_cycles.len() == 10,
        "the walk did not complete"
    );
    let mut text = String::from("record,tick,a,b,c,d,e\n");
    for e in &o.events {
        text.push_str(&format!("event,{},{:?},{:?}\n", e.tick, e.leg, e.kind));
    }
    let mut ticks: Vec<u64> = o
        .gait_cycles
        .iter()
        .flat_map(|c| [c.start_tick, c.end_tick])
        .collect();
    ticks.dedup();
    for t in ticks {
        let z = states[&t];
        text.push_str(&format!(
            "section,{t},{},{},{},{},{}\n",
            z[0], z[1], z[2], z[3], z[4]
        ));
    }
    text
}

/// The first difference between two walk traces: an event's line must be equal, a section
/// state's numbers within the golden tolerance.
fn walk_difference(actual: &str, expected: &str) -> Option<String> {
    let (a, e): (Vec<&str>, Vec<&str>) = (actual.lines().collect(), expected.lines().collect());
    if a.len() != e.len() {
        return Some(format!("{} lines, golden {}", a.len(), e.len()));
    }
    for (k, (x, y)) in a.iter().zip(&e).enumerate() {
        let (fx, fy): (Vec<&str>, Vec<&str>) = (x.split(',').collect(), y.split(',').collect());
        let same = fx.len() == fy.len()
            && fx[..2] == fy[..2]
            && fx[2..].iter().zip(&fy[2..]).all(|(p, q)| {
                match (p.parse::<f64>(), q.parse::<f64>()) {
                    (Ok(p), Ok(q)) => (p - q).abs() <= ABS_TOL + REL_TOL * q.abs(),
                    _ => p == q,
                }
            });
        if !same {
            return Some(format!("line {}: {x} (golden {y})", k + 1));
        }
    }
    None
}

const WALK_GOLDEN: &str = "hil-walk-10-strides.csv";

/// Regenerate only when the physics changed on purpose (and say why in the commit):
///     HIL_GOLDEN_WRITE=1 cargo test --release -p hil-tests --test golden hil_walk
#[test]
fn hil_walk_ten_strides_matches_golden() {
    let actual = walk_trace();
    if std::env::var("HIL_GOLDEN_WRITE").is_ok_and(|v| v == "1") {
        std::fs::write(golden_path(WALK_GOLDEN), &actual).unwrap();
    }
    let expected = golden_text(WALK_GOLDEN);
    assert!(expected.lines().count() > 50, "golden walk trace too short");
    if let Some(diff) = walk_difference(&actual, &expected) {
        panic!("the ten-stride HiL walk differs from the golden trace: {diff}");
    }
}

/// The walk golden's comparison sees one event a tick late and a section state moved by 1e-6.
#[test]
fn hil_walk_one_tick_shift_is_detected() {
    let expected = golden_text(WALK_GOLDEN);
    assert!(walk_difference(&expected, &expected).is_none());
    let line = expected
        .lines()
        .position(|l| l.starts_with("event,"))
        .unwrap()
        + 4;
    let shifted: String = expected
        .lines()
        .enumerate()
        .map(|(k, l)| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            if k == line {
                f[1] = (f[1].parse::<u64>().unwrap() + 1).to_string();
            }
            f.join(",") + "\n"
        })
        .collect();
    assert!(walk_difference(&shifted, &expected).is_some());
    let nudged: String = expected
        .lines()
        .map(|l| {
            if l.starts_with("section,") {
                let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
                f[3] = (f[3].parse::<f64>().unwrap() + 1e-6).to_string();
                f.join(",") + "\n"
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert!(walk_difference(&nudged, &expected).is_some());
}
