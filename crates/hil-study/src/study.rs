//! The study file and its resolution into runs.
//!
//! ```toml
//! name = "feet"
//! base = "../run-walk.toml"      # the run config, relative to this file ("default": embedded)
//! mode = "hil"                   # "hil": the HiL in one process; "sim": the numerical twin
//! strides = 12                   # gait cycles per run
//! skip_strides = 2               # left out of the statistics (the start transient)
//! seeds = 3                      # repeats: bench.sensor.seed = 1, 2, 3 (or a list: [7, 8])
//! design = "full"                # the cartesian product of the factors, or "list"
//! record = true                  # an MCAP recording per run
//!
//! [factors]
//! foot = ["c-walk", "soft", "feet/my-foot.toml"]
//! "model.body.mass_kg" = [28.0, 30.0, 32.0]
//! "transfer.contact.on_threshold_n" = { from = 10.0, to = 20.0, steps = 3 }
//! ```
//!
//! With `design = "list"`, `[[conditions]]` tables each give a `name` and a value per factor
//! key (a key a condition leaves out keeps the base config's value). Everything is checked
//! when the file loads: every key exists in the resolved run config, every value has the
//! key's type and passes the run config's own validation (ranges), every foot resolves, no
//! factor is empty, ranges are well formed. A refusal names the factor, the value and what
//! is valid.

pub use crate::index::{Condition, Level, Mode};
use crate::index::{RunEntry, StudyIndex};
use hil_run::run_config::{foot_from_arg, RunConfig};
use serde::Deserialize;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use toml::Value;

/// The feet shipped with the bench, by the name a study gives.
pub const SHIPPED_FEET: &[&str] = &["c-walk", "soft", "rigid"];

/// The config key the seeds set.
pub const SEED_KEY: &str = "bench.sensor.seed";

/// Why a study cannot be loaded, run or reported.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The study file cannot be read.
    #[error("cannot read the study file {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The study file is not valid TOML or has unknown or missing keys.
    #[error("{origin}: {message}")]
    Parse {
        /// The file.
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// The base run config is refused.
    #[error("study `base`: {0}")]
    Base(hil_run::config::ConfigError),
    /// A factor or one of its values is refused.
    #[error("factor `{factor}`: {message}")]
    Factor {
        /// The factor's key.
        factor: String,
        /// The value, what is wrong and what is valid.
        message: String,
    },
    /// A study-level key is refused (`strides`, `seeds`, `design`, `conditions`).
    #[error("study `{key}`: {message}")]
    Key {
        /// The key.
        key: &'static str,
        /// The value, what is wrong and what is valid.
        message: String,
    },
    /// The output folder holds another study (or is damaged); nothing was written to it.
    #[error("{}: {message}", dir.display())]
    Folder {
        /// The folder.
        dir: PathBuf,
        /// What it holds.
        message: String,
    },
    /// A file of the study folder cannot be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A run's process or the scheduler could not be started.
    #[error("{what}: {source}")]
    Spawn {
        /// What was started.
        what: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The scheduler refused the job.
    #[error("sbatch: {0}")]
    Scheduler(String),
    /// Runs whose process ended without a result (each named, with its log's last lines);
    /// the next `study run` runs them again.
    #[error("{0}")]
    TasksFailed(String),
}

impl StudyError {
    /// True for bad input (the study file, its values, a folder of another study): exit 2.
    pub fn is_bad_input(&self) -> bool {
        !matches!(
            self,
            StudyError::Write { .. }
                | StudyError::Spawn { .. }
                | StudyError::Scheduler(_)
                | StudyError::TasksFailed(_)
        )
    }
}

/// The repeats: a count (seeds 1..=n) or the seeds themselves.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Seeds {
    Count(i64),
    List(Vec<i64>),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    name: String,
    base: String,
    #[serde(default = "default_mode")]
    mode: Mode,
    strides: i64,
    #[serde(default = "default_skip")]
    skip_strides: i64,
    seeds: Seeds,
    design: String,
    #[serde(default = "default_record")]
    record: bool,
    #[serde(default)]
    factors: toml::Table,
    #[serde(default)]
    conditions: Vec<toml::Table>,
}

