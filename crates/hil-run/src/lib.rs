//! # hil-run
//!
//! A HiL run in one process, as every other part of the workspace's binary uses it: the run
//! config (`run_config`: model, platform, bench, foot and transfer, resolved and validated;
//! `config`: the model-only config of `sim`), the simulation of the model alone (`sim`), the
//! HiL loop assembled on the virtual bench and its report (`run`), the periodic gait written
//! as a config (`gait`) and found on the HiL's own map (`gait_bench`), the CSV trace
//! (`trace`) and atomic output files (`output`).
//!
//! The recording (`hil-record`), the processes (`hil-ipc`), the reports (`hil-report`) and the
//! binary (`hil-cli`) build on it; it imports none of them.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod config;
pub mod cycles;
pub mod gait;
pub mod gait_bench;
pub mod output;
pub mod run;
pub mod run_config;
pub mod sim;
pub mod trace;
