//! The transfer process's view of its peers: a [`transfer::Bench`] and a
//! [`transfer::NumericalModel`] whose calls are requests to the bench and model processes.
//!
//! Both are lockstep: a call sends the request and waits for the reply of the same sequence
//! number, so the loop over them ([`transfer::HilLoop`]) computes exactly what it computes
//! over the in-process bench and model. The bench is asked once per control period: it steps
//! on to the next control tick with the commands it holds, and each `step` takes the next of
//! its frames ([`BenchRequest`]). With the real-time clock the bench steps on the wall clock
//! instead, the commands go out as soon as they are computed, and each `step` takes the next
//! frame; a frame missed because this process fell too far behind stops the run.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use crate::Peer;
use transfer::{Bench, BenchError, LegCommands, ModelFault, NumericalModel, SensorFrame};
use vpp_model::{GaitEvent, InterfaceCommand, InterfaceWrench, Leg, LegPhase, Sample};

use super::wire::TickTiming;
use super::wire::{self, BenchReply, BenchRequest, Header, Kind, ModelReply, ModelRequest};
use super::{Inbox, IpcError, Link, Outbox};

/// The link shared by the proxies of one process (one node, one status service).
pub type SharedLink = Rc<RefCell<Link>>;

/// The topic names of the run's services.
pub mod topic {
    /// Transfer -> bench.
    pub const BENCH_REQUEST: &str = "bench/request";
    /// Bench -> transfer.
    pub const BENCH_REPLY: &str = "bench/reply";
    /// Transfer -> model.
    pub const MODEL_REQUEST: &str = "model/request";
    /// Model -> transfer.
    pub const MODEL_REPLY: &str = "model/reply";
    /// Transfer -> recorder.
    pub const RECORD_TICK: &str = "record/tick";
    /// Recorder -> transfer: acknowledged ticks.
    pub const RECORD_ACK: &str = "record/ack";
    /// Transfer -> recorder and supervisor: the run's end.
    pub const RUN_END: &str = "run/end";
}

/// Frames the transfer process may fall behind a free-running bench before it loses one
/// (0.5 s of base ticks): far more than the overrun strategy lets a coupled run fall behind
/// (`transfer.realtime`), so a stalled transfer process is stopped for its missed deadlines,
/// counted frame by frame as it catches up, before a frame is lost.
pub const FREE_RUN_FRAMES: usize = 2500;

/// Messages the bench's request channel holds: with the real-time clock the transfer process
/// sends each control tick's commands while the bench steps on its own (16 control ticks of
/// them); in lockstep one request is in flight.
pub const REQUESTS: usize = 16;

/// Messages each of the model's channels holds: one, as in iceoryx2's own benchmark. The
/// transfer process sends the model its next request only after the reply to the last one
/// (both clocks), so one is all that is ever in flight; a hello repeated while the model
/// starts replaces the one before, and a reply is taken by its sequence number. A subscriber
/// of one message is iceoryx2's cheapest hop (`docs/PERFORMANCE.md`, "The service's shape").
pub const MODEL_MESSAGES: usize = 1;

/// Messages the bench's reply channel holds: in lockstep a whole control period of frames
/// (`ticks_per_control`) and more; with the real-time clock ([`FREE_RUN_FRAMES`]) as far as
/// the transfer process may fall behind the bench. Both sides open the channel with it.
pub fn reply_frames(ticks_per_control: u64, free_running: bool) -> usize {
    match free_running {
        true => FREE_RUN_FRAMES,
        false => (2 * ticks_per_control.max(1) as usize).max(REQUESTS),
    }
}

/// The bench process, seen from the transfer process.
pub struct RemoteBench {
    link: SharedLink,
    request: Outbox<BenchRequest>,
    reply: Inbox<BenchReply>,
    commands: LegCommands,
    frame: SensorFrame,
    base_tick_s: f64,
    /// Base ticks per control period: a request covers the ticks up to the next control tick.
    ticks_per_control: u64,
    /// Frames of the current request still to come.
    pending: u64,
    /// The real-time clock: the bench steps on its own; commands are sent when applied.
    free_running: bool,
    /// A request has started the bench (real-time clock).
    started: bool,
    /// The timing of the latest frame (shared with the recorder feed).
    timing: Rc<Cell<TickTiming>>,
    seq: u64,
    lost: Option<IpcError>,
    /// While parking: how long a silent bench whose node is alive is waited for.
    patience: Option<std::time::Duration>,
}

