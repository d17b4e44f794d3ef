//! The bench configuration file: TOML, unknown keys refused, every value validated.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use vpp_model::{ModelConfig, ParamError};

/// `configs/default.toml`, embedded so every command works with no file given.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../../../configs/default.toml");

/// A model config file (`sim --config`, `gait find --config`, `run --model-config`): the
/// walking model only, `[model.*]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// The walking model (`[model.*]`).
    pub model: ModelConfig,
}

/// Why a configuration could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Read {
        /// The path given.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not valid TOML, an unknown key, a missing key or a wrong type.
    #[error("config {origin}: {message}")]
    Parse {
        /// File path or "embedded default".
        origin: String,
        /// The parser's message (names the key and the line).
        message: String,
    },
    /// A value out of range.
    #[error("config {origin}: {source}")]
    Invalid {
        /// File path or "embedded default".
        origin: String,
        /// Which value and what is valid.
        source: ParamError,
    },
}

impl SimConfig {
    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<SimConfig, ConfigError> {
        let config: SimConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        config
            .model
            .validate()
            .map_err(|source| ConfigError::Invalid {
                origin: origin.to_string(),
                source,
            })?;
        Ok(config)
    }

    /// Loads a file, or the embedded default when `path` is `None`.
    pub fn load(path: Option<&Path>) -> Result<SimConfig, ConfigError> {
        match path {
            None => SimConfig::from_toml_str(DEFAULT_CONFIG_TOML, "embedded default"),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|source| ConfigError::Read {
                    path: p.to_path_buf(),
                    source,
                })?;
                SimConfig::from_toml_str(&text, &p.display().to_string())
            }
        }
    }
}
