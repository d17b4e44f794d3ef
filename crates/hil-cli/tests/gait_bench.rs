//! `hil-cli gait find --bench`: the finder on the HiL's own return map (the virtual bench in
//! the loop, `hil_run::gait_bench`). A short search on loosened settings lowers the residual
//! and reports the result; bad input (a missing run config, a config that does not walk one
//! HiL stride, the VPP model) exits 2 with a clear message.

use std::path::Path;
use std::process::Command;

use hil_run::gait::{config_toml, report_text, GaitMap};
use hil_run::gait_bench::{bench_settings, bench_stride, find_on_bench};
use hil_run::run_config::RunConfig;
use vpp_model::periodic::{FinderSettings, FreeParameter, Progress};

fn configs() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"))
}

fn run_walk() -> RunConfig {
    RunConfig::load(Some(&configs().join("run-walk.toml"))).unwrap()
}

fn held(key: &str, v: f64) -> FreeParameter {
    FreeParameter {
        key: key.into(),
        lo: v,
        hi: v,
    }
}

/// One evaluation is deterministic (bitwise) and its stride begins at the run's first left
/// midstance, not at the start.
#[test]
fn one_bench_stride_is_deterministic_and_past_the_lead_in() {
    let config = run_walk();
    let a = bench_stride(&config, &config.model, 2).unwrap();
    let b = bench_stride(&config, &config.model, 2).unwrap();
    assert_eq!(a, b);
    let from = a.from.expect("the HiL's map begins later in the run");
    assert_ne!(from.section, vpp_model::periodic::start_of(&config.model));
    // One HiL gait cycle (0.92 s on this config).
    let cycle_s = a.stride.ticks as f64 * config.model.integration.time_step_s;
    assert!((0.85..1.0).contains(&cycle_s), "{cycle_s}");
}

/// A short search on loosened settings (two iterations, pitch and pitch rate held, a looser
/// handover, two runs at once): the residual falls below the start's, the report and the
/// config say it was found on the HiL, with five eigenvalues.
#[test]
fn a_short_bench_search_lowers_the_residual_and_reports_it() {
    let config = run_walk();
    let z0 = vpp_model::periodic::start_of(&config.model);
    let free = [
        held("model.initial.pitch_rad", z0[3]),
        held("model.initial.pitch_rate_radps", z0[4]),
        FreeParameter {
            key: "model.initial.vx_mps".into(),
            lo: 0.8,
            hi: 1.2,
        },
    ];
    let settings = FinderSettings {
        max_iterations: 2,
        handover_residual: 0.05,
        ..bench_settings()
    };
    // The residual at the search's start: one evaluation there, without the stabiliser (the
    // search's own).
    let mut bare = config.model.clone();
    bare.stabiliser = vpp_model::StabiliserConfig::None;
    let s0 = bench_stride(&config, &bare, 2).unwrap();
    let scale = vpp_model::periodic::section_scale(&config.model);
    let from = s0.from.unwrap().section;
    let r0 = (0..5)
        .map(|i| ((s0.stride.section[i] - from[i]) / scale[i]).abs())
        .fold(0.0, f64::max);
    let mut residuals = Vec::new();
    let mut runs = 0;
    let fp = find_on_bench(
        &config,
        &free,
        &settings,
        2,
        2,
        |p| {
            if let Progress::Averaged { residual, .. } = p {
                residuals.push(*residual);
            }
        },
        |b| runs = b.runs,
    )
    .unwrap();
    eprintln!("start residual {r0:.3e}, then {residuals:?}; {runs} HiL runs");
    let last = *residuals.last().expect("at least one iteration");
    assert!(last < r0, "{last} against {r0}");
    assert!(fp.residual_scaled <= settings.handover_residual);
    assert!(!fp.tick_exact);
    assert_eq!(fp.eigenvalues.len(), 5);
    assert!(fp.spectral_radius.is_finite() && fp.spectral_radius > 0.0);
    // Every HiL run is counted: the search's, and its final check (which `strides` leaves
    // out, as the twin's finder does).
    assert_eq!(runs, fp.strides + 1);
    let map = GaitMap::Bench {
        foot: config.foot.name.clone(),
        strides: 2,
    };
    let text = report_text(&fp, 1.0, &map);
    assert!(
        text.contains("fixed point of the HiL's return map"),
        "{text}"
    );
    assert!(text.contains("the lead-in"), "{text}");
    assert!(
        text.contains("eigenvalues without the stabiliser"),
        "{text}"
    );
    let toml = config_toml(&config.model_config(), &fp, "run-walk.toml", &map);
    assert!(toml.contains("gait find --bench"), "{toml}");
    let back = hil_run::config::SimConfig::from_toml_str(&toml, "found").unwrap();
    assert_eq!(back.model, fp.config);
}

fn hil_cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(args)
        .output()
        .unwrap()
}

/// A missing run config, a foot that does not walk one HiL stride (the rigid foot stops on the
/// force limit at its first heel strike), and the VPP model: exit 2, saying why, no file.
#[test]
fn bad_input_to_bench_search_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gait.toml");
    let out_s = out.to_str().unwrap();
    let walk = configs().join("run-walk.toml");
    let walk = walk.to_str().unwrap();
    for (args, expect) in [
        (
            vec!["--config", "/nonexistent/run.toml"],
            "/nonexistent/run.toml",
        ),
        (
            vec!["--config", walk, "--foot", "rigid"],
            "the start state does not walk a stride: the HiL walked 0 of the 2 strides",
        ),
        (
            vec!["--config", walk, "--model", "vpp"],
            "gait find --bench: the HiL runs the amputee model",
        ),
    ] {
        let o = hil_cli(&[&["gait", "find", "--bench", "--out", out_s][..], &args[..]].concat());
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expect), "{args:?}: {stderr}");
        assert!(!out.exists());
    }
    // --foot without --bench is refused by the parser.
    let o = hil_cli(&["gait", "find", "--foot", "soft"]);
    assert_eq!(o.status.code(), Some(2));
}
