//! `hil-cli record`: the recorder process, which writes every tick the transfer process
//! sends (MCAP, CSV, live view) and the run's end.

use std::path::PathBuf;

use crate::Peer;
use serde::{Deserialize, Serialize};
use transfer::{StopReason, SupervisorState};

use super::{lost_of, realtime_start, Ended, ServeError};
use crate::proxy::topic;
use crate::realtime::Clock;
use crate::wire::{Header, Kind, State};
use crate::wire::{Status, TickRecord, WireSupervisor};
use crate::{IpcError, IpcOptions, Link};
use hil_run::run_config::RunConfig;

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
        ticks: link.pair_inbox(
            topic::RECORD_TICK,
            crate::record_channel_ticks(
                options,
                config.model.integration.time_step_s,
                args.strides,
            ),
        )?,
        acks: link.pair_outbox::<Status>(topic::RECORD_ACK, crate::RECORD_LOCKSTEP_TICKS)?,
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

/// The recorder process's services.
struct RecorderPorts {
    ticks: crate::Inbox<TickRecord>,
    acks: crate::Outbox<Status>,
    end: crate::SliceInbox,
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
