//! The bodies of the run's processes: `hil-cli model`, `hil-cli bench-driver`,
//! `hil-cli record` serve requests until the transfer process ends the run;
//! `hil-cli transfer` drives the run ([`run_transfer`]).
//!
//! Fault paths (a peer died or stopped answering, [`IpcError::PeerLost`]):
//! - the bench process parks the platform on its own when the transfer process is lost
//!   ([`transfer::park`] with a controller of its own) and reports `safe`;
//! - the model process reports `safe` and ends (there is nothing to park);
//! - the transfer process stops the run with [`StopReason::PeerLost`] within two control
//!   ticks of the loss, parks through the bench if the bench is alive, and ends the
//!   recording;
//! - the recorder closes the file with everything it received and the fault in the summary.

use std::cell::{Cell, RefCell};
use std::path::PathBuf;
use std::rc::Rc;

use crate::Peer;
use serde::{Deserialize, Serialize};
use stewart::{FkSettings, Geometry, PlatformController};
use transfer::{Bench, HilLoop, PlatformLoop, StopReason, SupervisorState};
use virtual_bench::VirtualBench;
use vpp_model::sim::StopRule;
use vpp_model::{Model, ModelKind, Sample};

use super::proxy::{topic, RemoteBench, RemoteModel, FREE_RUN_FRAMES};
use super::realtime::{Clock, Pacer};
use super::wire::{self, BenchReply, BenchRequest, Header, Kind, ModelReply, ModelRequest, State};
use super::wire::{Status, TickRecord, TickTiming, WireSupervisor};
use super::{IpcError, IpcOptions, Link, RECORD_WINDOW_TICKS};
use hil_record::RecordError;
use hil_run::run::{foot_geometry, run_hil_on, RunError, RunReport};
use hil_run::run_config::RunConfig;

/// Why a process of a run failed.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The coupling failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The run could not be built or started.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The bench config was refused.
    #[error("bench: {0}")]
    Bench(#[from] virtual_bench::ConfigError),
    /// The platform config was refused.
    #[error("platform: {0}")]
    Platform(#[from] stewart::PlatformError),
    /// The model config was refused.
    #[error(transparent)]
    Model(#[from] vpp_model::ParamError),
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Records never reached the recorder: the recording is incomplete.
    #[error(
        "the recording is incomplete: {lost} of {of} ticks never reached the recorder (its \
         buffer was overwritten); the file holds the others and names the gap in its summary"
    )]
    TicksLost {
        /// Ticks missing.
        lost: u64,
        /// Ticks sent.
        of: u64,
    },
    /// Writing the CSV trace failed.
    #[error("cannot write the CSV trace {path}: {source}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// How a serving process ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ended {
    /// The transfer process ended the run.
    Done,
    /// A peer was lost; the process went to its safe state.
    Safe {
        /// The lost peer.
        lost: Peer,
        /// Why it is taken as lost.
        why: String,
        /// The process's tick when it noticed.
        tick: u64,
        /// Bench only: whether the platform parked.
        parked: Option<bool>,
    },
}

fn lost_of(e: IpcError, tick: u64) -> Result<Ended, ServeError> {
    match e {
        IpcError::PeerLost { peer, why } => Ok(Ended::Safe {
            lost: peer,
            why,
            tick,
            parked: None,
        }),
        IpcError::Interrupted => Ok(Ended::Safe {
            lost: Peer::Supervisor,
            why: "interrupted".into(),
            tick,
            parked: None,
        }),
        e => Err(e.into()),
    }
}

/// The bench process: the virtual bench of `config`, stepped on the transfer process's
/// requests (one per control period, [`BenchRequest`]). Parks on its own if the transfer
/// process is lost.
pub fn serve_bench(options: &IpcOptions, config: &RunConfig) -> Result<Ended, ServeError> {
    let link = Link::new(options, Peer::Bench)?;
    let bench = VirtualBench::new(&config.platform, &config.bench, &config.foot)?;
    let pacer = realtime_start(options, Peer::Bench).then(|| {
        Pacer::new(
            bench.base_tick_s(),
            u64::from(config.transfer.control_period_ticks),
            options.wait,
        )
    });
    let requests = link.inbox::<BenchRequest>(topic::BENCH_REQUEST, 16)?;
    let replies = match pacer.is_some() {
        // The frames of a free-running bench wait in shared memory for the transfer process.
        true => link.buffered_outbox::<BenchReply>(topic::BENCH_REPLY, FREE_RUN_FRAMES)?,
        false => link.outbox::<BenchReply>(topic::BENCH_REPLY)?,
    };
    let hanging_n = bench.read_frame().wrench.force_n;
    link.status(State::Ready, 0, None)?;
    BenchServer {
        link,
        bench,
        requests,
        replies,
        config,
        hanging_n,
    }
    .serve(pacer)
}

