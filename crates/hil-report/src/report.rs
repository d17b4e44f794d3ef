//! `hil-cli report` and `hil-cli replay`: a recording read back into the model's samples, its
//! gait metrics (the same `vpp_model::metrics::gait_metrics` the run used), CSV per channel,
//! and the model re-run against the recorded interface wrenches.

use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use vpp_model::metrics::{gait_metrics, GaitMetrics};
use vpp_model::sim::{GaitCycle, RunTracker, StopRule};
use vpp_model::{GaitEvent, Model, ModelConfig, ModelKind, Sample};

use hil_record::messages::{self as msg, Scales};
use hil_record::read::{ReadError, Recording};
use hil_record::topic;

/// Why a recording cannot be reported or replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The file could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The recording's description is incomplete or its config does not parse.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Writing an output failed.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error("cannot draw {path}: {source}")]
    Plot {
        /// The file.
        path: PathBuf,
        /// The drawing error.
        source: DrawError,
    },
}

/// Why a figure could not be drawn: the drawing backend's error (the PNG encoder, the SVG
/// writer, the font), whichever backend it was.
#[derive(Debug, thiserror::Error)]
#[error(transparent)]
pub struct DrawError(Box<dyn std::error::Error + Send + Sync>);

impl DrawError {
    pub(crate) fn of<E: std::error::Error + Send + Sync + 'static>(e: E) -> Self {
        DrawError(Box::new(e))
    }
}

/// A recording decoded: the model's samples and events, its config, its metrics.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The file as read.
    pub recording: Recording,
    /// `run` or `sim`.
    pub command: String,
    /// The foot.
    pub foot: String,
    /// The model kind.
    pub kind: ModelKind,
    /// The model config (from the recorded config).
    pub model: ModelConfig,
    /// The recorded samples, in tick order.
    pub samples: Vec<Sample>,
    /// The events of each sample.
    pub events: Vec<[Option<GaitEvent>; 4]>,
    /// The gait cycles found in the samples.
    pub gait_cycles: Vec<GaitCycle>,
    /// Metrics of the first complete gait cycle, or why there are none.
    pub metrics: Result<GaitMetrics, hil_run::sim::MetricsMissing>,
    /// Metrics of every complete gait cycle.
    pub per_stride: Vec<GaitMetrics>,
    /// m g, N.
    pub body_weight_n: f64,
    /// The recorder's counts (from the summary; absent in a cut file).
    pub recorder: Option<Value>,
    /// The run's summary JSON as recorded (absent in a cut file).
    pub run_summary: Option<Value>,
}

