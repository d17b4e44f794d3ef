//! `hil-cli report`: recordings read back, their gait-metrics table, CSV per channel, figures.

use super::error::{BadInput, CliError};
use super::outputs::{print_stdout, write_summary};
use clap::Args;
use hil_report::plots::write_plots;
use hil_report::report::{load, report_text, write_csvs, Loaded};
use std::path::PathBuf;

/// The arguments of `report`.
#[derive(Args)]
pub struct ReportArgs {
    /// The recordings (MCAP files written by `run` or `sim`).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Write the summary here (JSON).
    #[arg(long)]
    summary_json: Option<PathBuf>,
    /// Write one CSV per channel into this folder (a subfolder per file for several).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Draw the paper's Figures 7-10 into this folder (PNG and SVG).
    #[arg(long)]
    plots: Option<PathBuf>,
}

/// Prints the table and writes the outputs; a cut recording is reported, then an error.
pub fn report(args: ReportArgs) -> Result<(), CliError> {
    let runs = args
        .files
        .iter()
        .map(|f| load(f))
        .collect::<Result<Vec<_>, _>>()?;
    let mut text = report_text(&runs);
    let written = write_outputs(&args, &runs, &mut text);
    print_stdout(&text)?;
    written?;
    match runs.iter().find(|r| r.recording.cut.is_some()) {
        Some(r) => Err(BadInput::Cut {
            path: r.recording.path.clone(),
            reason: r.recording.cut.clone().unwrap_or_default(),
        }
        .into()),
        None => Ok(()),
    }
}

/// The summary, the CSV files and the figures asked for; what was written goes into `text`.
fn write_outputs(args: &ReportArgs, runs: &[Loaded], text: &mut String) -> Result<(), CliError> {
    if let Some(path) = &args.summary_json {
        let summary = serde_json::json!({
            "recordings": runs.iter().map(|r| r.summary_json()).collect::<Vec<_>>()
        });
        write_summary(path, &summary)?;
    }
    if let Some(dir) = &args.csv {
        for r in runs {
            let d = if runs.len() == 1 {
                dir.clone()
            } else {
                dir.join(r.label())
            };
            let n = write_csvs(r, &d)?.len();
            text.push_str(&format!("wrote {n} CSV files into {}\n", d.display()));
        }
    }
    if let Some(dir) = &args.plots {
        let n = write_plots(runs, dir)?.len();
        text.push_str(&format!("wrote {n} figures into {}\n", dir.display()));
    }
    Ok(())
}
