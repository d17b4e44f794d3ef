//! Recording a run to MCAP, for Foxglove and for `hil-cli report` / `replay`, and serving it
//! live to Foxglove ([`live`]).
//!
//! The loop copies each tick into a bounded lock-free SPSC ring buffer (`rtrb`); a writer
//! thread encodes the messages (JSON for the numeric channels, protobuf for Foxglove's
//! `foxglove.FrameTransform` / `foxglove.SceneUpdate`) once, and writes them with the `mcap`
//! crate and/or hands them to the live view's WebSocket server: one queue, one encoding, two
//! outputs with the same channels ([`channels`]). A tick that finds the queue full waits for
//! room (the wait is counted): a recording never loses a tick. No real-time loop feeds a
//! recorder directly: under the real-time clock the transfer process hands its ticks to the
//! recorder process through the record channel's buffer in shared memory, which holds the
//! backlog (`ipc::record_buffer_ticks`), and the recorder process waits here instead.
//!
//! Times: `log_time = publish_time = tick * dT` in ns (0.2 ms: `tick * 200_000`), the model
//! tick. Chunks are closed at least every [`CHUNK_PERIOD_S`] of simulated time, so a killed
//! run leaves a file readable up to its last closed chunk. The file is written as
//! `<out>.<pid>.tmp` and renamed to `<out>` when complete.
//!
//! The file explains itself: metadata `hil-cli.run` holds the command, the model kind, the
//! stop rule and the run's full resolved config (TOML); metadata `hil-cli.summary`, written at
//! the end, the run's summary JSON and the recorder's counts.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod live;
pub mod messages;
pub mod read;
pub mod scene;
pub mod timing;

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

use live::{LiveOut, LiveServer, LiveStats};
use messages::{Scales, SupervisorCheck, SupervisorMsg};
pub use scene::BenchScene;

/// Chunks close at least this often, s of simulated time.
pub const CHUNK_PERIOD_S: f64 = 0.1;
/// The 3D scene is published every this many model ticks (4 ms at 0.2 ms).
pub const SCENE_EVERY_TICKS: u64 = 20;
/// Ticks the queue holds (about 1.6 s of simulated time at 0.2 ms).
pub const QUEUE_TICKS: usize = 8192;
/// The metadata record with the run's description and config.
pub const RUN_METADATA: &str = "hil-cli.run";
/// The metadata record with the run's summary (written at the end).
pub const SUMMARY_METADATA: &str = "hil-cli.summary";
/// The format version in [`RUN_METADATA`].
pub const FORMAT_VERSION: &str = "1";

/// Topics.
pub mod topic {
    /// The trunk, the energies.
    pub const MODEL_STATE: &str = "/model/state";
    /// The left leg.
    pub const LEG_LEFT: &str = "/model/leg/left";
    /// The right leg.
    pub const LEG_RIGHT: &str = "/model/leg/right";
    /// The interface wrench the model took.
    pub const INTERFACE_WRENCH: &str = "/model/interface_wrench";
    /// The interface command.
    pub const INTERFACE_COMMAND: &str = "/model/interface_command";
    /// Gait events.
    pub const EVENTS: &str = "/model/events";
    /// Raw sensor wrench.
    pub const SENSOR_RAW: &str = "/bench/sensor/raw";
    /// Tared, filtered sensor wrench.
    pub const SENSOR_ADAPTED: &str = "/bench/sensor/adapted";
    /// Leg lengths, speeds, drive forces.
    pub const LEGS: &str = "/bench/legs";
    /// The bench's timing of each tick (real-time clock only).
    pub const TIMING: &str = "/bench/timing";
    /// Foot pose command / desired / limited / actual.
    pub const FOOT_POSE: &str = "/transfer/foot_pose";
    /// Limiter result, active limits, leg setpoints and commands.
    pub const CONTROL: &str = "/platform/control";
    /// Supervisor state and what it checked (every control tick), stop reason.
    pub const SUPERVISOR: &str = "/supervisor";
    /// foxglove.FrameTransform.
    pub const TF: &str = "/tf";
    /// foxglove.SceneUpdate.
    pub const SCENE: &str = "/scene";
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created, written or renamed.
    #[error("recording {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("recording {path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// The config could not be serialised.
    #[error("recording: cannot serialise the config: {0}")]
    Config(String),
    /// The live view could not open its channels.
    #[error(transparent)]
    Live(#[from] live::LiveError),
    /// The writer thread could not start.
    #[error("recording: cannot start the writer thread: {0}")]
    Thread(std::io::Error),
    /// The writer thread panicked.
    #[error("recording {0}: the writer thread panicked")]
    Panicked(String),
}

/// What a recording describes.
#[derive(Debug, Clone, Serialize)]
pub struct RunInfo {
    /// `run` or `sim`.
    pub command: String,
    /// `amputee` or `vpp`.
    pub model_kind: String,
    /// The stop rule, e.g. `strides 1`.
    pub stop: String,
    /// The foot (`analytic` for `sim`).
    pub foot: String,
    /// `run_config` (a resolved `hil-cli run` config) or `model_config` (`hil-cli sim`).
    pub config_kind: String,
    /// The full resolved config, TOML.
    pub config_toml: String,
    /// The model's time step, s.
    pub time_step_s: f64,
    /// m g, N.
    pub body_weight_n: f64,
    /// m g l_0, N m.
    pub torque_scale_n_m: f64,
    /// The bench's base tick, s (the real-time deadline of a tick).
    pub base_tick_s: f64,
    /// The run is paced by the real-time clock: the recording has the bench's timing.
    pub timed: bool,
}

impl RunInfo {
    /// The metadata record's map.
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut m = self.description();
        m.insert("config_kind".into(), self.config_kind.clone());
        m.insert("config_format".into(), "toml".into());
        m.insert("config".into(), self.config_toml.clone());
        m.insert("time_step_s".into(), format!("{:?}", self.time_step_s));
        m.insert("body_weight_n".into(), format!("{:?}", self.body_weight_n));
        m.insert(
            "torque_scale_n_m".into(),
            format!("{:?}", self.torque_scale_n_m),
        );
        if self.timed {
            m.insert("clock".into(), "realtime".into());
        }
        m
    }

