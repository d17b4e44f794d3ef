//! `hil-cli compare`: the HiL with several feet in parallel, their outputs.

use std::process::Command;

/// Three feet, three strides each: the table, the JSON (every foot with how its run ended) and
/// the CSV (a row per metric and foot). No foot walks past its second stride with the default
/// platform (README, "The HiL beyond one stride"), so no statistics and no differences yet.
#[test]
fn compare_runs_every_foot_and_writes_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("compare.json");
    let csv = dir.path().join("compare.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(["compare", "--feet", "c-walk,soft,rigid", "--strides", "3"])
        .arg("--summary-json")
        .arg(&json)
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    eprintln!("{stdout}");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("gait cycle [s]"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let feet = v["feet"].as_array().unwrap();
    let names: Vec<&str> = feet.iter().map(|f| f["foot"].as_str().unwrap()).collect();
    assert_eq!(names, ["c-walk-like", "soft", "rigid"]);
    for f in feet {
        assert!(!f["end"].as_str().unwrap().is_empty());
        assert!(f["strides"].as_u64().unwrap() <= 3);
    }
    // The rigid foot stops safely at heel strike (README, "hil-cli run").
    assert_eq!(feet[2]["safety_stop"], true);
    assert_eq!(v["skipped"], 2);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("metric,foot,n,mean,std,differs_from"));
    assert_eq!(lines.count(), 3 * hil_report::compare::METRICS.len());
}

/// `--foot` is refused: compare takes a list.
#[test]
fn compare_refuses_foot() {
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(["compare", "--feet", "c-walk", "--foot", "soft"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--feet"));
}

/// `--record-dir`: one recording per foot, and `report` draws them on the same axes (each
/// figure with a series per foot, named by the foot).
#[test]
fn compare_records_each_foot_for_report_to_draw_together() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("feet");
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args([
            "compare",
            "--feet",
            "c-walk,soft",
            "--strides",
            "1",
            "--record-dir",
        ])
        .arg(&rec)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files: Vec<_> = ["c-walk-like", "soft"]
        .iter()
        .map(|f| rec.join(format!("{f}.mcap")))
        .collect();
    for f in &files {
        let r = hil_record::read::Recording::read(f).unwrap();
        assert_eq!(r.cut, None, "{}", f.display());
        assert!(stdout.contains(&f.display().to_string()), "{stdout}");
    }
    let plots = dir.path().join("plots");
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .arg("report")
        .args(&files)
        .arg("--plots")
        .arg(&plots)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = std::fs::read_to_string(plots.join("fig9a_grf_y.svg")).unwrap();
    for foot in ["c-walk-like", "soft"] {
        assert!(svg.contains(foot), "no series of {foot} in the GRF figure");
    }
}

/// `--record-dir` where no folder can be made: the command fails naming the foot.
#[test]
fn compare_fails_when_a_foot_cannot_be_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args([
            "compare",
            "--feet",
            "soft",
            "--strides",
            "1",
            "--record-dir",
        ])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("foot soft") && e.contains("a-file"), "{e}");
}