fn default_mode() -> Mode {
    Mode::Hil
}
fn default_skip() -> i64 {
    2
}
fn default_record() -> bool {
    true
}

/// One run: a condition with a seed.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Position in the study (the Slurm array index).
    pub index: usize,
    /// Index into [`Study::conditions`].
    pub condition: usize,
    /// The sensor noise's seed.
    pub seed: u64,
    /// The content hash of what the run depends on (hex, 16 digits): its name in `runs/`.
    pub hash: String,
    /// The resolved, validated run config.
    pub config: RunConfig,
}

/// A study, resolved and checked.
#[derive(Debug, Clone)]
pub struct Study {
    /// Its name.
    pub name: String,
    /// HiL or twin.
    pub mode: Mode,
    /// Gait cycles per run.
    pub strides: u32,
    /// Strides left out of the statistics at the start of each run.
    pub skip_strides: u32,
    /// Whether each run is recorded (MCAP).
    pub record: bool,
    /// The factors' keys: `foot` first, then the others sorted.
    pub factors: Vec<String>,
    /// The conditions, in design order.
    pub conditions: Vec<Condition>,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The runs: condition-major, seed-minor.
    pub runs: Vec<RunSpec>,
    /// The content hash of the whole study (its runs' hashes, conditions and statistics
    /// settings).
    pub hash: String,
}

/// A factor's value: a foot argument or a config value.
#[derive(Debug, Clone)]
enum Setting {
    Foot(String),
    Value(Value),
}

/// SHA-256 of `text` as 16 hex digits.
pub fn short_hash(text: &str) -> String {
    let digest = Sha256::digest(text.as_bytes());
    digest[..8].iter().map(|b| format!("{b:02x}")).collect()
}

/// A value as the study file would write it (numbers in Rust's shortest exact form).
fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Float(f) => format!("{f}"),
        other => other.to_string(),
    }
}

fn parse_err(origin: &str, message: impl Into<String>) -> StudyError {
    StudyError::Parse {
        origin: origin.to_string(),
        message: message.into(),
    }
}

fn factor_err(factor: &str, message: impl Into<String>) -> StudyError {
    StudyError::Factor {
        factor: factor.to_string(),
        message: message.into(),
    }
}

/// The values of a factor: a list, or a range `{ from, to, steps }`.
fn factor_values(factor: &str, v: &Value) -> Result<Vec<Value>, StudyError> {
    const RANGE: &str = "valid: a list of values, or { from = <number>, to = <number>, \
                         steps = <integer >= 2> }";
    let values = match v {
        Value::Array(a) => a.clone(),
        Value::Table(t) => {
            let num = |k: &str| match t.get(k) {
                Some(Value::Float(f)) if f.is_finite() => Some(*f),
                Some(Value::Integer(i)) => Some(*i as f64),
                _ => None,
            };
            let unknown: Vec<&String> = t
                .keys()
                .filter(|k| !["from", "to", "steps"].contains(&k.as_str()))
                .collect();
            let steps = match t.get("steps") {
                Some(Value::Integer(s)) if *s >= 2 && *s <= 1000 => Some(*s),
                _ => None,
            };
            let (Some(from), Some(to), Some(steps), true) =
                (num("from"), num("to"), steps, unknown.is_empty())
            else {
                return Err(factor_err(factor, format!("malformed range {v}; {RANGE}")));
            };
            (0..steps)
                .map(|i| Value::Float(from + (to - from) * i as f64 / (steps - 1) as f64))
                .collect()
        }
        other => {
            return Err(factor_err(
                factor,
                format!("{other} is neither a list nor a range; {RANGE}"),
            ))
        }
    };
    if values.is_empty() {
        return Err(factor_err(
            factor,
            format!("is empty; {RANGE} (at least one value)"),
        ));
    }
    Ok(values)
}

