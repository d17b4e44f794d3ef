//! The [`Recorder`]: a writer thread fed through a lock-free queue, which writes the MCAP file
//! (chunked, indexed, the summary last) and serves the live view.

use crate::{channels, messages, scene, topic, BenchScene, ChannelSpec, RecordError, RunInfo};
use crate::{CHUNK_PERIOD_S, QUEUE_TICKS, RUN_METADATA, SCENE_EVERY_TICKS, SUMMARY_METADATA};
use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use rtrb::{Consumer, Producer, RingBuffer};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use transfer::{Adapted, HilTick, SagittalPose, SensorFrame, SupervisorState};
use vpp_model::{GaitEvent, Sample};

use crate::live::{LiveOut, LiveServer, LiveStats};
use crate::messages::{Scales, SupervisorCheck, SupervisorMsg};

/// One bench tick's copy (what a [`HilTick`] refers to).
#[derive(Debug, Clone, Copy)]
struct BenchPart {
    frame: SensorFrame,
    adapted: Adapted,
    poses: [SagittalPose; 4],
    correction_n: f64,
    control: Option<stewart::PlatformTick>,
    supervisor: SupervisorCheck,
    /// The bench's timing (real-time clock).
    timing: Option<crate::timing::TickTiming>,
}

/// One tick in the queue.
#[derive(Debug, Clone, Copy)]
struct Item {
    sample: Sample,
    events: [Option<GaitEvent>; 4],
    bench: Option<BenchPart>,
}

/// The recorder's counts.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq, Eq)]
pub struct RecordStats {
    /// Ticks handed to the recorder.
    pub ticks: u64,
    /// Ticks dropped because the queue was full: none since every tick waits for room (the
    /// key stays in the file's summary, which readers of format version 1 expect).
    pub dropped_ticks: u64,
    /// Ticks that waited for room in the queue (a timing figure: the writer was slower than
    /// the loop for a while; zero for a stride, whose ticks fit in the queue).
    pub waited_ticks: u64,
    /// Messages written to the file.
    pub messages: u64,
    /// Chunks closed by the 100 ms rule.
    pub chunks_closed: u64,
    /// The live view's counts (not stored in the file: they depend on the viewers).
    #[serde(skip)]
    pub live: Option<LiveStats>,
}

impl RecordStats {
    /// What a command prints when its recorder closed: the file (`path`), the live view
    /// (`live_url`), and what was lost.
    pub fn closing_text(&self, path: Option<&Path>, live_url: Option<&str>) -> String {
        let mut s = String::new();
        if let Some(path) = path {
            let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
            s.push_str(&format!(
                "recorded {} ({} ticks, {} messages, {:.2} MB)\n",
                path.display(),
                self.ticks,
                self.messages,
                size as f64 / 1e6
            ));
        }
        if let Some(l) = &self.live {
            s.push_str(&format!(
                "live view {}: {} viewer(s); {} ticks served, {} messages sent, {} not sent (no viewer subscribed to their channel)\n",
                live_url.unwrap_or("(closed)"),
                l.viewers,
                l.ticks,
                l.sent,
                l.unsubscribed
            ));
            if l.backlog_full_reports > 0 {
                s.push_str(&format!(
                    "WARNING: a viewer fell behind: the live server reported its queue full {} time(s) and dropped that viewer's oldest queued messages (it does not count them)\n",
                    l.backlog_full_reports
                ));
            }
        }
        if self.dropped_ticks > 0 {
            s.push_str(&format!(
                "WARNING: the recorder's queue overflowed: {} of {} ticks were dropped (not recorded{})\n",
                self.dropped_ticks,
                self.ticks,
                if self.live.is_some() { ", not served live" } else { "" }
            ));
        }
        if self.waited_ticks > 0 {
            s.push_str(&format!(
                "(the simulation waited for the recorder on {} ticks)\n",
                self.waited_ticks
            ));
        }
        s
    }
}

/// The file side of the writer thread.
struct FileOut {
    writer: Writer<BufWriter<File>>,
    /// The temporary file written.
    tmp: PathBuf,
    /// MCAP channel id per channel.
    ids: Vec<u16>,
    ticks_per_chunk: u64,
    last_chunk_tick: u64,
    chunks: u64,
    messages: u64,
}

impl FileOut {
    fn err(&self, source: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.tmp.clone(),
            source,
        }
    }
}

