//! The limiter's two QP solvers over recorded HiL strides: the default stride and three
//! strides of `configs/run-walk.toml` (the fast platform with its phase-scheduled bounds),
//! each run once with clarabel alone (the solver of record) and once with the active-set step
//! first (the default). Every control tick's command must be the same
//! ([`stewart::LimiterOutput::same_command`]) and the whole trace (every model tick's CSV row:
//! model state, forces, the four foot poses) the same text. The active-set step must have
//! answered more than half of the limited ticks on its own, or the test would compare
//! clarabel with itself (it answers 84-86 % of them alone; the others have a row near the
//! edge of being active or a narrow bound interval, `stewart::qp`'s `STRICT_RATIO`). Random
//! inputs: stewart's `tests/limiter_solvers.rs`.

use std::path::Path;

use hil_run::run::run_hil;
use hil_run::run_config::RunConfig;
use hil_run::trace::{write_hil_header, write_hil_row};
use stewart::{LimiterOutput, LimiterStatus, QpSolver};
use vpp_model::sim::StopRule;

/// The run's trace as CSV text and every control tick's limiter output.
fn run(config: &RunConfig, strides: u32, qp_solver: QpSolver) -> (String, Vec<LimiterOutput>) {
    let mut config = config.clone();
    config.platform.limiter.qp_solver = qp_solver;
    let mut csv = Vec::new();
    let mut limited = Vec::new();
    write_hil_header(&mut csv).unwrap();
    let report = run_hil(&config, StopRule::Strides(strides), |t| {
        write_hil_row(&mut csv, t).unwrap();
        if let Some(c) = t.control {
            limited.push(c.limited);
        }
    })
    .unwrap();
    assert!(
        report.sim.outcome.completed,
        "{qp_solver:?}: the run did not complete"
    );
    (String::from_utf8(csv).unwrap(), limited)
}

fn check(name: &str, config: &RunConfig, strides: u32) {
    let (trace_a, ticks_a) = run(config, strides, QpSolver::Clarabel);
    let (trace_b, ticks_b) = run(config, strides, QpSolver::ActiveSetFirst);
    for (k, (a, b)) in ticks_a.iter().zip(&ticks_b).enumerate() {
        assert!(
            a.same_command(b),
            "{name}, control tick {k}: clarabel and the active-set step differ\n\
             clarabel: {a:?}\nactive set: {b:?}"
        );
    }
    assert_eq!(ticks_a.len(), ticks_b.len(), "{name}: control ticks");
    assert!(trace_a == trace_b, "{name}: the traces differ");
    let limited = |ticks: &[LimiterOutput], fast: bool| {
        ticks
            .iter()
            .filter(|o| {
                matches!(o.status, LimiterStatus::Limited { iterations, .. }
                    if (iterations == 0) == fast)
            })
            .count()
    };
    let (by_step, by_clarabel) = (limited(&ticks_b, true), limited(&ticks_b, false));
    eprintln!(
        "{name}: {} control ticks, {} limited: {by_step} answered by the active-set step alone, \
         {by_clarabel} with clarabel",
        ticks_b.len(),
        by_step + by_clarabel
    );
    assert!(by_step + by_clarabel > 500, "{name}: few limited ticks");
    assert!(
        by_step > by_clarabel,
        "{name}: the active-set step answered only {by_step} of the limited ticks alone"
    );
}

#[test]
fn default_stride_is_the_same_with_either_solver() {
    check("default stride", &RunConfig::load(None).unwrap(), 1);
}

#[test]
fn walk_is_the_same_with_either_solver() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/run-walk.toml");
    check(
        "run-walk, 3 strides",
        &RunConfig::load(Some(&path)).unwrap(),
        3,
    );
}