impl RemoteBench {
    /// Connects to the bench process: hello, layout check, its current frame. The loop over
    /// it runs its controller every `ticks_per_control` base ticks; `free_running`: the bench
    /// steps on the wall clock (the real-time clock).
    pub fn connect(
        link: SharedLink,
        ticks_per_control: u64,
        free_running: bool,
    ) -> Result<Self, IpcError> {
        let ticks_per_control = ticks_per_control.max(1);
        let frames = reply_frames(ticks_per_control, free_running);
        let (request, reply) = {
            let l = link.borrow();
            (
                l.pair_outbox::<BenchRequest>(topic::BENCH_REQUEST, REQUESTS)?,
                l.pair_inbox::<BenchReply>(topic::BENCH_REPLY, frames)?,
            )
        };
        let mut b = Self {
            link,
            request,
            reply,
            commands: LegCommands::default(),
            frame: SensorFrame::default(),
            base_tick_s: transfer::BASE_TICK_S,
            ticks_per_control,
            pending: 0,
            free_running,
            started: false,
            timing: Rc::default(),
            seq: 0,
            lost: None,
            patience: None,
        };
        let r = b.exchange(Kind::Hello, 1, true)?;
        b.link.borrow().check_layout(Peer::Bench, &r.header)?;
        b.frame = r.frame;
        b.base_tick_s = r.base_tick_s;
        Ok(b)
    }

    /// Sends a request of `kind` over `ticks` and waits for its (first) reply; with `repeat`,
    /// as a hello ([`Link::hello`]).
    fn exchange(&mut self, kind: Kind, ticks: u64, repeat: bool) -> Result<BenchReply, IpcError> {
        let msg = self.next_request(kind, ticks);
        let seq = msg.header.seq;
        self.request.send(msg)?;
        if repeat {
            return self.link.borrow_mut().hello(
                &self.request,
                msg,
                &self.reply,
                Peer::Bench,
                |r| r.header.seq == seq,
            );
        }
        self.next_frame()
    }

    /// Real-time clock: sends the commands (the first request starts the bench).
    fn start_or_send(&mut self) -> Result<(), BenchError> {
        self.started = true;
        let msg = self.next_request(Kind::Step, 0);
        let sent = self.request.send(msg);
        sent.map(|_| ()).map_err(|e| {
            let text = e.to_string();
            self.lost = Some(e);
            BenchError::Lost(text)
        })
    }

    /// The next request (a new sequence number): `kind`, the held commands for the bench's
    /// next tick, over `ticks` base ticks (0: on the wall clock).
    fn next_request(&mut self, kind: Kind, ticks: u64) -> BenchRequest {
        self.seq += 1;
        BenchRequest {
            header: Header::new(kind, self.seq),
            commands: self.commands,
            ticks: ticks as u32,
            parked: 0,
            tick: self.frame.tick,
        }
    }

    /// Waits for the next frame of the current request.
    fn next_frame(&mut self) -> Result<BenchReply, IpcError> {
        let (seq, any) = (self.seq, self.free_running);
        let mut link = self.link.borrow_mut();
        let timeout = self.patience.unwrap_or(link.options().peer_timeout());
        let reply = &self.reply;
        link.wait_poll_within(reply, Peer::Bench, &[], timeout, || {
            while let Some(r) = reply.try_receive()? {
                if r.header.kind() == Ok(Kind::Step) && (any || r.header.seq == seq) {
                    return Ok(Some(r));
                }
            }
            Ok(None)
        })
    }

    /// The timing of the latest frame, updated on every step (zero in lockstep).
    pub fn timing(&self) -> Rc<Cell<TickTiming>> {
        self.timing.clone()
    }

    /// Asks the bench process to end; `parked`: the loop parked the platform (if not, the
    /// bench parks it on its own first).
    pub fn shutdown(&mut self, parked: bool) {
        let mut msg = self.next_request(Kind::Shutdown, 0);
        msg.parked = u32::from(parked);
        let _ = self.request.send(msg);
    }

    /// The error that lost the bench, if it was lost.
    pub fn lost(&self) -> Option<&IpcError> {
        self.lost.as_ref()
    }
}

impl Bench for RemoteBench {
    fn apply_leg_commands(&mut self, commands: &LegCommands) -> Result<(), BenchError> {
        if let Some((leg, value)) = commands
            .force_n
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
        {
            return Err(BenchError::NonFiniteCommand { leg, value: *value });
        }
        self.commands = *commands;
        if self.free_running {
            // Out at once: the bench applies them at its first slot after they arrive.
            return self.start_or_send();
        }
        if self.pending > 0 {
            // The bench has stepped on with the old commands already.
            return Err(BenchError::Hardware(format!(
                "leg commands at bench tick {} between two control ticks: the bench process \
                 holds its commands for {} base ticks",
                self.frame.tick, self.ticks_per_control
            )));
        }
        Ok(())
    }

