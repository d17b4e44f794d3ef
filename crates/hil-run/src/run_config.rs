//! The run config of `hil-cli run`: one TOML that names or embeds the model, the platform, the
//! bench, the foot, and holds the transfer settings. Each of `model`, `platform`, `bench` and
//! `foot` is either a file name (relative to the run config's folder; for the embedded
//! default, one of the shipped `configs/` files) or the section itself as a table. Every part
//! is validated as on its own; errors name the part, the key, the value and the valid range.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use stewart::StewartConfig;
use transfer::TransferConfig;
use virtual_bench::{BenchConfig, FootConfig};
use vpp_model::ModelConfig;

use crate::config::{ConfigError, SimConfig};

/// `configs/run-default.toml`, embedded so `hil-cli run` works with no file given.
pub const DEFAULT_RUN_TOML: &str = include_str!("../../../configs/run-default.toml");

/// The shipped config files, embedded, by their path under `configs/`.
pub const SHIPPED: &[(&str, &str)] = &[
    (
        "default.toml",
        include_str!("../../../configs/default.toml"),
    ),
    (
        "insam2021-table1.toml",
        include_str!("../../../configs/insam2021-table1.toml"),
    ),
    (
        "stewart-default.toml",
        include_str!("../../../configs/stewart-default.toml"),
    ),
    (
        "bench-default.toml",
        include_str!("../../../configs/bench-default.toml"),
    ),
    (
        "feet/c-walk.toml",
        include_str!("../../../configs/feet/c-walk.toml"),
    ),
    (
        "feet/soft.toml",
        include_str!("../../../configs/feet/soft.toml"),
    ),
    (
        "feet/rigid.toml",
        include_str!("../../../configs/feet/rigid.toml"),
    ),
    (
        "feet/twin-axial.toml",
        include_str!("../../../configs/feet/twin-axial.toml"),
    ),
];

/// A part of the run config: a file to read, or the table itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Part<T> {
    /// A file name, relative to the run config's folder.
    File(String),
    /// The section inline.
    Inline(T),
}

/// The file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfigFile {
    /// The walking model: a file with `[model.*]` sections, or `[model.*]` here.
    pub model: Part<ModelConfig>,
    /// The Stewart platform (geometry, legs, controller, limiter).
    pub platform: Part<StewartConfig>,
    /// The virtual bench (physics, mount, drives, encoders, sensor, ground).
    pub bench: Part<BenchConfig>,
    /// The prosthetic foot on the bench.
    pub foot: Part<FootConfig>,
    /// The transfer system.
    pub transfer: TransferConfig,
}

/// Everything a run needs, resolved and validated.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunConfig {
    /// The walking model.
    pub model: ModelConfig,
    /// The platform.
    pub platform: StewartConfig,
    /// The bench.
    pub bench: BenchConfig,
    /// The foot.
    pub foot: FootConfig,
    /// The transfer system.
    pub transfer: TransferConfig,
}

/// Where a run config's files are looked up.
enum Origin<'a> {
    Embedded,
    Dir(&'a Path),
}

