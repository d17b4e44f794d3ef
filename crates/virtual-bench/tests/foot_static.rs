//! Static checks of the foot and the force-torque sensor on the foot rig
//! (no platform in the load path): known press force, weight at rest,
//! force-deflection stiffness of every shipped foot.

use virtual_bench::{BenchConfig, FootConfig, FootRig, RigMode};

fn ideal_bench() -> BenchConfig {
    let mut b = BenchConfig::default_config();
    b.sensor = b.sensor.ideal();
    b
}

/// Mean of the sensor's Fz over `n` ticks.
fn mean_fz(rig: &mut FootRig, n: usize) -> f64 {
    let mut s = 0.0;
    for _ in 0..n {
        rig.step();
        s += rig.reading().force_n[2];
    }
    s / n as f64
}

#[test]
fn foot_hanging_in_air_reads_its_weight() {
    for foot in FootConfig::shipped() {
        let mut rig = FootRig::new(&ideal_bench(), &foot, RigMode::Displacement, 0.05);
        for _ in 0..2000 {
            rig.step();
        }
        let fz = mean_fz(&mut rig, 500);
        let w = rig.load_mass_kg() * rig.gravity_mps2();
        // The foot pulls the mount down: Fz = -m g.
        assert!(
            (fz + w).abs() < 0.01 * w,
            "{}: Fz {fz} N, weight {w} N",
            foot.name
        );
        let (g, _) = rig.ground_contact();
        assert_eq!(g.z, 0.0, "no ground contact in the air");
    }
}

#[test]
fn pressed_foot_reads_the_press_force_within_one_percent_and_ground_carries_all() {
    for foot in FootConfig::shipped() {
        for press in [100.0, 300.0, 800.0] {
            let mut rig = FootRig::new(
                &ideal_bench(),
                &foot,
                RigMode::Force {
                    damping_n_s_per_m: 2000.0,
                },
                0.001,
            );
            rig.set_press_force_n(press);
            for _ in 0..5000 {
                rig.step();
            }
            // Mount weightless: the sensor carries the press force (foot pushes up).
            let fz = mean_fz(&mut rig, 500);
            assert!(
                (fz - press).abs() < 0.01 * press,
                "{} at {press} N: sensor Fz {fz} N",
                foot.name
            );
            // Body at rest: the ground carries the press force plus the foot's m g.
            let (g, _) = rig.ground_contact();
            let expect = press + rig.load_mass_kg() * rig.gravity_mps2();
            assert!(
                (g.z - expect).abs() < 0.01 * expect,
                "{} at {press} N: ground {} N vs {expect} N",
                foot.name,
                g.z
            );
            eprintln!(
                "{} press {press}: sensor {fz:.4} ground {:.4} expect {expect:.4}",
                foot.name, g.z
            );
        }
    }
}

/// Quasi-static displacement-controlled load test: the mount moves down at
/// 10 mm/s from first contact; least-squares slope of sensor Fz against the
/// travel of the foot interface (keel) over the loaded part (20-100 % of the
/// test load).
///
/// The plate is frictionless, as the low-friction (roller) plates of foot
/// stiffness tests are: with stiction the spreading of heel and toe under load
/// adds a friction moment to the springs (a few percent, solver-dependent).
fn measured_stiffness(foot: &FootConfig, max_force_n: f64) -> f64 {
    let mut bench = ideal_bench();
    bench.ground.friction = 0.0;
    let mut rig = FootRig::new(&bench, foot, RigMode::Displacement, 0.0002);
    let z0 = rig.mount_height_m();
    let k0 = rig.keel_height_m();
    // 10 mm/s; 0.5 mm/s for the rigid foot (enough points on its steep curve).
    let speed = if foot.rigid_keel { 0.0005 } else { 0.01 }; // m/s
    let travel = max_force_n / foot.flat_stiffness_n_per_m().min(1e6) + 0.0006;
    let ticks = (travel / speed / 2e-4) as usize;
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for k in 1..=ticks {
        let z = z0 - speed * 2e-4 * k as f64;
        rig.set_mount_height_m(z);
        rig.step();
        let f = rig.reading().force_n[2];
        if f > 0.2 * max_force_n && f < max_force_n {
            xs.push(k0 - rig.keel_height_m());
            ys.push(f);
        }
    }
    assert!(xs.len() > 20, "{}: only {} points", foot.name, xs.len());
    let n = xs.len() as f64;
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

#[test]
fn force_deflection_stiffness_matches_config_within_five_percent() {
    for foot in FootConfig::shipped() {
        // Small-deflection stiffness: load up to 5 mm deflection (at most 400 N).
        let f_max = (foot.flat_stiffness_n_per_m() * 0.005).min(400.0);
        let k = measured_stiffness(&foot, f_max);
        if foot.rigid_keel {
            // Rigid: only the contact and the sensor deflect.
            eprintln!("{}: measured {k:.0} N/m (rigid keel)", foot.name);
            assert!(k > 1e6, "{}: rigid foot only {k} N/m", foot.name);
            continue;
        }
        let expect = foot.flat_stiffness_n_per_m();
        eprintln!(
            "{}: measured {k:.0} N/m, config {expect:.0} N/m, err {:.2} %",
            foot.name,
            100.0 * (k / expect - 1.0)
        );
        assert!(
            (k / expect - 1.0).abs() < 0.05,
            "{}: measured {k} N/m vs config {expect} N/m",
            foot.name
        );
    }
}