/// The bench process's state.
struct BenchServer<'a> {
    link: Link,
    bench: VirtualBench,
    requests: super::Inbox<BenchRequest>,
    replies: super::Outbox<BenchReply>,
    config: &'a RunConfig,
    /// The sensor's reading before the run (the foot hanging free), N.
    hanging_n: [f64; 3],
}

impl BenchServer<'_> {
    /// Serves requests until the shutdown: in lockstep a batch of ticks per request; with the
    /// real-time clock (`pacer`), the first step request starts [`BenchServer::free_run`].
    fn serve(mut self, mut pacer: Option<Pacer>) -> Result<Ended, ServeError> {
        loop {
            let tick = self.bench.read_frame().tick;
            let req = match self
                .link
                .wait_for(&self.requests, Peer::Transfer, &[], |_| true)
            {
                Ok(r) => r,
                Err(e) => return self.alone(e, tick),
            };
            match (req.header.kind(), pacer.take()) {
                (Ok(Kind::Hello), p) => {
                    pacer = p;
                    self.link.check_layout(Peer::Transfer, &req.header)?;
                    let hello = bench_reply(&req, &self.bench, Ok(()), TickTiming::default());
                    self.replies.send(hello)?;
                }
                (Ok(Kind::Step), Some(p)) if req.ticks == 0 => return self.free_run(p, req),
                (Ok(Kind::Step), mut p) => {
                    self.step_batch(&req, p.as_mut())?;
                    pacer = p;
                }
                (_, p) => return self.done(&req, tick, p.as_ref()),
            }
        }
    }

    /// A lockstep step request: the commands, then `req.ticks` base ticks, a frame after
    /// each; a bench error ends the batch early, reported in the frame of the tick that
    /// failed.
    fn step_batch(
        &mut self,
        req: &BenchRequest,
        mut pacer: Option<&mut Pacer>,
    ) -> Result<(), IpcError> {
        for i in 0..req.ticks.max(1) {
            let mut timing = TickTiming::default();
            if let Some(p) = pacer.as_deref_mut() {
                timing.lateness_s = p.wait_slot(self.bench.read_frame().tick);
            }
            let r = if i == 0 {
                let applied = self.bench.apply_leg_commands(&req.commands);
                applied.and_then(|()| self.bench.step())
            } else {
                self.bench.step()
            };
            if let Some(p) = pacer.as_deref_mut() {
                timing.step_s = p.step_done();
            }
            let failed = r.is_err();
            self.replies
                .send(bench_reply(req, &self.bench, r, timing))?;
            if failed {
                break;
            }
        }
        Ok(())
    }

    /// The real-time clock: one base tick per slot of the wall clock until the shutdown,
    /// starting with `first`'s commands; each step applies the newest commands that arrived
    /// (an older set not yet applied is dropped, and counted as a missed control tick). Every
    /// 25 ticks (5 ms) it checks that the transfer process is alive. A bench error goes back
    /// to serving requests one by one.
    fn free_run(mut self, mut pacer: Pacer, first: BenchRequest) -> Result<Ended, ServeError> {
        let mut next = Some(first);
        let mut last = first;
        let mut last_heard = std::time::Instant::now();
        loop {
            let tick = self.bench.read_frame().tick;
            let mut timing = TickTiming {
                lateness_s: pacer.wait_slot(tick),
                ..Default::default()
            };
            while let Some(r) = self.requests.try_receive()? {
                last_heard = std::time::Instant::now();
                match r.header.kind() {
                    Ok(Kind::Step) => {
                        if let Some(dropped) = next.replace(r) {
                            pacer.commands_dropped(dropped.tick);
                        }
                    }
                    Ok(Kind::Hello) => {}
                    _ => return self.done(&r, tick, Some(&pacer)),
                }
            }
            let mut stepped = Ok(());
            if let Some(r) = next.take() {
                timing.command_latency_s = pacer.commands_applied(r.tick);
                timing.commands_applied = 1;
                stepped = self.bench.apply_leg_commands(&r.commands);
                last = r;
            }
            let stepped = stepped.and_then(|()| self.bench.step());
            timing.step_s = pacer.step_done();
            timing.missed_control_ticks = pacer.missed_control_ticks();
            let failed = stepped.is_err();
            self.replies
                .send(bench_reply(&last, &self.bench, stepped, timing))?;
            self.link.heartbeat(tick)?;
            if failed {
                return self.serve(Some(pacer));
            }
            if tick % 25 == 0 {
                if let Err(e) = self.transfer_alive(&mut last_heard) {
                    return self.alone(e, tick);
                }
            }
        }
    }

    /// While free-running: the transfer process is lost if the supervisor reported it (it
    /// reports any child that ends without success) or if it sent nothing (no request, no
    /// heartbeat) for the peer timeout. Not the node list: reading it from the file system
    /// took up to a millisecond here, a missed tick.
    fn transfer_alive(&mut self, last_heard: &mut std::time::Instant) -> Result<(), IpcError> {
        let code = wire::peer_code(Peer::Transfer);
        let mut heard = false;
        self.link.poll_status(|s| heard |= s.process == code)?;
        if heard {
            *last_heard = std::time::Instant::now();
        }
        let why = if self.link.is_reported_lost(Peer::Transfer) {
            "the supervisor reported it lost".to_string()
        } else if last_heard.elapsed() >= self.link.options().peer_timeout() {
            format!("no answer for {}", self.link.options().peer_timeout_text())
        } else {
            return Ok(());
        };
        Err(IpcError::PeerLost {
            peer: Peer::Transfer,
            why,
        })
    }

    /// The shutdown `req`: if the transfer process could not park the platform, the bench
    /// parks it on its own ([`park_alone`]); then it reports `done`, and the pacing's figures
    /// on stdout.
    fn done(
        self,
        req: &BenchRequest,
        tick: u64,
        pacer: Option<&Pacer>,
    ) -> Result<Ended, ServeError> {
        let link = self.link;
        if req.parked == 0 {
            let parked = park_alone(self.bench, self.config, self.hanging_n)?;
            eprintln!(
                "bench process: the transfer process ended the run without parking the \
                 platform; {}",
                match parked {
                    true => "parked it on its own",
                    false => "PARK FAILED on its own too",
                }
            );
        }
        link.status(State::Done, tick, None)?;
        if let Some(p) = pacer {
            println!(
                "timing: {}",
                serde_json::to_string(&p.timing()).expect("timing serialises")
            );
        }
        Ok(Ended::Done)
    }

    /// The transfer process is lost (`e`, noticed at bench tick `tick`): the bench parks the
    /// platform on its own ([`park_alone`]) and reports `safe`.
    fn alone(self, e: IpcError, tick: u64) -> Result<Ended, ServeError> {
        let ended = match lost_of(e, tick)? {
            Ended::Safe {
                lost, why, tick, ..
            } => Ended::Safe {
                lost,
                why,
                tick,
                parked: Some(park_alone(self.bench, self.config, self.hanging_n)?),
            },
            d => d,
        };
        if let Ended::Safe { lost, tick, .. } = &ended {
            self.link.status(State::Safe, *tick, Some(*lost))?;
        }
        Ok(ended)
    }
}

