//! Bad input: every config value out of range, non-finite or unknown gives an error naming the
//! key, exit status 2 from the CLI, and no output file (not even half-written).

use hil_run::config::{SimConfig, DEFAULT_CONFIG_TOML};
use proptest::prelude::*;
use std::path::Path;
use std::process::Command;

#[path = "common/run_default.rs"]
mod run_default;

/// A valid range `lo .. hi`, each end open or closed.
#[derive(Debug, Clone, Copy)]
struct Range {
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
}

const fn pos(hi: f64) -> Range {
    Range {
        lo: 0.0,
        lo_open: true,
        hi,
        hi_open: false,
    }
}
const fn closed(lo: f64, hi: f64) -> Range {
    Range {
        lo,
        lo_open: false,
        hi,
        hi_open: false,
    }
}
const fn open(lo: f64, hi: f64) -> Range {
    Range {
        lo,
        lo_open: true,
        hi,
        hi_open: true,
    }
}

/// Every numeric key of `[model.*]` with a fixed range, as documented in `ModelConfig::validate`.
const KEYS: &[(&str, &str, Range)] = &[
    ("body", "mass_kg", pos(500.0)),
    ("body", "inertia_kg_m2", pos(100.0)),
    ("body", "vpp_distance_m", closed(0.0, 2.0)),
    ("body", "hip_distance_m", closed(0.0, 1.0)),
    ("body", "gravity_mps2", closed(1.0, 30.0)),
    ("leg", "rest_length_m", pos(3.0)),
    ("leg", "stiffness_n_per_m", pos(1e7)),
    ("leg", "touchdown_angle_deg", open(0.0, 90.0)),
    ("amputated_leg", "upper_rest_length_m", pos(3.0)),
    ("amputated_leg", "upper_stiffness_n_per_m", pos(1e7)),
    ("amputated_leg", "upper_damping_n_s_per_m", closed(0.0, 1e5)),
    ("amputated_leg", "interface_mass_kg", pos(10.0)),
    ("amputated_leg", "foot_height_m", pos(0.5)),
    ("cop_shift", "heel_length_m", closed(0.0, 0.15)),
    ("cop_shift", "forefoot_length_m", closed(0.0, 0.3)),
    ("cop_shift", "takeoff_angle_deg", open(90.0, 180.0)),
    ("analytic_foot", "stiffness_n_per_m", pos(1e7)),
    ("analytic_foot", "damping_n_s_per_m", closed(0.0, 1e5)),
    ("initial", "x_m", closed(-1e3, 1e3)),
    ("initial", "y_m", pos(3.0)),
    ("initial", "vx_mps", pos(5.0)),
    ("initial", "vy_mps", closed(-5.0, 5.0)),
    ("initial", "pitch_rad", closed(-1.0, 1.0)),
    ("initial", "pitch_rate_radps", closed(-10.0, 10.0)),
    ("integration", "time_step_s", closed(1e-6, 1e-3)),
];

fn with_value(section: &str, key: &str, value: toml::Value) -> String {
    let mut t: toml::Table = toml::from_str(DEFAULT_CONFIG_TOML).unwrap();
    let model = t.get_mut("model").unwrap().as_table_mut().unwrap();
    model
        .get_mut(section)
        .unwrap()
        .as_table_mut()
        .unwrap()
        .insert(key.to_string(), value);
    toml::to_string(&t).unwrap()
}

/// Values outside a range: non-finite, just beyond each end, far beyond each end.
fn bad_values(r: Range) -> Vec<f64> {
    let step = |x: f64| (x.abs() * 1e-9).max(1e-12);
    let mut v = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    v.push(if r.lo_open { r.lo } else { r.lo - step(r.lo) });
    v.push(if r.hi_open { r.hi } else { r.hi + step(r.hi) });
    v.extend([r.lo - 1.0, r.hi + 1.0, -1e12, 1e12]);
    v
}

