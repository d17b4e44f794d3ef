//! `hil-cli compare`: the HiL with several feet in parallel, the gait metrics' stride-to-stride
//! statistics side by side.

use super::args::RunSetup;
use super::error::{BadInput, CliError, IoFailure};
use super::outputs::{print_stdout, write_summary};
use clap::Args;
use hil_report::compare::compare;
use hil_run::output::AtomicFile;
use hil_run::run_config::foot_from_arg;
use std::io::Write;
use std::path::PathBuf;

/// The arguments of `compare`.
#[derive(Args)]
pub struct CompareArgs {
    #[command(flatten)]
    setup: RunSetup,
    /// The feet, comma-separated: c-walk, soft, rigid (shipped) or foot config files.
    #[arg(long, value_delimiter = ',', required = true)]
    feet: Vec<String>,
    /// Threads (default: one per core).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    threads: Option<u32>,
    /// Write the comparison here (JSON).
    #[arg(long)]
    summary_json: Option<PathBuf>,
    /// Write the table here (CSV: metric, foot, n, mean, std, differs_from).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Record each foot's run into this folder as `<foot>.mcap` (`hil-cli report` then draws
    /// the feet on the same axes).
    #[arg(long)]
    record_dir: Option<PathBuf>,
}

/// Runs every foot, prints the table, writes the outputs.
pub fn compare_command(args: CompareArgs) -> Result<(), CliError> {
    if args.setup.foot_given() {
        return Err(BadInput::Foot(hil_run::config::ConfigError::Parse {
            origin: "--foot".into(),
            message: "compare takes --feet (a list), not --foot".into(),
        })
        .into());
    }
    let config = args.setup.load()?;
    let feet = args
        .feet
        .iter()
        .map(|f| foot_from_arg(f).map_err(BadInput::Foot))
        .collect::<Result<Vec<_>, _>>()?;
    let threads = args.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |n| n as usize,
    );
    let started = std::time::Instant::now();
    let dir = args.record_dir.as_deref();
    let c = compare(&config, &feet, args.setup.strides, threads, dir, |line| {
        eprintln!("{line} ({:.1} s)", started.elapsed().as_secs_f64());
    });
    if let Some(path) = &args.summary_json {
        write_summary(path, &c)?;
    }
    if let Some(path) = &args.csv {
        let written = AtomicFile::create(path).and_then(|mut f| {
            f.writer().write_all(c.csv().as_bytes())?;
            f.commit()
        });
        written.map_err(|source| IoFailure::Write {
            what: "CSV",
            path: path.clone(),
            source,
        })?;
    }
    let mut text = c.table();
    let recorded: Vec<String> = c
        .feet
        .iter()
        .filter_map(|f| f.recording.as_ref().map(|p| p.display().to_string()))
        .collect();
    if !recorded.is_empty() {
        text.push_str(&format!(
            "recorded {}\n(all feet on the same axes: hil-cli report {} --plots DIR)\n",
            recorded.join(", "),
            recorded.join(" ")
        ));
    }
    print_stdout(&text)?;
    // Asked for recordings: every foot has its file, or the command fails naming it.
    match c
        .feet
        .iter()
        .find(|f| dir.is_some() && f.recording.is_none())
    {
        Some(f) => Err(IoFailure::CompareRecording {
            foot: f.foot.clone(),
            why: f.error.clone().unwrap_or_default(),
        }
        .into()),
        None => Ok(()),
    }
}
