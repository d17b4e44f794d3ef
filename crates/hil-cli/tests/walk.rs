//! The HiL that walks on: `configs/run-walk.toml` (the periodic gait on the fast platform,
//! `configs/stewart-fast.toml`, with the legs' bounds by phase) walks ten HiL strides with the
//! C-Walk-like foot and with the soft foot; the rigid foot stops safely. The phase schedule:
//! stance bounds in the model's prosthetic stance, swing bounds in its swing, the blend between;
//! the swing's bounds in stance put the sensor noise on the foot (README, "A platform that can
//! walk").

use std::path::Path;

use hil_run::run::{run_hil, RunReport};
use hil_run::run_config::{foot_from_arg, RunConfig};
use stewart::MotionBounds;
use transfer::{StopReason, SupervisorState};
use vpp_model::sim::StopRule;

fn configs() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"))
}

fn run_walk() -> RunConfig {
    RunConfig::load(Some(&configs().join("run-walk.toml"))).unwrap()
}

/// Mean and sample standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

fn assert_walked(r: &RunReport, strides: usize) {
    assert!(
        matches!(r.hil.supervisor, SupervisorState::Safe { reason: None, .. }),
        "{:?}",
        r.hil.supervisor
    );
    assert!(r.sim.outcome.completed && !r.sim.outcome.fell);
    assert_eq!(r.sim.outcome.gait_cycles.len(), strides);
    assert_eq!(r.per_stride.len(), strides);
}

/// One control tick of the schedule: the model's prosthetic stance and the bounds in force.
#[derive(Debug, Clone, Copy)]
struct Scheduled {
    stance: bool,
    motion: MotionBounds,
}

/// Ten HiL strides with the C-Walk-like foot, no fall, no safety stop (the sensor noise on: the
/// force limit does not trip in stance); after the first two strides close to periodic. Every
/// control tick's bounds are the stance's in stance, the swing's in swing, and between the two
/// only within the blend after a touch-down or take-off.
#[test]
fn run_walk_walks_ten_strides_close_to_periodic_with_bounds_by_phase() {
    let config = run_walk();
    let phase = config.transfer.phase_limits.unwrap();
    let mut ticks = Vec::new();
    let r = run_hil(&config, StopRule::Strides(10), |t| {
        if let Some(c) = t.control {
            ticks.push(Scheduled {
                stance: t.sample.right.stance,
                motion: c.motion,
            });
        }
    })
    .unwrap();
    assert_walked(&r, 10);
    assert!(config.bench.sensor.noise_force_std_n > 0.0);
    assert!(
        r.hil.max_interface_force_n < 0.75 * config.transfer.safety.max_force_bw * r.body_weight_n,
        "{}",
        r.hil.max_interface_force_n
    );

    // Close to periodic after the first two strides.
    let rest = &r.per_stride[2..];
    let (gc, gc_sd) = mean_sd(&rest.iter().map(|m| m.gait_cycle_s).collect::<Vec<_>>());
    let peaks: Vec<f64> = rest.iter().map(|m| m.grf_right_y_peaks_bw[0]).collect();
    let (peak, peak_sd) = mean_sd(&peaks);
    let pitch = rest
        .iter()
        .map(|m| m.trunk_pitch_change_rad.abs())
        .fold(0.0, f64::max);
    eprintln!(
        "gait cycle {gc:.4} +- {gc_sd:.5} s, GRF_y peak {peak:.1} +- {peak_sd:.2} % BW, \
         largest trunk pitch change {pitch:.4} rad per stride"
    );
    assert!(gc_sd < 0.01 * gc, "{gc_sd} of {gc}");
    assert!(rest.iter().all(|m| m.grf_right_y_peaks_bw.len() == 1));
    assert!(peak_sd < 3.0, "{peak_sd}");
    assert!(pitch < 0.01, "{pitch}");

    // The schedule, control tick by control tick (1 ms): at most one tick of slack for the
    // phase change itself, then the blend of blend_time_s.
    let (stance, swing) = (phase.stance(), phase.swing());
    let blend_ticks = (phase.blend_time_s / 1e-3).round() as usize + 1;
    let between = |b: &MotionBounds| {
        (stance.max_speed_mps..=swing.max_speed_mps).contains(&b.max_speed_mps)
            && (stance.max_accel_mps2..=swing.max_accel_mps2).contains(&b.max_accel_mps2)
    };
    let (mut since, mut blended, mut settled) = (usize::MAX, 0, [0usize; 2]);
    for (k, s) in ticks.iter().enumerate() {
        if k > 0 && s.stance != ticks[k - 1].stance {
            since = 0;
        }
        since = since.saturating_add(1);
        assert!(between(&s.motion), "tick {k}: {:?}", s.motion);
        if since > blend_ticks {
            let want = if s.stance { stance } else { swing };
            assert_eq!(s.motion, want, "control tick {k}, {since} after the change");
            settled[usize::from(s.stance)] += 1;
        } else if s.motion != stance && s.motion != swing {
            blended += 1;
        }
    }
    eprintln!(
        "{} control ticks at the swing's bounds, {} at the stance's, {blended} in a blend",
        settled[0], settled[1]
    );
    // Both phases and blends seen: ten strides have twenty phase changes.
    assert!(settled[0] > 1000 && settled[1] > 5000, "{settled:?}");
    assert!(blended >= 20 * (blend_ticks - 3), "{blended}");
}

