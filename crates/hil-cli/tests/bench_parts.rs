//! `hil-cli bench`: the stride's time part by part with both fidelities of the bench and the
//! limiter's QP solver as configured and clarabel alone, side by side in one run. What is checked is the bookkeeping (the same stride, the parts adding up,
//! the ratios as defined); the speeds themselves are figures, not assertions.

use std::process::Command;

#[test]
fn bench_gives_each_part_per_tick_for_both_fidelities_and_the_ratios_from_them() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let out = Command::new(env!("CARGO_BIN_EXE_hil-cli"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(["bench", "--summary-json"])
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let b: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(b["configured"], "lean");
    let runs = b["runs"].as_array().unwrap();
    let fidelities: Vec<&str> = runs
        .iter()
        .map(|r| r["fidelity"].as_str().unwrap())
        .collect();
    assert_eq!(fidelities, ["full", "full", "lean", "lean"]);
    assert_eq!(b["configured_qp_solver"], "active_set_first");
    let solvers: Vec<&str> = runs
        .iter()
        .map(|r| r["qp_solver"].as_str().unwrap())
        .collect();
    assert_eq!(
        solvers,
        [
            "active_set_first",
            "clarabel",
            "active_set_first",
            "clarabel"
        ]
    );
    // The same stride both ways (it ends at the gait event, which lean's physics may move by
    // a tick or so: the figures are per tick).
    let ticks: Vec<i64> = runs.iter().map(|r| r["ticks"].as_i64().unwrap()).collect();
    // With either solver the stride is the same, tick for tick (the commands are the same).
    assert!(
        ticks[0] > 1000 && (ticks[0] - ticks[2]).abs() <= 10,
        "{ticks:?}"
    );
    assert_eq!((ticks[0], ticks[2]), (ticks[1], ticks[3]), "{ticks:?}");
    for r in runs {
        let t = &r["times"];
        let s = |k: &str| t[k].as_f64().unwrap();
        let (model, control, bench, total) =
            (s("model_s"), s("control_s"), s("bench_s"), s("total_s"));
        assert!(model > 0.0 && control > 0.0 && bench > 0.0, "{t}");
        let rest = total - model - control - bench;
        assert!(rest >= 0.0, "the parts are inside the loop's time: {t}");
        let ratio = r["control_and_rest_over_bench"].as_f64().unwrap();
        assert!(
            (ratio - (control + rest) / bench).abs() <= 1e-12 * ratio.abs(),
            "{r}"
        );
        let rtf = r["real_time_factor"].as_f64().unwrap();
        let simulated = r["simulated_s"].as_f64().unwrap();
        assert!((rtf - simulated / total).abs() <= 1e-12 * rtf, "{r}");
    }
    for row in [
        "model (vpp-model step)",
        "control (QP limiter, IK, leg loops)",
        "bench (rapier tick)",
        "rest (frames, adaptation, supervisor)",
        "QP solver",
        "real-time factor (goal >= 10)",
        "(control + rest) / bench (goal <= 0.5)",
    ] {
        assert!(stdout.contains(row), "{row} missing:\n{stdout}");
    }
}