/// The writer side, in its thread.
struct Sink {
    file: Option<FileOut>,
    live: Option<LiveOut>,
    /// Channel index by topic.
    index: BTreeMap<&'static str, usize>,
    /// Sequence number per channel.
    seq: Vec<u32>,
    buf: Vec<u8>,
    ns_per_tick: u64,
    /// The bench's base tick, s (a tick's real-time deadline).
    base_tick_s: f64,
    scales: Scales,
    bench: Option<BenchScene>,
}

impl Sink {
    /// Encodes one message (`encode` fills the buffer) for the outputs that take it: the file
    /// always, the live view if a viewer subscribed to the channel.
    fn emit(
        &mut self,
        topic: &'static str,
        tick: u64,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), RecordError> {
        let i = self.index[topic];
        self.seq[i] += 1;
        let live = self.live.as_mut().is_some_and(|l| l.wants(i));
        if self.file.is_none() && !live {
            return Ok(());
        }
        self.buf.clear();
        encode(&mut self.buf);
        let ns = tick * self.ns_per_tick;
        if let Some(f) = self.file.as_mut() {
            let header = MessageHeader {
                channel_id: f.ids[i],
                sequence: self.seq[i],
                log_time: ns,
                publish_time: ns,
            };
            f.messages += 1;
            if let Err(e) = f.writer.write_to_known_channel(&header, &self.buf) {
                return Err(f.err(e));
            }
        }
        if let (true, Some(l)) = (live, self.live.as_mut()) {
            l.publish(i, ns, &self.buf);
        }
        Ok(())
    }

    fn json<T: Serialize>(
        &mut self,
        topic: &'static str,
        tick: u64,
        m: &T,
    ) -> Result<(), RecordError> {
        self.emit(topic, tick, |b| {
            serde_json::to_writer(b, m).expect("messages serialise")
        })
    }

    fn proto<T: prost::Message>(
        &mut self,
        topic: &'static str,
        tick: u64,
        m: &T,
    ) -> Result<(), RecordError> {
        self.emit(topic, tick, |b| m.encode(b).expect("a Vec grows"))
    }

    fn item(&mut self, it: &Item) -> Result<(), RecordError> {
        let s = &it.sample;
        let k = self.scales;
        let t = s.tick;
        if let Some(l) = self.live.as_mut() {
            l.stats.ticks += 1;
        }
        self.json(topic::MODEL_STATE, t, &messages::model_state(s, &k))?;
        self.json(topic::LEG_LEFT, t, &messages::leg(s, &s.left, &k))?;
        self.json(topic::LEG_RIGHT, t, &messages::leg(s, &s.right, &k))?;
        self.json(topic::INTERFACE_WRENCH, t, &messages::interface_wrench(s))?;
        self.json(topic::INTERFACE_COMMAND, t, &messages::interface_command(s))?;
        if let Some(e) = messages::events(s, &it.events) {
            self.json(topic::EVENTS, t, &e)?;
        }
        let scene_tick = t % SCENE_EVERY_TICKS == 0;
        let ns = t * self.ns_per_tick;
        if let Some(b) = &it.bench {
            let ts = s.time_s;
            self.json(topic::SENSOR_RAW, t, &messages::raw_wrench(t, ts, &b.frame))?;
            self.json(
                topic::SENSOR_ADAPTED,
                t,
                &messages::adapted_wrench(t, ts, &b.frame, &b.adapted),
            )?;
            self.json(topic::LEGS, t, &messages::legs(t, ts, &b.frame))?;
            let [command, desired, limited, actual] = b.poses.map(messages::SagittalMsg::from);
            self.json(
                topic::FOOT_POSE,
                t,
                &messages::FootPoseMsg {
                    tick: t,
                    time_s: messages::FiniteOrNull(ts),
                    command,
                    desired,
                    limited,
                    actual,
                    force_correction_n: messages::FiniteOrNull(b.correction_n),
                },
            )?;
            if let Some(tm) = &b.timing {
                let m = messages::timing(t, ts, &b.frame, tm, self.base_tick_s);
                self.json(topic::TIMING, t, &m)?;
            }
            if let Some(c) = &b.control {
                self.json(topic::CONTROL, t, &messages::control(t, ts, c))?;
                let m = SupervisorMsg::from_check(t, ts, &b.supervisor, k.body_weight_n);
                self.json(topic::SUPERVISOR, t, &m)?;
            }
        }
        if scene_tick {
            let mut tfs = scene::model_transforms(ns, s);
            let mut entities = scene::model_entities(ns, s, k.body_weight_n);
            if let (Some(geom), Some(b)) = (self.bench, &it.bench) {
                tfs.extend(scene::bench_transforms(ns, &geom, &b.poses[3]));
                entities.extend(scene::bench_entities(
                    ns,
                    &geom,
                    &b.poses[3],
                    b.adapted.wrench.force_n,
                    k.body_weight_n,
                ));
            }
            for tf in &tfs {
                self.proto(topic::TF, t, tf)?;
            }
            self.proto(topic::SCENE, t, &scene::update(entities))?;
        }
        if let Some(f) = self.file.as_mut() {
            if t >= f.last_chunk_tick + f.ticks_per_chunk {
                if let Err(e) = f.writer.flush() {
                    return Err(f.err(e));
                }
                f.last_chunk_tick = t;
                f.chunks += 1;
            }
        }
        Ok(())
    }
}

