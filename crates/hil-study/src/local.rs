//! The local executor: each missing run as its own process (`PROGRAM study task ...`), at
//! most `jobs` at once, with a progress bar and ETA. A run whose result is there is skipped;
//! a process that ends without a result is reported with its log's last lines and is missing
//! again on the next `study run`.

use crate::folder::{self, last_lines, EXIT_LINE};
use crate::study::{Study, StudyError};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// How the local executor starts the runs.
#[derive(Debug, Clone)]
pub struct LocalOptions {
    /// The program whose `study task` runs one run (the `hil-cli` binary).
    pub program: PathBuf,
    /// The study file, as the tasks are to load it.
    pub study_file: PathBuf,
    /// Processes at once.
    pub jobs: usize,
    /// Draw the progress bar (on standard error, when it is a terminal).
    pub progress: bool,
}

/// A run whose process ended without a result.
#[derive(Debug, Clone)]
pub struct TaskFailure {
    /// The run's index.
    pub index: usize,
    /// Its condition and seed.
    pub what: String,
    /// Its log's last lines.
    pub log_tail: String,
}

/// What a `study run` did.
#[derive(Debug, Clone, Default)]
pub struct LocalSummary {
    /// Runs of the study.
    pub total: usize,
    /// Runs whose result was there before (not run again).
    pub skipped: usize,
    /// Runs this call ran to a result.
    pub ran: usize,
    /// Runs whose process ended without a result.
    pub failed: Vec<TaskFailure>,
}

impl LocalSummary {
    /// What ran, as a line.
    pub fn text(&self, dir: &Path) -> String {
        format!(
            "ran {}, skipped {} (done before), failed {}; results in {}\n",
            self.ran,
            self.skipped,
            self.failed.len(),
            dir.display()
        )
    }

    /// The runs whose process ended without a result, with their logs' last lines.
    pub fn failures_text(&self) -> Option<String> {
        if self.failed.is_empty() {
            return None;
        }
        let mut text = String::from(
            "runs whose process ended without a result (run the study again to retry them):",
        );
        for f in &self.failed {
            text.push_str(&format!(
                "\nrun {} ({}):\n    {}",
                f.index,
                f.what,
                f.log_tail.replace('\n', "\n    ")
            ));
        }
        Some(text)
    }
}

/// The runs of `study` whose result is not in `dir`.
pub fn missing(study: &Study, dir: &Path) -> Vec<usize> {
    study
        .runs
        .iter()
        .filter(|r| folder::read_result(dir, &r.hash).is_none())
        .map(|r| r.index)
        .collect()
}

fn spawn(
    study: &Study,
    opts: &LocalOptions,
    dir: &Path,
    index: usize,
) -> Result<Child, StudyError> {
    let log = folder::log_path(dir, index);
    let file = std::fs::File::create(&log).map_err(|source| StudyError::Write {
        path: log.clone(),
        source,
    })?;
    let err = file
        .try_clone()
        .map_err(|source| StudyError::Write { path: log, source })?;
    Command::new(&opts.program)
        .arg("study")
        .arg("task")
        .arg(&opts.study_file)
        .arg("--index")
        .arg(index.to_string())
        .arg("--out")
        .arg(dir)
        .stdin(Stdio::null())
        .stdout(file)
        .stderr(err)
        .spawn()
        .map_err(|source| StudyError::Spawn {
            what: format!(
                "run {index} of study `{}` ({})",
                study.name,
                opts.program.display()
            ),
            source,
        })
}

/// Runs what is missing of `study` in `dir` (prepared here; a folder of another study is
/// refused before anything runs).
pub fn run_local(
    study: &Study,
    dir: &Path,
    opts: &LocalOptions,
) -> Result<LocalSummary, StudyError> {
    folder::open(study, dir, true)?;
    folder::remove_partial(dir);
    let todo = missing(study, dir);
    let mut summary = LocalSummary {
        total: study.runs.len(),
        skipped: study.runs.len() - todo.len(),
        ..LocalSummary::default()
    };
    let bar = ProgressBar::with_draw_target(
        Some(todo.len() as u64),
        if opts.progress {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} runs, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .expect("the template is valid")
        .progress_chars("=> "),
    );
    bar.set_prefix(format!("study {}", study.name));
    let mut queue = todo.into_iter();
    let mut running: Vec<(usize, Child)> = Vec::new();
    loop {
        while running.len() < opts.jobs.max(1) {
            let Some(index) = queue.next() else { break };
            running.push((index, spawn(study, opts, dir, index)?));
        }
        if running.is_empty() {
            break;
        }
        let mut k = 0;
        while k < running.len() {
            let status = running[k]
                .1
                .try_wait()
                .map_err(|source| StudyError::Spawn {
                    what: format!("waiting for run {}", running[k].0),
                    source,
                })?;
            let Some(status) = status else {
                k += 1;
                continue;
            };
            let (index, _) = running.swap_remove(k);
            let log = folder::log_path(dir, index);
            let code = status
                .code()
                .map_or_else(|| "killed by a signal".into(), |c| c.to_string());
            if let Ok(mut f) = std::fs::OpenOptions::new().append(true).open(&log) {
                let _ = writeln!(f, "{EXIT_LINE} {code}");
            }
            let spec = &study.runs[index];
            if folder::read_result(dir, &spec.hash).is_some() {
                summary.ran += 1;
            } else {
                summary.failed.push(TaskFailure {
                    index,
                    what: format!(
                        "{} seed {}",
                        study.conditions[spec.condition].name, spec.seed
                    ),
                    log_tail: last_lines(&log, 5),
                });
            }
            bar.inc(1);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    bar.finish_and_clear();
    summary.failed.sort_by_key(|f| f.index);
    Ok(summary)
}
