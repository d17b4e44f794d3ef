//! `hil-cli gait find`: the config it writes (what `sim` and `run` take), its comments, the
//! exit status when there is no fixed point.

mod common;

use hil_run::config::SimConfig;
use std::process::Command;
use vpp_model::StabiliserConfig;

fn hil_cli() -> Command {
    // Runs record to runs/ under the working directory: keep that out of the source tree.
    let mut c = Command::new(env!("CARGO_BIN_EXE_hil-cli"));
    c.current_dir(env!("CARGO_TARGET_TMPDIR"));
    c
}

const FOOT_AND_GAIN: [&str; 8] = [
    "--free",
    "cop_shift.heel_length_m=0.03..0.12",
    "--free",
    "cop_shift.forefoot_length_m=0.05..0.2",
    "--free",
    "cop_shift.takeoff_angle_deg=100..135",
    "--free",
    "stabiliser.speed_gain_deg_per_mps=-60..0",
];

/// The twin's gait: the config `gait find` writes parses, carries every changed value's old
/// value in a comment, walks 50 strides through `sim`'s code path with the 50th stride's
/// section state within 1e-6 of the fixed point, and `sim` and `run` take it.
#[test]
fn gait_find_writes_a_config_sim_and_run_take() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gait.toml");
    let json = dir.path().join("gait.json");
    let o = hil_cli()
        .args(["gait", "find"])
        .args(FOOT_AND_GAIN)
        .arg("--out")
        .arg(&out)
        .arg("--summary-json")
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    eprintln!("{stdout}");
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("averaged map, iteration 1"),
        "progress: {stderr}"
    );
    assert!(stdout.contains("an exact periodic orbit"), "{stdout}");
    let text = std::fs::read_to_string(&out).unwrap();
    for (key, was) in [
        ("heel_length_m", "was 0.05 (searched in [0.03, 0.12])"),
        ("forefoot_length_m", "was 0.13 (searched in [0.05, 0.2])"),
        ("takeoff_angle_deg", "was 105 (searched in [100, 135])"),
        ("y_m", "was 1.0709"),
        ("pitch_rate_radps", "was -0.0071"),
        ("kind", "was none"),
    ] {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("{key} = ")))
            .unwrap_or_else(|| panic!("no {key} in\n{text}"));
        assert!(line.ends_with(&format!("# gait find: {was}")), "{line}");
    }
    // Unchanged values carry no comment, the held speed included.
    let vx = text.lines().find(|l| l.starts_with("vx_mps = ")).unwrap();
    assert_eq!(vx, "vx_mps = 0.97633");
    assert!(text.starts_with("# A periodic gait of the amputee model"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(summary["residual_scaled"].as_f64().unwrap() < 1e-8);
    assert!(summary["spectral_radius"].as_f64().unwrap() > 1.0);
    assert!(summary["stabilised_spectral_radius"].as_f64().unwrap() < 1.0);
    eprintln!(
        "wall time of the search {} s, {} strides simulated",
        summary["wall_time_s"], summary["strides_simulated"]
    );

    // 50 strides through sim's code path, the section states from its samples.
    let config = SimConfig::load(Some(&out)).unwrap();
    assert!(matches!(
        config.model.stabiliser,
        StabiliserConfig::FootPlacement { .. }
    ));
    let (report, d50) = common::walk_from_the_section(&config, 50);
    assert_eq!(report.per_stride.len(), 50);
    eprintln!("50th stride's section state {d50:.2e} from the fixed point");
    assert!(d50 < 1e-6);
    // The per-stride metrics repeat (it is periodic).
    let m1 = report.per_stride[0].as_ref().unwrap();
    let m50 = report.per_stride[49].as_ref().unwrap();
    assert!((m1.gait_cycle_s - m50.gait_cycle_s).abs() < 1e-12);
    assert!((m1.com_oscillation_m - m50.com_oscillation_m).abs() < 1e-6);

    // The binary takes it: sim (per-stride list in its summary) and run.
    let sim_json = dir.path().join("sim.json");
    let o = hil_cli()
        .args(["sim", "--no-record", "--strides", "50", "--config"])
        .arg(&out)
        .arg("--summary-json")
        .arg(&sim_json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sim: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sim_json).unwrap()).unwrap();
    assert_eq!(sim["fell"], false);
    assert_eq!(sim["metrics_per_stride"].as_array().unwrap().len(), 50);
    let o = hil_cli()
        .args(["run", "--no-record", "--model-config"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("1 gait cycle(s); completed"), "{stdout}");
}

/// Bounds that exclude a fixed point: exit status 2, the message says so, no file written.
#[test]
fn no_fixed_point_within_the_bounds_exits_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gait.toml");
    let o = hil_cli()
        .args([
            "gait",
            "find",
            "--free",
            "cop_shift.heel_length_m=0.04..0.05",
            "--free",
            "cop_shift.forefoot_length_m=0.12..0.14",
            "--free",
            "cop_shift.takeoff_angle_deg=104..106",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    eprintln!("{stderr}");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr.contains("error: gait find: no fixed point within the bounds"),
        "{stderr}"
    );
    assert!(!out.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// A malformed or unknown --free is bad input (exit 2) naming what is valid.
#[test]
fn bad_free_arguments_exit_2() {
    for (arg, expect) in [
        ("cop_shift.heel_length_m", "expected KEY=LO..HI"),
        ("cop_shift.heel_length_m=a..0.1", "`a` is not a number"),
        ("cop_shift.heel=0.03..0.1", "model.cop_shift.heel_length_m"),
        ("cop_shift.heel_length_m=0.1..0.03", "not an interval"),
    ] {
        let o = hil_cli()
            .args(["gait", "find", "--free", arg])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{arg}: {stderr}");
        assert!(stderr.contains(expect), "{arg}: {stderr}");
    }
}
