//! `hil-cli study`: the front of `hil_study` (the study file, the runs, the executors, the
//! status) and `hil_report::study` (the statistics, figures and HTML page).

use super::error::{CliError, IoFailure};
use super::outputs::print_stdout;
use clap::{Args, Subcommand, ValueEnum};
use hil_study::local::{run_local, LocalOptions};
use hil_study::slurm::{submit, SlurmOptions};
use hil_study::{Study, StudyError};
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::PathBuf;

/// The arguments of `study`.
#[derive(Args)]
pub struct StudyArgs {
    #[command(subcommand)]
    command: StudyCommand,
}

#[derive(Subcommand)]
enum StudyCommand {
    /// Run what is missing of a study (each condition x seed a process), resumable.
    Run(RunArgs),
    /// One run of a study (what each executor starts; a Slurm array task).
    Task(TaskArgs),
    /// Strides, conditions and comparisons (CSV), figures, one HTML page.
    Report(ReportArgs),
    /// What is done, running, failed or missing.
    Status(StatusArgs),
}

/// Where the runs go.
#[derive(Clone, Copy, ValueEnum)]
enum Executor {
    /// Processes on this machine, `--jobs` at once.
    Local,
    /// A Slurm job array (`sbatch`), one array task per run, on a shared folder.
    Slurm,
}

#[derive(Args)]
struct RunArgs {
    /// The study file (TOML).
    study: PathBuf,
    /// The study folder (results, recordings, logs).
    #[arg(long)]
    out: PathBuf,
    /// Runs at once (local; default: the core count).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=256))]
    jobs: Option<u32>,
    /// Local processes or a Slurm job array.
    #[arg(long, value_enum, default_value = "local")]
    executor: Executor,
    /// Slurm: the partition.
    #[arg(long)]
    partition: Option<String>,
    /// Slurm: at most this many array tasks at once (`--array=...%M`).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100000))]
    max_parallel: Option<u32>,
    /// Slurm: print the sbatch script, submit nothing.
    #[arg(long)]
    dry_run: bool,
    /// Slurm: wait until the array has ended (`sbatch --wait`).
    #[arg(long)]
    wait: bool,
}

#[derive(Args)]
struct TaskArgs {
    /// The study file (TOML).
    study: PathBuf,
    /// The run's index (0-based; `$SLURM_ARRAY_TASK_ID`).
    #[arg(long)]
    index: usize,
    /// The study folder.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct ReportArgs {
    /// The study folder.
    dir: PathBuf,
    /// Where the report goes (default: DIR/report).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct StatusArgs {
    /// The study folder.
    dir: PathBuf,
}

/// Runs the `study` subcommand.
pub fn study(args: StudyArgs) -> Result<(), CliError> {
    match args.command {
        StudyCommand::Run(a) => run(a),
        StudyCommand::Task(a) => {
            let study = Study::load(&a.study)?;
            let done = hil_study::task::run_task(&study, a.index, &a.out)?;
            let spec = &study.runs[a.index];
            print_stdout(&format!(
                "run {} ({} seed {}, {}): {done:?}\n",
                a.index, study.conditions[spec.condition].name, spec.seed, spec.hash
            ))
        }
        StudyCommand::Report(a) => print_stdout(&report(&a.dir, a.out)?),
        StudyCommand::Status(a) => print_stdout(&hil_study::status::status_text(&a.dir)?),
    }
}

/// Writes the report of the study in `dir` (into `out`, default `dir/report`); what to print.
pub fn report(dir: &std::path::Path, out: Option<PathBuf>) -> Result<String, CliError> {
    let data = hil_report::study::load(dir)?;
    let out = out.unwrap_or_else(|| dir.join("report"));
    let files = hil_report::study_page::write_report(&data, &out)?;
    Ok(hil_report::study::summary_text(&data, files.len(), &out))
}

fn run(a: RunArgs) -> Result<(), CliError> {
    let study = Study::load(&a.study)?;
    let program = std::env::current_exe().map_err(IoFailure::Exe)?;
    let head = format!(
        "study {} ({}): {} conditions x {} seeds = {} runs of {} strides\n",
        study.name,
        study.hash,
        study.conditions.len(),
        study.seeds.len(),
        study.runs.len(),
        study.strides
    );
    match a.executor {
        Executor::Local => {
            let jobs = a.jobs.map_or_else(
                || std::thread::available_parallelism().map_or(1, |n| n.get()),
                |n| n as usize,
            );
            let opts = LocalOptions {
                program,
                study_file: a.study.clone(),
                jobs,
                progress: std::io::stderr().is_terminal(),
            };
            print_stdout(&head)?;
            run_local_front(&study, &a.out, &opts)
        }
        Executor::Slurm => {
            let opts = SlurmOptions {
                program,
                study_file: a.study.clone(),
                partition: a.partition,
                max_parallel: a.max_parallel,
                wait: a.wait,
            };
            let s = submit(&study, &a.out, &opts, a.dry_run)?;
            let mut text = head;
            match (&s.script, a.dry_run) {
                (None, _) => text.push_str("nothing missing; nothing submitted\n"),
                (Some(script), true) => text.push_str(script),
                (Some(_), false) => {
                    let _ = writeln!(
                        text,
                        "{}: {} array tasks ({} done before); `hil-cli study status {}`",
                        s.sbatch,
                        s.submitted,
                        s.skipped,
                        a.out.display()
                    );
                }
            }
            print_stdout(&text)
        }
    }
}

/// Runs what is missing of `study` in `dir` on this machine, prints what ran; the runs whose
/// process ended without a result are the error.
pub fn run_local_front(
    study: &Study,
    dir: &std::path::Path,
    opts: &LocalOptions,
) -> Result<(), CliError> {
    let s = run_local(study, dir, opts)?;
    print_stdout(&s.text(dir))?;
    match s.failures_text() {
        None => Ok(()),
        Some(text) => Err(IoFailure::Study(StudyError::TasksFailed(text)).into()),
    }
}
