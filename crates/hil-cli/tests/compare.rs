//! `hil-cli compare`: a thin front to the study (the feet as its one factor).

use std::process::Command;

/// Three feet, three strides each on the platform that walks: a study folder with one run per
/// foot (result and recording), its report, the table; the rigid foot's safety stop is its
/// result, not a failure of the command.
#[test]
fn compare_is_a_study_of_the_feet() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("feet");
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/run-walk.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args([
            "compare",
            "--feet",
            "c-walk,soft,rigid",
            "--strides",
            "3",
            "--config",
            config,
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("ran 3, skipped 0"), "{stdout}");
    assert!(stdout.contains("gait_cycle [s]"), "{stdout}");
    assert!(stdout.contains("seed 1): done, SafetyStop"), "{stdout}");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    let names: Vec<&str> = index["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["c-walk", "soft", "rigid"]);
    assert_eq!(index["skip_strides"], 2);
    for run in index["runs"].as_array().unwrap() {
        let hash = run["hash"].as_str().unwrap();
        let mcap = out.join("runs").join(format!("{hash}.mcap"));
        let r = hil_record::read::Recording::read(&mcap).unwrap();
        assert_eq!(r.cut, None, "{}", mcap.display());
    }
    for f in ["compare.toml", "report/conditions.csv", "report/index.html"] {
        assert!(out.join(f).exists(), "{f}");
    }
    // Again: everything is there, nothing runs.
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args([
            "compare",
            "--feet",
            "c-walk,soft,rigid",
            "--strides",
            "3",
            "--config",
            config,
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("ran 0, skipped 3"));
}

/// `--foot` is refused: compare takes a list.
#[test]
fn compare_refuses_foot() {
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args([
            "compare", "--feet", "c-walk", "--foot", "soft", "--out", "x",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--foot"));
}

/// An unknown foot is refused before anything runs (exit 2, no folder).
#[test]
fn compare_refuses_an_unknown_foot() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(["compare", "--feet", "c-walk,wooden"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("wooden") && e.contains("c-walk, soft, rigid"),
        "{e}"
    );
    assert!(!out.exists());
}