/// The soft foot walks ten strides too; the rigid one stops safely at its first heel strike
/// (the interface force limit: the platform's 30 kg meet the ground with no compliance but the
/// contact's) and parks.
#[test]
fn soft_walks_ten_strides_rigid_stops_safely() {
    let mut config = run_walk();
    config.foot = foot_from_arg("soft").unwrap();
    let r = run_hil(&config, StopRule::Strides(10), |_| {}).unwrap();
    assert_walked(&r, 10);
    config.foot = foot_from_arg("rigid").unwrap();
    let r = run_hil(&config, StopRule::Strides(10), |_| {}).unwrap();
    assert!(
        matches!(
            r.hil.supervisor,
            SupervisorState::Safe {
                reason: Some(StopReason::ForceLimit { .. }),
                ..
            }
        ),
        "{:?}",
        r.hil.supervisor
    );
    assert!(r.sim.outcome.gait_cycles.is_empty());
}

/// Why the bounds by phase: the same run with the swing's bounds in stance too (the platform
/// allowed to follow the interface mass's response to the sensor noise) feeds the noise into the
/// foot: every stride's GRF_y has dozens of local peaks instead of the one hump it has with the
/// stance bounds (the first test).
#[test]
fn swing_bounds_in_stance_put_the_sensor_noise_on_the_foot() {
    let mut config = run_walk();
    let p = config.transfer.phase_limits.as_mut().unwrap();
    p.stance_max_speed_mps = p.swing_max_speed_mps;
    p.stance_max_accel_mps2 = p.swing_max_accel_mps2;
    let r = run_hil(&config, StopRule::Strides(4), |_| {}).unwrap();
    let peaks: Vec<usize> = r
        .per_stride
        .iter()
        .map(|m| m.grf_right_y_peaks_bw.len())
        .collect();
    eprintln!(
        "{:?}; GRF_y local peaks per stride {peaks:?}",
        r.hil.supervisor
    );
    assert!(!peaks.is_empty());
    assert!(peaks.iter().all(|&n| n > 10), "{peaks:?}");
}

/// Bad phase limits are refused before the platform moves, naming the key, the value and the
/// valid range: a swing bound beyond the platform, a stance bound above the swing's, a blend
/// longer than the model's shortest swing; `run` exits 2 and so the platform never moves.
#[test]
fn bad_phase_limits_exit_2_naming_the_key() {
    let text = std::fs::read_to_string(configs().join("run-walk.toml")).unwrap();
    let cases = [
        (
            "swing_max_speed_mps = 2.0 ",
            "swing_max_speed_mps = 3.5 ",
            "transfer.phase_limits.swing_max_speed_mps",
            "(0, 3] m/s",
        ),
        (
            "stance_max_accel_mps2 = 10.0 ",
            "stance_max_accel_mps2 = 45.0 ",
            "transfer.phase_limits.stance_max_accel_mps2",
            "(0, 40] m/s^2",
        ),
        (
            "blend_time_s = 0.02 ",
            "blend_time_s = 0.3 ",
            "transfer.phase_limits.blend_time_s",
            "[0, 0.25] s",
        ),
    ];
    let dir = std::env::temp_dir().join(format!("hil-walk-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in [
        "gait-walk.toml",
        "stewart-fast.toml",
        "bench-fast.toml",
        "feet/c-walk.toml",
    ] {
        let to = dir.join(name);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(configs().join(name), to).unwrap();
    }
    for (from, to, key, range) in cases {
        assert!(text.contains(from), "{from}");
        let bad = text.replace(from, to);
        let e = RunConfig::from_toml_str(&bad, "run-walk.toml", Some(configs()))
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && e.contains(range), "{e}");
        let path = dir.join("bad.toml");
        std::fs::write(&path, &bad).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_hil-cli"))
            .args(["run", "--in-process", "--no-record", "--config"])
            .arg(&path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(key) && stderr.contains(range), "{stderr}");
        assert!(!String::from_utf8_lossy(&out.stdout).contains("HiL run"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
