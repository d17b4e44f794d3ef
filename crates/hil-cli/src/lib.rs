//! Library side of the `hil-cli` binary: configuration loading, the commands, trace files.
// Unsafe code only where iceoryx2 needs it: `ipc::wire` declares its payloads zero-copy safe.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod bench;
pub mod compare;
pub mod config;
pub mod gait;
pub mod ipc;
pub mod output;
pub mod platform_check;
pub mod plots;
pub mod record;
pub mod report;
pub mod run;
pub mod run_config;
pub mod sim;
pub mod trace;
