//! The shipped `configs/run-default.toml` as text to edit, its file references made absolute
//! so that the edited copy can live in a temporary folder.

use std::path::Path;

/// `configs/run-default.toml` with its model, platform, bench and foot files named by their
/// absolute paths.
pub fn run_default_toml() -> String {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut text = std::fs::read_to_string(configs.join("run-default.toml")).unwrap();
    for f in [
        "default.toml",
        "stewart-default.toml",
        "bench-default.toml",
        "feet/c-walk.toml",
    ] {
        let abs = configs.join(f).display().to_string();
        text = text.replace(&format!("\"{f}\""), &format!("{abs:?}"));
    }
    text
}
