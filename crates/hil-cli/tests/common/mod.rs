//! Helpers shared by the integration tests.

use hil_run::config::SimConfig;
use hil_run::sim::{simulate_with, SimReport};
use vpp_model::periodic::{start_of, SectionDetector};
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

/// `strides` strides of the amputee model of `config` through `sim`'s code path, from the
/// config's start state; the report and how far the last stride's left-midstance section
/// state lies from the start's (largest component). Asserts that it did not fall and that
/// every stride crossed the section.
pub fn walk_from_the_section(config: &SimConfig, strides: u32) -> (SimReport, f64) {
    let fixed = start_of(&config.model);
    let mut detector = SectionDetector::default();
    let mut states = Vec::new();
    let report = simulate_with(
        config,
        ModelKind::Amputee,
        StopRule::Strides(strides),
        None,
        |s, _| states.extend(detector.update(s)),
    )
    .unwrap();
    assert!(!report.outcome.fell);
    assert_eq!(states.len(), strides as usize);
    let last = states.last().expect("at least one stride");
    let d = (0..5)
        .map(|i| (last[i] - fixed[i]).abs())
        .fold(0.0, f64::max);
    (report, d)
}
