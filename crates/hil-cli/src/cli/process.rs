//! The processes of a multi-process run, each a subcommand: `model`, `transfer`,
//! `bench-driver`, `record`. `hil-cli run` starts and supervises them; each can also be
//! started by hand with the same `--run-id` (a real bench's driver then takes the place of
//! `bench-driver`).

use super::error::CliError;
use super::outputs::{print_stdout, write_summary};
use clap::{Args, ValueEnum};
use hil_ipc::serve::{self, Ended, RecordArgs};
use hil_ipc::{IpcOptions, WaitStrategy};
use hil_run::run_config::RunConfig;
use std::path::PathBuf;
use vpp_model::params::{self, Range};
use vpp_model::sim::StopRule;

/// How a process waits for its next message.
#[derive(Clone, Copy, ValueEnum)]
pub enum WaitArg {
    /// Busy-poll (lowest latency; a core per waiting process).
    Spin,
    /// Busy-poll briefly, then yield the core between polls.
    SpinThenYield,
    /// Sleep on an iceoryx2 event until the sender notifies.
    Event,
}

impl From<WaitArg> for WaitStrategy {
    fn from(w: WaitArg) -> Self {
        match w {
            WaitArg::Spin => WaitStrategy::Spin,
            WaitArg::SpinThenYield => WaitStrategy::SpinThenYield,
            WaitArg::Event => WaitStrategy::Event,
        }
    }
}

/// Which clock drives a multi-process run.
#[derive(Clone, Copy, ValueEnum)]
pub enum ClockArg {
    /// As fast as the processes go, deterministic: the in-process run's messages bit for bit.
    Lockstep,
    /// The bench paced by the wall clock at the base tick (0.2 ms); lateness measured.
    Realtime,
}

/// The coupling's options, shared by `run` and the process subcommands.
#[derive(Args, Clone)]
pub struct CouplingArgs {
    /// Which clock drives the run.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub clock: ClockArg,
    /// How each process waits for its next message (see docs/PERFORMANCE.md for the
    /// measurement behind the default).
    #[arg(long, value_enum, default_value = "event")]
    pub wait: WaitArg,
    /// A peer that sends nothing (no reply, no heartbeat) for this many control ticks of wall
    /// time (1 ms each by default) is taken as lost.
    #[arg(long, default_value_t = 10_000, value_parser = parse_timeout_ticks)]
    pub peer_timeout_ticks: u64,
    /// With --clock realtime: how far the recorder may fall behind the loop, s of model time
    /// (the record channel's buffer in shared memory; default: the run's length at 2 s a
    /// stride, 10 to 60 s). A recorder further behind stops the run ("recording fell
    /// behind") instead of losing ticks.
    #[arg(long, value_parser = parse_record_buffer_s)]
    pub record_buffer_s: Option<f64>,
}

fn parse_record_buffer_s(s: &str) -> Result<f64, String> {
    let range = Range::closed(0.01, 600.0, "s of model time");
    let v: f64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a number; valid: {}", range.describe()))?;
    // The workspace's one message: "is not a finite number" or "is out of range".
    params::check("--record-buffer-s", v, range).map_err(|e| e.to_string())?;
    Ok(v)
}

/// Heartbeats come every 20 ms: a timeout below 100 control ticks would take a busy peer for
/// a lost one.
fn parse_timeout_ticks(s: &str) -> Result<u64, String> {
    let range = Range::closed(100.0, 600_000.0, "control ticks").note("a whole number");
    let v: u64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number; valid: {}", range.describe()))?;
    params::check("--peer-timeout-ticks", v as f64, range).map_err(|e| e.to_string())?;
    Ok(v)
}

impl CouplingArgs {
    /// The options of run `run_id` whose control period is `control_period_s`.
    pub fn options(&self, run_id: String, control_period_s: f64) -> IpcOptions {
        IpcOptions {
            run_id,
            wait: self.wait.into(),
            peer_timeout_ticks: self.peer_timeout_ticks,
            control_period_s,
            clock: match self.clock {
                ClockArg::Lockstep => hil_ipc::realtime::Clock::Lockstep,
                ClockArg::Realtime => hil_ipc::realtime::Clock::Realtime,
            },
            record_buffer_s: self.record_buffer_s,
        }
    }
}

/// What every process subcommand takes.
#[derive(Args)]
pub struct ProcessArgs {
    /// The run to join (service prefix `hil/<run-id>/`).
    #[arg(long)]
    run_id: String,
    /// The run config (TOML); the embedded configs/run-default.toml when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    coupling: CouplingArgs,
}

impl ProcessArgs {
    fn load(&self) -> Result<(IpcOptions, RunConfig), CliError> {
        let config = RunConfig::load(self.config.as_deref())?;
        let period_s = config.control_period_s();
        Ok((self.coupling.options(self.run_id.clone(), period_s), config))
    }
}

/// `hil-cli model`.
#[derive(Args)]
pub struct ModelArgs {
    #[command(flatten)]
    process: ProcessArgs,
}

/// `hil-cli bench-driver`.
#[derive(Args)]
pub struct BenchDriverArgs {
    #[command(flatten)]
    process: ProcessArgs,
}

/// `hil-cli record`.
#[derive(Args)]
pub struct RecordProcessArgs {
    #[command(flatten)]
    process: ProcessArgs,
    /// Strides of the run (the file's description).
    #[arg(long, default_value_t = 1)]
    strides: u32,
    /// The MCAP file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The CSV trace.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Serve the live view at this address too.
    #[arg(long)]
    live: Option<std::net::SocketAddr>,
    /// With --live: wait until a viewer subscribes before the run.
    #[arg(long, requires = "live")]
    live_wait: bool,
}