fn invalid(path: &Path, message: impl Into<String>) -> ReportError {
    ReportError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The model config and kind of a recording.
pub fn recorded_model(rec: &Recording) -> Result<(ModelKind, ModelConfig), ReportError> {
    let p = &rec.path;
    let text = rec
        .run_value("config")
        .ok_or_else(|| invalid(p, "the run metadata has no `config`"))?;
    let origin = format!("{} (recorded config)", p.display());
    let model = match rec.run_value("config_kind") {
        Some("run_config") => {
            hil_run::run_config::RunConfig::from_toml_str(text, &origin, None)
                .map_err(|e| invalid(p, e.to_string()))?
                .model
        }
        Some("model_config") => {
            hil_run::config::SimConfig::from_toml_str(text, &origin)
                .map_err(|e| invalid(p, e.to_string()))?
                .model
        }
        other => {
            return Err(invalid(
                p,
                format!("unknown config_kind {other:?}; valid: run_config, model_config"),
            ))
        }
    };
    let kind = match rec.run_value("model_kind") {
        Some("amputee") => ModelKind::Amputee,
        Some("vpp") => ModelKind::Vpp,
        other => {
            return Err(invalid(
                p,
                format!("unknown model_kind {other:?}; valid: amputee, vpp"),
            ))
        }
    };
    Ok((kind, model))
}

/// Reads and decodes a recording.
pub fn load(path: &Path) -> Result<Loaded, ReportError> {
    from_recording(Recording::read(path)?)
}

/// Decodes a recording read with [`Recording::read`].
pub fn from_recording(recording: Recording) -> Result<Loaded, ReportError> {
    let (kind, model) = recorded_model(&recording)?;
    let channels = ModelChannels::decode(&recording)?;
    let samples = channels.samples(&recording)?;
    let ev = channels.events_of(&recording.path, &samples)?;
    let mut tracker = RunTracker::new(StopRule::Ticks(u64::MAX), model.integration.time_step_s);
    for (s, e) in samples.iter().zip(&ev) {
        tracker.observe(s, e, s.tick + 1);
    }
    let outcome = tracker.finish();
    let bw = model.body.mass_kg * model.body.gravity_mps2;
    let per_stride: Vec<GaitMetrics> = outcome
        .gait_cycles
        .iter()
        .filter_map(|c| gait_metrics(&samples, c.start_tick, c.end_tick, bw).ok())
        .collect();
    let metrics = hil_run::sim::first_cycle_metrics(&outcome, |start, end| {
        gait_metrics(&samples, start, end, bw)
    });
    let recorder = recording
        .summary
        .as_ref()
        .and_then(|s| s.get("recorder"))
        .and_then(|r| serde_json::from_str(r).ok());
    let run_summary = recording
        .summary
        .as_ref()
        .and_then(|s| s.get("summary"))
        .and_then(|r| serde_json::from_str(r).ok());
    Ok(Loaded {
        run_summary,
        command: recording.run_value("command").unwrap_or("?").to_string(),
        foot: recording.run_value("foot").unwrap_or("?").to_string(),
        recording,
        kind,
        model,
        samples,
        events: ev,
        gait_cycles: outcome.gait_cycles,
        metrics,
        per_stride,
        body_weight_n: bw,
        recorder,
    })
}

/// The model's channels of a recording, decoded.
struct ModelChannels {
    states: Vec<msg::ModelStateMsg>,
    left: Vec<msg::LegMsg>,
    right: Vec<msg::LegMsg>,
    wrench: Vec<msg::InterfaceWrenchMsg>,
    command: Vec<msg::InterfaceCommandMsg>,
    events: Vec<msg::EventsMsg>,
}

impl ModelChannels {
    /// Decodes the model's channels of `recording`.
    fn decode(recording: &Recording) -> Result<Self, ReportError> {
        Ok(ModelChannels {
            states: recording.decode(topic::MODEL_STATE)?,
            left: recording.decode(topic::LEG_LEFT)?,
            right: recording.decode(topic::LEG_RIGHT)?,
            wrench: recording.decode(topic::INTERFACE_WRENCH)?,
            command: recording.decode(topic::INTERFACE_COMMAND)?,
            events: recording.decode(topic::EVENTS)?,
        })
    }

    /// The samples, one per tick in tick order: an error if the channels with one message
    /// per tick are not that (in a cut `recording`: the samples up to there).
    fn samples(&self, recording: &Recording) -> Result<Vec<Sample>, ReportError> {
        let n = [
            self.states.len(),
            self.left.len(),
            self.right.len(),
            self.wrench.len(),
            self.command.len(),
        ]
        .into_iter()
        .min()
        .unwrap_or(0);
        let mut samples = Vec::with_capacity(n);
        for i in 0..n {
            let t = self.states[i].tick;
            if [
                self.left[i].tick,
                self.right[i].tick,
                self.wrench[i].tick,
                self.command[i].tick,
            ] != [t; 4]
                || (i > 0 && t != self.states[i - 1].tick + 1)
            {
                if recording.cut.is_some() {
                    break;
                }
                return Err(invalid(
                    &recording.path,
                    format!("the model channels are not one message per tick at message {i} (tick {t}); a tick was dropped while recording?"),
                ));
            }
            samples.push(msg::sample_from(
                &self.states[i],
                &self.left[i],
                &self.right[i],
                &self.wrench[i],
                &self.command[i],
            ));
        }
        Ok(samples)
    }

    /// The gait events of each of `samples` (none at a tick without an events message); an
    /// error names `path` if a message does not parse.
    fn events_of(
        &self,
        path: &Path,
        samples: &[Sample],
    ) -> Result<Vec<[Option<GaitEvent>; 4]>, ReportError> {
        let mut by_tick: BTreeMap<u64, [Option<GaitEvent>; 4]> = BTreeMap::new();
        for e in &self.events {
            let parsed = msg::parse_events(e)
                .ok_or_else(|| invalid(path, format!("bad gait event at tick {}", e.tick)))?;
            by_tick.insert(e.tick, parsed);
        }
        Ok(samples
            .iter()
            .map(|s| by_tick.get(&s.tick).copied().unwrap_or([None; 4]))
            .collect())
    }
}

impl Loaded {
    /// A short name for tables and legends: the file's stem.
    pub fn label(&self) -> String {
        self.recording
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.recording.path.display().to_string())
    }

    /// Messages per topic.
    pub fn counts(&self) -> BTreeMap<String, usize> {
        let mut c: BTreeMap<String, usize> = self
            .recording
            .channels
            .values()
            .map(|ch| (ch.topic.clone(), 0))
            .collect();
        for m in &self.recording.messages {
            if let Some(ch) = self.recording.channels.get(&m.channel_id) {
                *c.entry(ch.topic.clone()).or_default() += 1;
            }
        }
        c
    }

    /// What the run's summary says against taking the file as a valid real-time result: the
    /// "not real time" mark of a run whose control ticks missed deadlines, a recording with a
    /// gap.
    pub fn marks(&self) -> Vec<String> {
        let Some(summary) = &self.run_summary else {
            return Vec::new();
        };
        let mut marks = Vec::new();
        if let Some(m) = summary["real_time"]["mark"].as_str() {
            marks.push(format!("NOT REAL TIME: {m} (--on-overrun continue)"));
        }
        if summary["recording"]["complete"] == Value::Bool(false) {
            marks.push(format!(
                "INCOMPLETE: {} of {} ticks never reached the recorder",
                summary["recording"]["lost_ticks"], summary["recording"]["sent_ticks"]
            ));
        }
        marks
    }

    /// The summary JSON of this recording.
    pub fn summary_json(&self) -> Value {
        let dt = self.model.integration.time_step_s;
        json!({
            "file": self.recording.path.display().to_string(),
            "command": self.command,
            "foot": self.foot,
            "model": match self.kind { ModelKind::Vpp => "vpp", ModelKind::Amputee => "amputee" },
            "ticks": self.samples.len(),
            "duration_s": self.samples.len() as f64 * dt,
            "cut": self.recording.cut,
            "gait_cycles": self.gait_cycles.iter().map(|c| json!({"start_s": c.start_tick as f64 * dt, "end_s": c.end_tick as f64 * dt})).collect::<Vec<_>>(),
            "metrics": self.metrics.as_ref().ok(),
            "metrics_missing": self.metrics.as_ref().err().map(|e| e.to_string()),
            "metrics_per_stride": self.per_stride,
            "channels": self.counts(),
            "recorder": self.recorder,
            "marks": self.marks(),
        })
    }
}

