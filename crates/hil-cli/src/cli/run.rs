//! `hil-cli run`: the HiL test, the amputee model walking on the virtual bench.

use super::args::{Outputs, RunSetup};
use super::error::{CliError, IoFailure};
use super::outputs::{finish_recorder, print_stdout};
use clap::Args;
use hil_cli::record::live::{self, LiveServer, BACKLOG_MESSAGES};
use hil_cli::record::Recorder;
use hil_cli::record::{default_path, for_run, Outputs as RecordOutputs, Overflow, RecordError};
use hil_cli::run::{comparison_table, human_summary, run_hil};
use hil_cli::run_config::RunConfig;
use hil_cli::sim::simulate;
use hil_cli::trace::{write_hil_header, write_hil_row};
use std::net::SocketAddr;
use std::path::PathBuf;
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
    /// Serve the run live to Foxglove (its WebSocket protocol) at ADDR while it goes on
    /// [default: 127.0.0.1:8765; port 0: a free one]; with or without the recording.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = live::DEFAULT_ADDR, value_parser = parse_live_addr)]
    live: Option<SocketAddr>,
    /// With --live: wait until a viewer subscribes to a channel before the run starts.
    #[arg(long, requires = "live")]
    live_wait: bool,
}

fn parse_live_addr(s: &str) -> Result<SocketAddr, String> {
    live::parse_addr(s).map_err(|e| e.to_string())
}

/// The recorder of a run: its file (`record`: `Some(out)`, the default path for `None`) and/or
/// its live view at `live` (waiting for a viewer if `wait`); `None` for neither.
fn start_run_recorder(
    config: &RunConfig,
    strides: u32,
    record: Option<Option<PathBuf>>,
    live: Option<SocketAddr>,
    wait: bool,
) -> Result<Option<Recorder>, CliError> {
    if record.is_none() && live.is_none() {
        return Ok(None);
    }
    let (info, scene) = for_run(config, strides)?;
    let server = match live {
        Some(addr) => Some(
            LiveServer::start(addr, BACKLOG_MESSAGES, &info.description())
                .map_err(RecordError::from)?,
        ),
        None => None,
    };
    let outputs = RecordOutputs {
        file: record.map(|out| out.unwrap_or_else(|| default_path(&info))),
        live: server,
    };
    let r = Recorder::start_outputs(outputs, &info, Some(scene), Overflow::Drop)?;
    if let Some(l) = r.live() {
        eprintln!(
            "live view: {} (Foxglove: Open connection -> Foxglove WebSocket)",
            l.url()
        );
        if wait {
            eprintln!("waiting for a viewer to subscribe to a channel ...");
            l.wait_for_subscriber(None);
        }
    }
    Ok(Some(r))
}

/// Runs the HiL test, writes the outputs, prints the summary and the comparison with the
/// numerical twin.
pub fn run(args: RunArgs) -> Result<(), CliError> {
    let RunArgs {
        setup,
        in_process: _,
        outputs,
        live,
        live_wait,
    } = args;
    let config = setup.load()?;
    let strides = setup.strides;
    let mut recorder = start_run_recorder(&config, strides, outputs.record_to(), live, live_wait)?;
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
