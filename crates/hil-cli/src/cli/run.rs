//! `hil-cli run`: the HiL test, the amputee model walking on the virtual bench.

use super::args::{Outputs, RunSetup};
use super::error::{CliError, IoFailure};
use super::outputs::{finish_recorder, outcome, print_stdout, report_text};
use super::process::CouplingArgs;
use clap::{Args, ValueEnum};
use hil_ipc::launch::{fresh_run_id, launch, LaunchArgs};
use hil_record::live;
use hil_record::{default_path, for_run, start_for_run, Recorder};
use hil_run::run::run_hil;
use hil_run::run_config::RunConfig;
use hil_run::trace::{write_hil_header, write_hil_row};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Instant;
use vpp_model::sim::StopRule;

/// The arguments of `run`.
#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    setup: RunSetup,
    /// Run everything in this one process (the default: the model, the transfer system, the
    /// bench and the recorder as four processes over iceoryx2, in lockstep).
    #[arg(long)]
    in_process: bool,
    #[command(flatten)]
    coupling: CouplingArgs,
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
    /// With --clock realtime: what missed control deadlines do (overrides the config's
    /// `transfer.realtime.on_overrun`): `stop` parks the run after
    /// `max_missed_control_ticks` within `window_control_ticks` (exit 4), `continue` completes
    /// it marked "not real time".
    #[arg(long, value_enum)]
    on_overrun: Option<OnOverrunArg>,
}

/// What missed real-time deadlines do.
#[derive(Clone, Copy, ValueEnum)]
pub enum OnOverrunArg {
    /// Stop safely and park (exit 4).
    Stop,
    /// Complete the run, marked "not real time".
    Continue,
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
    let file = match record {
        None => None,
        Some(Some(p)) => Some(p),
        Some(None) => Some(default_path(&for_run(config, strides)?.0)),
    };
    Ok(start_for_run(config, strides, file, live, wait, false)?)
}

/// Runs the HiL test, writes the outputs, prints the summary and the comparison with the
/// numerical twin.
pub fn run(args: RunArgs) -> Result<(), CliError> {
    let RunArgs {
        setup,
        in_process,
        coupling,
        outputs,
        live,
        live_wait,
        on_overrun,
    } = args;
    let mut config = setup.load()?;
    if let Some(o) = on_overrun {
        config.transfer.realtime.on_overrun = match o {
            OnOverrunArg::Stop => transfer::OnOverrun::Stop,
            OnOverrunArg::Continue => transfer::OnOverrun::Continue,
        };
    }
    let strides = setup.strides;
    if !in_process {
        return run_processes(&config, strides, &coupling, &outputs, live, live_wait);
    }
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
    let summary = report.summary_json();
    outputs.commit(csv, &summary)?;
    let mut text = report_text(&config, &report, strides);
    if let Some(r) = recorder {
        text.push_str(&finish_recorder(r, Some(&report.hil.supervisor), &summary)?);
    }
    print_stdout(&text)?;
    outcome(&report)
}

/// Seconds of the machine check before a real-time run.
const FLOOR_CHECK_S: f64 = 0.5;

/// Before a real-time run: an idle thread on each core with the bench's real-time set-up paced
/// on the 0.2 ms slots for [`FLOOR_CHECK_S`] (`bench ipc`'s machine floor). A machine that
/// wakes one later than the control period cannot hold the run's deadlines either: say so, and
/// what the overrun strategy will do.
fn check_machine_floor(config: &RunConfig) {
    let floor = hil_ipc::perf::machine_floor(FLOOR_CHECK_S);
    let period_us = config.control_period_s() * 1e6;
    let late = floor.late_over_control_period;
    if late == 0 && floor.lateness.p99_us <= period_us {
        return;
    }
    let r = &config.transfer.realtime;
    eprintln!(
        "WARNING: this machine cannot hold the real-time deadlines: idle real-time threads \
         (one on each core) paced on the {:.1} ms slots for {FLOOR_CHECK_S} s woke later \
         than the {:.1} ms control period {late} times (lateness p99 {:.0} us, max {:.0} us). Expect missed \
         control deadlines: with --on-overrun {} the run {}. `hil-cli bench ipc` measures \
         the floor longer; a machine with isolated cores (isolcpus, nohz_full), a PREEMPT_RT \
         kernel and no other load holds them.",
        transfer::BASE_TICK_S * 1e3,
        period_us * 1e-3,
        floor.lateness.p99_us,
        floor.lateness.max_us,
        r.on_overrun.name(),
        match r.on_overrun {
            transfer::OnOverrun::Stop => format!(
                "stops after {} misses within {} control ticks (exit 4)",
                r.max_missed_control_ticks, r.window_control_ticks
            ),
            transfer::OnOverrun::Continue => "completes, marked \"not real time\"".to_string(),
        }
    );
}

/// The run as four processes ([`launch`]): prints what the transfer process and the recorder
/// printed; a process that died is named in the error.
fn run_processes(
    config: &RunConfig,
    strides: u32,
    coupling: &CouplingArgs,
    outputs: &Outputs,
    live: Option<SocketAddr>,
    live_wait: bool,
) -> Result<(), CliError> {
    let out = match outputs.record_to() {
        None => None,
        Some(Some(p)) => Some(p),
        Some(None) => Some(default_path(&for_run(config, strides)?.0)),
    };
    if matches!(coupling.clock, super::process::ClockArg::Realtime) {
        check_machine_floor(config);
    }
    let exe = std::env::current_exe().map_err(IoFailure::Exe)?;
    let launched = launch(
        &exe,
        &LaunchArgs {
            config_toml: toml::to_string(config)
                .map_err(|e| IoFailure::ConfigToml(e.to_string()))?,
            strides,
            out,
            csv: outputs.csv.clone(),
            summary_json: outputs.summary_json.clone(),
            live,
            live_wait,
            ipc: coupling.options(fresh_run_id(), config.control_period_s()),
        },
    )?;
    print_stdout(&launched.transfer_stdout)?;
    print_stdout(&launched.recorder_stdout)?;
    if let Some(t) = hil_ipc::launch::timing_of(&launched.bench_stdout) {
        print_stdout(&hil_ipc::launch::timing_text(&t))?;
    }
    if let Some(code) = launched.failed {
        return Err(CliError::Exited(code));
    }
    if let Some((process, why)) = launched.fault {
        return Err(CliError::ProcessFault { process, why });
    }
    match launched.transfer_code {
        Some(0) => Ok(()),
        code => Err(CliError::Exited(code.map_or(1, |c| c.clamp(1, 255) as u8))),
    }
}