/// The metrics table of several recordings, side by side (the rows of `hil-cli run`'s table).
pub fn metrics_table(runs: &[Loaded]) -> String {
    let mut s = String::new();
    let rows: Vec<Option<Vec<(&'static str, String)>>> = runs
        .iter()
        .map(|r| r.metrics.as_ref().ok().map(hil_run::run::metric_rows))
        .collect();
    let keys: Vec<&str> = rows
        .iter()
        .flatten()
        .next()
        .map(|r| r.iter().map(|(k, _)| *k).collect())
        .unwrap_or_default();
    let w = runs
        .iter()
        .map(|r| r.label().len())
        .max()
        .unwrap_or(0)
        .clamp(14, 40);
    let _ = write!(s, "{:<27}", "first gait cycle");
    for r in runs {
        let _ = write!(s, " {:>w$}", r.label());
    }
    s.push('\n');
    for (i, k) in keys.iter().enumerate() {
        let _ = write!(s, "{k:<27}");
        for r in &rows {
            let cell = r.as_ref().map_or("-".to_string(), |r| r[i].1.clone());
            let _ = write!(s, " {cell:>w$}");
        }
        s.push('\n');
    }
    s
}

/// The report's text: per file what it holds, then the metrics side by side.
pub fn report_text(runs: &[Loaded]) -> String {
    let mut s = String::new();
    for r in runs {
        let dt = r.model.integration.time_step_s;
        let _ = writeln!(
            s,
            "{}: hil-cli {} ({} model, foot {}), {} ticks = {:.3} s of model time, {} gait cycle(s), {} channels, {} messages",
            r.recording.path.display(),
            r.command,
            match r.kind { ModelKind::Vpp => "vpp", ModelKind::Amputee => "amputee" },
            r.foot,
            r.samples.len(),
            r.samples.len() as f64 * dt,
            r.gait_cycles.len(),
            r.recording.channels.len(),
            r.recording.messages.len(),
        );
        if let Some(rec) = &r.recorder {
            let dropped = rec
                .get("dropped_ticks")
                .and_then(Value::as_u64)
                .unwrap_or(0);
            if dropped > 0 {
                let _ = writeln!(
                    s,
                    "  WARNING: {dropped} ticks were dropped while recording (queue overflow)"
                );
            }
        }
        for line in r.marks() {
            let _ = writeln!(s, "  {line}");
        }
        if let Some(cut) = &r.recording.cut {
            let _ = writeln!(s, "  CUT: {cut}; what follows is what could be read");
        }
        if let Err(e) = &r.metrics {
            let _ = writeln!(s, "  no gait metrics: {e}");
        }
    }
    s.push_str(&metrics_table(runs));
    s
}

/// Flattens a JSON message into `(column, value)` pairs (arrays as `name[i]`).
fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(o) => {
            for (k, x) in o {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, x, out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), x, out);
            }
        }
        Value::Null => out.push((prefix.to_string(), "NaN".to_string())),
        Value::String(t) => out.push((prefix.to_string(), t.replace([',', '\n'], ";"))),
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