/// The reply to `req`: the bench's frame now and the step's result as a wire error code.
fn bench_reply(
    req: &BenchRequest,
    bench: &VirtualBench,
    stepped: Result<(), transfer::BenchError>,
    timing: TickTiming,
) -> BenchReply {
    let mut reply = BenchReply {
        header: req.header.reply(),
        frame: bench.read_frame(),
        base_tick_s: bench.base_tick_s(),
        timing,
        ..Default::default()
    };
    reply.set_error(stepped.as_ref().map(|_| ()));
    reply
}

/// With the real-time clock: the process's real-time set-up, reported on stderr. True if the
/// clock is real-time.
fn realtime_start(options: &IpcOptions, me: Peer) -> bool {
    if options.clock != Clock::Realtime {
        return false;
    }
    for note in super::realtime::setup(me, options.wait) {
        eprintln!("{me} process: {note}");
    }
    true
}

/// Model time the bench's own park is allowed at least, s.
pub const PARK_ALONE_TIMEOUT_S: f64 = 10.0;

/// The bench's own park after the transfer process was lost or could not park: a controller of its own, started
/// at the measured pose, drives the platform to its neutral pose (within the limiter's limits)
/// until it rests there with the foot unloaded (the sensor back at its reading before the run).
fn park_alone(
    bench: VirtualBench,
    config: &RunConfig,
    hanging_n: [f64; 3],
) -> Result<bool, ServeError> {
    let geometry = Geometry::new(&config.platform.geometry, &config.platform.legs)
        .map_err(stewart::PlatformError::from)?;
    let neutral = geometry.neutral_pose();
    let frame = bench.read_frame();
    let pose = geometry
        .forward_kinematics(&frame.leg_length_m, &neutral, &FkSettings::default())
        .map(|f| f.pose)
        .unwrap_or(neutral);
    let controller = PlatformController::new(&config.platform, &pose)?;
    // The last resort: at least PARK_ALONE_TIMEOUT_S, however short the run's own park time.
    let safety = transfer::SafetyConfig {
        park_timeout_s: config
            .transfer
            .safety
            .park_timeout_s
            .max(PARK_ALONE_TIMEOUT_S),
        ..config.transfer.safety
    };
    let mut platform = PlatformLoop::new(
        bench,
        controller,
        u64::from(config.transfer.control_period_ticks),
    );
    let threshold_n = config.transfer.contact.off_threshold_n;
    let parked = transfer::park(&mut platform, &neutral, &safety, |f| {
        let d: f64 = (0..3)
            .map(|i| (f.wrench.force_n[i] - hanging_n[i]).powi(2))
            .sum();
        d.sqrt() < threshold_n
    });
    Ok(parked.is_some())
}

