//! Library side of the `hil-cli` binary: what only the binary needs beside its command line
//! (`src/cli/`): the stride's benchmarks (`perf`), `platform check` and its `--find-limits`. The run itself is `hil-run`, the recording
//! `hil-record`, the processes `hil-ipc`, the reports `hil-report`.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod perf;
pub mod platform_check;
pub mod platform_limits;
