//! `hil-cli`: the command-line front end of the prosthetic-foot HiL bench.
//!
//! Exit status: 0 the command ran (a fall is a result, see the summary), 1 a run-time failure
//! (I/O), 2 bad input (arguments, config file, config values), 3 the model diverged, 4 (`run`)
//! the safety supervisor stopped the run (its reason is printed).

use anyhow::Context;
use clap::{Args, Parser, Subcommand, ValueEnum};
use hil_cli::config::HilConfig;
use hil_cli::output::AtomicFile;
use hil_cli::record::{Overflow, RecordError, Recorder, RunInfo};
use hil_cli::sim::{simulate, simulate_with, SimError};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

#[derive(Parser)]
#[command(
    name = "hil-cli",
    version,
    about = "Hardware-in-the-loop bench for prosthetic feet"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum ModelArg {
    /// The original VPP biped (Maus et al. 2010).
    Vpp,
    /// The amputee model of Insam et al. (2021) with the analytic foot.
    Amputee,
}

#[derive(Clone, Copy, ValueEnum)]
enum FidelityArg {
    /// Every leg a cylinder and a piston on its joints.
    Full,
    /// The legs as force elements, their masses lumped into the plate (about 3x cheaper).
    Lean,
}

impl From<FidelityArg> for virtual_bench::Fidelity {
    fn from(f: FidelityArg) -> Self {
        match f {
            FidelityArg::Full => virtual_bench::Fidelity::Full,
            FidelityArg::Lean => virtual_bench::Fidelity::Lean,
        }
    }
}

/// What `run` and `sim` write: the trace, the summary, the recording.
#[derive(Args)]
struct Outputs {
    /// Write the trace at every model step (0.2 ms) here (CSV, units in the header).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write the summary here (JSON).
    #[arg(long)]
    summary_json: Option<PathBuf>,
    /// Record the run to this MCAP file (default: runs/<command>-<foot>-<config hash>.mcap).
    #[arg(long, conflicts_with = "no_record")]
    out: Option<PathBuf>,
    /// Do not record the run.
    #[arg(long)]
    no_record: bool,
}

/// What `run` and `bench` set up: the config, the foot, the strides, the scene's fidelity.
#[derive(Args)]
struct RunSetup {
    /// Run config (TOML); the embedded configs/run-default.toml when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The foot: c-walk, soft, rigid (shipped) or a foot config file.
    #[arg(long)]
    foot: Option<String>,
    /// Gait cycles to run, each from left midstance to the next left midstance.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    strides: u32,
    /// The rapier scene's fidelity (overrides the bench config's `physics.fidelity`).
    #[arg(long, value_enum)]
    fidelity: Option<FidelityArg>,
}

