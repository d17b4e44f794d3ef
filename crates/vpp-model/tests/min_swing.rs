//! The minimum swing (`model.leg.min_swing_time_s`): a leg that took off may not touch down
//! again before that time. Without it, an intact leg whose spring is back at rest length while
//! its hip is already low enough for a touch-down (`y_h <= l_0 sin(alpha_0)`, the hip descending)
//! takes off and is planted again in the same tick (README, "How the paper's gaps are resolved",
//! item 4).

use vpp_model::sim::{run, RunOutcome, StopRule};
use vpp_model::{default_config, EventKind, GaitEvent, Leg, ModelConfig, ModelKind, Sample};

fn walk(c: &ModelConfig, kind: ModelKind, strides: u32) -> RunOutcome {
    run(c, kind, StopRule::Strides(strides), 2_000_000, |_, _| {}).unwrap()
}

/// The run and its samples (sample `i` is the state at tick `i`).
fn walk_with_samples(c: &ModelConfig, kind: ModelKind, strides: u32) -> (RunOutcome, Vec<Sample>) {
    let mut samples = Vec::new();
    let out = run(c, kind, StopRule::Strides(strides), 2_000_000, |s, _| {
        samples.push(*s)
    })
    .unwrap();
    (out, samples)
}

/// Each take-off paired with the next touch-down of the same leg.
fn swings(events: &[GaitEvent]) -> Vec<(GaitEvent, GaitEvent)> {
    events
        .iter()
        .enumerate()
        .filter(|(_, e)| e.kind == EventKind::TakeOff)
        .filter_map(|(i, off)| {
            events[i + 1..]
                .iter()
                .find(|e| e.leg == off.leg && e.kind == EventKind::TouchDown)
                .map(|on| (*off, *on))
        })
        .collect()
}

/// The VPP model (Table 1's values; the default differs from them only in the residual leg)
/// started at 0.6 m/s instead of 0.98 m/s.
fn slow_vpp(min_swing_time_s: f64) -> ModelConfig {
    let mut c = default_config();
    c.initial.vx_mps = 0.6;
    c.leg.min_swing_time_s = min_swing_time_s;
    c
}

/// The amputee twin with a steeper angle of attack and no CoP shift: it walks 20 strides.
fn steep_amputee(min_swing_time_s: f64) -> ModelConfig {
    let mut c = default_config();
    c.leg.touchdown_angle_deg = 80.0;
    c.cop_shift.in_amputee_model = false;
    c.leg.min_swing_time_s = min_swing_time_s;
    c
}

/// With no minimum swing, a leg takes off and touches down again within one tick: the slow VPP
/// model and the steep amputee twin both do it (with the minimum they never do: the next test).
#[test]
fn without_a_minimum_swing_a_leg_takes_off_and_touches_down_in_one_tick() {
    for (name, kind, config) in [
        (
            "slow VPP",
            ModelKind::Vpp,
            slow_vpp as fn(f64) -> ModelConfig,
        ),
        ("steep amputee", ModelKind::Amputee, steep_amputee),
    ] {
        let no_minimum = config(0.0);
        let (out, samples) = walk_with_samples(&no_minimum, kind, 20);
        let instant: Vec<_> = swings(&out.events)
            .into_iter()
            .filter(|(off, on)| on.tick == off.tick)
            .collect();
        let (off, _) = *instant
            .first()
            .unwrap_or_else(|| panic!("{name}: no take-off and touch-down in the same tick"));
        eprintln!(
            "{name}, no minimum swing: {} swings of zero ticks, the first: {:?} leg at tick {}",
            instant.len(),
            off.leg,
            off.tick
        );
        // Why: at that tick the spring was back at rest length (take-off) and the hip was low
        // enough and descending (touch-down), so the leg was planted again ahead of the hip, at
        // rest length; a tick before it stood on its old foot point, behind the hip.
        for (off, _) in &instant {
            let leg_of = |s: &Sample| match off.leg {
                Leg::Left => s.left,
                Leg::Right => s.right,
            };
            let (before, at) = (&samples[off.tick as usize - 1], &samples[off.tick as usize]);
            let l0 = no_minimum.leg.rest_length_m;
            let a0 = no_minimum.leg.touchdown_angle_deg.to_radians();
            assert!(leg_of(before).stance && leg_of(at).stance);
            assert!(leg_of(before).foot_point_x_m < before.hip_m[0]);
            assert!(leg_of(at).foot_point_x_m > at.hip_m[0]);
            assert!(at.hip_m[1] <= l0 * a0.sin());
            // Hip velocity (Appendix A): d/dt (y - r_h cos(phi)).
            let r_h = no_minimum.body.hip_distance_m;
            assert!(at.com_velocity_mps[1] + r_h * at.pitch_rad.sin() * at.pitch_rate_radps < 0.0);
            assert!((leg_of(at).length_m - l0).abs() < 1e-12);
        }
    }
}

/// With the default 0.05 s, no touch-down follows a take-off of the same leg within 0.05 s over
/// 20 strides of both models (the default amputee twin tips over in its third stride, so the
/// steep amputee twin walks the 20 strides), and the rule binds: some swing lasts exactly the
/// minimum.
#[test]
fn no_touch_down_within_the_minimum_swing_over_twenty_strides() {
    let default = default_config();
    assert_eq!(default.leg.min_swing_time_s, 0.05);
    let min_ticks = (0.05 / default.integration.time_step_s).round() as u64;
    let mut binding = 0;
    for (name, kind, config, must_complete) in [
        ("default VPP", ModelKind::Vpp, default.clone(), true),
        (
            "default amputee",
            ModelKind::Amputee,
            default.clone(),
            false,
        ),
        ("slow VPP", ModelKind::Vpp, slow_vpp(0.05), false),
        (
            "steep amputee",
            ModelKind::Amputee,
            steep_amputee(0.05),
            true,
        ),
    ] {
        let out = walk(&config, kind, 20);
        assert!(
            out.completed || !must_complete,
            "{name}: {} strides",
            out.gait_cycles.len()
        );
        let swings = swings(&out.events);
        assert!(swings.len() >= 4, "{name}: only {} swings", swings.len());
        for (off, on) in &swings {
            assert!(
                on.tick - off.tick >= min_ticks,
                "{name}: {:?} leg took off at tick {} and touched down at {}",
                off.leg,
                off.tick,
                on.tick
            );
        }
        binding += swings
            .iter()
            .filter(|(off, on)| on.tick - off.tick == min_ticks)
            .count();
        eprintln!(
            "{name}: {} strides, {} swings, the shortest {} ticks",
            out.gait_cycles.len(),
            swings.len(),
            swings.iter().map(|(a, b)| b.tick - a.tick).min().unwrap()
        );
    }
    assert!(binding > 0, "the minimum swing never bound");
}
