//! One run of a study (`hil-cli study task STUDY --index I --out DIR`, what either executor
//! starts): the HiL in this process or the twin, its recording, its result. The recording is
//! renamed into place when complete, then the result; a run killed at any moment leaves
//! neither half-written, and a result is only there once its recording is.

use crate::folder::{self, Outcome, RunResult};
use crate::metrics::{CurveRecorder, CURVES, METRICS};
use crate::study::{Mode, RunSpec, Study, StudyError};
use hil_run::output::json_file;
use hil_run::run::{end_text, run_hil};
use hil_run::sim::simulate_with;
use std::path::Path;
use vpp_model::metrics::GaitMetrics;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

/// What a task did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskDone {
    /// The run's result was already there.
    Skipped,
    /// The run ran; its result says how it ended.
    Ran(Outcome),
}

/// Runs run `index` of `study` into `dir` (prepared by `study run`), unless its result is
/// there already.
pub fn run_task(study: &Study, index: usize, dir: &Path) -> Result<TaskDone, StudyError> {
    let Some(spec) = study.runs.get(index) else {
        return Err(StudyError::Key {
            key: "index",
            message: format!(
                "{index} is out of range; valid: 0 ..= {}",
                study.runs.len().saturating_sub(1)
            ),
        });
    };
    folder::open(study, dir, false)?;
    if folder::read_result(dir, &spec.hash).is_some() {
        return Ok(TaskDone::Skipped);
    }
    let result = run_one(study, spec, dir);
    let path = folder::result_path(dir, &spec.hash);
    json_file(&path, &result)
        .and_then(|f| f.commit())
        .map_err(|source| StudyError::Write { path, source })?;
    Ok(TaskDone::Ran(result.outcome))
}

fn metric_row(m: &GaitMetrics) -> Vec<Option<f64>> {
    METRICS.iter().map(|d| (d.get)(m)).collect()
}

/// The run itself; every way it can end is a result.
fn run_one(study: &Study, spec: &RunSpec, dir: &Path) -> RunResult {
    let mut result = RunResult {
        hash: spec.hash.clone(),
        index: spec.index,
        condition: study.conditions[spec.condition].name.clone(),
        seed: spec.seed,
        outcome: Outcome::Failed,
        end: String::new(),
        gait_cycles: 0,
        metric_columns: METRICS.iter().map(|m| m.column.to_string()).collect(),
        strides: Vec::new(),
        curve_keys: CURVES.iter().map(|c| c.key.to_string()).collect(),
        cycles: Vec::new(),
        recording: None,
    };
    let mcap_name = format!("{}.mcap", spec.hash);
    let mcap = study.record.then(|| folder::runs_dir(dir).join(&mcap_name));
    let stop = StopRule::Strides(study.strides);
    let mut curves = CurveRecorder::default();
    let config = &spec.config;
    let recorded = match study.mode {
        Mode::Hil => {
            let mut recorder = match hil_record::start_for_run(
                config,
                study.strides,
                mcap.clone(),
                None,
                false,
                false,
            ) {
                Ok(r) => r,
                Err(e) => {
                    result.end = format!("not recorded: {e}");
                    return result;
                }
            };
            let report = match run_hil(config, stop, |t| {
                curves.push(t.sample);
                if let Some(r) = recorder.as_mut() {
                    r.hil_tick(t);
                }
            }) {
                Ok(r) => r,
                Err(e) => {
                    result.end = format!("did not run: {e}");
                    return result;
                }
            };
            let o = &report.sim.outcome;
            result.outcome = if report.safety_stop() {
                Outcome::SafetyStop
            } else if o.diverged.is_some() {
                Outcome::Diverged
            } else if o.fell {
                Outcome::Fell
            } else {
                Outcome::Completed
            };
            result.end = end_text(&report.hil.supervisor, o.completed);
            result.gait_cycles = o.gait_cycles.len();
            result.strides = report
                .sim
                .per_stride
                .iter()
                .map(|m| m.as_ref().map(metric_row))
                .collect();
            recorder
                .map(|r| r.finish(Some(&report.hil.supervisor), &report.summary_json()))
                .transpose()
                .map(|s| s.is_some())
        }
        Mode::Sim => {
            let model = config.model_config();
            let mut recorder = match mcap.as_ref().map(|p| {
                hil_record::for_sim(&model, ModelKind::Amputee, stop)
                    .and_then(|info| hil_record::Recorder::start(p, &info, None))
            }) {
                Some(Err(e)) => {
                    result.end = format!("not recorded: {e}");
                    return result;
                }
                Some(Ok(r)) => Some(r),
                None => None,
            };
            let report = match simulate_with(&model, ModelKind::Amputee, stop, None, |s, e| {
                curves.push(s);
                if let Some(r) = recorder.as_mut() {
                    r.model_tick(s, e);
                }
            }) {
                Ok(r) => r,
                Err(e) => {
                    result.end = format!("did not run: {e}");
                    return result;
                }
            };
            let o = &report.outcome;
            (result.outcome, result.end) = match (&o.diverged, o.fell, o.completed) {
                (Some(e), _, _) => (Outcome::Diverged, format!("diverged: {e}")),
                (None, true, _) => (Outcome::Fell, "fell".into()),
                (None, false, true) => (Outcome::Completed, "completed".into()),
                (None, false, false) => (Outcome::Completed, "stopped at the time limit".into()),
            };
            result.gait_cycles = o.gait_cycles.len();
            result.strides = report
                .per_stride
                .iter()
                .map(|m| m.as_ref().map(metric_row))
                .collect();
            recorder
                .map(|r| r.finish(None, &report.summary_json()))
                .transpose()
                .map(|s| s.is_some())
        }
    };
    match recorded {
        Ok(true) => result.recording = Some(mcap_name),
        Ok(false) => {}
        Err(e) => {
            result.outcome = Outcome::Failed;
            result.end = format!("{}; the recording failed: {e}", result.end);
        }
    }
    result.cycles = curves.cycles();
    result
}
