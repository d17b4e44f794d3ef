//! `hil-cli transfer`: the HiL loop over the remote model and bench, its real-time interlock
//! and the feed of ticks to the recorder.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use crate::Peer;
use transfer::{HilLoop, StopReason, SupervisorState};
use vpp_model::sim::StopRule;

use super::{realtime_start, wait_state, RunEnd, ServeError};
use crate::proxy::{topic, RemoteBench, RemoteModel};
use crate::wire::{Kind, State};
use crate::wire::{Status, TickRecord, TickTiming, WireSupervisor};
use crate::{IpcError, IpcOptions, Link, RECORD_WINDOW_TICKS};
use hil_run::run::{hil_setup, run_hil_on, RunError, RunReport};
use hil_run::run_config::RunConfig;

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
    let setup = hil_setup(config)?;
    let feed_stop = Cell::new(None);
    let mut interlock = Interlock {
        asked: 0,
        overrun: realtime.then(|| transfer::OverrunMonitor::new(&config.transfer.realtime)),
        control_period_ticks: u64::from(config.transfer.control_period_ticks),
    };
    let report = {
        // The loop borrows the proxies; they are shut down through them afterwards.
        let hil = HilLoop::with_model(&setup, &mut model, &mut bench).map_err(RunError::from)?;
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
    end: &crate::SliceOutbox,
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
/// backlog ([`crate::record_buffer_ticks`]), and a backlog that would overflow it stops the run
/// ([`StopReason::RecordingFellBehind`]) before a tick is lost.
struct RecordFeed {
    ticks: crate::Outbox<TickRecord>,
    acks: crate::Inbox<Status>,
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
        let capacity = crate::record_channel_ticks(l.options(), dt, strides);
        let ticks = l.pair_outbox::<TickRecord>(topic::RECORD_TICK, capacity)?;
        let acks = l.pair_inbox::<Status>(topic::RECORD_ACK, crate::RECORD_LOCKSTEP_TICKS)?;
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
            capacity: capacity as u64,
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