/// Where a recorder's ticks go: a file, a live view, or both.
#[derive(Debug, Default)]
pub struct Outputs {
    /// The MCAP file (written as `<file>.<pid>.tmp`, renamed when complete).
    pub file: Option<PathBuf>,
    /// The live view's server; the recorder opens the channels on it.
    pub live: Option<LiveServer>,
}

/// Records one run to a file and/or serves it live. Create with [`Recorder::start`] (a file)
/// or [`Recorder::start_outputs`], feed every tick, close with [`Recorder::finish`].
pub struct Recorder {
    producer: Producer<Item>,
    handle: Option<JoinHandle<(Sink, Result<(), RecordError>)>>,
    stats: RecordStats,
    /// The file and its temporary name.
    file: Option<(PathBuf, PathBuf)>,
    live: Option<LiveServer>,
    ns_per_tick: u64,
    last_tick: u64,
}

/// The temporary name a recording is written under by this process: `<path>.<pid>.tmp`
/// (two runs writing the same file do not share it).
pub fn tmp_path(path: &Path) -> PathBuf {
    tmp_path_for(path, std::process::id())
}

/// The temporary name a recording is written under by process `pid`.
pub fn tmp_path_for(path: &Path, pid: u32) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(format!(".{pid}.tmp"));
    PathBuf::from(s)
}

