//! Helpers shared by the workspace-level tests.
#![forbid(unsafe_code)]

use std::path::PathBuf;

/// `tests/golden/<name>`.
pub fn golden_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("golden")
        .join(name)
}