/// The model process: the amputee model of `config`, stepped on the transfer process's
/// requests.
pub fn serve_model(options: &IpcOptions, config: &RunConfig) -> Result<Ended, ServeError> {
    let mut link = Link::new(options, Peer::Model)?;
    realtime_start(options, Peer::Model);
    let mut model = Model::new(&config.model, ModelKind::Amputee)?;
    let requests = link.inbox::<ModelRequest>(topic::MODEL_REQUEST, 16)?;
    let replies = link.outbox::<ModelReply>(topic::MODEL_REPLY)?;
    link.status(State::Ready, 0, None)?;
    let mut reply = ModelReply::default();
    loop {
        let req = match link.wait_for(&requests, Peer::Transfer, &[], |_| true) {
            Ok(r) => r,
            Err(e) => {
                let ended = lost_of(e, model.tick())?;
                if let Ended::Safe { lost, tick, .. } = &ended {
                    link.status(State::Safe, *tick, Some(*lost))?;
                }
                return Ok(ended);
            }
        };
        reply.header = req.header.reply();
        match req.header.kind() {
            Ok(Kind::Hello) => {
                link.check_layout(Peer::Transfer, &req.header)?;
                reply.sample = Sample::default();
                reply.events = Default::default();
                reply.state = wire::ModelState::of(&model, None);
            }
            Ok(Kind::Step) => match model.step_into(&req.wrench, &mut reply.sample) {
                Ok(events) => {
                    reply.events = wire::encode_events(&events);
                    reply.state = wire::ModelState::of(&model, None);
                }
                Err(e) => {
                    reply.events = Default::default();
                    reply.state = wire::ModelState::of(&model, Some(&e));
                }
            },
            _ => {
                link.status(State::Done, model.tick(), None)?;
                return Ok(Ended::Done);
            }
        }
        replies.send(reply)?;
    }
}

/// The end of a run, transfer -> recorder (JSON on the `run/end` service).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunEnd {
    /// The supervisor's end state.
    pub supervisor: WireSupervisor,
    /// The run's summary JSON.
    pub summary: serde_json::Value,
}

/// What the recorder writes.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordArgs {
    /// The MCAP file (`None`: no recording).
    pub out: Option<PathBuf>,
    /// The CSV trace.
    pub csv: Option<PathBuf>,
    /// Strides of the run (the file's description).
    pub strides: u32,
    /// Serve the live view here too.
    pub live: Option<std::net::SocketAddr>,
    /// Wait for a live viewer before the run.
    pub live_wait: bool,
}

/// The recorder process: writes every tick the transfer process sends (MCAP and CSV, the
/// same writers as an in-process run) and acknowledges it. Returns how it ended and the line
/// to print.
pub fn serve_recorder(
    options: &IpcOptions,
    config: &RunConfig,
    args: &RecordArgs,
) -> Result<(Ended, String), ServeError> {
    let mut link = Link::new(options, Peer::Recorder)?;
    realtime_start(options, Peer::Recorder);
    let timed = options.clock == Clock::Realtime;
    let ports = RecorderPorts {
        ticks: record_inbox(&link, config, args.strides, timed)?,
        acks: link.outbox::<Status>(topic::RECORD_ACK)?,
        end: link.slice_inbox(topic::RUN_END)?,
    };
    let mut w = RecordWriter {
        recorder: hil_record::start_for_run(
            config,
            args.strides,
            args.out.clone(),
            args.live,
            args.live_wait,
            timed,
        )?,
        csv: open_csv(args.csv.as_ref())?,
        csv_error: None,
        timed,
        last_tick: 0,
        received: 0,
        lost_ticks: 0,
    };
    let outcome = w.receive(&mut link, &ports);
    let (supervisor, summary, ended) = w.outcome(outcome)?;
    let last_tick = w.last_tick;
    let line = w.finish(&supervisor, &summary)?;
    let code = if ended == Ended::Done {
        State::Done
    } else {
        State::Safe
    };
    link.status(code, last_tick, None)?;
    Ok((ended, line))
}

/// The recorder's side of the record channel: in lockstep the usual 256 messages (the
/// transfer process stays within [`RECORD_WINDOW_TICKS`] of the acknowledgements); with the
/// real-time clock the whole backlog the recorder may fall behind
/// ([`super::record_buffer_ticks`]).
fn record_inbox(
    link: &Link,
    config: &RunConfig,
    strides: u32,
    timed: bool,
) -> Result<super::Inbox<TickRecord>, IpcError> {
    if timed {
        let capacity = super::record_buffer_ticks(
            link.options(),
            config.model.integration.time_step_s,
            strides,
        );
        link.buffered_inbox(topic::RECORD_TICK, capacity as usize)
    } else {
        link.inbox(topic::RECORD_TICK, 256)
    }
}

/// The recorder process's services.
struct RecorderPorts {
    ticks: super::Inbox<TickRecord>,
    acks: super::Outbox<Status>,
    end: super::SliceInbox,
}