    /// The short description (no config): format, writer, command, model, stop rule, foot; the
    /// live view's `serverInfo` metadata.
    pub fn description(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("format_version".into(), FORMAT_VERSION.into());
        m.insert(
            "writer".into(),
            format!("hil-cli {}", env!("CARGO_PKG_VERSION")),
        );
        m.insert("command".into(), self.command.clone());
        m.insert("model_kind".into(), self.model_kind.clone());
        m.insert("stop".into(), self.stop.clone());
        m.insert("foot".into(), self.foot.clone());
        m
    }
}

/// One channel: topic, schema and message encoding, the same in the file and the live view.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// The topic.
    pub topic: &'static str,
    /// The schema's name (`hil.ModelState`, `foxglove.FrameTransform`, ...).
    pub schema_name: String,
    /// `jsonschema` or `protobuf`.
    pub schema_encoding: String,
    /// The schema (a JSON schema, or a protobuf `FileDescriptorSet`).
    pub schema_data: Vec<u8>,
    /// `json` or `protobuf`.
    pub message_encoding: &'static str,
}

/// A JSON channel whose schema is the shape of `example`.
fn json_channel<T: Serialize>(topic: &'static str, name: &str, example: &T) -> ChannelSpec {
    let schema = messages::json_schema_of(name, &messages::example_value(example));
    ChannelSpec {
        topic,
        schema_name: name.to_string(),
        schema_encoding: "jsonschema".into(),
        schema_data: serde_json::to_vec(&schema).expect("schemas serialise"),
        message_encoding: "json",
    }
}

/// A JSON channel whose schema is the shape of `T`'s default value.
fn json_of<T: Serialize + Default>(topic: &'static str, name: &str) -> ChannelSpec {
    json_channel(topic, name, &T::default())
}

/// A channel of one of Foxglove's well-known (protobuf) message types.
fn foxglove_channel<T: foxglove::Encode>(topic: &'static str) -> ChannelSpec {
    let s = T::get_schema().expect("foxglove's well-known schemas");
    ChannelSpec {
        topic,
        schema_name: s.name,
        schema_encoding: s.encoding,
        schema_data: s.data.into_owned(),
        message_encoding: "protobuf",
    }
}

/// The channels of a recording, in channel-id order: the model's, the bench's (`bench`: a HiL
/// run; with its timing if `timed`: the real-time clock), the 3D scene.
pub fn channels(bench: bool, timed: bool) -> Vec<ChannelSpec> {
    use messages::*;
    let events = EventsMsg {
        events: vec![EventMsg {
            leg: "right".into(),
            kind: "touch_down".into(),
        }],
        ..Default::default()
    };
    let control = ControlMsg {
        active: vec!["none".into(); 6],
        ..Default::default()
    };
    let mut v = vec![
        json_of::<ModelStateMsg>(topic::MODEL_STATE, "hil.ModelState"),
        json_of::<LegMsg>(topic::LEG_LEFT, "hil.Leg"),
        json_of::<LegMsg>(topic::LEG_RIGHT, "hil.Leg"),
        json_of::<InterfaceWrenchMsg>(topic::INTERFACE_WRENCH, "hil.InterfaceWrench"),
        json_of::<InterfaceCommandMsg>(topic::INTERFACE_COMMAND, "hil.InterfaceCommand"),
        json_channel(topic::EVENTS, "hil.GaitEvents", &events),
        json_of::<SupervisorMsg>(topic::SUPERVISOR, "hil.Supervisor"),
    ];
    if bench {
        v.extend([
            json_of::<WrenchMsg>(topic::SENSOR_RAW, "hil.SensorWrench"),
            json_of::<WrenchMsg>(topic::SENSOR_ADAPTED, "hil.SensorWrench"),
            json_of::<LegsMsg>(topic::LEGS, "hil.BenchLegs"),
            json_of::<FootPoseMsg>(topic::FOOT_POSE, "hil.FootPose"),
            json_channel(topic::CONTROL, "hil.PlatformControl", &control),
        ]);
        if timed {
            v.push(json_of::<TimingMsg>(topic::TIMING, "hil.BenchTiming"));
        }
    }
    v.push(foxglove_channel::<foxglove::messages::FrameTransform>(
        topic::TF,
    ));
    v.push(foxglove_channel::<foxglove::messages::SceneUpdate>(
        topic::SCENE,
    ));
    v
}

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
                    time_s: messages::N(ts),
                    command,
                    desired,
                    limited,
                    actual,
                    force_correction_n: messages::N(b.correction_n),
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

