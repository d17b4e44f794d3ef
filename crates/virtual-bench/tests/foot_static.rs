//! Static checks of the foot and the force-torque sensor on the foot rig
//! (no platform in the load path): known press force, weight at rest,
//! force-deflection stiffness of every shipped foot (flat, heel only, toe
//! only), the torque of an offset mass (r x F), rig validation.

use virtual_bench::{BenchConfig, ConfigError, FootConfig, FootRig, RigMode, RigSupport};
use vpp_model::ParamError;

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
        let mut rig = FootRig::new(&ideal_bench(), &foot, RigMode::Displacement, 0.05).unwrap();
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
            )
            .unwrap();
            rig.set_press_force_n(press).unwrap();
            for _ in 0..5000 {
                rig.step();
            }
            // Mount weightless: the sensor carries the press force (foot pushes up).
            // Means over 500 ticks (0.1 s): the one-body rigid foot's stiff contact
            // rings tick to tick by about +-6 % around its mean.
            let n = 500;
            let (mut fz, mut gz) = (0.0, 0.0);
            for _ in 0..n {
                rig.step();
                fz += rig.reading().force_n[2] / n as f64;
                gz += rig.ground_contact().0.z / n as f64;
            }
            assert!(
                (fz - press).abs() < 0.01 * press,
                "{} at {press} N: sensor Fz {fz} N",
                foot.name
            );
            // Body at rest: the ground carries the press force plus the foot's m g.
            let expect = press + rig.load_mass_kg() * rig.gravity_mps2();
            assert!(
                (gz - expect).abs() < 0.01 * expect,
                "{} at {press} N: ground {gz} N vs {expect} N",
                foot.name
            );
            eprintln!(
                "{} press {press}: sensor {fz:.4} N ({:+.3} %), ground {gz:.4} N vs {expect:.4} N ({:+.3} %)",
                foot.name,
                100.0 * (fz / press - 1.0),
                100.0 * (gz / expect - 1.0)
            );
        }
    }
}