#[derive(Subcommand)]
enum Command {
    /// Benchmark the HiL stride: wall time against simulated time, the share of each part.
    Bench {
        #[command(flatten)]
        setup: RunSetup,
        /// Write the figures here (JSON).
        #[arg(long)]
        summary_json: Option<PathBuf>,
        /// Instead: time the stride without and with MCAP recording, side by side (best of 3).
        #[arg(long)]
        recording: bool,
    },
    /// The HiL test: the amputee model walking on the virtual bench (platform, sensor, foot).
    Run {
        #[command(flatten)]
        setup: RunSetup,
        /// Accepted for compatibility: the run is in one process.
        #[arg(long)]
        in_process: bool,
        #[command(flatten)]
        outputs: Outputs,
    },
    /// Read recordings back: the gait-metrics table (side by side for several), CSV, figures.
    Report {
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
    },
    /// Re-run the model against a recording's interface wrenches; exit 0 if it reproduces
    /// the recorded model trajectory bit for bit, 5 if not.
    Replay {
        /// The recording.
        file: PathBuf,
    },
    /// Simulate the walking model alone (no bench).
    Sim {
        /// Which model.
        #[arg(long, value_enum, default_value = "amputee")]
        model: ModelArg,
        /// Config file (TOML); the embedded configs/default.toml when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Gait cycles to run, each from left midstance to the next left midstance.
        #[arg(long, conflicts_with = "steps", value_parser = clap::value_parser!(u32).range(1..))]
        strides: Option<u32>,
        /// Stop after this many touch-downs instead.
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        steps: Option<u32>,
        #[command(flatten)]
        outputs: Outputs,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Report {
            files,
            summary_json,
            csv,
            plots,
        } => report_command(&files, summary_json, csv, plots),
        Command::Replay { file } => replay_command(&file),
        Command::Run {
            setup:
                RunSetup {
                    config,
                    foot,
                    strides,
                    fidelity,
                },
            in_process: _,
            outputs:
                Outputs {
                    csv,
                    summary_json,
                    out,
                    no_record,
                },
        } => match load_run_config(config, foot, fidelity) {
            Ok(c) => run_command(&c, strides, csv, summary_json, (!no_record).then_some(out)),
            Err(code) => code,
        },
        Command::Bench {
            setup:
                RunSetup {
                    config,
                    foot,
                    strides,
                    fidelity,
                },
            summary_json,
            recording,
        } => match load_run_config(config, foot, fidelity) {
            Ok(c) if recording => bench_recording_command(&c, strides, summary_json),
            Ok(c) => bench_command(&c, strides, summary_json),
            Err(code) => code,
        },
        Command::Sim {
            model,
            config,
            strides,
            steps,
            outputs:
                Outputs {
                    csv,
                    summary_json,
                    out,
                    no_record,
                },
        } => {
            let config = match HilConfig::load(config.as_deref()) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let kind = match model {
                ModelArg::Vpp => ModelKind::Vpp,
                ModelArg::Amputee => ModelKind::Amputee,
            };
            let stop = match (strides, steps) {
                (_, Some(n)) => StopRule::Steps(n),
                (Some(n), None) => StopRule::Strides(n),
                (None, None) => StopRule::Strides(1),
            };
            // Both outputs are written to temporary files and renamed only when the run and
            // both files are complete: an error leaves neither.
            let mut csv_file = match csv.as_deref().map(AtomicFile::create).transpose() {
                Ok(f) => f,
                Err(e) => {
                    eprintln!(
                        "error: cannot create CSV file {}: {e}",
                        csv.as_ref().unwrap().display()
                    );
                    return ExitCode::from(1);
                }
            };
            let mut recorder = if no_record {
                None
            } else {
                match start_recorder(
                    hil_cli::record::for_sim(&config, kind, stop),
                    None,
                    out,
                    hil_cli::record::Overflow::Wait,
                ) {
                    Ok(r) => Some(r),
                    Err(code) => return code,
                }
            };
            let report = match simulate_with(
                &config,
                kind,
                stop,
                csv_file
                    .as_mut()
                    .map(|f| f.writer() as &mut dyn std::io::Write),
                |s, e| {
                    if let Some(r) = recorder.as_mut() {
                        r.model_tick(s, e);
                    }
                },
            ) {
                Ok(r) => r,
                Err(e @ SimError::Config(_)) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(1);
                }
            };
            let written = (|| -> anyhow::Result<()> {
                let json = summary_json
                    .as_ref()
                    .map(|path| -> anyhow::Result<(AtomicFile, &PathBuf)> {
                        let mut f = AtomicFile::create(path).with_context(|| {
                            format!("cannot create summary file {}", path.display())
                        })?;
                        serde_json::to_writer_pretty(f.writer(), &report.summary_json())
                            .with_context(|| {
                                format!("cannot write summary file {}", path.display())
                            })?;
                        writeln!(f.writer())?;
                        Ok((f, path))
                    })
                    .transpose()?;
                if let (Some(f), Some(path)) = (csv_file.take(), csv.as_ref()) {
                    f.commit()
                        .with_context(|| format!("cannot write CSV file {}", path.display()))?;
                }
                if let Some((f, path)) = json {
                    f.commit()
                        .with_context(|| format!("cannot write summary file {}", path.display()))?;
                }
                Ok(())
            })();
            if let Err(e) = written {
                eprintln!("error: {e:#}");
                return ExitCode::from(1);
            }
            let mut text = report.human_summary();
            if let Some(r) = recorder {
                match finish_recorder(r, None, &report.summary_json()) {
                    Ok(line) => text.push_str(&line),
                    Err(code) => return code,
                }
            }
            let mut out = std::io::stdout().lock();
            if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
                eprintln!("error: cannot write to standard output: {e}");
                return ExitCode::from(1);
            }
            if report.outcome.diverged.is_some() {
                return ExitCode::from(3);
            }
            ExitCode::SUCCESS
        }
    }
}