/// The CSV trace at `path` (its header written), if one is asked for.
fn open_csv(
    path: Option<&PathBuf>,
) -> Result<Option<(hil_run::output::AtomicFile, PathBuf)>, ServeError> {
    let Some(path) = path else {
        return Ok(None);
    };
    let csv_error = |source| ServeError::Csv {
        path: path.clone(),
        source,
    };
    let mut f = hil_run::output::AtomicFile::create(path).map_err(csv_error)?;
    hil_run::trace::write_hil_header(f.writer()).map_err(csv_error)?;
    Ok(Some((f, path.clone())))
}

/// What the recorder process writes to, and its counts.
struct RecordWriter {
    recorder: Option<hil_record::Recorder>,
    csv: Option<(hil_run::output::AtomicFile, PathBuf)>,
    /// The first CSV write error (the file is then not committed).
    csv_error: Option<std::io::Error>,
    /// The run is paced by the real-time clock: each tick's timing is recorded.
    timed: bool,
    /// The model tick of the last record.
    last_tick: u64,
    /// The sequence number of the last record.
    received: u64,
    /// Records lost in gaps of the sequence.
    lost_ticks: u64,
}

impl RecordWriter {
    /// Receives, writes and acknowledges the ticks until the run's end message (or the loss
    /// of the transfer process).
    fn receive(&mut self, link: &mut Link, ports: &RecorderPorts) -> Result<RunEnd, IpcError> {
        loop {
            let got = link.wait_poll(&ports.ticks, Peer::Transfer, &[], || {
                if let Some(t) = ports.ticks.try_receive()? {
                    return Ok(Some(Ok(t)));
                }
                Ok(ports.end.try_receive()?.map(Err))
            })?;
            match got {
                Ok(t) if t.header.kind() == Ok(Kind::Hello) => {
                    link.check_layout(Peer::Transfer, &t.header)?;
                    ports.acks.send(Status {
                        header: Header::new(Kind::Hello, t.header.seq),
                        ..Default::default()
                    })?;
                }
                Ok(t) => {
                    self.write(&t);
                    let ack = Status {
                        header: Header::new(Kind::Message, t.header.seq),
                        tick: t.header.seq,
                        ..Default::default()
                    };
                    // The real-time loop reads the acknowledgements without waiting for them:
                    // no wake-up.
                    match self.timed {
                        true => ports.acks.send_quietly(ack)?,
                        false => ports.acks.send(ack)?,
                    };
                }
                Err(bytes) => {
                    return serde_json::from_slice::<RunEnd>(&bytes).map_err(|e| {
                        IpcError::PeerLost {
                            peer: Peer::Transfer,
                            why: format!("its end message does not parse: {e}"),
                        }
                    })
                }
            }
        }
    }

    /// Writes one tick to the file, the live view and the CSV trace.
    fn write(&mut self, t: &TickRecord) {
        // A gap in the sequence: ticks the subscriber's buffer overwrote (only with the
        // real-time clock, where the loop does not wait for the recorder).
        self.lost_ticks += t.header.seq.saturating_sub(self.received + 1);
        self.received = t.header.seq;
        self.last_tick = t.sample.tick;
        let timing = self.timed.then_some(t.timing);
        t.with_tick(|h| {
            if let Some(r) = self.recorder.as_mut() {
                r.hil_tick_timed(h, timing);
            }
            if let (Some((f, _)), None) = (self.csv.as_mut(), self.csv_error.as_ref()) {
                if let Err(e) = hil_run::trace::write_hil_row(f.writer(), h) {
                    self.csv_error = Some(e);
                }
            }
        });
    }

    /// The supervisor's end state, the summary and how the process ended: the transfer
    /// process's, or, if it was lost, a stopping supervisor and the fault record.
    fn outcome(
        &self,
        received: Result<RunEnd, IpcError>,
    ) -> Result<(SupervisorState, serde_json::Value, Ended), ServeError> {
        let recorded = self.received - self.lost_ticks;
        let e = match received {
            Ok(e) => return Ok((e.supervisor.decode(), e.summary, Ended::Done)),
            Err(e) => e,
        };
        let ended = lost_of(e, self.last_tick)?;
        let Ended::Safe {
            lost, why, tick, ..
        } = &ended
        else {
            unreachable!("lost_of gives Safe")
        };
        let s = SupervisorState::Stopping {
            reason: Some(StopReason::PeerLost {
                process: lost.name(),
            }),
            tick: *tick,
        };
        let summary = serde_json::json!({ "fault": fault_json(*lost, why, *tick, recorded) });
        Ok((s, summary, ended))
    }

