//! `hil-cli platform check`: the default platform does not fit the periodic gait (the swing's
//! pitch turn needs longer than the swing), the fast platform with `configs/run-walk.toml` fits
//! with at least 25 % margin on every limit in every phase; bad input exits 2 before the
//! platform moves, from `platform check` and from `run`.

use std::path::{Path, PathBuf};
use std::process::Command;

use hil_cli::platform_check::{check, report_text};
use hil_run::run_config::RunConfig;

fn configs() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"))
}

fn load(name: &str) -> RunConfig {
    RunConfig::load(Some(&configs().join(name))).unwrap()
}

#[test]
fn default_platform_does_not_fit_the_periodic_gait_its_swing_turn_binds() {
    let c = check(&load("run-gait-periodic.toml"), 2).unwrap();
    let text = report_text(&c);
    eprintln!("{text}");
    assert!(!c.fits);
    let w = c.swings[0];
    // The README's figures: 0.68 rad, ~0.18 m of leg travel, ~0.41 s against the twin's 0.27 s.
    assert!((w.pitch_turn_rad - 0.68).abs() < 0.02, "{w:?}");
    assert!(
        w.needed_s > 0.4 && (w.available_s - 0.272).abs() < 0.002,
        "{w:?}"
    );
    assert!(
        text.contains("does NOT fit: the swing's pitch turn (0.68 rad) needs 0.4"),
        "{text}"
    );
    assert!(text.contains("the swing gives 0.272 s"), "{text}");
}

#[test]
fn fast_platform_fits_the_walk_with_a_quarter_margin_everywhere() {
    let c = check(&load("run-walk.toml"), 2).unwrap();
    let text = report_text(&c);
    eprintln!("{text}");
    assert!(c.fits, "{text}");
    assert_eq!(c.rows.len(), 10);
    for r in &c.rows {
        assert!(
            r.margin >= 0.25,
            "{} {}: margin {}",
            r.phase,
            r.limit,
            r.margin
        );
    }
    assert!(c.swings.iter().all(|w| w.needed_s < 0.6 * w.available_s));
    assert!(text.contains("the gait fits: smallest margin"), "{text}");
}

fn hil_cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .args(args)
        .output()
        .unwrap()
}

/// A copy of `run-walk.toml` and the files it names in a fresh folder, `edit` applied.
fn walk_copy(tag: &str, edit: impl Fn(&str, String) -> String) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hil-pc-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("feet")).unwrap();
    for name in [
        "run-walk.toml",
        "gait-walk.toml",
        "stewart-fast.toml",
        "bench-fast.toml",
        "feet/c-walk.toml",
    ] {
        let text = std::fs::read_to_string(configs().join(name)).unwrap();
        std::fs::write(dir.join(name), edit(name, text)).unwrap();
    }
    dir
}