/// The run config with the `--foot` override; errors are bad input (exit 2).
fn load_run_config(
    config: Option<PathBuf>,
    foot: Option<String>,
    fidelity: Option<FidelityArg>,
) -> Result<hil_cli::run_config::RunConfig, ExitCode> {
    let mut config = hil_cli::run_config::RunConfig::load(config.as_deref()).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })?;
    if let Some(f) = foot {
        config.foot = hil_cli::run_config::foot_from_arg(&f).map_err(|e| {
            eprintln!("error: --foot: {e}");
            ExitCode::from(2)
        })?;
    }
    if let Some(f) = fidelity {
        config.bench.physics.fidelity = f.into();
    }
    Ok(config)
}

fn bench_command(
    config: &hil_cli::run_config::RunConfig,
    strides: u32,
    summary_json: Option<PathBuf>,
) -> ExitCode {
    let report = match hil_cli::bench::bench(config, strides) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    print_figures(&report.table(), &report, summary_json)
}

fn run_command(
    config: &hil_cli::run_config::RunConfig,
    strides: u32,
    csv: Option<PathBuf>,
    summary_json: Option<PathBuf>,
    record: Option<Option<PathBuf>>,
) -> ExitCode {
    let mut recorder = match record {
        None => None,
        Some(out) => {
            let (info, scene) = match hil_cli::record::for_run(config, strides) {
                Ok((i, s)) => (Ok(i), Some(s)),
                Err(e) => (Err(e), None),
            };
            match start_recorder(info, scene, out, Overflow::Drop) {
                Ok(r) => Some(r),
                Err(code) => return code,
            }
        }
    };
    // The trace is streamed to a temporary file, renamed only when the run is complete.
    let mut csv_file = match csv.as_deref().map(AtomicFile::create).transpose() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot create CSV file: {e}");
            return ExitCode::from(1);
        }
    };
    let mut write_error: Option<std::io::Error> = None;
    if let Some(f) = csv_file.as_mut() {
        if let Err(e) = hil_cli::trace::write_hil_header(f.writer()) {
            write_error = Some(e);
        }
    }
    let started = std::time::Instant::now();
    let mut last_progress = started;
    let report = hil_cli::run::run_hil(config, StopRule::Strides(strides), |t| {
        if let Some(r) = recorder.as_mut() {
            r.hil_tick(t);
        }
        if let (Some(f), None) = (csv_file.as_mut(), write_error.as_ref()) {
            if let Err(e) = hil_cli::trace::write_hil_row(f.writer(), t) {
                write_error = Some(e);
            }
        }
        // Progress for the user only (wall clock never enters the physics).
        if t.sample.tick % 500 == 0 && last_progress.elapsed().as_secs_f64() > 2.0 {
            last_progress = std::time::Instant::now();
            eprintln!(
                "  ... model time {:.2} s, wall {:.1} s",
                t.sample.time_s,
                started.elapsed().as_secs_f64()
            );
        }
    });
    let report = match report {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(e) = write_error {
        eprintln!("error: cannot write the CSV trace: {e}");
        return ExitCode::from(1);
    }
    let twin = simulate(
        &config.model_config(),
        ModelKind::Amputee,
        StopRule::Strides(strides),
        None,
    );
    let written = (|| -> anyhow::Result<()> {
        if let Some(path) = summary_json.as_ref() {
            let mut f = AtomicFile::create(path)
                .with_context(|| format!("cannot create summary file {}", path.display()))?;
            serde_json::to_writer_pretty(f.writer(), &report.summary_json())?;
            writeln!(f.writer())?;
            f.commit()
                .with_context(|| format!("cannot write summary file {}", path.display()))?;
        }
        if let (Some(f), Some(path)) = (csv_file.take(), csv.as_ref()) {
            f.commit()
                .with_context(|| format!("cannot write CSV file {}", path.display()))?;
        }
        Ok(())
    })();
    if let Err(e) = written {
        eprintln!("error: {e:#}");
        return ExitCode::from(1);
    }
    let mut text = hil_cli::run::human_summary(&report);
    match &twin {
        Ok(t) => text.push_str(&hil_cli::run::comparison_table(&report, t)),
        Err(e) => text.push_str(&format!("(no twin to compare: {e})\n")),
    }
    if let Some(r) = recorder {
        match finish_recorder(r, Some(&report.hil.supervisor), &report.summary_json()) {
            Ok(line) => text.push_str(&line),
            Err(code) => return code,
        }
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        eprintln!("error: cannot write to standard output: {e}");
        return ExitCode::from(1);
    }
    if report.sim.outcome.diverged.is_some() {
        return ExitCode::from(3);
    }
    if report.safety_stop() {
        return ExitCode::from(4);
    }
    ExitCode::SUCCESS
}