/// Writes one CSV per JSON channel into `dir` (`model_state.csv` for `/model/state`); the
/// first column is the log time in s. Protobuf channels (the 3D scene) are skipped. Returns
/// the files written.
pub fn write_csvs(run: &Loaded, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    use std::io::Write;
    let werr = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Write {
            path: path.clone(),
            source,
        }
    };
    std::fs::create_dir_all(dir).map_err(werr(dir))?;
    let mut written = Vec::new();
    for ch in run.recording.channels.values() {
        if ch.message_encoding != "json" {
            continue;
        }
        let name = ch.topic.trim_start_matches('/').replace('/', "_");
        let path = dir.join(format!("{name}.csv"));
        let file = std::fs::File::create(&path).map_err(werr(&path))?;
        let mut w = std::io::BufWriter::new(file);
        let mut header: Option<Vec<String>> = None;
        for m in run.recording.messages_on(&ch.topic) {
            let v: Value = serde_json::from_slice(&m.data).map_err(|e| ReportError::Invalid {
                path: run.recording.path.clone(),
                message: format!("{}: {e}", ch.topic),
            })?;
            let mut cells = Vec::new();
            flatten("", &v, &mut cells);
            if header.is_none() {
                let h: Vec<String> = cells.iter().map(|(k, _)| k.clone()).collect();
                writeln!(w, "log_time_s,{}", h.join(",")).map_err(werr(&path))?;
                header = Some(h);
            }
            let line: Vec<&str> = cells.iter().map(|(_, x)| x.as_str()).collect();
            writeln!(w, "{:?},{}", m.log_time_ns as f64 * 1e-9, line.join(","))
                .map_err(werr(&path))?;
        }
        w.flush().map_err(werr(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// Ticks replayed.
    pub ticks: usize,
    /// Ticks whose model messages differ from the recorded ones.
    pub mismatched_ticks: usize,
    /// The first difference: tick, topic, field, recorded and replayed value.
    pub first_mismatch: Option<(u64, String, String, String, String)>,
    /// The model stopped (diverged or refused an input) before the recording's end.
    pub stopped: Option<String>,
}

impl Replay {
    /// True if every recorded model message was reproduced bit for bit.
    pub fn reproduced(&self) -> bool {
        self.mismatched_ticks == 0 && self.stopped.is_none() && self.ticks > 0
    }
}

fn first_difference(a: &Value, b: &Value, path: &str) -> Option<(String, String, String)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                let p = format!("{path}.{k}");
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = first_difference(va, vb, &p) {
                            return Some(d);
                        }
                    }
                    None => return Some((p, va.to_string(), "(missing)".into())),
                }
            }
            None
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (va, vb))| first_difference(va, vb, &format!("{path}[{i}]"))),
        _ if a == b => None,
        _ => Some((path.to_string(), a.to_string(), b.to_string())),
    }
}

/// A topic, the replayed message, the recorded one.
type Compared<'a> = (&'a str, Vec<u8>, Option<&'a [u8]>);

/// Re-runs the numerical model (kind and config from the file) against the recorded
/// interface wrenches and compares every model message it produces, byte for byte, with the
/// recorded one (floats are recorded in shortest round-trip form, so equal bytes are equal
/// bits).
pub fn replay(run: &Loaded) -> Result<Replay, ReportError> {
    let mut model = Model::new(&run.model, run.kind)
        .map_err(|e| invalid(&run.recording.path, e.to_string()))?;
    let k = Scales {
        body_weight_n: run.body_weight_n,
        torque_scale_n_m: run.body_weight_n * run.model.leg.rest_length_m,
    };
    let recorded_messages = RecordedMessages::new(&run.recording)?;
    let mut out = Replay {
        ticks: 0,
        mismatched_ticks: 0,
        first_mismatch: None,
        stopped: None,
    };
    let mut sample = Sample::default();
    for (i, recorded) in run.samples.iter().enumerate() {
        if model.tick() != recorded.tick {
            out.stopped = Some(format!(
                "the recording's tick {} does not follow the model's tick {}",
                recorded.tick,
                model.tick()
            ));
            break;
        }
        let ev = match model.step_into(&recorded.interface, &mut sample) {
            Ok(e) => e,
            Err(e) => {
                out.stopped = Some(e.to_string());
                break;
            }
        };
        out.ticks += 1;
        out.compare(
            sample.tick,
            &recorded_messages.compared(i, &sample, &ev, &k),
        );
    }
    Ok(out)
}

