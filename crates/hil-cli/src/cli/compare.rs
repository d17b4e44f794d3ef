//! `hil-cli compare`: a thin front to the study. The feet are the one factor of a study
//! (`--seeds` repeats, the first two strides left out), written as `DIR/compare.toml`, run
//! by the local executor into `DIR` and reported there (`DIR/report/index.html`).

use super::error::{CliError, IoFailure};
use super::outputs::print_stdout;
use super::study::{report, run_local_front};
use clap::Args;
use hil_study::local::LocalOptions;
use hil_study::Study;
use std::path::{Path, PathBuf};

/// The arguments of `compare`.
#[derive(Args)]
pub struct CompareArgs {
    /// Run config (TOML); the embedded configs/run-default.toml when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The feet, comma-separated: c-walk, soft, rigid (shipped) or foot config files.
    #[arg(long, value_delimiter = ',', required = true)]
    feet: Vec<String>,
    /// Gait cycles per run.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    strides: u32,
    /// Runs per foot, differing only in the seed of the sensor noise (2 or more: the CIs and
    /// p-values are over the runs).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    seeds: u32,
    /// Runs at once (default: the core count).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=256))]
    jobs: Option<u32>,
    /// The study folder: compare.toml, the runs (results and recordings), the report.
    #[arg(long)]
    out: PathBuf,
}

/// A path as the study file gives it: absolute, as TOML text.
fn absolute(p: &Path) -> String {
    let p = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    toml::Value::String(p.display().to_string()).to_string()
}

/// Writes the study of the feet, runs what is missing of it, reports it.
pub fn compare_command(args: CompareArgs) -> Result<(), CliError> {
    let base = args
        .config
        .as_deref()
        .map_or_else(|| "\"default\"".to_string(), absolute);
    let feet: Vec<String> = args
        .feet
        .iter()
        .map(|f| match f.as_str() {
            "c-walk" | "soft" | "rigid" => toml::Value::String(f.clone()).to_string(),
            file => absolute(Path::new(file)),
        })
        .collect();
    let text = format!(
        "# hil-cli compare --feet {} --strides {} --seeds {}\nname = \"compare\"\nbase = {base}\n\
         mode = \"hil\"\nstrides = {}\nskip_strides = {}\nseeds = {}\ndesign = \"full\"\n\
         record = true\n\n[factors]\nfoot = [{}]\n",
        args.feet.join(","),
        args.strides,
        args.seeds,
        args.strides,
        args.strides.saturating_sub(1).min(2),
        args.seeds,
        feet.join(", ")
    );
    let study = Study::from_toml_str(&text, "compare", Path::new("."))?;
    // A folder of another study is refused before the study file is written into it.
    hil_study::folder::open(&study, &args.out, true)?;
    let file = args.out.join("compare.toml");
    hil_report::study::write_text(&file, text.as_bytes())?;
    let opts = LocalOptions {
        program: std::env::current_exe().map_err(IoFailure::Exe)?,
        study_file: file,
        jobs: args.jobs.map_or_else(
            || std::thread::available_parallelism().map_or(1, |n| n.get()),
            |n| n as usize,
        ),
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
    };
    run_local_front(&study, &args.out, &opts)?;
    print_stdout(&report(&args.out, None)?)?;
    let data = hil_report::study::load(&args.out)?;
    let status = hil_study::status::status_text(&args.out)?;
    print_stdout(&(status + &hil_report::study::conditions_table(&data)))
}
