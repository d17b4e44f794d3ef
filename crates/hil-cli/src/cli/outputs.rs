//! Output files that appear only when complete (through [`AtomicFile`]), standard output, and
//! the recorder's start and end, for every subcommand the same.

use super::args::Outputs;
use super::error::{CliError, IoFailure};
use hil_record::{default_path, BenchScene, Recorder, RunInfo};
use hil_run::output::{json_file, AtomicFile};
use hil_run::run::{comparison_table, human_summary, RunReport};
use hil_run::run_config::RunConfig;
use hil_run::sim::simulate;
use std::io::Write;
use std::path::Path;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

impl Outputs {
    /// The CSV trace's file (renamed into place by [`Outputs::commit`]), if asked for.
    pub fn create_csv(&self) -> Result<Option<AtomicFile>, CliError> {
        let Some(path) = &self.csv else {
            return Ok(None);
        };
        let file = AtomicFile::create(path).map_err(|source| IoFailure::Create {
            what: "CSV",
            path: path.clone(),
            source,
        })?;
        Ok(Some(file))
    }

    /// Writes the summary, then renames the CSV trace and the summary into place: a failure
    /// before the renames leaves neither.
    pub fn commit(
        &self,
        csv: Option<AtomicFile>,
        summary: &serde_json::Value,
    ) -> Result<(), CliError> {
        let summary = match &self.summary_json {
            Some(path) => Some((prepare_json(path, summary)?, path)),
            None => None,
        };
        if let (Some(file), Some(path)) = (csv, &self.csv) {
            commit(file, "CSV", path)?;
        }
        if let Some((file, path)) = summary {
            commit(file, "summary", path)?;
        }
        Ok(())
    }
}

/// Writes `value` as JSON to `path`, atomically.
pub fn write_summary(path: &Path, value: &impl serde::Serialize) -> Result<(), CliError> {
    commit(prepare_json(path, value)?, "summary", path)
}

fn prepare_json(path: &Path, value: &impl serde::Serialize) -> Result<AtomicFile, CliError> {
    json_file(path, value).map_err(|source| write_failure("summary", path, source))
}

fn commit(file: AtomicFile, what: &'static str, path: &Path) -> Result<(), CliError> {
    file.commit()
        .map_err(|source| write_failure(what, path, source))
}

fn write_failure(what: &'static str, path: &Path, source: std::io::Error) -> CliError {
    IoFailure::Write {
        what,
        path: path.to_path_buf(),
        source,
    }
    .into()
}

/// Prints `text` to standard output; a closed or full output is an error, not a panic.
pub fn print_stdout(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|e| IoFailure::Stdout(e).into())
}

/// Starts the recorder at `out`, or at the default path for `info`.
pub fn start_recorder(
    info: RunInfo,
    scene: Option<BenchScene>,
    out: Option<std::path::PathBuf>,
) -> Result<Recorder, CliError> {
    let path = out.unwrap_or_else(|| default_path(&info));
    Ok(Recorder::start(&path, &info, scene)?)
}

/// Closes the recording; the lines to print about it.
pub fn finish_recorder(
    r: Recorder,
    supervisor: Option<&transfer::SupervisorState>,
    summary: &serde_json::Value,
) -> Result<String, CliError> {
    let path = r.path().map(Path::to_path_buf);
    let url = r.live().map(|l| l.url());
    let stats = r.finish(supervisor, summary)?;
    Ok(stats.closing_text(path.as_deref(), url.as_deref()))
}

/// What a HiL run prints: the summary and the table against the numerical twin.
pub fn report_text(config: &RunConfig, report: &RunReport, strides: u32) -> String {
    let twin = simulate(
        &config.model_config(),
        ModelKind::Amputee,
        StopRule::Strides(strides),
        None,
    );
    let mut text = human_summary(report);
    match &twin {
        Ok(t) => text.push_str(&comparison_table(report, t)),
        Err(e) => text.push_str(&format!("(no twin to compare: {e})\n")),
    }
    text
}

/// A HiL run's result as the exit status tells it: diverged, safety stop, or fine.
pub fn outcome(report: &RunReport) -> Result<(), CliError> {
    if let Some(e) = &report.sim.outcome.diverged {
        return Err(CliError::ModelDiverged(e.clone()));
    }
    if report.safety_stop() {
        return Err(CliError::SafetyStop(report.hil.supervisor));
    }
    Ok(())
}