/// The recorded model messages, raw: those of the channels with one message per tick by
/// message index, the events by tick.
struct RecordedMessages<'a> {
    state: Vec<&'a [u8]>,
    left: Vec<&'a [u8]>,
    right: Vec<&'a [u8]>,
    wrench: Vec<&'a [u8]>,
    command: Vec<&'a [u8]>,
    events: BTreeMap<u64, &'a [u8]>,
}

impl<'a> RecordedMessages<'a> {
    /// The model messages of `rec` (the events' ticks decoded).
    fn new(rec: &'a Recording) -> Result<Self, ReportError> {
        let raw =
            |t: &str| -> Vec<&'a [u8]> { rec.messages_on(t).map(|m| m.data.as_slice()).collect() };
        let mut events: BTreeMap<u64, &[u8]> = BTreeMap::new();
        for (m, d) in rec
            .decode::<msg::EventsMsg>(topic::EVENTS)?
            .iter()
            .zip(raw(topic::EVENTS))
        {
            events.insert(m.tick, d);
        }
        Ok(RecordedMessages {
            state: raw(topic::MODEL_STATE),
            left: raw(topic::LEG_LEFT),
            right: raw(topic::LEG_RIGHT),
            wrench: raw(topic::INTERFACE_WRENCH),
            command: raw(topic::INTERFACE_COMMAND),
            events,
        })
    }

    /// Each model message of the replayed `sample` (events `ev`, scales `k`), serialised,
    /// beside the recorded one at message index `i` (the events: at the sample's tick).
    fn compared(
        &self,
        i: usize,
        sample: &Sample,
        ev: &[Option<GaitEvent>; 4],
        k: &Scales,
    ) -> [Compared<'a>; 6] {
        [
            (
                topic::MODEL_STATE,
                serde_json::to_vec(&msg::model_state(sample, k)).expect("serialises"),
                Some(self.state[i]),
            ),
            (
                topic::LEG_LEFT,
                serde_json::to_vec(&msg::leg(sample, &sample.left, k)).expect("serialises"),
                Some(self.left[i]),
            ),
            (
                topic::LEG_RIGHT,
                serde_json::to_vec(&msg::leg(sample, &sample.right, k)).expect("serialises"),
                Some(self.right[i]),
            ),
            (
                topic::INTERFACE_WRENCH,
                serde_json::to_vec(&msg::interface_wrench(sample)).expect("serialises"),
                Some(self.wrench[i]),
            ),
            (
                topic::INTERFACE_COMMAND,
                serde_json::to_vec(&msg::interface_command(sample)).expect("serialises"),
                Some(self.command[i]),
            ),
            (
                topic::EVENTS,
                msg::events(sample, ev)
                    .map(|e| serde_json::to_vec(&e).expect("serialises"))
                    .unwrap_or_default(),
                self.events.get(&sample.tick).copied(),
            ),
        ]
    }
}

impl Replay {
    /// Compares one tick's replayed messages with the recorded ones: a tick with any
    /// difference is counted, the first difference kept.
    fn compare(&mut self, tick: u64, replayed: &[Compared]) {
        let mut bad = false;
        for (t, mine, theirs) in replayed {
            let theirs = theirs.unwrap_or(&[]);
            if mine.as_slice() != theirs {
                bad = true;
                if self.first_mismatch.is_none() {
                    let a: Value = serde_json::from_slice(theirs).unwrap_or(Value::Null);
                    let b: Value = serde_json::from_slice(mine).unwrap_or(Value::Null);
                    let (field, x, y) = first_difference(&a, &b, "")
                        .unwrap_or_else(|| ("(bytes)".into(), String::new(), String::new()));
                    self.first_mismatch = Some((tick, t.to_string(), field, x, y));
                }
            }
        }
        if bad {
            self.mismatched_ticks += 1;
        }
    }
}