    fn step(&mut self) -> Result<(), BenchError> {
        if self.lost.is_some() {
            return Err(BenchError::Lost("lost earlier in the run".into()));
        }
        // The transfer process drives every tick through here: its heartbeat.
        if let Err(e) = self.link.borrow_mut().heartbeat(self.frame.tick) {
            self.lost = Some(e);
            return Err(BenchError::Lost("the status service failed".into()));
        }
        let r = if self.free_running {
            if !self.started {
                self.start_or_send()?;
            }
            self.next_frame()
        } else if self.pending == 0 {
            // Up to the next control tick.
            let ticks = self.ticks_per_control - self.frame.tick % self.ticks_per_control;
            self.pending = ticks;
            self.exchange(Kind::Step, ticks, false)
        } else {
            self.next_frame()
        };
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                let text = e.to_string();
                self.lost = Some(e);
                return Err(BenchError::Lost(text));
            }
        };
        self.pending = self.pending.saturating_sub(1);
        if self.free_running && r.frame.tick != self.frame.tick + 1 {
            let e = BenchError::Hardware(format!(
                "frames lost: the transfer process fell more than {FREE_RUN_FRAMES} ticks behind \
                 the bench (expected bench tick {}, got {})",
                self.frame.tick + 1,
                r.frame.tick
            ));
            self.frame = r.frame;
            return Err(e);
        }
        let stepped = r.bench_error();
        if stepped.is_err() {
            // The bench ended the batch at the failed tick.
            self.pending = 0;
        }
        self.frame = r.frame;
        self.timing.set(r.timing);
        stepped
    }

    fn read_frame(&self) -> SensorFrame {
        self.frame
    }

    fn base_tick_s(&self) -> f64 {
        self.base_tick_s
    }

    fn parking(&mut self) {
        let timeout = self.link.borrow().options().peer_timeout();
        self.patience = Some(timeout.max(super::PARK_PATIENCE));
    }
}

/// The model process, seen from the transfer process.
pub struct RemoteModel {
    link: SharedLink,
    request: Outbox<ModelRequest>,
    reply: Inbox<ModelReply>,
    state: wire::ModelState,
    time_step_s: f64,
    body_weight_n: f64,
    seq: u64,
    lost: Option<IpcError>,
}

impl RemoteModel {
    /// Connects to the model process (hello, layout check, its start state). `time_step_s`
    /// and `body_weight_n` are those of the run's model config.
    pub fn connect(
        link: SharedLink,
        time_step_s: f64,
        body_weight_n: f64,
    ) -> Result<Self, IpcError> {
        let (request, reply) = {
            let l = link.borrow();
            (
                l.pair_outbox::<ModelRequest>(topic::MODEL_REQUEST, MODEL_MESSAGES)?,
                l.pair_inbox::<ModelReply>(topic::MODEL_REPLY, MODEL_MESSAGES)?,
            )
        };
        let mut m = Self {
            link,
            request,
            reply,
            state: wire::ModelState::default(),
            time_step_s,
            body_weight_n,
            seq: 0,
            lost: None,
        };
        m.seq += 1;
        let seq = m.seq;
        let hello = ModelRequest {
            header: Header::new(Kind::Hello, seq),
            wrench: InterfaceWrench::default(),
        };
        let r = m
            .link
            .borrow_mut()
            .hello(&m.request, hello, &m.reply, Peer::Model, |r| {
                r.header.seq == seq
            })?;
        m.link.borrow().check_layout(Peer::Model, &r.header)?;
        m.state = r.state;
        Ok(m)
    }

    /// Asks the model process to end.
    pub fn shutdown(&mut self) {
        self.seq += 1;
        let _ = self.request.send(ModelRequest {
            header: Header::new(Kind::Shutdown, self.seq),
            wrench: InterfaceWrench::default(),
        });
    }

    /// The error that lost the model, if it was lost.
    pub fn lost(&self) -> Option<&IpcError> {
        self.lost.as_ref()
    }
}

impl NumericalModel for RemoteModel {
    fn tick(&self) -> u64 {
        self.state.tick
    }

    fn time_step_s(&self) -> f64 {
        self.time_step_s
    }

    fn body_weight_n(&self) -> f64 {
        self.body_weight_n
    }

    fn interface_command(&self) -> InterfaceCommand {
        self.state.command
    }

    fn phase(&self, leg: Leg) -> LegPhase {
        self.state.phase(leg)
    }

    fn has_fallen(&self) -> bool {
        self.state.fallen == 1
    }

    fn step_into(
        &mut self,
        input: &InterfaceWrench,
        out: &mut Sample,
    ) -> Result<[Option<GaitEvent>; 4], ModelFault> {
        if self.lost.is_some() {
            return Err(ModelFault::Lost(Peer::Model.name()));
        }
        self.seq += 1;
        let seq = self.seq;
        let sent = self.request.send(ModelRequest {
            header: Header::new(Kind::Step, seq),
            wrench: *input,
        });
        let r = sent.and_then(|_| {
            self.link
                .borrow_mut()
                .wait_for(&self.reply, Peer::Model, &[], |r| r.header.seq == seq)
        });
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                let peer = match &e {
                    IpcError::PeerLost { peer, .. } => *peer,
                    _ => Peer::Model,
                };
                self.lost = Some(e);
                return Err(ModelFault::Lost(peer.name()));
            }
        };
        self.state = r.state;
        if let Some(e) = r.state.error() {
            return Err(ModelFault::Step(e));
        }
        *out = r.sample;
        Ok(wire::decode_events(&r.events))
    }
}