fn assert_refused(text: &str, key: &str, value: f64) {
    let err = SimConfig::from_toml_str(text, "test").expect_err("bad value accepted");
    let msg = err.to_string();
    assert!(msg.contains(key), "error does not name `{key}`: {msg}");
    assert!(
        msg.contains(&format!("{value}")),
        "error does not give the value {value}: {msg}"
    );
    assert!(
        msg.contains("valid"),
        "error does not say what is valid: {msg}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn any_bad_value_is_refused_naming_its_key(k in 0..KEYS.len(), pick in 0usize..16) {
        let (section, key, range) = KEYS[k];
        let bad = bad_values(range);
        let value = bad[pick % bad.len()];
        let text = with_value(section, key, toml::Value::Float(value));
        assert_refused(&text, &format!("model.{section}.{key}"), value);
    }

    #[test]
    fn any_unknown_key_is_refused_naming_it(k in 0..KEYS.len(), name in "[a-z][a-z_]{0,12}") {
        let (section, _, _) = KEYS[k];
        let table: toml::Table = toml::from_str(DEFAULT_CONFIG_TOML).unwrap();
        prop_assume!(!table["model"][section].as_table().unwrap().contains_key(&name));
        let text = with_value(section, &name, toml::Value::Float(1.0));
        let msg = SimConfig::from_toml_str(&text, "test").unwrap_err().to_string();
        prop_assert!(msg.contains(&name) && msg.contains("unknown field"), "{}", msg);
    }

    /// Valid values inside the ranges are accepted (the checks are not over-strict).
    #[test]
    fn values_inside_their_range_are_accepted(m in 1.0f64..200.0, k in 1e3f64..1e5, a in 1.0f64..89.0) {
        let mut t: toml::Table = toml::from_str(DEFAULT_CONFIG_TOML).unwrap();
        let model = t["model"].as_table_mut().unwrap();
        model["body"].as_table_mut().unwrap().insert("mass_kg".into(), m.into());
        model["leg"].as_table_mut().unwrap().insert("stiffness_n_per_m".into(), k.into());
        model["leg"].as_table_mut().unwrap().insert("touchdown_angle_deg".into(), a.into());
        prop_assert!(SimConfig::from_toml_str(&toml::to_string(&t).unwrap(), "test").is_ok());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// The same through the binary: exit status 2, the key on stderr, no file written.
    #[test]
    fn cli_refuses_any_bad_value_with_status_2(k in 0..KEYS.len(), pick in 0usize..16) {
        let (section, key, range) = KEYS[k];
        let bad = bad_values(range);
        let dir = tempfile::tempdir().unwrap();
        let cfg = dir.path().join("bad.toml");
        std::fs::write(&cfg, with_value(section, key, toml::Value::Float(bad[pick % bad.len()]))).unwrap();
        let out = hil_cli()
            .args(["sim", "--config"])
            .arg(&cfg)
            .arg("--csv")
            .arg(dir.path().join("t.csv"))
            .arg("--summary-json")
            .arg(dir.path().join("s.json"))
            .output()
            .unwrap();
        prop_assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        let full_key = format!("model.{section}.{key}");
        prop_assert!(err.contains(&full_key), "{}", err);
        prop_assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}

#[test]
fn shipped_configs_equal_the_documented_ones() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let table1 = SimConfig::load(Some(&dir.join("insam2021-table1.toml"))).unwrap();
    assert_eq!(table1.model, vpp_model::ModelConfig::insam2021_table1());
    let default = SimConfig::load(Some(&dir.join("default.toml"))).unwrap();
    assert_eq!(default.model, vpp_model::default_config());
    assert_eq!(SimConfig::load(None).unwrap(), default);
}

/// Ranges that depend on other values: the fall criteria, and the consistency checks.
#[test]
fn dependent_ranges_and_inconsistent_values_are_refused() {
    // Initial hip height 1.0709 - 0.1 = 0.9709 m; initial pitch 0 rad.
    for (section, key, value, named) in [
        (
            "fall",
            "min_hip_height_m",
            -0.1,
            "model.fall.min_hip_height_m",
        ),
        (
            "fall",
            "min_hip_height_m",
            0.9709,
            "model.fall.min_hip_height_m",
        ),
        (
            "fall",
            "max_trunk_pitch_rad",
            0.0,
            "model.fall.max_trunk_pitch_rad",
        ),
        (
            "fall",
            "max_trunk_pitch_rad",
            3.2,
            "model.fall.max_trunk_pitch_rad",
        ),
        (
            "amputated_leg",
            "foot_height_m",
            0.2,
            "model.amputated_leg.foot_height_m",
        ),
        ("body", "hip_distance_m", 1.0, "model.body.hip_distance_m"),
        (
            "amputated_leg",
            "interface_mass_kg",
            3.0,
            "model.amputated_leg.interface_mass_kg",
        ),
        ("initial", "y_m", 1.2, "model.initial.y_m"),
        // Explicit Euler unstable for the interface mass on the residual leg in swing.
        (
            "amputated_leg",
            "upper_damping_n_s_per_m",
            100.0,
            "model.amputated_leg.upper_damping_n_s_per_m",
        ),
        (
            "amputated_leg",
            "upper_damping_n_s_per_m",
            0.0,
            "model.amputated_leg.upper_damping_n_s_per_m",
        ),
    ] {
        let text = with_value(section, key, toml::Value::Float(value));
        let msg = SimConfig::from_toml_str(&text, "test")
            .expect_err(&format!("{key} = {value} accepted"))
            .to_string();
        assert!(msg.contains(named), "{key} = {value}: {msg}");
    }
}

/// Table 1's residual leg with the analytic foot is numerically unstable under explicit Euler:
/// the amputee simulation refuses it (exit 2, naming the keys); the VPP model walks with it.
#[test]
fn cli_refuses_the_table1_amputee_twin_and_walks_its_vpp_model() {
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/insam2021-table1.toml");
    let out = hil_cli()
        .args(["sim", "--model", "amputee", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("explicit Euler is unstable")
            && err.contains("model.analytic_foot.stiffness_n_per_m"),
        "{err}"
    );
    let out = hil_cli()
        .args(["sim", "--model", "vpp", "--steps", "50", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("50 steps"));
}

/// A CSV path that cannot be written: exit 1, no summary and no temporary file left behind.
#[test]
fn cli_failed_output_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let not_a_file = dir.path().join("sub");
    std::fs::create_dir(&not_a_file).unwrap();
    let json = dir.path().join("summary.json");
    let out = hil_cli()
        .args(["sim", "--model", "vpp", "--csv"])
        .arg(&not_a_file)
        .arg("--summary-json")
        .arg(&json)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        left,
        vec![std::ffi::OsString::from("sub")],
        "files left behind: {left:?}"
    );
    assert!(std::fs::read_dir(&not_a_file).unwrap().next().is_none());
}

/// Standard output that cannot be written is an error with exit 1, not a panic.
#[test]
fn cli_full_stdout_is_an_error_not_a_panic() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return; // no /dev/full on this system
    };
    let out = hil_cli()
        .args(["sim", "--model", "vpp"])
        .stdout(full)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("standard output"));
}

