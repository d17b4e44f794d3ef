//! What a study is, as its folder keeps it (`study.json`) and the report reads it: the mode,
//! the conditions and their levels, the runs and their hashes.

use serde::{Deserialize, Serialize};

/// What runs a condition: the HiL or the twin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The HiL on the virtual bench, in one process (`hil_run::run::run_hil`).
    Hil,
    /// The numerical twin: the amputee model with the analytic foot (`hil-cli sim`).
    Sim,
}

/// One level of a factor in a condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Level {
    /// The factor's key (`foot`, `model.body.mass_kg`).
    pub factor: String,
    /// The value as the study file gives it, as text (`c-walk`, `28`); `base` where a listed
    /// condition leaves the factor out.
    pub text: String,
}

/// A condition: one level of every factor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// Its name: the list design's `name`, or the levels joined (`c-walk`, `soft mass_kg=28`).
    pub name: String,
    /// Its levels, in the order of [`Study::factors`].
    pub levels: Vec<Level>,
}

/// One run in the index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEntry {
    /// Position (the Slurm array index).
    pub index: usize,
    /// Index into the conditions.
    pub condition: usize,
    /// Its seed.
    pub seed: u64,
    /// Its content hash: the name of its files.
    pub hash: String,
}

/// `study.json`: what the report needs to know of the study, and its hash.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyIndex {
    /// The study's name.
    pub name: String,
    /// HiL or twin.
    pub mode: Mode,
    /// Gait cycles per run.
    pub strides: u32,
    /// Strides left out of the statistics at the start of each run.
    pub skip_strides: u32,
    /// Factor keys.
    pub factors: Vec<String>,
    /// The conditions.
    pub conditions: Vec<Condition>,
    /// The runs.
    pub runs: Vec<RunEntry>,
    /// The study's content hash (empty while it is computed).
    #[serde(default)]
    pub hash: String,
}
