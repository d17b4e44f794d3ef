//! Leg controller against a simulated leg: moving mass, force limit, gravity and
//! an external (foot) load, hard end stops. The force command is held over each
//! 1 ms tick (zero-order hold) and the leg integrated with 20 sub-steps
//! (semi-implicit Euler).

#![allow(clippy::needless_range_loop)]

use stewart::{Geometry, LegCommand, LegController, LegMeasurement, LegSetpoint, StewartConfig};

const G_MPS2: f64 = 9.81;

struct SimLeg {
    mass_kg: f64,
    position_m: f64,
    velocity_mps: f64,
    min_m: f64,
    max_m: f64,
}

impl SimLeg {
    /// Advances one tick with leg force `force_n` and external load `load_n`
    /// (positive = pushing the leg in). Asserts the force limit.
    fn step(&mut self, force_n: f64, load_n: f64, dt: f64) {
        let sub = 20;
        let h = dt / sub as f64;
        for _ in 0..sub {
            let a = (force_n - load_n) / self.mass_kg - G_MPS2;
            self.velocity_mps += a * h;
            self.position_m += self.velocity_mps * h;
            if self.position_m < self.min_m {
                self.position_m = self.min_m;
                self.velocity_mps = self.velocity_mps.max(0.0);
            }
            if self.position_m > self.max_m {
                self.position_m = self.max_m;
                self.velocity_mps = self.velocity_mps.min(0.0);
            }
        }
    }
    fn measure(&self) -> LegMeasurement {
        LegMeasurement {
            position_m: self.position_m,
            velocity_mps: self.velocity_mps,
        }
    }
}

fn setup(cfg: &StewartConfig) -> (LegController, SimLeg, f64, f64) {
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let m = g.effective_leg_mass_kg();
    let c = LegController::new(&cfg.controller, &g.limits, m).unwrap();
    let l0 = g.leg_lengths_m(&g.neutral_pose())[0];
    let leg = SimLeg {
        mass_kg: m,
        position_m: l0,
        velocity_mps: 0.0,
        min_m: g.limits.stroke_min_length_m,
        max_m: g.limits.stroke_max_length_m,
    };
    (c, leg, l0, g.limits.max_force_n)
}

/// Runs `ticks` ticks towards a fixed set point (no feedforward), returns the
/// trajectory of positions and the commands.
fn run(
    c: &mut LegController,
    leg: &mut SimLeg,
    target_m: f64,
    load_n: impl Fn(usize) -> f64,
    ticks: usize,
) -> (Vec<f64>, Vec<LegCommand>) {
    let dt = c.sample_time_s();
    let mut xs = Vec::with_capacity(ticks);
    let mut cmds = Vec::with_capacity(ticks);
    for k in 0..ticks {
        let sp = LegSetpoint {
            position_m: target_m,
            ..Default::default()
        };
        let cmd = c.update(&sp, &leg.measure());
        assert!(
            cmd.force_n.abs() <= c.max_force_n(),
            "force limit exceeded: {}",
            cmd.force_n
        );
        leg.step(cmd.force_n, load_n(k), dt);
        xs.push(leg.position_m);
        cmds.push(cmd);
    }
    (xs, cmds)
}

/// Settle at the start position carrying gravity and `load_n` first.
fn settle(c: &mut LegController, leg: &mut SimLeg, load_n: f64) {
    let x0 = leg.position_m;
    run(c, leg, x0, |_| load_n, 3000);
    assert!((leg.position_m - x0).abs() < 1e-5);
}

/// Stated bound: a set-point step (small or large) overshoots by less than 2 %
/// of the step, and is within 1 % of the step after 0.5 s (small) / 1 s (large).
const OVERSHOOT_BOUND: f64 = 0.02;

#[test]
fn small_step_settles_with_bounded_overshoot() {
    let cfg = StewartConfig::default();
    let (mut c, mut leg, l0, _) = setup(&cfg);
    settle(&mut c, &mut leg, 300.0);
    let step = 0.002;
    let (xs, cmds) = run(&mut c, &mut leg, l0 + step, |_| 300.0, 1000);
    let peak = xs.iter().cloned().fold(f64::MIN, f64::max);
    let overshoot = (peak - (l0 + step)) / step;
    assert!(
        overshoot < OVERSHOOT_BOUND,
        "overshoot {:.2} %",
        overshoot * 100.0
    );
    assert!(xs
        .iter()
        .skip(500)
        .all(|x| (x - l0 - step).abs() < 0.01 * step));
    assert!(!cmds.iter().skip(50).any(|c| c.saturated));
    // and it does move: rise to 90 % within 0.2 s
    assert!(xs[200] - l0 > 0.9 * step, "too slow: {}", xs[200] - l0);
}

