//! What a recording is of ([`RunInfo`]): the command, the model, the config, the scales;
//! built for a `run` ([`for_run`]) or a `sim` ([`for_sim`]).

use crate::{BenchScene, RecordError, FORMAT_VERSION};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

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
    config: &hil_run::config::SimConfig,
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