#[test]
fn missing_key_is_named() {
    let text = DEFAULT_CONFIG_TOML.replace("mass_kg = 30.0", "");
    let msg = SimConfig::from_toml_str(&text, "test")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("mass_kg"), "{msg}");
}

fn hil_cli() -> Command {
    // Runs record to runs/ under the working directory: keep that out of the source tree.
    let mut c = Command::new(env!("CARGO_BIN_EXE_hil-cli"));
    c.current_dir(env!("CARGO_TARGET_TMPDIR"));
    c
}

#[test]
fn cli_refuses_bad_config_with_status_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(
        &cfg,
        with_value("leg", "touchdown_angle_deg", toml::Value::Float(95.0)),
    )
    .unwrap();
    let csv = dir.path().join("trace.csv");
    let json = dir.path().join("summary.json");
    let out = hil_cli()
        .args(["sim", "--config"])
        .arg(&cfg)
        .arg("--csv")
        .arg(&csv)
        .arg("--summary-json")
        .arg(&json)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("model.leg.touchdown_angle_deg") && err.contains("(0, 90)"),
        "{err}"
    );
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        left,
        vec![std::ffi::OsString::from("bad.toml")],
        "files left behind: {left:?}"
    );
}

#[test]
fn cli_missing_config_file_is_named_with_status_2() {
    let out = hil_cli()
        .args(["sim", "--config", "/nonexistent/x.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/x.toml"));
}

