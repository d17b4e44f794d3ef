//! `study status DIR`: per run, done (and how it ended), running, failed (its process ended
//! without a result; its log's last lines) or missing, for either executor: both write the
//! same files (the result, `logs/<index>.log` ending in the exit line when the process ended).

use crate::folder::{self, last_lines, Outcome, StudyIndex, EXIT_LINE};
use crate::study::StudyError;
use std::fmt::Write as _;
use std::path::Path;

/// The state of one run.
#[derive(Debug, Clone, PartialEq)]
pub enum RunState {
    /// Its result is there.
    Done(Outcome),
    /// Its process started and has not ended (or was killed with its `study run`).
    Running,
    /// Its process ended without a result; the log's last lines.
    Failed(String),
    /// Not started.
    Missing,
}

/// Each run's state, in index order.
pub fn states(dir: &Path) -> Result<(StudyIndex, Vec<RunState>), StudyError> {
    let index = folder::read_index(dir)?;
    let states = index
        .runs
        .iter()
        .map(|r| {
            if let Some(res) = folder::read_result(dir, &r.hash) {
                return RunState::Done(res.outcome);
            }
            let log = folder::log_path(dir, r.index);
            if !log.exists() {
                return RunState::Missing;
            }
            let tail = last_lines(&log, 6);
            if tail
                .lines()
                .last()
                .is_some_and(|l| l.starts_with(EXIT_LINE))
            {
                RunState::Failed(tail)
            } else {
                RunState::Running
            }
        })
        .collect();
    Ok((index, states))
}

/// The status as text: the counts, then a line per run that is not done as `completed`.
pub fn status_text(dir: &Path) -> Result<String, StudyError> {
    let (index, states) = states(dir)?;
    let count = |f: &dyn Fn(&RunState) -> bool| states.iter().filter(|s| f(s)).count();
    let mut s = format!(
        "study {} ({} runs): done {} (of which completed {}), running {}, failed {}, missing {}\n",
        index.name,
        states.len(),
        count(&|s| matches!(s, RunState::Done(_))),
        count(&|s| matches!(s, RunState::Done(Outcome::Completed))),
        count(&|s| matches!(s, RunState::Running)),
        count(&|s| matches!(s, RunState::Failed(_))),
        count(&|s| matches!(s, RunState::Missing)),
    );
    for (r, st) in index.runs.iter().zip(&states) {
        let what = format!(
            "run {} ({} seed {})",
            r.index, index.conditions[r.condition].name, r.seed
        );
        match st {
            RunState::Done(Outcome::Completed) => {}
            RunState::Done(o) => {
                let end = folder::read_result(dir, &r.hash)
                    .map(|x| x.end)
                    .unwrap_or_default();
                let _ = writeln!(s, "{what}: done, {o:?}: {end}");
            }
            RunState::Running => {
                let _ = writeln!(s, "{what}: running");
            }
            RunState::Failed(tail) => {
                let _ = writeln!(s, "{what}: FAILED; the end of its log:");
                for l in tail.lines() {
                    let _ = writeln!(s, "    {l}");
                }
            }
            RunState::Missing if dir.join("slurm").join("array.sh").exists() => {
                let _ = writeln!(s, "{what}: missing (or still queued in the Slurm array)");
            }
            RunState::Missing => {
                let _ = writeln!(s, "{what}: missing");
            }
        }
    }
    Ok(s)
}