    /// Closes the recording and commits the CSV trace; the line to print.
    fn finish(
        self,
        supervisor: &SupervisorState,
        summary: &serde_json::Value,
    ) -> Result<String, ServeError> {
        let mut line = String::new();
        let mut summary = summary.clone();
        if self.lost_ticks > 0 {
            summary["recording"] = serde_json::json!({
                "complete": false,
                "lost_ticks": self.lost_ticks,
                "sent_ticks": self.received,
            });
        }
        if let Some(r) = self.recorder {
            let path = r.path().map(std::path::Path::to_path_buf);
            let url = r.live().map(|l| l.url());
            let stats = r.finish(Some(supervisor), &summary)?;
            line = stats.closing_text(path.as_deref(), url.as_deref());
        }
        if let Some((f, path)) = self.csv {
            if let Some(source) = self.csv_error {
                return Err(ServeError::Csv { path, source });
            }
            f.commit()
                .map_err(|source| ServeError::Csv { path, source })?;
        }
        if self.lost_ticks > 0 {
            // The file holds what arrived and says what is missing; the run is not a result.
            print!("{line}");
            return Err(ServeError::TicksLost {
                lost: self.lost_ticks,
                of: self.received,
            });
        }
        Ok(line)
    }
}

/// The fault record of a recording: which process was lost, when, why.
fn fault_json(lost: Peer, why: &str, tick: u64, ticks_recorded: u64) -> serde_json::Value {
    serde_json::json!({
        "process": lost.name(),
        "why": why,
        "model_tick": tick,
        "ticks_recorded": ticks_recorded,
    })
}

/// What the transfer process did.
pub struct TransferEnd {
    /// The run's report.
    pub report: RunReport,
    /// The peer whose loss stopped the run, if one did.
    pub lost: Option<(Peer, String)>,
    /// The summary JSON (the in-process run's, plus `fault` when a peer was lost).
    pub summary: serde_json::Value,
}

/// The transfer process: connects to the bench and model processes (and the recorder when
/// `record`), runs the HiL loop of `config` over them until `stop`, sends the end to the
/// recorder, and ends the bench and model processes.
pub fn run_transfer(
    options: &IpcOptions,
    config: &RunConfig,
    stop: StopRule,
    record: bool,
) -> Result<TransferEnd, ServeError> {
    let link = Rc::new(RefCell::new(Link::new(options, Peer::Transfer)?));
    let realtime = realtime_start(options, Peer::Transfer);
    let end = link.borrow().slice_outbox(topic::RUN_END)?;
    let m = &config.model;
    let body_weight_n = m.body.mass_kg * m.body.gravity_mps2;
    let mut model = RemoteModel::connect(link.clone(), m.integration.time_step_s, body_weight_n)?;
    let mut bench = RemoteBench::connect(
        link.clone(),
        u64::from(config.transfer.control_period_ticks),
        realtime,
    )?;
    let timing = bench.timing();
    let strides = match stop {
        StopRule::Strides(n) => n,
        _ => 1,
    };
    let mut feed = match record {
        true => Some(RecordFeed::connect(&link, config, strides, !realtime)?),
        false => None,
    };
    let mounting = virtual_bench::mounting(&config.platform, &config.bench, &config.foot)?;
    let feed_stop = Cell::new(None);
    let mut interlock = Interlock {
        asked: 0,
        overrun: realtime.then(|| transfer::OverrunMonitor::new(&config.transfer.realtime)),
        control_period_ticks: u64::from(config.transfer.control_period_ticks),
    };
    let report = {
        // The loop borrows the proxies; they are shut down through them afterwards.
        let hil = HilLoop::with_model(
            &mut model,
            &config.model,
            &config.transfer,
            &config.platform,
            &mut bench,
            mounting,
            foot_geometry(&config.foot),
        )
        .map_err(RunError::from)?;
        let sink = |t: &transfer::HilTick| {
            if let Some(f) = feed.as_mut() {
                f.send(&link, t, timing.get());
                feed_stop.set(f.stop());
            }
        };
        run_hil_on(config, hil, stop, false, sink, |tick| {
            interlock.check(&link, feed_stop.get(), tick, timing.get())
        })?
        .0
    };
    let recorder_lost = feed.as_ref().and_then(|f| f.lost.clone());
    let lost_peer = recorder_lost
        .clone()
        .or_else(|| lost_proxy(&model, &bench, &report.hil.supervisor));
    let mut summary = fault_summary(&report, lost_peer.as_ref());
    if let Some(m) = &interlock.overrun {
        summary["real_time"] = real_time_json(m, &bench.timing().get());
    }
    // The bench first: a free-running bench would count the control ticks of the recorder's
    // closing as missed.
    bench.shutdown(matches!(
        report.hil.supervisor,
        SupervisorState::Safe { .. }
    ));
    model.shutdown();
    if record && recorder_lost.is_none() {
        end_recording(&link, &end, &report.hil.supervisor, &summary)?;
    }
    let code = match lost_peer {
        Some(_) => State::Safe,
        None => State::Done,
    };
    let lost_process = lost_peer.as_ref().map(|(p, _)| *p);
    let tick = report.sim.outcome.ticks;
    link.borrow().status(code, tick, lost_process)?;
    Ok(TransferEnd {
        report,
        lost: lost_peer,
        summary,
    })
}

