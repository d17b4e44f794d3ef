//! The Slurm executor: the missing runs as one job array (one array task per run), each task
//! `PROGRAM study task STUDY --index $SLURM_ARRAY_TASK_ID --out DIR` on a folder all nodes
//! share, its output in `DIR/logs/<index>.log` ending in the same exit line as a local run's.

use crate::folder::{self, EXIT_LINE};
use crate::local::missing;
use crate::study::{Study, StudyError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// How the job array is written and submitted.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// The program whose `study task` runs one run, as the nodes see it.
    pub program: PathBuf,
    /// The study file, as the nodes see it.
    pub study_file: PathBuf,
    /// `--partition`.
    pub partition: Option<String>,
    /// At most this many array tasks at once (`%M`).
    pub max_parallel: Option<u32>,
    /// Wait for the array to end (`sbatch --wait`).
    pub wait: bool,
}

/// A path as absolute text (the nodes start in another folder).
fn absolute(p: &Path) -> String {
    std::path::absolute(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// Single-quoted for the shell.
fn quoted(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// The sbatch script for the runs `indices` of `study` in `dir`; `None` when nothing is missing.
pub fn script(study: &Study, dir: &Path, indices: &[usize], opts: &SlurmOptions) -> Option<String> {
    if indices.is_empty() {
        return None;
    }
    let list: Vec<String> = indices.iter().map(|i| i.to_string()).collect();
    let mut array = list.join(",");
    if let Some(m) = opts.max_parallel {
        let _ = write!(array, "%{m}");
    }
    let mut s = String::from("#!/bin/bash\n");
    let _ = writeln!(s, "#SBATCH --job-name=hil-study-{}", study.name);
    let _ = writeln!(s, "#SBATCH --array={array}");
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task=1");
    let _ = writeln!(s, "#SBATCH --output={}/logs/%a.log", absolute(dir));
    if let Some(p) = &opts.partition {
        let _ = writeln!(s, "#SBATCH --partition={p}");
    }
    let _ = writeln!(
        s,
        "# study {} (hash {}): {} of {} runs; one array task per run",
        study.name,
        study.hash,
        indices.len(),
        study.runs.len()
    );
    let _ = writeln!(
        s,
        "{} study task {} --index \"$SLURM_ARRAY_TASK_ID\" --out {}",
        quoted(&absolute(&opts.program)),
        quoted(&absolute(&opts.study_file)),
        quoted(&absolute(dir))
    );
    let _ = writeln!(s, "rc=$?\necho \"{EXIT_LINE} $rc\"\nexit $rc");
    Some(s)
}

/// What a Slurm submission did.
#[derive(Debug, Clone)]
pub struct Submitted {
    /// The script (written to `DIR/slurm/array.sh`).
    pub script: Option<String>,
    /// Runs whose result was there.
    pub skipped: usize,
    /// Runs in the array.
    pub submitted: usize,
    /// What sbatch printed (its job id).
    pub sbatch: String,
}

/// Prepares `dir`, writes the script for what is missing and, unless `dry_run`, submits it.
pub fn submit(
    study: &Study,
    dir: &Path,
    opts: &SlurmOptions,
    dry_run: bool,
) -> Result<Submitted, StudyError> {
    let todo = if dry_run && !dir.join("study.json").exists() {
        (0..study.runs.len()).collect()
    } else {
        folder::open(study, dir, !dry_run)?;
        missing(study, dir)
    };
    let script = script(study, dir, &todo, opts);
    let mut out = Submitted {
        script: script.clone(),
        skipped: study.runs.len() - todo.len(),
        submitted: todo.len(),
        sbatch: String::new(),
    };
    let (Some(text), false) = (script, dry_run) else {
        return Ok(out);
    };
    folder::remove_partial(dir);
    let sdir = dir.join("slurm");
    std::fs::create_dir_all(&sdir).map_err(|source| StudyError::Write {
        path: sdir.clone(),
        source,
    })?;
    let path = sdir.join("array.sh");
    std::fs::write(&path, text).map_err(|source| StudyError::Write {
        path: path.clone(),
        source,
    })?;
    let mut cmd = Command::new("sbatch");
    if opts.wait {
        cmd.arg("--wait");
    }
    let o = cmd
        .arg(&path)
        .output()
        .map_err(|source| StudyError::Spawn {
            what: "sbatch (is Slurm installed?)".into(),
            source,
        })?;
    out.sbatch = String::from_utf8_lossy(&o.stdout).trim().to_string();
    // `--wait` exits non-zero when an array task failed; the status says which.
    let submitted = out.sbatch.starts_with("Submitted");
    if !(o.status.success() || opts.wait && submitted) {
        return Err(StudyError::Scheduler(format!(
            "{} {}",
            out.sbatch,
            String::from_utf8_lossy(&o.stderr).trim()
        )));
    }
    Ok(out)
}