/// Starts the recorder at `out` or the default path; errors are I/O (exit 1).
fn start_recorder(
    info: Result<RunInfo, RecordError>,
    scene: Option<hil_cli::record::BenchScene>,
    out: Option<PathBuf>,
    overflow: Overflow,
) -> Result<Recorder, ExitCode> {
    let info = info.map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(1)
    })?;
    let path = out.unwrap_or_else(|| hil_cli::record::default_path(&info));
    Recorder::start(&path, &info, scene, overflow).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(1)
    })
}

/// Closes the recording; the line to print, or exit 1.
fn finish_recorder(
    r: Recorder,
    supervisor: Option<&transfer::SupervisorState>,
    summary: &serde_json::Value,
) -> Result<String, ExitCode> {
    let path = r.path().to_path_buf();
    let stats = r.finish(supervisor, summary).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(1)
    })?;
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let mut line = format!(
        "recorded {} ({} ticks, {} messages, {:.2} MB)\n",
        path.display(),
        stats.ticks,
        stats.messages,
        size as f64 / 1e6
    );
    if stats.dropped_ticks > 0 {
        line.push_str(&format!(
            "WARNING: the recorder's queue overflowed: {} of {} ticks were dropped (not recorded)\n",
            stats.dropped_ticks, stats.ticks
        ));
    }
    if stats.waited_ticks > 0 {
        line.push_str(&format!(
            "(the simulation waited for the recorder on {} ticks)\n",
            stats.waited_ticks
        ));
    }
    Ok(line)
}

/// Exit status of a report error: a bad, cut or foreign file is bad input (2), a write 1.
fn report_error(e: &hil_cli::report::ReportError) -> ExitCode {
    eprintln!("error: {e}");
    match e {
        hil_cli::report::ReportError::Write { .. } | hil_cli::report::ReportError::Plot { .. } => {
            ExitCode::from(1)
        }
        hil_cli::report::ReportError::Read(hil_cli::record::read::ReadError::Io { .. }) => {
            ExitCode::from(2)
        }
        _ => ExitCode::from(2),
    }
}

