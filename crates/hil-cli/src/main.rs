//! `hil-cli`: the command-line front end of the prosthetic-foot HiL bench.
//!
//! Exit status: 0 the command ran (a fall is a result, see the summary), 1 a run-time failure
//! (I/O), 2 bad input (arguments, config file, config values), 3 the model diverged, 4 (`run`)
//! the safety supervisor stopped the run (its reason is printed), 5 (`replay`) the recording
//! was not reproduced, 6 (`run` and its processes) a process of a multi-process run died or
//! stopped answering (the others went to their safe state).
//!
//! Each subcommand is a file in `cli/` (its arguments and its body, returning
//! `Result<(), CliError>`); `main` prints an error once and maps it to the exit status
//! ([`cli::CliError::exit_code`]).
#![forbid(unsafe_code)]

mod cli;

use clap::{Parser, Subcommand};
use cli::CliError;
use std::process::ExitCode;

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

#[derive(Subcommand)]
enum Command {
    /// Benchmark the HiL stride: wall time against simulated time, the share of each part.
    Bench(cli::bench::BenchArgs),
    /// The HiL test: the amputee model walking on the virtual bench (platform, sensor, foot).
    Run(cli::run::RunArgs),
    /// Read recordings back: the gait-metrics table (side by side for several), CSV, figures.
    Report(cli::report::ReportArgs),
    /// Re-run the model against a recording's interface wrenches; exit 0 if it reproduces
    /// the recorded model trajectory bit for bit, 5 if not.
    Replay(cli::replay::ReplayArgs),
    /// Simulate the walking model alone (no bench).
    Sim(cli::sim::SimArgs),
    /// Periodic gaits: `gait find` searches a fixed point of the stride-to-stride map.
    Gait(cli::gait::GaitArgs),
    /// What a platform must do for a gait: `platform check` sets the legs' strokes, speeds,
    /// accelerations and forces per phase beside the platform's limits.
    Platform(cli::platform::PlatformArgs),
    /// The feet compared: a study with the foot as its one factor (`--seeds` repeats), run
    /// into `--out` and reported there (a thin front to `study`).
    Compare(cli::compare::CompareArgs),
    /// Studies: feet and parameters over many strides and seeds (`study run`, `task`,
    /// `report`, `status`), on this machine or a Slurm cluster.
    Study(cli::study::StudyArgs),
    /// A process of a multi-process run: the numerical model.
    Model(cli::process::ModelArgs),
    /// A process of a multi-process run: the transfer system (drives the run).
    Transfer(cli::process::TransferArgs),
    /// A process of a multi-process run: the virtual bench (platform, sensor, foot).
    BenchDriver(cli::process::BenchDriverArgs),
    /// A process of a multi-process run: the recorder (MCAP, CSV).
    Record(cli::process::RecordProcessArgs),
    /// Is this machine fit for `--clock realtime`? Kernel, cores, real-time rights, quota, the
    /// idle floor at the 0.2 ms slot (and cyclictest's), a verdict per tick.
    Doctor(cli::doctor::DoctorArgs),
    /// The echo peer of `bench ipc` (started by it).
    #[command(hide = true)]
    BenchEcho(cli::process::EchoArgs),
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One write: the run's processes share the terminal, and a line written in pieces
            // interleaves with the others' (a pipe keeps a write of < 4 KiB whole).
            use std::io::Write;
            let line = format!("error: {e}\n");
            let _ = std::io::stderr().lock().write_all(line.as_bytes());
            ExitCode::from(e.exit_code())
        }
    }
}

fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Bench(args) => cli::bench::bench(args),
        Command::Run(args) => cli::run::run(args),
        Command::Report(args) => cli::report::report(args),
        Command::Replay(args) => cli::replay::replay(args),
        Command::Sim(args) => cli::sim::sim(args),
        Command::Model(args) => cli::process::model(args),
        Command::Transfer(args) => cli::process::transfer(args),
        Command::BenchDriver(args) => cli::process::bench_driver(args),
        Command::Record(args) => cli::process::record(args),
        Command::BenchEcho(args) => cli::process::bench_echo(args),
        Command::Gait(args) => cli::gait::gait(args),
        Command::Compare(args) => cli::compare::compare_command(args),
        Command::Platform(args) => cli::platform::platform(args),
        Command::Doctor(args) => cli::doctor::doctor(args),
        Command::Study(args) => cli::study::study(args),
    }
}