#[test]
fn cli_bad_arguments_exit_2() {
    for args in [
        &["sim", "--model", "robot"][..],
        &["sim", "--strides", "0"],
        &["sim", "--steps", "2", "--strides", "1"],
    ] {
        let out = hil_cli().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}

#[test]
fn cli_writes_complete_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("trace.csv");
    let json = dir.path().join("summary.json");
    let out = hil_cli()
        .args(["sim", "--model", "vpp", "--steps", "50"])
        .arg("--csv")
        .arg(&csv)
        .arg("--summary-json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(summary["fell"], false);
    assert_eq!(summary["steps"], 50);
    let events = summary["events"].as_array().unwrap();
    assert_eq!(
        events.iter().filter(|e| e["kind"] == "touch_down").count(),
        50
    );
    assert!(events
        .iter()
        .all(|e| e["leg"] == "left" || e["leg"] == "right"));
    for key in [
        "gait_cycle_s",
        "stance_right_pct",
        "stance_left_pct",
        "single_support_right_pct",
        "com_oscillation_m",
        "speed_start_mps",
        "speed_end_mps",
        "grf_right_y_peaks_bw",
        "grf_right_y_m_shape",
        "grf_right_x_min_n",
        "grf_right_x_max_n",
        "hip_torque_right_first_half_sign",
        "hip_torque_right_second_half_sign",
        "damper_energy_pct",
    ] {
        assert!(!summary["metrics"][key].is_null(), "metric {key} missing");
    }
    let trace = hil_run::trace::parse(&std::fs::read_to_string(&csv).unwrap()).unwrap();
    assert_eq!(trace.rows.len() as u64, summary["ticks"].as_u64().unwrap());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("50 steps") && stdout.contains("did not fall"),
        "{stdout}"
    );
}

/// The overrun strategy and the record buffer: a bad `--on-overrun` or `--record-buffer-s`,
/// and `[transfer.realtime]` out of range, get exit 2 naming the flag or key, before any
/// process starts.
#[test]
fn cli_refuses_a_bad_overrun_strategy_or_window_with_status_2() {
    for (args, named) in [
        (&["run", "--on-overrun", "ignore"][..], "--on-overrun"),
        (&["run", "--record-buffer-s", "0"], "--record-buffer-s"),
        (&["run", "--record-buffer-s", "NaN"], "--record-buffer-s"),
    ] {
        let out = hil_cli().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err}");
    }
    let base = run_default::run_default_toml();
    let dir = tempfile::tempdir().unwrap();
    for (section, named) in [
        (
            "window_control_ticks = 0",
            "transfer.realtime.window_control_ticks",
        ),
        (
            "window_control_ticks = 10\nmax_missed_control_ticks = 11",
            "transfer.realtime.max_missed_control_ticks",
        ),
        ("on_overrun = \"ignore\"", "on_overrun"),
    ] {
        let mut text = base.clone();
        text.push_str(&format!("\n[transfer.realtime]\n{section}\n"));
        let cfg = dir.path().join("rt.toml");
        std::fs::write(&cfg, text).unwrap();
        let out_file = dir.path().join("rt.mcap");
        let out = hil_cli()
            .args(["run", "--clock", "realtime", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(&out_file)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{section}: {err}");
        assert!(err.contains(named), "{section}: {err}");
        assert!(!out_file.exists(), "{section}: nothing recorded");
    }
}
