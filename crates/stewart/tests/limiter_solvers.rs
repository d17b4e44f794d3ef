//! The limiter's two QP solvers ([`QpSolver`]) give the same commands: two limiters, one
//! with clarabel alone (the solver of record) and one with the active-set step first, are
//! driven through the same 12 000 seeded random ticks (stance-like noise on a moving target,
//! far targets the legs cannot reach in one tick, speed and acceleration bounds switched as
//! the phase schedule does) and must pass on the same command every tick: the same pose,
//! leg lengths, speeds, accelerations, active limits and status
//! ([`stewart::LimiterOutput::same_command`]). The same is held over recorded HiL strides by
//! `hil-run`'s `tests/limiter_solvers.rs`.
//!
//! The test would be empty if the active-set step never answered: it also asserts that it
//! answered most of the QPs, and that there were thousands of them.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stewart::{Geometry, MotionBounds, Pose, QpSolver, StewartConfig, WorkspaceLimiter};

const DT: f64 = 1e-3;

/// One tick's input: the desired pose and the motion bounds in force.
struct Input {
    desired: Pose,
    motion: MotionBounds,
}

/// `n` ticks around `home`: a target moving on a slow loop (2 cm, 0.05 rad) with white
/// noise on top (the interface mass's response to the sensor noise; its size is drawn per
/// segment, 1e-6 to 1e-4 m), and now and then a far target held for 20-200 ticks; the motion
/// bounds change every 300-700 ticks between a fifth of the capability and all of it.
fn inputs(geometry: &Geometry, n: usize, seed: u64) -> Vec<Input> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let home = geometry.neutral_pose();
    let cap = geometry.limits;
    let mut out = Vec::with_capacity(n);
    let mut motion = MotionBounds {
        max_speed_mps: cap.max_speed_mps,
        max_accel_mps2: cap.max_accel_mps2,
    };
    let mut next_switch = 0;
    let mut noise_m = 1e-5;
    let mut far: Option<(Pose, usize)> = None;
    for k in 0..n {
        if k == next_switch {
            next_switch += rng.random_range(300..700);
            motion = MotionBounds {
                max_speed_mps: cap.max_speed_mps * rng.random_range(0.2..=1.0),
                max_accel_mps2: cap.max_accel_mps2 * rng.random_range(0.2..=1.0),
            };
            noise_m = 10f64.powf(rng.random_range(-6.0..-4.0));
        }
        if far.is_none() && rng.random_bool(0.002) {
            let a: [f64; 6] = std::array::from_fn(|_| rng.random_range(-0.2..0.2));
            let pose = Pose::new(
                home.translation_m + Vector3::new(a[0], a[1], a[2]),
                UnitQuaternion::from_euler_angles(a[3], a[4], a[5]),
            );
            far = Some((pose, rng.random_range(20..200)));
        }
        let desired = match far {
            Some((pose, left)) => {
                far = (left > 1).then_some((pose, left - 1));
                pose
            }
            None => {
                let t = k as f64 * DT;
                let w = 2.0 * std::f64::consts::PI * 0.7;
                let mut noise = || noise_m * (rng.random::<f64>() - 0.5) * 3.46;
                let p = Vector3::new(
                    0.02 * (w * t).sin() + noise(),
                    0.01 * (1.3 * w * t).cos() + noise(),
                    0.02 * (0.8 * w * t).sin() + noise(),
                );
                let r = UnitQuaternion::from_euler_angles(
                    0.02 * (w * t).cos() + 10.0 * noise(),
                    0.05 * (w * t).sin() + 10.0 * noise(),
                    10.0 * noise(),
                );
                Pose::new(home.translation_m + p, r)
            }
        };
        out.push(Input { desired, motion });
    }
    out
}

#[test]
fn active_set_first_gives_clarabel_s_commands() {
    let mut config = StewartConfig::default();
    let geometry = Geometry::new(&config.geometry, &config.legs).unwrap();
    let home = geometry.neutral_pose();
    config.limiter.qp_solver = QpSolver::Clarabel;
    let mut reference = WorkspaceLimiter::new(&geometry, &config.limiter, DT, &home).unwrap();
    config.limiter.qp_solver = QpSolver::ActiveSetFirst;
    let mut fast = WorkspaceLimiter::new(&geometry, &config.limiter, DT, &home).unwrap();
    let ticks = inputs(&geometry, 12_000, 20);
    let mut held = 0;
    for (k, input) in ticks.iter().enumerate() {
        reference.set_motion_bounds(input.motion).unwrap();
        fast.set_motion_bounds(input.motion).unwrap();
        let a = reference.limit(&input.desired);
        let b = fast.limit(&input.desired);
        assert!(
            a.same_command(&b),
            "tick {k}: clarabel and the active-set step differ\nclarabel: {a:?}\nactive set: {b:?}"
        );
        held += a.is_held() as usize;
    }
    let solves = fast.solve_count();
    let answered = solves - fast.clarabel_solve_count();
    eprintln!(
        "{} ticks, {} QP solves: the active-set step answered {answered} ({:.1} %), clarabel \
         {}; {held} held ticks",
        ticks.len(),
        solves,
        100.0 * answered as f64 / solves as f64,
        fast.clarabel_solve_count()
    );
    assert_eq!(solves, reference.solve_count(), "the same QPs were solved");
    assert!(solves > 5_000, "only {solves} QP solves in the test");
    assert!(
        answered * 2 > solves,
        "the active-set step answered only {answered} of {solves} QPs"
    );
}