/// The config value at a dotted `key` of `table`, or what the valid keys there are.
fn lookup<'a>(table: &'a toml::Table, key: &str) -> Result<&'a Value, String> {
    let mut here = table;
    let parts: Vec<&str> = key.split('.').collect();
    for (k, part) in parts.iter().enumerate() {
        let prefix = parts[..k].join(".");
        let valid = || {
            let mut keys: Vec<String> = here
                .keys()
                .map(|n| {
                    if prefix.is_empty() {
                        n.clone()
                    } else {
                        format!("{prefix}.{n}")
                    }
                })
                .collect();
            keys.sort();
            keys.join(", ")
        };
        match here.get(*part) {
            Some(Value::Table(t)) if k + 1 < parts.len() => here = t,
            Some(Value::Table(_)) => {
                return Err(format!(
                    "is a section, not a value; valid: a key under it ({})",
                    valid_under(here, part, &prefix)
                ))
            }
            Some(v) if k + 1 == parts.len() => return Ok(v),
            _ => {
                return Err(format!(
                    "is not a key of the run config; valid: {}",
                    valid()
                ))
            }
        }
    }
    Err("is empty; valid: a dotted key of the run config".into())
}

fn valid_under(table: &toml::Table, part: &str, prefix: &str) -> String {
    let full = if prefix.is_empty() {
        part.to_string()
    } else {
        format!("{prefix}.{part}")
    };
    match table.get(part) {
        Some(Value::Table(t)) => {
            let mut keys: Vec<String> = t.keys().map(|k| format!("{full}.{k}")).collect();
            keys.sort();
            keys.join(", ")
        }
        _ => full,
    }
}

/// Sets `key` of `table` to `value`, which must have the type of the value there.
fn set(table: &mut toml::Table, key: &str, value: &Value) -> Result<(), String> {
    let old = lookup(table, key)?.clone();
    let new = match (&old, value) {
        (Value::Float(_), Value::Integer(i)) => Value::Float(*i as f64),
        (Value::Float(_), Value::Float(_))
        | (Value::Integer(_), Value::Integer(_))
        | (Value::String(_), Value::String(_))
        | (Value::Boolean(_), Value::Boolean(_)) => value.clone(),
        (Value::Integer(_), Value::Float(f)) if f.fract() == 0.0 && f.abs() < 9e15 => {
            Value::Integer(*f as i64)
        }
        (Value::Array(_), _) => {
            return Err(format!(
                "{} for a list-valued key; valid: the key of one element is not addressable, \
                 give a scalar key",
                value_text(value)
            ))
        }
        _ => {
            return Err(format!(
                "{} has the wrong type; valid: a value of type {} like the base config's {}",
                value_text(value),
                old.type_str(),
                value_text(&old)
            ))
        }
    };
    let mut here = table;
    let parts: Vec<&str> = key.split('.').collect();
    for part in &parts[..parts.len() - 1] {
        here = match here.get_mut(*part) {
            Some(Value::Table(t)) => t,
            _ => unreachable!("lookup found the key"),
        };
    }
    here.insert(parts[parts.len() - 1].to_string(), new);
    Ok(())
}

/// What the run config's validation refused, without its origin.
fn refusal(e: &hil_run::config::ConfigError) -> String {
    match e {
        hil_run::config::ConfigError::Invalid { source, .. } => source.to_string(),
        other => other.to_string(),
    }
}

/// Resolves a foot argument (a shipped name or a file relative to `dir`).
fn resolve_foot(arg: &str, dir: &Path) -> Result<virtual_bench::FootConfig, StudyError> {
    let resolved = if SHIPPED_FEET.contains(&arg) {
        arg.to_string()
    } else {
        dir.join(arg).display().to_string()
    };
    if !SHIPPED_FEET.contains(&arg) && !Path::new(&resolved).is_file() {
        return Err(factor_err(
            "foot",
            format!(
                "`{arg}` is neither a shipped foot nor a file ({resolved} not found); valid: {} \
                 or a foot config file relative to the study file",
                SHIPPED_FEET.join(", ")
            ),
        ));
    }
    foot_from_arg(&resolved).map_err(|e| factor_err("foot", format!("`{arg}` is refused: {e}")))
}