/// Creates the file (as `<path>.<pid>.tmp`), writes the header, the run's metadata, the
/// schemas and the channels.
fn open_file(
    path: &Path,
    info: &RunInfo,
    specs: &[ChannelSpec],
) -> Result<(FileOut, PathBuf), RecordError> {
    let tmp = tmp_path(path);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| RecordError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let file = File::create(&tmp).map_err(|source| RecordError::Io {
        path: tmp.clone(),
        source,
    })?;
    let mcap_err = |source| RecordError::Mcap {
        path: tmp.clone(),
        source,
    };
    let mut writer = WriteOptions::new()
        .profile("")
        .library(format!("hil-cli {}", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .chunk_size(Some(4 << 20))
        .create(BufWriter::with_capacity(1 << 20, file))
        .map_err(mcap_err)?;
    // The run's description first, outside any chunk: a truncated file still has it.
    writer
        .write_metadata(&Metadata {
            name: RUN_METADATA.to_string(),
            metadata: info.to_metadata(),
        })
        .map_err(mcap_err)?;
    let mut ids = Vec::with_capacity(specs.len());
    for s in specs {
        let sid = writer
            .add_schema(&s.schema_name, &s.schema_encoding, &s.schema_data)
            .map_err(mcap_err)?;
        let id = writer
            .add_channel(sid, s.topic, s.message_encoding, &BTreeMap::new())
            .map_err(mcap_err)?;
        ids.push(id);
    }
    let ticks_per_chunk = ((CHUNK_PERIOD_S / info.time_step_s).round() as u64).max(1);
    Ok((
        FileOut {
            writer,
            tmp: tmp.clone(),
            ids,
            ticks_per_chunk,
            last_chunk_tick: 0,
            chunks: 0,
            messages: 0,
        },
        tmp,
    ))
}

impl Recorder {
    /// Records to `path` (as `<path>.<pid>.tmp`): writes the header, the schemas, the channels
    /// and the run's metadata, and starts the writer thread. `bench` is the bench's fixed
    /// geometry for the 3D scene (`None`: the model alone).
    pub fn start(
        path: &Path,
        info: &RunInfo,
        bench: Option<BenchScene>,
    ) -> Result<Recorder, RecordError> {
        Self::start_outputs(
            Outputs {
                file: Some(path.to_path_buf()),
                live: None,
            },
            info,
            bench,
        )
    }

    /// [`Recorder::start`] to a file, a live view, both (or neither: the ticks are counted).
    pub fn start_outputs(
        outputs: Outputs,
        info: &RunInfo,
        bench: Option<BenchScene>,
    ) -> Result<Recorder, RecordError> {
        let specs = channels(bench.is_some(), info.timed);
        let (file, paths) = match &outputs.file {
            Some(path) => {
                let (f, tmp) = open_file(path, info, &specs)?;
                (Some(f), Some((path.clone(), tmp)))
            }
            None => (None, None),
        };
        let live = match &outputs.live {
            Some(server) => Some(LiveOut {
                channels: server.open(&specs)?,
                stats: LiveStats::default(),
            }),
            None => None,
        };
        let ns_per_tick = (info.time_step_s * 1e9).round() as u64;
        let mut sink = Sink {
            file,
            live,
            index: specs
                .iter()
                .enumerate()
                .map(|(i, s)| (s.topic, i))
                .collect(),
            seq: vec![0; specs.len()],
            buf: Vec::with_capacity(4096),
            ns_per_tick,
            base_tick_s: info.base_tick_s,
            scales: Scales {
                body_weight_n: info.body_weight_n,
                torque_scale_n_m: info.torque_scale_n_m,
            },
            bench,
        };
        let running = SupervisorMsg::from_state(0, 0.0, &SupervisorState::Running);
        sink.json(topic::SUPERVISOR, 0, &running)?;
        let (producer, consumer) = RingBuffer::<Item>::new(QUEUE_TICKS);
        let handle = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || {
                let r = drain(&mut sink, consumer);
                (sink, r)
            })
            .map_err(RecordError::Thread)?;
        Ok(Recorder {
            producer,
            handle: Some(handle),
            stats: RecordStats::default(),
            file: paths,
            live: outputs.live,
            ns_per_tick,
            last_tick: 0,
        })
    }

    /// The file the recording ends in (`None`: live only, or neither).
    pub fn path(&self) -> Option<&Path> {
        self.file.as_ref().map(|(p, _)| p.as_path())
    }

    /// The live view's server.
    pub fn live(&self) -> Option<&LiveServer> {
        self.live.as_ref()
    }

    fn push(&mut self, item: Item) {
        self.stats.ticks += 1;
        self.last_tick = item.sample.tick;
        match self.producer.push(item) {
            Ok(()) => {}
            Err(rtrb::PushError::Full(mut item)) => {
                self.stats.waited_ticks += 1;
                loop {
                    std::thread::yield_now();
                    match self.producer.push(item) {
                        Ok(()) => break,
                        Err(rtrb::PushError::Full(i)) => {
                            if self.producer.is_abandoned() {
                                self.stats.dropped_ticks += 1;
                                break;
                            }
                            item = i;
                        }
                    }
                }
            }
        }
    }

    /// Hands one HiL tick to the writer (copies it; waits while the queue is full).
    #[inline]
    pub fn hil_tick(&mut self, t: &HilTick) {
        self.hil_tick_timed(t, None);
    }

    /// [`Recorder::hil_tick`] with the bench's timing of the tick (a recording started with
    /// [`RunInfo::timed`]).
    #[inline]
    pub fn hil_tick_timed(&mut self, t: &HilTick, timing: Option<crate::timing::TickTiming>) {
        self.push(Item {
            sample: *t.sample,
            events: *t.events,
            bench: Some(BenchPart {
                frame: *t.frame,
                adapted: *t.adapted,
                poses: t.foot_poses(),
                correction_n: t.force_correction_n,
                control: t.control.copied(),
                supervisor: SupervisorCheck::of(t),
                timing,
            }),
        });
    }

    /// Hands one model tick (no bench) to the writer.
    #[inline]
    pub fn model_tick(&mut self, sample: &Sample, events: &[Option<GaitEvent>; 4]) {
        self.push(Item {
            sample: *sample,
            events: *events,
            bench: None,
        });
    }

    /// Lets the writer thread end and hands back its side.
    fn join(&mut self) -> Result<(Sink, Result<(), RecordError>), RecordError> {
        let handle = self.handle.take().expect("joined once");
        let (dummy, _) = RingBuffer::<Item>::new(1);
        drop(std::mem::replace(&mut self.producer, dummy));
        handle.join().map_err(|_| {
            RecordError::Panicked(match &self.file {
                Some((_, tmp)) => tmp.display().to_string(),
                None => "(live view)".to_string(),
            })
        })
    }

    /// Ends the recording: waits for the writer, writes the supervisor's end state (a HiL
    /// run) and the summary, closes the file and renames it into place; stops the live view.
    pub fn finish(
        mut self,
        supervisor: Option<&SupervisorState>,
        summary: &serde_json::Value,
    ) -> Result<RecordStats, RecordError> {
        let (mut sink, result) = self.join()?;
        result?;
        let last_tick = self.last_tick;
        if let Some(s) = supervisor {
            let time_s = last_tick as f64 * self.ns_per_tick as f64 * 1e-9;
            let m = SupervisorMsg::from_state(last_tick, time_s, s);
            sink.json(topic::SUPERVISOR, last_tick, &m)?;
        }
        let mut stats = self.stats;
        if let Some(l) = sink.live.take() {
            let server = self.live.take().expect("a live sink has its server");
            stats.live = Some(LiveStats {
                viewers: server.viewers(),
                backlog_full_reports: server.backlog_full_reports(),
                ..l.stats
            });
            server.stop();
        }
        if let (Some(mut f), Some((path, tmp))) = (sink.file.take(), self.file.take()) {
            stats.messages = f.messages;
            stats.chunks_closed = f.chunks;
            let mut meta = BTreeMap::new();
            meta.insert(
                "recorder".to_string(),
                serde_json::to_string(&stats).expect("stats serialise"),
            );
            meta.insert("summary".to_string(), summary.to_string());
            f.writer
                .write_metadata(&Metadata {
                    name: SUMMARY_METADATA.to_string(),
                    metadata: meta,
                })
                .map_err(|e| f.err(e))?;
            f.writer.finish().map_err(|e| f.err(e))?;
            let io = |source| RecordError::Io {
                path: tmp.clone(),
                source,
            };
            f.writer
                .into_inner()
                .into_inner()
                .map_err(|e| io(e.into_error()))?
                .sync_all()
                .map_err(io)?;
            std::fs::rename(&tmp, &path).map_err(|source| RecordError::Io {
                path: path.clone(),
                source,
            })?;
        }
        Ok(stats)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // Not finished: the run failed in-process (a refused config, an I/O error). Let the
        // writer thread end and remove the half-written file, as every output of a failed run
        // is removed. (A killed process never gets here: its `.tmp` file stays, readable up to
        // its last closed chunk.) The live view stops with its server.
        if self.handle.is_some() {
            let _ = self.join();
            if let Some((_, tmp)) = &self.file {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}

fn drain(sink: &mut Sink, mut consumer: Consumer<Item>) -> Result<(), RecordError> {
    loop {
        match consumer.pop() {
            Ok(item) => sink.item(&item)?,
            Err(_) => {
                if consumer.is_abandoned() {
                    // The producer is gone; take what it left.
                    while let Ok(item) = consumer.pop() {
                        sink.item(&item)?;
                    }
                    return Ok(());
                }
                std::thread::sleep(std::time::Duration::from_micros(500));
            }
        }
    }
}

/// Starts the recorder of a HiL run of `config`: its file (if `file`) and/or its live view at
/// `live` (printing the viewer's URL, and waiting for a viewer to subscribe if `wait`);
/// `None` for neither. `timed`: the run is paced by the real-time clock, and each tick's
/// timing is recorded. One way for `run --in-process` and the recorder process.
pub fn start_for_run(
    config: &hil_run::run_config::RunConfig,
    strides: u32,
    file: Option<PathBuf>,
    live: Option<std::net::SocketAddr>,
    wait: bool,
    timed: bool,
) -> Result<Option<Recorder>, RecordError> {
    if file.is_none() && live.is_none() {
        return Ok(None);
    }
    let (mut info, scene) = crate::for_run(config, strides)?;
    info.timed = timed;
    let server = match live {
        Some(addr) => Some(crate::live::LiveServer::start(
            addr,
            crate::live::BACKLOG_MESSAGES,
            &info.description(),
        )?),
        None => None,
    };
    let r = Recorder::start_outputs(Outputs { file, live: server }, &info, Some(scene))?;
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