/// Quasi-static displacement-controlled load test: the mount moves down at
/// 10 mm/s from first contact; least-squares slope of sensor Fz against the
/// travel of the foot interface (keel) over the loaded part (20-100 % of the
/// test load). `support` selects the full plate or a strip under heel / toe.
///
/// The plate is frictionless, as the low-friction (roller) plates of foot
/// stiffness tests are: with stiction the spreading of heel and toe under load
/// adds a friction moment to the springs (a few percent, solver-dependent).
fn measured_stiffness(
    foot: &FootConfig,
    support: RigSupport,
    expect_n_per_m: f64,
    max_force_n: f64,
) -> f64 {
    let mut bench = ideal_bench();
    bench.ground.friction = 0.0;
    let mut rig =
        FootRig::with_support(&bench, foot, RigMode::Displacement, 0.0002, support).unwrap();
    let z0 = rig.mount_height_m();
    let k0 = rig.keel_height_m();
    // 10 mm/s; 0.05 mm/s for the rigid foot (enough points on its steep curve).
    let speed_mps = if foot.rigid_keel { 0.00005 } else { 0.01 };
    let travel_m = max_force_n / expect_n_per_m.min(1e6) + 0.0004;
    let ticks = (travel_m / speed_mps / 2e-4) as usize;
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for k in 1..=ticks {
        let z = z0 - speed_mps * 2e-4 * k as f64;
        rig.set_mount_height_m(z).unwrap();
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

/// Strip under heel or toe: 15 mm either side of the contact, so the other
/// contact and the midfoot (40 mm ahead of the axis) are off the strip.
const STRIP_HALF_LENGTH_M: f64 = 0.015;

#[test]
fn force_deflection_stiffness_matches_config_within_five_percent() {
    for foot in FootConfig::shipped() {
        let cases: [(&str, RigSupport, f64); 3] = match foot.springs() {
            Some(s) => [
                ("flat", RigSupport::Plate, foot.flat_stiffness_n_per_m()),
                (
                    "heel only",
                    RigSupport::UnderHeel {
                        half_length_m: STRIP_HALF_LENGTH_M,
                    },
                    s.heel_stiffness_n_per_m,
                ),
                (
                    "toe only",
                    RigSupport::UnderToe {
                        half_length_m: STRIP_HALF_LENGTH_M,
                    },
                    s.forefoot_stiffness_n_per_m,
                ),
            ],
            None => [
                ("flat", RigSupport::Plate, f64::INFINITY),
                (
                    "heel only",
                    RigSupport::UnderHeel {
                        half_length_m: STRIP_HALF_LENGTH_M,
                    },
                    f64::INFINITY,
                ),
                (
                    "toe only",
                    RigSupport::UnderToe {
                        half_length_m: STRIP_HALF_LENGTH_M,
                    },
                    f64::INFINITY,
                ),
            ],
        };
        for (what, support, expect) in cases {
            // Small-deflection stiffness: load up to 5 mm deflection (at most 400 N).
            let f_max = (expect * 0.005).min(400.0);
            let k = measured_stiffness(&foot, support, expect, f_max);
            if foot.rigid_keel {
                // Rigid: no springs; what yields is the sensor element and the
                // contact regularisation. Bound: 5e7 N/m, 1000x the stiffest shipped
                // spring (50 kN/m), in every load case (off-axis, toe only, the
                // sensor's 2e6 N m/rad over the 0.13 m lever is ~1.2e8 N/m).
                eprintln!("{} {what}: measured {k:.3e} N/m (rigid keel)", foot.name);
                assert!(k > 5e7, "{} {what}: rigid foot only {k} N/m", foot.name);
                continue;
            }
            eprintln!(
                "{} {what}: measured {k:.0} N/m, config {expect:.0} N/m, err {:.2} %",
                foot.name,
                100.0 * (k / expect - 1.0)
            );
            assert!(
                (k / expect - 1.0).abs() < 0.05,
                "{} {what}: measured {k} N/m vs config {expect} N/m",
                foot.name
            );
        }
    }
}

/// ARCHITECTURE's claim that the sensor wrench is exact, with its sign and
/// frame: a test weight clamped to the hanging foot at a known offset r (foot
/// frame F = sensor frame S, here parallel to the world) adds exactly its weight
/// F = (0, 0, -m g) (the foot pulls the platform down) and the torque r x F
/// about the sensor origin: Tx = -m g r_y, Ty = +m g r_x, Tz = 0.
#[test]
fn offset_mass_reads_r_cross_f_on_the_sensor() {
    // Tolerance: 0.01 % of the expected torque (measured: ~1e-6 relative, the
    // sensor element's urad tilt under the payload moment).
    const REL_TOL: f64 = 1e-4;
    let mass_kg = 2.0;
    for foot in FootConfig::shipped() {
        // Without and with the payload, both settled 0.4 s in the air.
        let settle = |payload: Option<[f64; 3]>| {
            let mut rig = FootRig::new(&ideal_bench(), &foot, RigMode::Displacement, 0.05).unwrap();
            if let Some(r) = payload {
                rig.add_payload(mass_kg, r).unwrap();
            }
            for _ in 0..2000 {
                rig.step();
            }
            (rig.true_wrench(), rig.gravity_mps2())
        };
        let (w0, g) = settle(None);
        for r in [
            [0.10, 0.0, -0.05],
            [0.0, 0.08, -0.05],
            [-0.06, -0.04, -0.12],
        ] {
            let (w, _) = settle(Some(r));
            let f = [0.0, 0.0, -mass_kg * g];
            // r x F
            let t_expect = [
                r[1] * f[2] - r[2] * f[1],
                r[2] * f[0] - r[0] * f[2],
                r[0] * f[1] - r[1] * f[0],
            ];
            let dt: Vec<f64> = (0..3).map(|i| w.torque_nm[i] - w0.torque_nm[i]).collect();
            let dfz = w.force_n[2] - w0.force_n[2];
            let scale = (r[0].hypot(r[1])) * mass_kg * g;
            eprintln!(
                "{} payload {mass_kg} kg at {r:?} m: dT = [{:.6}, {:.6}, {:.6}] N m, expect \
                 [{:.6}, {:.6}, {:.6}]; dFz {dfz:.6} N",
                foot.name, dt[0], dt[1], dt[2], t_expect[0], t_expect[1], t_expect[2]
            );
            assert!(
                (dfz - f[2]).abs() < REL_TOL * mass_kg * g,
                "{}: dFz {dfz} N vs {} N",
                foot.name,
                f[2]
            );
            for i in 0..3 {
                assert!(
                    (dt[i] - t_expect[i]).abs() < REL_TOL * scale,
                    "{}: payload at {r:?}: dT[{i}] = {} N m vs r x F = {} N m",
                    foot.name,
                    dt[i],
                    t_expect[i]
                );
            }
        }
    }
}

#[test]
fn rig_refuses_bad_settings_naming_the_key() {
    let foot = FootConfig::c_walk();
    let key_of = |e: ConfigError| match e {
        ConfigError::Invalid(
            ParamError::OutOfRange { key, .. } | ParamError::NotFinite { key, .. },
        )
        | ConfigError::Inconsistent { key, .. } => key,
        other => panic!("unexpected error {other}"),
    };
    let force = |d: f64| RigMode::Force {
        damping_n_s_per_m: d,
    };
    for d in [f64::NAN, 0.0, -5.0, f64::INFINITY] {
        let e = FootRig::new(&ideal_bench(), &foot, force(d), 0.001)
            .err()
            .expect("bad damping refused");
        assert_eq!(key_of(e), "rig.force.damping_n_s_per_m", "damping {d}");
    }
    let e = FootRig::new(&ideal_bench(), &foot, RigMode::Displacement, -0.01)
        .err()
        .unwrap();
    assert_eq!(key_of(e), "rig.clearance_m");
    let mut bench = ideal_bench();
    bench.physics.contact_natural_frequency_hz = f64::NAN;
    let e = FootRig::new(&bench, &foot, RigMode::Displacement, 0.01)
        .err()
        .unwrap();
    assert_eq!(key_of(e), "physics.contact_natural_frequency_hz");
    let mut bad_foot = foot.clone();
    bad_foot.heel_length_m = 2.0;
    let e = FootRig::new(&ideal_bench(), &bad_foot, RigMode::Displacement, 0.01)
        .err()
        .unwrap();
    assert_eq!(key_of(e), "heel_length_m");
    let e = FootRig::with_support(
        &ideal_bench(),
        &foot,
        RigMode::Displacement,
        0.01,
        RigSupport::UnderToe { half_length_m: 0.0 },
    )
    .err()
    .unwrap();
    assert_eq!(key_of(e), "rig.support.half_length_m");
    let mut rig = FootRig::new(&ideal_bench(), &foot, force(2000.0), 0.01).unwrap();
    let e = rig.add_payload(-1.0, [0.0; 3]).unwrap_err();
    assert_eq!(key_of(e), "payload.mass_kg");
}

/// A rig refuses the other mode's command with an error, and nothing changes.
#[test]
fn rig_refuses_the_other_modes_command() {
    let foot = FootConfig::c_walk();
    let mut rig = FootRig::new(&ideal_bench(), &foot, RigMode::Displacement, 0.05).unwrap();
    let e = rig.set_press_force_n(100.0).unwrap_err();
    assert_eq!(e.wanted, "force");
    assert!(e.to_string().contains("not force-driven"), "{e}");
    rig.set_mount_height_m(0.3).unwrap();
    let mut rig = FootRig::new(
        &ideal_bench(),
        &foot,
        RigMode::Force {
            damping_n_s_per_m: 2000.0,
        },
        0.05,
    )
    .unwrap();
    assert_eq!(
        rig.set_mount_height_m(0.1).unwrap_err().wanted,
        "displacement"
    );
    rig.set_press_force_n(100.0).unwrap();
}