/// Sends the run's end to the recorder and waits for it to close its file.
fn end_recording(
    link: &Rc<RefCell<Link>>,
    end: &super::SliceOutbox,
    supervisor: &SupervisorState,
    summary: &serde_json::Value,
) -> Result<(), IpcError> {
    let msg = RunEnd {
        supervisor: WireSupervisor::encode(supervisor),
        summary: summary.clone(),
    };
    let bytes = serde_json::to_vec(&msg).expect("the end message serialises");
    end.send(&bytes)?;
    let _ = wait_state(link, Peer::Recorder, &[State::Done, State::Safe]);
    Ok(())
}

/// The transfer process's interlock, asked once per base tick: the recording's stop (a lost
/// recorder, a backlog that filled its buffer) at once; with the real-time clock the missed
/// control deadlines on every control tick ([`transfer::OverrunMonitor`]); every 5 ticks the
/// supervisor's fault reports; every 50, Ctrl-C.
struct Interlock {
    asked: u64,
    /// The real-time clock's overrun strategy.
    overrun: Option<transfer::OverrunMonitor>,
    control_period_ticks: u64,
}

impl Interlock {
    fn check(
        &mut self,
        link: &RefCell<Link>,
        recording: Option<StopReason>,
        bench_tick: u64,
        timing: TickTiming,
    ) -> Option<StopReason> {
        if let Some(r) = recording {
            return Some(r);
        }
        if let Some(m) = self.overrun.as_mut() {
            if bench_tick % self.control_period_ticks == 0 {
                if let Some(r) = m.control_tick(timing.missed_control_ticks) {
                    return Some(r);
                }
            }
        }
        self.asked += 1;
        if self.asked % 5 == 0 {
            let mut l = link.borrow_mut();
            if let Ok(Some(p)) = l.poll_status(|_| {}) {
                return Some(StopReason::PeerLost { process: p.name() });
            }
            if self.asked % 50 == 0 && l.interrupted() {
                return Some(StopReason::Interrupted);
            }
        }
        None
    }
}

/// The real-time clock's record in the summary: the overrun strategy, the control deadlines
/// the coupled run missed (and the bench's count at its last frame, start-up and park
/// included) and, when the coupled run missed any, the mark "not real time".
fn real_time_json(m: &transfer::OverrunMonitor, last: &TickTiming) -> serde_json::Value {
    let missed = m.missed_control_ticks();
    let c = m.config();
    let mut v = serde_json::json!({
        "on_overrun": c.on_overrun.name(),
        "max_missed_control_ticks": c.max_missed_control_ticks,
        "window_control_ticks": c.window_control_ticks,
        "missed_control_ticks": missed,
        "bench_missed_control_ticks": last.missed_control_ticks,
        "worst_window_missed_control_ticks": m.worst_window(),
        "real_time": missed == 0,
    });
    if missed > 0 {
        v["mark"] = serde_json::Value::String(not_real_time_mark(missed));
    }
    v
}

/// The mark of a real-time run whose control ticks missed deadlines.
pub fn not_real_time_mark(missed: u64) -> String {
    format!("not real time: {missed} deadlines missed")
}

/// The peer a proxy lost (model first), or the one the supervisor's stop names.
fn lost_proxy(
    model: &RemoteModel,
    bench: &RemoteBench,
    supervisor: &SupervisorState,
) -> Option<(Peer, String)> {
    if let Some(IpcError::PeerLost { peer, why }) = model.lost().or(bench.lost()) {
        return Some((*peer, why.clone()));
    }
    match supervisor {
        SupervisorState::Safe {
            reason: Some(StopReason::PeerLost { process }),
            ..
        }
        | SupervisorState::ParkFailed {
            reason: Some(StopReason::PeerLost { process }),
            ..
        } => Peer::of_name(process).map(|p| (p, "the supervisor reported it lost".into())),
        _ => None,
    }
}

/// The run's summary JSON, with the `fault` record if a peer was `lost`.
fn fault_summary(report: &RunReport, lost: Option<&(Peer, String)>) -> serde_json::Value {
    let mut summary = report.summary_json();
    if let Some((p, why)) = lost {
        let stop_tick = match report.hil.supervisor {
            SupervisorState::Safe { tick, .. } | SupervisorState::ParkFailed { tick, .. } => tick,
            _ => 0,
        };
        summary["fault"] = serde_json::json!({
            "process": p.name(),
            "why": why,
            "model_tick": report.sim.outcome.ticks,
            "bench_stop_tick": stop_tick,
        });
    }
    summary
}

/// The transfer process's side of the recording: each tick's record to the recorder. In
/// lockstep at most [`RECORD_WINDOW_TICKS`] ahead of its acknowledgements; with the real-time
/// clock the loop never waits for it: the record channel's buffer in shared memory holds the
/// backlog ([`super::record_buffer_ticks`]), and a backlog that would overflow it stops the run
/// ([`StopReason::RecordingFellBehind`]) before a tick is lost.
struct RecordFeed {
    ticks: super::Outbox<TickRecord>,
    acks: super::Inbox<Status>,
    /// Records sent (the last one's sequence number).
    sent: u64,
    /// The highest sequence number acknowledged.
    acked: u64,
    /// Wait for the acknowledgements (lockstep).
    wait: bool,
    /// With the real-time clock: the ticks the record channel holds.
    capacity: u64,
    /// The stop when the backlog filled the buffer; nothing is sent after it.
    fell_behind: Option<StopReason>,
    /// The peer lost while feeding, and why; nothing is sent after it.
    lost: Option<(Peer, String)>,
}