#[test]
fn large_step_is_speed_limited_and_settles() {
    let cfg = StewartConfig::default();
    let (mut c, mut leg, l0, _) = setup(&cfg);
    settle(&mut c, &mut leg, 300.0);
    let step = 0.12;
    let dt = c.sample_time_s();
    let mut prev = leg.position_m;
    let mut max_speed = 0.0f64;
    let (xs, _) = run(&mut c, &mut leg, l0 + step, |_| 300.0, 1500);
    for x in &xs {
        max_speed = max_speed.max((x - prev).abs() / dt);
        prev = *x;
    }
    let peak = xs.iter().cloned().fold(f64::MIN, f64::max);
    let overshoot = (peak - (l0 + step)) / step;
    assert!(
        overshoot < OVERSHOOT_BOUND,
        "overshoot {:.2} %",
        overshoot * 100.0
    );
    assert!(xs
        .iter()
        .skip(1000)
        .all(|x| (x - l0 - step).abs() < 0.01 * step));
    // the position loop limits the speed reference to max_speed_mps; the PI
    // velocity loop overshoots it by < 15 % (the QP limiter upstream is what
    // keeps commanded trajectories within the speed limit)
    assert!(
        max_speed < 1.15 * cfg.legs.max_speed_mps,
        "speed {max_speed}"
    );
    assert!(
        max_speed > 0.9 * cfg.legs.max_speed_mps,
        "speed {max_speed}"
    );
}

#[test]
fn force_limit_is_never_exceeded_and_saturates_under_overload() {
    let cfg = StewartConfig::default();
    let (mut c, mut leg, l0, f_max) = setup(&cfg);
    settle(&mut c, &mut leg, 0.0);
    // a load far above the force limit: the leg is pushed to its end stop, the
    // integrator builds up until the command reaches the limit, and it stays
    // exactly at the limit (never above; `run` asserts |F| <= F_max every tick)
    let (_, cmds) = run(&mut c, &mut leg, l0, |_| 2.0 * f_max, 3000);
    assert!(cmds
        .iter()
        .skip(1000)
        .all(|c| c.saturated && c.force_n == f_max));
}

#[test]
fn no_integral_windup_after_long_saturation() {
    let cfg = StewartConfig::default();
    let (mut c, mut leg, l0, f_max) = setup(&cfg);
    let stance_load_n = 3000.0;
    settle(&mut c, &mut leg, stance_load_n);
    let integral_before = c.integral_n();
    // 3 s of overload (GRF peak beyond the leg's capacity): the leg is pushed
    // to its end stop while the controller is saturated the whole time
    let (_, cmds) = run(&mut c, &mut leg, l0, |_| 1.5 * f_max, 3000);
    let saturated = cmds.iter().filter(|c| c.saturated).count();
    assert!(
        saturated > 2500,
        "saturated for only {saturated} of 3000 ticks"
    );
    assert_eq!(leg.position_m, leg.min_m);
    // the integrator did not run away (it would sit at the clamp, f_max)
    let drift = (c.integral_n() - integral_before).abs();
    assert!(drift < 0.1 * f_max, "integrator drifted by {drift} N");
    // back to the normal load: returns to the set point without overshoot
    // beyond the stated bound of the recovery stroke
    let stroke = l0 - leg.min_m;
    let (xs, _) = run(&mut c, &mut leg, l0, |_| stance_load_n, 2000);
    let peak = xs.iter().cloned().fold(f64::MIN, f64::max);
    assert!(
        (peak - l0) / stroke < OVERSHOOT_BOUND,
        "overshoot {} m",
        peak - l0
    );
    assert!((xs[1999] - l0).abs() < 1e-4);
}

#[test]
fn feedforward_tracks_a_ramp_better_than_feedback_alone() {
    let run_ramp = |kff: f64| {
        let mut cfg = StewartConfig::default();
        cfg.controller.velocity_feedforward_gain = kff;
        let (mut c, mut leg, l0, _) = setup(&cfg);
        settle(&mut c, &mut leg, 300.0);
        let dt = c.sample_time_s();
        let v = 0.3;
        let mut max_err = 0.0f64;
        for k in 0..300 {
            let t = k as f64 * dt;
            let sp = LegSetpoint {
                position_m: l0 + v * t,
                velocity_mps: v,
                acceleration_mps2: 0.0,
            };
            let cmd = c.update(&sp, &leg.measure());
            leg.step(cmd.force_n, 300.0, dt);
            if k > 100 {
                max_err = max_err.max((leg.position_m - (l0 + v * (t + dt))).abs());
            }
        }
        max_err
    };
    let with = run_ramp(1.0);
    let without = run_ramp(0.0);
    assert!(
        with < 0.2 * without,
        "with ff {with} m, without {without} m"
    );
}

#[test]
fn invalid_controller_config_names_the_key() {
    let mut cfg = StewartConfig::default();
    cfg.controller.velocity_bandwidth_hz = 500.0;
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let e = LegController::new(&cfg.controller, &g.limits, 5.0).unwrap_err();
    assert!(
        e.to_string().contains("controller.velocity_bandwidth_hz"),
        "{e}"
    );
    let mut cfg = StewartConfig::default();
    cfg.controller.sample_time_s = f64::NAN;
    let e = LegController::new(&cfg.controller, &g.limits, 5.0).unwrap_err();
    assert!(e.to_string().contains("controller.sample_time_s"), "{e}");
}
