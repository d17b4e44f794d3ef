//! `hil-cli bench-driver`: the virtual bench served to the transfer process, stepped in
//! lockstep or on the wall clock, parked on its own when the transfer process is lost.

use crate::Peer;
use stewart::{FkSettings, Geometry, PlatformController};
use transfer::{Bench, PlatformLoop};
use virtual_bench::VirtualBench;

use super::{lost_of, realtime_start, Ended, ServeError};
use crate::proxy::{reply_frames, topic, REQUESTS};
use crate::realtime::Pacer;
use crate::wire::TickTiming;
use crate::wire::{self, BenchReply, BenchRequest, Kind, State};
use crate::{IpcError, IpcOptions, Link};
use hil_run::run_config::RunConfig;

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
    let requests = link.pair_inbox::<BenchRequest>(topic::BENCH_REQUEST, REQUESTS)?;
    // The frames of a free-running bench wait in shared memory for the transfer process.
    let frames = reply_frames(
        u64::from(config.transfer.control_period_ticks),
        pacer.is_some(),
    );
    let replies = link.pair_outbox::<BenchReply>(topic::BENCH_REPLY, frames)?;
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
    requests: crate::Inbox<BenchRequest>,
    replies: crate::Outbox<BenchReply>,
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