impl RecordFeed {
    /// Connects to the recorder process (hello, layout check); `wait`: in lockstep, for
    /// its acknowledgements; otherwise the record channel holds the backlog of a run of
    /// `strides`.
    fn connect(
        link: &RefCell<Link>,
        config: &RunConfig,
        strides: u32,
        wait: bool,
    ) -> Result<Self, ServeError> {
        let mut l = link.borrow_mut();
        let dt = config.model.integration.time_step_s;
        let capacity = super::record_buffer_ticks(l.options(), dt, strides);
        let ticks = match wait {
            true => l.outbox::<TickRecord>(topic::RECORD_TICK)?,
            false => l.buffered_outbox::<TickRecord>(topic::RECORD_TICK, capacity as usize)?,
        };
        let acks = l.inbox::<Status>(topic::RECORD_ACK, 256)?;
        let m = &config.model;
        let body_weight_n = m.body.mass_kg * m.body.gravity_mps2;
        let supervisor = transfer::Supervisor::new(&config.transfer.safety, body_weight_n);
        let hello = l.hello(
            &ticks,
            TickRecord::hello(0, &supervisor),
            &acks,
            Peer::Recorder,
            |a| a.header.kind() == Ok(Kind::Hello),
        )?;
        l.check_layout(Peer::Recorder, &hello.header)?;
        Ok(Self {
            ticks,
            acks,
            sent: 0,
            acked: 0,
            wait,
            capacity,
            fell_behind: None,
            lost: None,
        })
    }

    /// Why the loop must stop for the recording, if it must.
    fn stop(&self) -> Option<StopReason> {
        self.fell_behind.or_else(|| {
            self.lost
                .as_ref()
                .map(|(p, _)| StopReason::PeerLost { process: p.name() })
        })
    }

    fn send(&mut self, link: &RefCell<Link>, t: &transfer::HilTick, timing: TickTiming) {
        if self.lost.is_some() || self.fell_behind.is_some() {
            return;
        }
        self.sent += 1;
        let record = TickRecord::of(t, self.sent, timing);
        // With the real-time clock the recorder is woken once per window, not per tick: a
        // wake-up is a system call in the loop and a context switch on a shared core.
        let sent = if self.wait || self.sent % RECORD_WINDOW_TICKS == 0 {
            self.ticks.send(record)
        } else {
            self.ticks.send_quietly(record)
        };
        if let Err(e) = sent {
            self.lost = Some((Peer::Recorder, e.to_string()));
            return;
        }
        while let Some(a) = self.acks.try_receive().ok().flatten() {
            self.acked = self.acked.max(a.tick);
        }
        if !self.wait {
            // The acknowledgements lag what the recorder took, so this backlog is an upper
            // bound: one more record must still fit before the loop's next tick stops it.
            let backlog = self.sent - self.acked;
            if backlog + 1 >= self.capacity {
                self.fell_behind = Some(StopReason::RecordingFellBehind {
                    backlog_ticks: backlog,
                    capacity_ticks: self.capacity,
                });
            }
            return;
        }
        if self.sent > self.acked + RECORD_WINDOW_TICKS {
            let need = self.sent - RECORD_WINDOW_TICKS;
            match link
                .borrow_mut()
                .wait_for(&self.acks, Peer::Recorder, &[], |a| a.tick >= need)
            {
                Ok(a) => self.acked = a.tick,
                Err(e) => {
                    let peer = match &e {
                        IpcError::PeerLost { peer, .. } => *peer,
                        _ => Peer::Recorder,
                    };
                    self.lost = Some((peer, e.to_string()));
                }
            }
        }
    }
}

/// Waits until `peer` reported one of `states`.
fn wait_state(link: &Rc<RefCell<Link>>, peer: Peer, states: &[State]) -> Result<(), IpcError> {
    let code = wire::peer_code(peer);
    let deadline = std::time::Instant::now() + link.borrow().options().peer_timeout();
    loop {
        let mut found = false;
        link.borrow_mut().poll_status(|s| {
            if s.process == code && s.state().is_ok_and(|st| states.contains(&st)) {
                found = true;
            }
        })?;
        if found {
            return Ok(());
        }
        if let Some(p) = link.borrow_mut().dead_peer(&[peer]) {
            return Err(IpcError::PeerLost {
                peer: p,
                why: "its node is dead".into(),
            });
        }
        if std::time::Instant::now() > deadline {
            return Err(IpcError::PeerLost {
                peer,
                why: "it did not report".into(),
            });
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}