/// `hil-cli transfer`.
#[derive(Args)]
pub struct TransferArgs {
    #[command(flatten)]
    process: ProcessArgs,
    /// Gait cycles to run.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    strides: u32,
    /// No recorder process takes part.
    #[arg(long)]
    no_record: bool,
    /// Write the summary here (JSON).
    #[arg(long)]
    summary_json: Option<PathBuf>,
}

fn ended(e: Ended) -> Result<(), CliError> {
    match e {
        Ended::Done => Ok(()),
        Ended::Safe {
            lost,
            why,
            tick,
            parked,
        } => Err(CliError::PeerLost {
            process: lost,
            why: format!(
                "{why}; noticed at tick {tick}{}",
                match parked {
                    Some(true) => ", platform parked",
                    Some(false) => ", PARK FAILED",
                    None => "",
                }
            ),
        }),
    }
}

/// The model process.
pub fn model(args: ModelArgs) -> Result<(), CliError> {
    let (options, config) = args.process.load()?;
    ended(serve::serve_model(&options, &config)?)
}

/// The bench process (the virtual bench).
pub fn bench_driver(args: BenchDriverArgs) -> Result<(), CliError> {
    let (options, config) = args.process.load()?;
    ended(serve::serve_bench(&options, &config)?)
}

/// The recorder process.
pub fn record(args: RecordProcessArgs) -> Result<(), CliError> {
    let (options, config) = args.process.load()?;
    let (e, line) = serve::serve_recorder(
        &options,
        &config,
        &RecordArgs {
            out: args.out,
            csv: args.csv,
            strides: args.strides,
            live: args.live,
            live_wait: args.live_wait,
        },
    )?;
    print_stdout(&line)?;
    ended(e)
}

/// The transfer process: runs the HiL loop over the other processes, prints the run's summary
/// and table like `run --in-process`.
pub fn transfer(args: TransferArgs) -> Result<(), CliError> {
    let (options, config) = args.process.load()?;
    let end = serve::run_transfer(
        &options,
        &config,
        StopRule::Strides(args.strides),
        !args.no_record,
    )?;
    if let Some(path) = &args.summary_json {
        write_summary(path, &end.summary)?;
    }
    let mut text = super::outputs::report_text(&config, &end.report, args.strides);
    if let Some(mark) = end.summary["real_time"]["mark"].as_str() {
        text.push_str(&format!(
            "{mark}: the platform moved on late commands; this is not a real-time HiL \
             result\n"
        ));
    }
    print_stdout(&text)?;
    if let Some((process, why)) = end.lost {
        return Err(CliError::PeerLost { process, why });
    }
    super::outputs::outcome(&end.report)
}

/// `hil-cli bench-echo` (the echo peer of `bench ipc`).
#[derive(Args)]
pub struct EchoArgs {
    /// Echo over iceoryx2 in this run.
    #[arg(long, conflicts_with = "udp")]
    run_id: Option<String>,
    /// Echo over UDP on this loopback port instead.
    #[arg(long)]
    udp: Option<u16>,
    /// With `--udp`: poll the socket, spinning, instead of blocking in `recv`.
    #[arg(long, requires = "udp")]
    spin: bool,
    /// Be the echo side of iceoryx2's own benchmark in two processes, of this run prefix.
    #[arg(long, conflicts_with_all = ["udp", "run_id"], requires_all = ["round_trips", "payload_bytes"])]
    reference: Option<String>,
    /// With `--reference`: the round trips to answer.
    #[arg(long, requires = "reference")]
    round_trips: Option<usize>,
    /// With `--reference`: the payload bytes of each answer.
    #[arg(long, requires = "reference")]
    payload_bytes: Option<usize>,
    /// With `--reference`: read each request's payload.
    #[arg(long, requires = "reference")]
    read_payload: bool,
    /// With `--run-id`: services of iceoryx2's own benchmark's shape (one publisher, one
    /// subscriber holding one message) instead of a run's.
    #[arg(long, requires = "run_id")]
    reference_shape: bool,
    #[command(flatten)]
    coupling: CouplingArgs,
}

/// The echo peer of `bench ipc`.
pub fn bench_echo(args: EchoArgs) -> Result<(), CliError> {
    if let (Some(prefix), Some(n), Some(bytes)) =
        (&args.reference, args.round_trips, args.payload_bytes)
    {
        return Ok(hil_ipc::pubsub_reference::echo_process(
            prefix,
            n,
            bytes,
            args.read_payload,
        )?);
    }
    match (args.udp, args.run_id) {
        (Some(port), _) => hil_ipc::perf::echo_udp(port, args.spin)
            .map_err(|e| super::error::IoFailure::IpcBench(format!("UDP echo: {e}")).into()),
        (None, Some(id)) => Ok(hil_ipc::perf::echo_iceoryx(
            &args.coupling.options(
                id,
                transfer::BASE_TICK_S * transfer::TICKS_PER_CONTROL_PERIOD as f64,
            ),
            match args.reference_shape {
                true => hil_ipc::perf::HopShape::Reference,
                false => hil_ipc::perf::HopShape::Ours,
            },
        )?),
        (None, None) => Err(super::error::IoFailure::IpcBench(
            "bench-echo needs --run-id, --udp or --reference".into(),
        )
        .into()),
    }
}