/// A deterministic 64-bit FNV-1a hash (the default file name's tag).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The default recording path: `runs/<command>-<foot>-<hash of config and stop rule>.mcap`.
pub fn default_path(info: &RunInfo) -> PathBuf {
    let mut key = info.config_toml.clone();
    key.push_str(&info.stop);
    key.push_str(&info.model_kind);
    let foot: String = info
        .foot
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    PathBuf::from("runs").join(format!(
        "{}-{}-{:08x}.mcap",
        info.command,
        foot,
        fnv1a64(key.as_bytes()) as u32
    ))
}

/// The description and the 3D geometry of a `hil-cli run` recording.
pub fn for_run(
    config: &hil_run::run_config::RunConfig,
    strides: u32,
) -> Result<(RunInfo, BenchScene), RecordError> {
    let config_toml = toml::to_string(config).map_err(|e| RecordError::Config(e.to_string()))?;
    let mounting = virtual_bench::mounting(&config.platform, &config.bench, &config.foot)
        .map_err(|e| RecordError::Config(e.to_string()))?;
    let geometry = stewart::Geometry::new(&config.platform.geometry, &config.platform.legs)
        .map_err(|e| RecordError::Config(e.to_string()))?;
    let m = &config.model;
    let bw = m.body.mass_kg * m.body.gravity_mps2;
    Ok((
        RunInfo {
            command: "run".into(),
            model_kind: "amputee".into(),
            stop: format!("strides {strides}"),
            foot: config.foot.name.clone(),
            config_kind: "run_config".into(),
            config_toml,
            time_step_s: m.integration.time_step_s,
            body_weight_n: bw,
            torque_scale_n_m: bw * m.leg.rest_length_m,
            base_tick_s: transfer::BASE_TICK_S,
            timed: false,
        },
        BenchScene {
            mounting,
            base_anchors_m: geometry.base_anchors_m,
            top_anchors_m: geometry.top_anchors_m,
            heel_length_m: config.foot.heel_length_m,
            forefoot_length_m: config.foot.forefoot_length_m,
            foot_height_m: config.foot.height_m,
        },
    ))
}

/// The description of a `hil-cli sim` recording.
pub fn for_sim(
    config: &hil_run::config::HilConfig,
    kind: vpp_model::ModelKind,
    stop: vpp_model::sim::StopRule,
) -> Result<RunInfo, RecordError> {
    let config_toml = toml::to_string(config).map_err(|e| RecordError::Config(e.to_string()))?;
    let m = &config.model;
    let bw = m.body.mass_kg * m.body.gravity_mps2;
    Ok(RunInfo {
        command: "sim".into(),
        model_kind: match kind {
            vpp_model::ModelKind::Vpp => "vpp",
            vpp_model::ModelKind::Amputee => "amputee",
        }
        .into(),
        stop: stop_text(stop),
        foot: match kind {
            vpp_model::ModelKind::Vpp => "point",
            vpp_model::ModelKind::Amputee => "analytic",
        }
        .into(),
        config_kind: "model_config".into(),
        config_toml,
        time_step_s: m.integration.time_step_s,
        body_weight_n: bw,
        torque_scale_n_m: bw * m.leg.rest_length_m,
        base_tick_s: m.integration.time_step_s,
        timed: false,
    })
}

/// `strides N`, `steps N`, `ticks N`.
pub fn stop_text(stop: vpp_model::sim::StopRule) -> String {
    match stop {
        vpp_model::sim::StopRule::Strides(n) => format!("strides {n}"),
        vpp_model::sim::StopRule::Steps(n) => format!("steps {n}"),
        vpp_model::sim::StopRule::Ticks(n) => format!("ticks {n}"),
    }
}

/// The stop rule back from [`stop_text`].
pub fn parse_stop(text: &str) -> Option<vpp_model::sim::StopRule> {
    let (k, n) = text.split_once(' ')?;
    match k {
        "strides" => n.parse().ok().map(vpp_model::sim::StopRule::Strides),
        "steps" => n.parse().ok().map(vpp_model::sim::StopRule::Steps),
        "ticks" => n.parse().ok().map(vpp_model::sim::StopRule::Ticks),
        _ => None,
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
    let (mut info, scene) = for_run(config, strides)?;
    info.timed = timed;
    let server = match live {
        Some(addr) => Some(live::LiveServer::start(
            addr,
            live::BACKLOG_MESSAGES,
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
