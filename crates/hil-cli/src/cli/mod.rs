//! The subcommands, one file each, and what they share: the arguments of `run`, `bench` and
//! `sim` ([`args`]), the output files, standard output and the recorder ([`outputs`]), the
//! error type and its exit status ([`error`]).

pub mod args;
pub mod bench;
pub mod compare;
pub mod doctor;
pub mod error;
pub mod gait;
pub mod outputs;
pub mod platform;
pub mod process;
pub mod replay;
pub mod report;
pub mod run;
pub mod sim;
pub mod study;

pub use error::CliError;