impl Origin<'_> {
    fn read(&self, name: &str) -> Result<(String, String), ConfigError> {
        match self {
            Origin::Embedded => SHIPPED
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(n, t)| (t.to_string(), format!("embedded {n}")))
                .ok_or_else(|| ConfigError::Parse {
                    origin: "embedded run config".into(),
                    message: format!(
                        "no shipped config `{name}`; valid: {}",
                        SHIPPED
                            .iter()
                            .map(|(n, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                }),
            Origin::Dir(dir) => {
                let path = dir.join(name);
                std::fs::read_to_string(&path)
                    .map(|t| (t, path.display().to_string()))
                    .map_err(|source| ConfigError::Read { path, source })
            }
        }
    }
}

fn invalid(origin: &str, part: &str, e: impl std::fmt::Display) -> ConfigError {
    ConfigError::Parse {
        origin: origin.to_string(),
        message: format!("[{part}]: {e}"),
    }
}

/// The foot named on the command line: a shipped one or a file.
pub fn foot_from_arg(arg: &str) -> Result<FootConfig, ConfigError> {
    let shipped = match arg {
        "c-walk" => Some("feet/c-walk.toml"),
        "soft" => Some("feet/soft.toml"),
        "rigid" => Some("feet/rigid.toml"),
        "twin-axial" => Some("feet/twin-axial.toml"),
        _ => None,
    };
    let (text, origin) = match shipped {
        Some(name) => Origin::Embedded.read(name)?,
        None => std::fs::read_to_string(arg)
            .map(|t| (t, arg.to_string()))
            .map_err(|e| ConfigError::Parse {
                origin: "--foot".into(),
                message: format!(
                    "`{arg}`: {e}; valid: c-walk, soft, rigid, twin-axial or a foot config file"
                ),
            })?,
    };
    FootConfig::from_toml_str(&text).map_err(|e| invalid(&origin, "foot", e))
}

impl RunConfig {
    /// The control period, s: `transfer.control_period_ticks` base ticks of the bench.
    pub fn control_period_s(&self) -> f64 {
        f64::from(self.transfer.control_period_ticks) * transfer::BASE_TICK_S
    }

    /// Parses, resolves and validates a run config; `dir` is where its file names are looked
    /// up (`None`: the shipped, embedded configs).
    pub fn from_toml_str(
        text: &str,
        origin: &str,
        dir: Option<&Path>,
    ) -> Result<RunConfig, ConfigError> {
        let file: RunConfigFile = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        let at = match dir {
            None => Origin::Embedded,
            Some(d) => Origin::Dir(d),
        };
        let model = match file.model {
            Part::Inline(m) => m,
            Part::File(name) => {
                let (text, o) = at.read(&name)?;
                SimConfig::from_toml_str(&text, &o)?.model
            }
        };
        model.validate().map_err(|source| ConfigError::Invalid {
            origin: origin.to_string(),
            source,
        })?;
        let platform = match file.platform {
            Part::Inline(p) => p,
            Part::File(name) => {
                let (text, o) = at.read(&name)?;
                StewartConfig::from_toml_str(&text).map_err(|e| invalid(&o, "platform", e))?
            }
        };
        stewart::PlatformController::new(
            &platform,
            &stewart::Pose::from_translation_m(nalgebra::Vector3::new(
                0.0,
                0.0,
                platform.geometry.neutral_height_m,
            )),
        )
        .map_err(|e| invalid(origin, "platform", e))?;
        let bench = match file.bench {
            Part::Inline(b) => b,
            Part::File(name) => {
                let (text, o) = at.read(&name)?;
                BenchConfig::from_toml_str(&text).map_err(|e| invalid(&o, "bench", e))?
            }
        };
        bench.validate().map_err(|e| invalid(origin, "bench", e))?;
        let foot = match file.foot {
            Part::Inline(f) => f,
            Part::File(name) => {
                let (text, o) = at.read(&name)?;
                FootConfig::from_toml_str(&text).map_err(|e| invalid(&o, "foot", e))?
            }
        };
        foot.validate().map_err(|e| invalid(origin, "foot", e))?;
        file.transfer
            .validate_with(&platform.legs, model.leg.min_swing_time_s)
            .map_err(|source| ConfigError::Invalid {
                origin: origin.to_string(),
                source,
            })?;
        Ok(RunConfig {
            model,
            platform,
            bench,
            foot,
            transfer: file.transfer,
        })
    }

    /// Loads a run config file, or the embedded default when `path` is `None`.
    pub fn load(path: Option<&Path>) -> Result<RunConfig, ConfigError> {
        match path {
            None => RunConfig::from_toml_str(DEFAULT_RUN_TOML, "embedded run-default.toml", None),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|source| ConfigError::Read {
                    path: p.to_path_buf(),
                    source,
                })?;
                let dir: PathBuf = p.parent().map(Path::to_path_buf).unwrap_or_default();
                RunConfig::from_toml_str(&text, &p.display().to_string(), Some(&dir))
            }
        }
    }

    /// The model part as the `sim` command's config (for the numerical twin).
    pub fn model_config(&self) -> SimConfig {
        SimConfig {
            model: self.model.clone(),
        }
    }
}
