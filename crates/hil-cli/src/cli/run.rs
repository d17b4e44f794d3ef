//! `hil-cli run`: the HiL test, the amputee model walking on the virtual bench.

use super::args::{Outputs, RunSetup};
use super::error::{CliError, IoFailure};
use super::outputs::{finish_recorder, print_stdout, start_recorder};
use clap::Args;
use hil_cli::record::{for_run, Overflow};
use hil_cli::run::{comparison_table, human_summary, run_hil};
use hil_cli::sim::simulate;
use hil_cli::trace::{write_hil_header, write_hil_row};
use std::time::Instant;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

/// The arguments of `run`.
#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    setup: RunSetup,
    /// Accepted for compatibility: the run is in one process.
    #[arg(long)]
    in_process: bool,
    #[command(flatten)]
    outputs: Outputs,
}

/// Runs the HiL test, writes the outputs, prints the summary and the comparison with the
/// numerical twin.
pub fn run(args: RunArgs) -> Result<(), CliError> {
    let RunArgs {
        setup,
        in_process: _,
        outputs,
    } = args;
    let config = setup.load()?;
    let strides = setup.strides;
    let mut recorder = match outputs.record_to() {
        None => None,
        Some(out) => {
            let (info, scene) = for_run(&config, strides)?;
            Some(start_recorder(info, Some(scene), out, Overflow::Drop)?)
        }
    };
    // The trace is streamed to a temporary file, renamed only when the run is complete.
    let mut csv = outputs.create_csv()?;
    let mut write_error = match csv.as_mut() {
        Some(f) => write_hil_header(f.writer()).err(),
        None => None,
    };
    let started = Instant::now();
    let mut last_progress = started;
    let report = run_hil(&config, StopRule::Strides(strides), |t| {
        if let Some(r) = recorder.as_mut() {
            r.hil_tick(t);
        }
        if let (Some(f), None) = (csv.as_mut(), write_error.as_ref()) {
            write_error = write_hil_row(f.writer(), t).err();
        }
        // Progress for the user only (wall clock never enters the physics).
        if t.sample.tick % 500 == 0 && last_progress.elapsed().as_secs_f64() > 2.0 {
            last_progress = Instant::now();
            eprintln!(
                "  ... model time {:.2} s, wall {:.1} s",
                t.sample.time_s,
                started.elapsed().as_secs_f64()
            );
        }
    })?;
    if let Some(e) = write_error {
        return Err(IoFailure::Csv(e).into());
    }
    let twin = simulate(
        &config.model_config(),
        ModelKind::Amputee,
        StopRule::Strides(strides),
        None,
    );
    let summary = report.summary_json();
    outputs.commit(csv, &summary)?;
    let mut text = human_summary(&report);
    match &twin {
        Ok(t) => text.push_str(&comparison_table(&report, t)),
        Err(e) => text.push_str(&format!("(no twin to compare: {e})\n")),
    }
    if let Some(r) = recorder {
        text.push_str(&finish_recorder(r, Some(&report.hil.supervisor), &summary)?);
    }
    print_stdout(&text)?;
    if let Some(e) = &report.sim.outcome.diverged {
        return Err(CliError::ModelDiverged(e.clone()));
    }
    if report.safety_stop() {
        return Err(CliError::SafetyStop(report.hil.supervisor));
    }
    Ok(())
}
