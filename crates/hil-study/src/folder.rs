//! The study folder:
//!
//! ```text
//! DIR/study.json          the study's index: its hash, factors, conditions, runs (written first;
//!                         a folder whose index has another hash is refused, never overwritten)
//! DIR/runs/<hash>.json    a run's result (written last, atomically: it marks the run done)
//! DIR/runs/<hash>.mcap    its recording
//! DIR/logs/<index>.log    what the run's process printed, and its exit status
//! DIR/report/             `study report`
//! ```
//!
//! Nothing in `study.json` or `runs/` depends on the machine, the time, the executor or
//! the folder's path: the same study gives the same bytes.

pub use crate::index::{RunEntry, StudyIndex};
use crate::study::{Study, StudyError};
use hil_run::output::json_file;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// All strides walked, parked.
    Completed,
    /// The model fell.
    Fell,
    /// The safety supervisor stopped it (or it could not park).
    SafetyStop,
    /// The model diverged.
    Diverged,
    /// The run could not happen (the bench or the loop refused it) or its recording failed.
    Failed,
}

/// `runs/<hash>.json`: one run's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// The run's content hash.
    pub hash: String,
    /// Its index in the study.
    pub index: usize,
    /// Its condition's name.
    pub condition: String,
    /// Its seed.
    pub seed: u64,
    /// How it ended.
    pub outcome: Outcome,
    /// The end as text (`completed, parked`, the supervisor's reason, the error).
    pub end: String,
    /// Gait cycles completed.
    pub gait_cycles: usize,
    /// The metric columns ([`crate::metrics::METRICS`]).
    pub metric_columns: Vec<String>,
    /// Per stride (gait cycle, left midstance to left midstance), per metric; `None` where a
    /// stride has no metrics or not this one.
    pub strides: Vec<Option<Vec<Option<f64>>>>,
    /// The curve keys ([`crate::metrics::CURVES`]).
    pub curve_keys: Vec<String>,
    /// Per prosthetic gait cycle (touch-down to touch-down), per curve, 101 points.
    pub cycles: Vec<Vec<Vec<f64>>>,
    /// The recording's file name in `runs/`, if recorded.
    pub recording: Option<String>,
}

/// `DIR/runs`.
pub fn runs_dir(dir: &Path) -> PathBuf {
    dir.join("runs")
}

/// `DIR/runs/<hash>.json`.
pub fn result_path(dir: &Path, hash: &str) -> PathBuf {
    runs_dir(dir).join(format!("{hash}.json"))
}

/// `DIR/logs/<index>.log`.
pub fn log_path(dir: &Path, index: usize) -> PathBuf {
    dir.join("logs").join(format!("{index}.log"))
}

/// The result of the run `hash`, if it is there, complete and of this run.
pub fn read_result(dir: &Path, hash: &str) -> Option<RunResult> {
    let text = std::fs::read_to_string(result_path(dir, hash)).ok()?;
    serde_json::from_str::<RunResult>(&text)
        .ok()
        .filter(|r| r.hash == hash)
}

/// Reads `DIR/study.json`.
pub fn read_index(dir: &Path) -> Result<StudyIndex, StudyError> {
    let path = dir.join("study.json");
    let text = std::fs::read_to_string(&path).map_err(|e| StudyError::Folder {
        dir: dir.to_path_buf(),
        message: format!(
            "no study here ({}: {e}); valid: a folder `study run` wrote",
            path.display()
        ),
    })?;
    serde_json::from_str(&text).map_err(|e| StudyError::Folder {
        dir: dir.to_path_buf(),
        message: format!("study.json is damaged: {e}"),
    })
}

/// Checks that `dir` holds `study` (or nothing yet); with `create`, makes the folder and
/// writes `study.json`. A folder of another study is refused and left as it is.
pub fn open(study: &Study, dir: &Path, create: bool) -> Result<(), StudyError> {
    let index_path = dir.join("study.json");
    if index_path.exists() {
        let found = read_index(dir)?;
        if found.hash != study.hash {
            return Err(StudyError::Folder {
                dir: dir.to_path_buf(),
                message: format!(
                    "holds another study (`{}`, hash {}; this is `{}`, hash {}); it is not \
                     overwritten; valid: this study's folder or a new one",
                    found.name, found.hash, study.name, study.hash
                ),
            });
        }
    } else if !create {
        return Err(StudyError::Folder {
            dir: dir.to_path_buf(),
            message: "has no study.json; valid: a folder `study run` prepared".into(),
        });
    } else if dir.exists() && std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_some()) {
        return Err(StudyError::Folder {
            dir: dir.to_path_buf(),
            message: "is not empty and holds no study; valid: an empty or a new folder".into(),
        });
    }
    if create {
        for d in [runs_dir(dir), dir.join("logs")] {
            std::fs::create_dir_all(&d).map_err(|source| StudyError::Write { path: d, source })?;
        }
        if !index_path.exists() {
            json_file(&index_path, &study.index())
                .and_then(|f| f.commit())
                .map_err(|source| StudyError::Write {
                    path: index_path,
                    source,
                })?;
        }
    }
    Ok(())
}

/// Removes what killed runs left half-written in `runs/` (temporary files; results are only
/// ever renamed into place whole). Only while no run of the study is going on.
pub fn remove_partial(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(runs_dir(dir)) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.contains(".tmp") {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The end line of a task's log: the executor (local, or the Slurm array's script) appends it
/// when the run's process ended.
pub const EXIT_LINE: &str = "hil-study task exit status";

/// The last `n` lines of a file (empty if it cannot be read).
pub fn last_lines(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}
