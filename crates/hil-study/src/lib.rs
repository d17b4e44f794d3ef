//! Studies: several feet and body or gait parameters, many strides each, repeated over seeds
//! of the sensor noise, on one machine or a Slurm cluster.
//!
//! - [`study`]: the study file (a base run config, its factors, the design), checked whole
//!   when it loads, and its resolution into runs, each named by the content hash of its
//!   resolved config.
//! - [`metrics`]: the gait metrics and the gait-cycle curves a run keeps, with their units.
//! - [`task`]: one run of a study (`hil-cli study task`): the HiL in this process or the twin,
//!   its recording and its result, written atomically.
//! - [`index`]: what a study is as its folder keeps it (mode, conditions, runs).
//! - [`folder`]: the study folder (`study.json`, `runs/`, `logs/`): which study it holds,
//!   which results are there.
//! - [`local`], [`slurm`]: the executors; [`status`]: what is done, running, failed, missing.
//!
//! The statistics, figures and HTML page are `hil_report::study`.
#![forbid(unsafe_code)]

pub mod folder;
pub mod index;
pub mod local;
pub mod metrics;
pub mod slurm;
pub mod status;
pub mod study;
pub mod task;

pub use study::{Study, StudyError};