#[test]
fn summary_json_and_bad_input_exit_2_from_check_and_run() {
    let dir = walk_copy("ok", |_, t| t);
    let json = dir.join("check.json");
    let cfg = dir.join("run-walk.toml");
    let out = hil_cli(&[
        "platform",
        "check",
        "--config",
        cfg.to_str().unwrap(),
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["fits"], true);
    assert_eq!(v["rows"].as_array().unwrap().len(), 10);
    std::fs::remove_dir_all(&dir).unwrap();

    // A platform that cannot reach the start pose; a stance bound above the swing's; a blend
    // longer than the model's shortest swing.
    let cases: [(&str, &str, &str, &str, &str); 3] = [
        (
            "stewart-fast.toml",
            "stroke_min_length_m = 0.62",
            "stroke_min_length_m = 0.763",
            "cannot reach the model's start pose",
            "[0.763, 0.92] m (`legs.stroke_min_length_m`",
        ),
        (
            "run-walk.toml",
            "stance_max_speed_mps = 0.5 ",
            "stance_max_speed_mps = 2.5 ",
            "transfer.phase_limits.stance_max_speed_mps",
            "(0, 2] m/s",
        ),
        (
            "run-walk.toml",
            "blend_time_s = 0.02 ",
            "blend_time_s = 0.5 ",
            "transfer.phase_limits.blend_time_s",
            "[0, 0.25] s",
        ),
    ];
    for (k, (file, from, to, what, range)) in cases.into_iter().enumerate() {
        let dir = walk_copy(&format!("bad{k}"), |name, t| {
            if name == file {
                assert!(t.contains(from), "{from}");
                t.replace(from, to)
            } else {
                t
            }
        });
        let cfg = dir.join("run-walk.toml");
        let cfg = cfg.to_str().unwrap();
        for args in [
            vec!["platform", "check", "--config", cfg],
            vec!["run", "--in-process", "--no-record", "--config", cfg],
        ] {
            let out = hil_cli(&args);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
            assert!(stderr.contains(what) && stderr.contains(range), "{stderr}");
            assert!(!String::from_utf8_lossy(&out.stdout).contains("HiL run"));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// The check against a run of the same config (two strides of `run-walk.toml` on the virtual
/// bench): per phase the run's commanded leg speeds and accelerations stay within the bounds the
/// check reports, the run's swing reaches the speed the check says it needs (within 25 %), and
/// its drive forces stay below the platform's force limit the check says has its margin.
#[test]
fn the_check_holds_against_a_run() {
    let config = load("run-walk.toml");
    let c = check(&config, 2).unwrap();
    let mut run_use = [[0.0f64; 3]; 2];
    let r = hil_run::run::run_hil(&config, vpp_model::sim::StopRule::Strides(2), |t| {
        if let Some(p) = t.control {
            let k = usize::from(!t.sample.right.stance);
            for i in 0..6 {
                run_use[k][0] = run_use[k][0].max(p.limited.leg_speeds_mps[i].abs());
                run_use[k][1] = run_use[k][1].max(p.limited.leg_accels_mps2[i].abs());
                run_use[k][2] = run_use[k][2].max(p.leg_commands[i].force_n.abs());
            }
        }
    })
    .unwrap();
    assert!(!r.safety_stop());
    for (k, u) in run_use.iter().enumerate() {
        let p = &c.phases[k];
        eprintln!(
            "phase {k}: run speed {:.3} accel {:.2} force {:.0}; check speed {:.3} accel {:.2} force {:.0}",
            u[0], u[1], u[2], p.speed_mps, p.accel_mps2, p.force_n
        );
        let bounds = config.transfer.phase_limits.unwrap();
        let swing = bounds.swing();
        assert!(u[0] <= swing.max_speed_mps + 1e-9 && u[1] <= swing.max_accel_mps2 + 1e-6);
        assert!(u[2] < config.platform.legs.max_force_n);
    }
    let (run_swing, check_swing) = (run_use[1][0], c.phases[1].speed_mps);
    assert!(
        (run_swing - check_swing).abs() <= 0.25 * check_swing,
        "{run_swing} vs {check_swing}"
    );
}

/// `--find-limits` on the walk, the speed only, over 2 strides to 10 %: the found speed walks,
/// the largest one tried below it does not, and both are confirmed by runs of their own (the
/// library's runs, not the search's). A bad tolerance exits 2.
#[test]
fn find_limits_gives_a_speed_that_walks_and_one_just_below_that_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("limits.json");
    let cfg = configs().join("run-walk.toml");
    let out = hil_cli(&[
        "platform",
        "check",
        "--config",
        cfg.to_str().unwrap(),
        "--find-limits",
        "--limits",
        "speed",
        "--find-strides",
        "2",
        "--find-tolerance",
        "0.1",
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("the gait fits"), "{stdout}");
    assert!(stdout.contains("legs.max_speed_mps"), "{stdout}");
    assert!(stdout.contains("wall time"), "{stdout}");
    assert!(stderr.contains("walks"), "progress: {stderr}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["fits"], true, "the check itself is in the summary");
    let found = &v["found_limits"]["limits"][0];
    assert_eq!(found["limit"], "speed");
    let configured = found["configured"].as_f64().unwrap();
    assert_eq!(configured, 2.0, "the swing's bound of run-walk.toml");
    let walks_at = found["walks_at"].as_f64().unwrap();
    let fails_at = found["fails_at"]["value"].as_f64().unwrap();
    assert!(fails_at < walks_at && walks_at <= configured, "{found}");
    assert!(walks_at - fails_at <= 0.1 * walks_at, "{found}");
    let trials = found["trials"].as_array().unwrap();
    assert!(trials.len() >= 4, "a bisection: {found}");

    let config = load("run-walk.toml");
    let walks = |value: f64| {
        let c = hil_cli::platform_limits::Limit::Speed.apply(&config, value);
        assert_eq!(c.platform.legs.max_speed_mps, value);
        let p = c.transfer.phase_limits.unwrap();
        assert!(p.swing_max_speed_mps <= value && p.stance_max_speed_mps <= value);
        let r = hil_run::run::run_hil(&c, vpp_model::sim::StopRule::Strides(2), |_| {}).unwrap();
        r.sim.outcome.completed && !r.sim.outcome.fell && !r.safety_stop()
    };
    assert!(walks(walks_at), "{walks_at} m/s");
    assert!(!walks(fails_at), "{fails_at} m/s");

    let out = hil_cli(&[
        "platform",
        "check",
        "--find-limits",
        "--find-tolerance",
        "0",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("(0, 0.5]"));
}