impl Study {
    /// Loads and checks a study file.
    pub fn load(path: &Path) -> Result<Study, StudyError> {
        let text = std::fs::read_to_string(path).map_err(|source| StudyError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Study::from_toml_str(&text, &path.display().to_string(), &dir)
    }

    /// Parses and checks a study; `dir` is where its file names are looked up.
    pub fn from_toml_str(text: &str, origin: &str, dir: &Path) -> Result<Study, StudyError> {
        let file: StudyFile = toml::from_str(text).map_err(|e| parse_err(origin, e.to_string()))?;
        let key_err = |key: &'static str, message: String| StudyError::Key { key, message };
        let strides = u32::try_from(file.strides)
            .ok()
            .filter(|s| (1..=1000).contains(s))
            .ok_or_else(|| {
                key_err(
                    "strides",
                    format!("{} is out of range; valid: 1 ..= 1000", file.strides),
                )
            })?;
        let skip_strides = u32::try_from(file.skip_strides)
            .ok()
            .filter(|s| *s < strides)
            .ok_or_else(|| {
                key_err(
                    "skip_strides",
                    format!(
                        "{} is out of range; valid: 0 ..= {} (below strides)",
                        file.skip_strides,
                        strides - 1
                    ),
                )
            })?;
        let seeds: Vec<u64> = match &file.seeds {
            Seeds::Count(n) if (1..=1000).contains(n) => (1..=*n as u64).collect(),
            Seeds::Count(n) => {
                return Err(key_err(
                    "seeds",
                    format!("{n} is out of range; valid: a count 1 ..= 1000 or a list of seeds"),
                ))
            }
            Seeds::List(l) => {
                let mut seen = std::collections::BTreeSet::new();
                for s in l {
                    if *s < 0 || !seen.insert(*s) {
                        return Err(key_err(
                            "seeds",
                            format!("{s} is negative or repeated; valid: distinct seeds >= 0"),
                        ));
                    }
                }
                if l.is_empty() {
                    return Err(key_err(
                        "seeds",
                        "is empty; valid: a count 1 ..= 1000 or a list of seeds".into(),
                    ));
                }
                l.iter().map(|s| *s as u64).collect()
            }
        };
        let base = if file.base == "default" {
            RunConfig::load(None)
        } else {
            RunConfig::load(Some(&dir.join(&file.base)))
        }
        .map_err(StudyError::Base)?;
        let base_table = match Value::try_from(&base) {
            Ok(Value::Table(t)) => t,
            _ => return Err(parse_err(origin, "the base run config does not serialise")),
        };
        // The factors and their levels.
        let mut factor_keys: Vec<String> = match file.design.as_str() {
            "full" => {
                if !file.conditions.is_empty() {
                    return Err(key_err("conditions", "is given with design = \"full\"; valid: design = \"list\" with [[conditions]], or [factors] alone".into()));
                }
                file.factors.keys().cloned().collect()
            }
            "list" => {
                if !file.factors.is_empty() {
                    return Err(key_err("factors", "is given with design = \"list\"; valid: the values in each [[conditions]] table".into()));
                }
                if file.conditions.is_empty() {
                    return Err(key_err(
                        "conditions",
                        "is empty; valid: at least one [[conditions]] table with a name".into(),
                    ));
                }
                let mut keys = std::collections::BTreeSet::new();
                for c in &file.conditions {
                    keys.extend(c.keys().filter(|k| *k != "name").cloned());
                }
                keys.into_iter().collect()
            }
            other => {
                return Err(key_err(
                    "design",
                    format!("`{other}` is unknown; valid: \"full\", \"list\""),
                ))
            }
        };
        factor_keys.sort_by_key(|k| (k != "foot", k.clone()));
        for k in &factor_keys {
            if k == SEED_KEY {
                return Err(factor_err(
                    k,
                    "is set by `seeds`; valid: any other key of the run config",
                ));
            }
            if k != "foot" {
                lookup(&base_table, k).map_err(|m| factor_err(k, m))?;
            }
        }
        // Each condition as (name, levels, settings).
        type Cond = (Option<String>, Vec<(String, Option<Setting>)>);
        let mut conds: Vec<Cond> = Vec::new();
        if file.design == "full" {
            let mut combos: Vec<Vec<(String, Option<Setting>)>> = vec![Vec::new()];
            for k in &factor_keys {
                let values = factor_values(k, &file.factors[k])?;
                let mut next = Vec::new();
                for combo in &combos {
                    for v in &values {
                        let setting = match (k.as_str(), v) {
                            ("foot", Value::String(s)) => Setting::Foot(s.clone()),
                            ("foot", other) => {
                                return Err(factor_err(
                                    k,
                                    format!(
                                    "{other} is not a foot name; valid: {} or a foot config file",
                                    SHIPPED_FEET.join(", ")
                                ),
                                ))
                            }
                            _ => Setting::Value(v.clone()),
                        };
                        let mut c = combo.clone();
                        c.push((value_text(v), Some(setting)));
                        next.push(c);
                    }
                }
                combos = next;
            }
            conds.extend(combos.into_iter().map(|c| (None, c)));
        } else {
            let mut names = std::collections::BTreeSet::new();
            for c in &file.conditions {
                let Some(Value::String(name)) = c.get("name") else {
                    return Err(key_err(
                        "conditions",
                        "a condition has no `name`; valid: name = \"<text>\"".into(),
                    ));
                };
                if !names.insert(name.clone()) {
                    return Err(key_err(
                        "conditions",
                        format!("`{name}` is named twice; valid: distinct names"),
                    ));
                }
                let mut levels = Vec::new();
                for k in &factor_keys {
                    let level = match (k.as_str(), c.get(k)) {
                        (_, None) => ("base".to_string(), None),
                        ("foot", Some(Value::String(s))) => (s.clone(), Some(Setting::Foot(s.clone()))),
                        ("foot", Some(other)) => {
                            return Err(factor_err(k, format!("{other} in condition `{name}` is not a foot name; valid: {} or a foot config file", SHIPPED_FEET.join(", "))))
                        }
                        (_, Some(v)) => (value_text(v), Some(Setting::Value(v.clone()))),
                    };
                    levels.push(level);
                }
                conds.push((Some(name.clone()), levels));
            }
        }
        // Resolve every condition x seed: the whole study is checked before anything runs.
        let mut conditions = Vec::new();
        let mut runs = Vec::new();
        let mut foot_cache: Vec<(String, virtual_bench::FootConfig)> = Vec::new();
        for (ci, (name, levels)) in conds.iter().enumerate() {
            let mut table = base_table.clone();
            for (k, (_, setting)) in factor_keys.iter().zip(levels) {
                match setting {
                    None => {}
                    Some(Setting::Foot(arg)) => {
                        let foot = match foot_cache.iter().find(|(a, _)| a == arg) {
                            Some((_, f)) => f.clone(),
                            None => {
                                let f = resolve_foot(arg, dir)?;
                                foot_cache.push((arg.clone(), f.clone()));
                                f
                            }
                        };
                        let v = Value::try_from(&foot)
                            .map_err(|e| factor_err(k, format!("`{arg}`: {e}")))?;
                        table.insert("foot".into(), v);
                    }
                    Some(Setting::Value(v)) => {
                        set(&mut table, k, v).map_err(|m| factor_err(k, m))?
                    }
                }
            }
            let label = name.clone().unwrap_or_else(|| {
                factor_keys
                    .iter()
                    .zip(levels)
                    .map(|(k, (text, _))| {
                        if k == "foot" {
                            text.clone()
                        } else {
                            format!("{}={text}", k.rsplit('.').next().unwrap_or(k))
                        }
                    })
                    .collect::<Vec<_>>()
                    .join(" ")
            });
            let label = if label.is_empty() {
                "base".to_string()
            } else {
                label
            };
            for seed in &seeds {
                let mut t = table.clone();
                set(&mut t, SEED_KEY, &Value::Integer(*seed as i64))
                    .map_err(|m| key_err("seeds", m))?;
                let text = toml::to_string(&t).map_err(|e| parse_err(origin, e.to_string()))?;
                let config = RunConfig::from_toml_str(&text, "the resolved run config", None)
                    .map_err(|e| {
                        let values: Vec<String> = factor_keys
                            .iter()
                            .zip(levels)
                            .map(|(k, (v, _))| format!("{k} = {v}"))
                            .collect();
                        let factor = factor_keys
                            .iter()
                            .find(|k| e.to_string().contains(k.rsplit('.').next().unwrap_or(k)));
                        StudyError::Factor {
                            factor: factor.cloned().unwrap_or_else(|| factor_keys.join(", ")),
                            message: format!(
                                "condition `{label}` ({}) is refused: {}",
                                values.join(", "),
                                refusal(&e)
                            ),
                        }
                    })?;
                let canonical =
                    toml::to_string(&config).map_err(|e| parse_err(origin, e.to_string()))?;
                let hash = short_hash(&format!(
                    "hil-study run 1\nmode = {:?}\nstrides = {strides}\nrecord = {}\n{canonical}",
                    file.mode, file.record
                ));
                runs.push(RunSpec {
                    index: runs.len(),
                    condition: ci,
                    seed: *seed,
                    hash,
                    config,
                });
            }
            conditions.push(Condition {
                name: label,
                levels: factor_keys
                    .iter()
                    .zip(levels)
                    .map(|(k, (text, _))| Level {
                        factor: k.clone(),
                        text: text.clone(),
                    })
                    .collect(),
            });
        }
        let mut names = std::collections::BTreeSet::new();
        for c in &conditions {
            if !names.insert(c.name.clone()) {
                return Err(key_err(
                    "design",
                    format!(
                        "two conditions are both `{}`; valid: distinct levels",
                        c.name
                    ),
                ));
            }
        }
        let mut study = Study {
            name: file.name,
            mode: file.mode,
            strides,
            skip_strides,
            record: file.record,
            factors: factor_keys,
            conditions,
            seeds,
            runs,
            hash: String::new(),
        };
        study.hash =
            short_hash(&serde_json::to_string(&study.index()).expect("the index serialises"));
        Ok(study)
    }

    /// The study's index (`study.json`; with `hash` empty until the study has it).
    pub fn index(&self) -> StudyIndex {
        StudyIndex {
            name: self.name.clone(),
            mode: self.mode,
            strides: self.strides,
            skip_strides: self.skip_strides,
            factors: self.factors.clone(),
            conditions: self.conditions.clone(),
            runs: self
                .runs
                .iter()
                .map(|r| RunEntry {
                    index: r.index,
                    condition: r.condition,
                    seed: r.seed,
                    hash: r.hash.clone(),
                })
                .collect(),
            hash: self.hash.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_evenly_spaced_and_malformed_ones_refused() {
        let v: Value = toml::from_str::<toml::Table>("r = { from = 28.0, to = 32, steps = 3 }")
            .unwrap()["r"]
            .clone();
        let values = factor_values("k", &v).unwrap();
        assert_eq!(
            values,
            vec![Value::Float(28.0), Value::Float(30.0), Value::Float(32.0)]
        );
        for bad in [
            "r = { from = 1.0, to = 2.0 }",
            "r = { from = 1.0, to = 2.0, steps = 1 }",
            "r = { from = 1.0, to = 2.0, steps = 2.5 }",
            "r = { from = 1.0, to = 2.0, steps = 3, by = 1 }",
            "r = []",
            "r = 3.0",
        ] {
            let v = toml::from_str::<toml::Table>(bad).unwrap()["r"].clone();
            let e = factor_values("k", &v).unwrap_err().to_string();
            assert!(
                e.starts_with("factor `k`: ") && e.contains("valid: "),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn set_keeps_the_type_and_names_valid_keys() {
        let mut t: toml::Table =
            toml::from_str("[a]\nx_m = 1.0\nn = 2\nname = \"s\"\n[a.b]\ny = true\n").unwrap();
        set(&mut t, "a.x_m", &Value::Integer(3)).unwrap();
        assert_eq!(t["a"]["x_m"], Value::Float(3.0));
        set(&mut t, "a.n", &Value::Float(4.0)).unwrap();
        assert_eq!(t["a"]["n"], Value::Integer(4));
        assert!(set(&mut t, "a.n", &Value::Float(4.5))
            .unwrap_err()
            .contains("wrong type"));
        assert!(set(&mut t, "a.name", &Value::Integer(1))
            .unwrap_err()
            .contains("wrong type"));
        let e = set(&mut t, "a.z", &Value::Integer(1)).unwrap_err();
        assert!(e.contains("a.b, a.n, a.name, a.x_m"), "{e}");
        assert!(set(&mut t, "a.b", &Value::Integer(1))
            .unwrap_err()
            .contains("a.b.y"));
    }
}