fn report_command(
    files: &[PathBuf],
    summary_json: Option<PathBuf>,
    csv: Option<PathBuf>,
    plots: Option<PathBuf>,
) -> ExitCode {
    let mut runs = Vec::new();
    for f in files {
        match hil_cli::report::load(f) {
            Ok(r) => runs.push(r),
            Err(e) => return report_error(&e),
        }
    }
    let mut text = hil_cli::report::report_text(&runs);
    let outputs = (|| -> Result<(), hil_cli::report::ReportError> {
        if let Some(path) = &summary_json {
            let v = serde_json::json!({
                "recordings": runs.iter().map(|r| r.summary_json()).collect::<Vec<_>>()
            });
            let werr = |source| hil_cli::report::ReportError::Write {
                path: path.clone(),
                source,
            };
            let mut f = AtomicFile::create(path).map_err(werr)?;
            serde_json::to_writer_pretty(f.writer(), &v)
                .map_err(|e| werr(std::io::Error::other(e)))?;
            writeln!(f.writer()).map_err(werr)?;
            f.commit().map_err(werr)?;
        }
        if let Some(dir) = &csv {
            for r in &runs {
                let d = if runs.len() == 1 {
                    dir.clone()
                } else {
                    dir.join(r.label())
                };
                let n = hil_cli::report::write_csvs(r, &d)?.len();
                text.push_str(&format!("wrote {n} CSV files into {}\n", d.display()));
            }
        }
        if let Some(dir) = &plots {
            let n = hil_cli::plots::write_plots(&runs, dir)?.len();
            text.push_str(&format!("wrote {n} figures into {}\n", dir.display()));
        }
        Ok(())
    })();
    print!("{text}");
    if let Err(e) = outputs {
        return report_error(&e);
    }
    if let Some(r) = runs.iter().find(|r| r.recording.cut.is_some()) {
        eprintln!(
            "error: {} was cut: {}",
            r.recording.path.display(),
            r.recording.cut.as_deref().unwrap_or("")
        );
        return ExitCode::from(2);
    }
    ExitCode::SUCCESS
}

fn replay_command(file: &std::path::Path) -> ExitCode {
    let run = match hil_cli::report::load(file) {
        Ok(r) => r,
        Err(e) => return report_error(&e),
    };
    let r = match hil_cli::report::replay(&run) {
        Ok(r) => r,
        Err(e) => return report_error(&e),
    };
    if let Some(cut) = &run.recording.cut {
        println!(
            "note: {} was cut ({cut}); replaying what could be read",
            file.display()
        );
    }
    if r.reproduced() {
        println!(
            "replay of {}: the model ({} ticks, config from the file) reproduces the recorded model trajectory bit for bit (state, both legs, interface wrench and command, gait events)",
            file.display(),
            r.ticks
        );
        if run.recording.cut.is_some() {
            return ExitCode::from(2);
        }
        return ExitCode::SUCCESS;
    }
    println!(
        "replay of {}: NOT reproduced: {} of {} ticks differ",
        file.display(),
        r.mismatched_ticks,
        r.ticks
    );
    if let Some((tick, topic, field, rec, rep)) = &r.first_mismatch {
        println!(
            "first difference at tick {tick}, {topic} {field}: recorded {rec}, replayed {rep}"
        );
    }
    if let Some(why) = &r.stopped {
        println!("the model stopped: {why}");
    }
    ExitCode::from(5)
}

fn bench_recording_command(
    config: &hil_cli::run_config::RunConfig,
    strides: u32,
    summary_json: Option<PathBuf>,
) -> ExitCode {
    let dir = std::env::temp_dir().join(format!("hil-cli-bench-{}", std::process::id()));
    let report = hil_cli::bench::bench_recording(config, strides, 3, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    let report = match report {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    print_figures(&report.table(), &report, summary_json)
}

/// Writes a benchmark's figures to `summary_json` (atomically) and prints its table.
fn print_figures(
    table: &str,
    figures: &impl serde::Serialize,
    summary_json: Option<PathBuf>,
) -> ExitCode {
    if let Some(path) = summary_json {
        let written = AtomicFile::create(&path).and_then(|mut f| {
            serde_json::to_writer_pretty(f.writer(), figures)?;
            writeln!(f.writer())?;
            f.commit()
        });
        if let Err(e) = written {
            eprintln!("error: cannot write summary file {}: {e}", path.display());
            return ExitCode::from(1);
        }
    }
    print!("{table}");
    ExitCode::SUCCESS
}
