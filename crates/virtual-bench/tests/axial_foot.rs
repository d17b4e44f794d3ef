//! The axial foot (`configs/feet/twin-axial.toml`) is the numerical twin's analytic foot on
//! the bench: pressed at a tilted pylon, the force along the pylon is `k` times the compression
//! along the axis (`vpp_model::AnalyticFoot`'s law, recomputed here from the rig's pose, not
//! read from the foot), and the frictionless sole takes only a vertical ground force.

use virtual_bench::{BenchConfig, ConfigError, FootConfig, FootRig, RigMode};

fn ideal_bench() -> BenchConfig {
    let mut b = BenchConfig::default_config();
    b.sensor = b.sensor.ideal();
    b
}

/// Moves the rig's mount to (`z_m`, `pitch_rad`) from where it is over `ticks` (cosine blend),
/// then holds it for `hold` ticks; returns the mean true wrench (sensor frame) of the hold's
/// last half and the sole's mean penetration into the ground then, m.
fn press(
    rig: &mut FootRig,
    from: (f64, f64),
    to: (f64, f64),
    ticks: u32,
    hold: u32,
) -> ([f64; 6], f64) {
    for i in 1..=ticks {
        let w = 0.5 * (1.0 - (std::f64::consts::PI * i as f64 / ticks as f64).cos());
        let z = from.0 + w * (to.0 - from.0);
        let p = from.1 + w * (to.1 - from.1);
        rig.set_mount_pose(z, p).unwrap();
        rig.step();
    }
    let mut sum = [0.0; 6];
    let mut depth_m = 0.0;
    for i in 0..hold {
        rig.set_mount_pose(to.0, to.1).unwrap();
        rig.step();
        if i >= hold / 2 {
            let w = rig.true_wrench().to_array();
            for k in 0..6 {
                sum[k] += w[k] / (hold - hold / 2) as f64;
            }
            depth_m += rig.ground_contact().1 / (hold - hold / 2) as f64;
        }
    }
    (sum, depth_m)
}

#[test]
fn pressed_at_a_tilt_the_axial_foot_pushes_k_times_its_axial_compression_along_the_pylon() {
    let foot = FootConfig::twin_axial();
    let axial = foot.axial.expect("an axial foot");
    let (k, h, r) = (
        axial.stiffness_n_per_m,
        foot.height_m,
        foot.contact_radius_m,
    );
    let g = ideal_bench().physics.gravity_mps2;
    for pitch in [0.0, 0.2, -0.26, 0.4] {
        let (s, c) = (f64::sin(pitch), f64::cos(pitch));
        let start = (foot.height_m + 0.02, 0.0);
        let mut rig = FootRig::new(&ideal_bench(), &foot, RigMode::Displacement, 0.02).unwrap();
        // In the air at the pitch: the weight below the sensor, to take off the loaded reading.
        let air_z = h * c + 0.01;
        let (air, _) = press(&mut rig, start, (air_z, pitch), 500, 500);
        for compression_m in [0.001, 0.004] {
            // The ball's lowest point on the ground: its centre r above it, h - r - delta
            // along the axis below the interface point.
            let z = (h - r - compression_m) * c + r;
            let (w, depth_m) = press(&mut rig, (air_z, pitch), (z, pitch), 1000, 1000);
            // The sensor frame turns with the pylon: z_S along it, x_S across it.
            let along_n = w[2] - air[2];
            // The spring's compression: what the pose asks less what the ground yields (rapier's
            // contact is compliant: the sole sinks in by `depth`, vertically). The sole's
            // weight, carried by the spring in the air, is on the ground now.
            let spring_m = compression_m - depth_m / c;
            let expected_n = k * spring_m + axial.sole_mass_kg * g * c;
            // The ground force in world axes: x_W = c x_S + s z_S (rotation about y).
            let fx_w = c * (w[0] - air[0]) + s * (w[2] - air[2]);
            let fz_w = -s * (w[0] - air[0]) + c * (w[2] - air[2]);
            eprintln!(
                "pitch {pitch:+.2} rad, compression {:.1} mm (sole {:.1} um into the ground): \
                 along the pylon {along_n:.2} N (k c {expected_n:.2} N), ground force world x \
                 {fx_w:.3} N, z {fz_w:.2} N",
                compression_m * 1e3,
                depth_m * 1e6
            );
            assert!(
                (along_n - expected_n).abs() <= 0.002 * expected_n,
                "pitch {pitch}: {along_n} N along the pylon, the analytic foot's {expected_n} N"
            );
            assert!(
                fx_w.abs() <= 0.005 * fz_w.abs(),
                "pitch {pitch}: the frictionless sole took a horizontal force {fx_w} N of {fz_w} N"
            );
        }
    }
}

#[test]
fn an_axial_foot_refuses_heel_springs_and_a_rigid_keel_and_needs_its_end_stop() {
    let key_of = |e: ConfigError| match e {
        ConfigError::Inconsistent { key, .. } => key,
        other => panic!("{other}"),
    };
    let mut f = FootConfig::twin_axial();
    f.heel_stiffness_n_per_m = Some(30_000.0);
    assert_eq!(key_of(f.validate().unwrap_err()), "heel_stiffness_n_per_m");
    let mut f = FootConfig::twin_axial();
    f.rigid_keel = true;
    assert_eq!(key_of(f.validate().unwrap_err()), "axial");
    let mut f = FootConfig::twin_axial();
    f.max_deflection_m = None;
    let e = f.validate().unwrap_err();
    assert!(e.to_string().contains("axial foot"), "{e}");
    assert_eq!(key_of(e), "max_deflection_m");
    let mut f = FootConfig::twin_axial();
    f.axial.as_mut().unwrap().stiffness_n_per_m = -1.0;
    let e = f.validate().unwrap_err().to_string();
    assert!(e.contains("axial.stiffness_n_per_m"), "{e}");
    // The sole ball may be small; a heel-and-toe foot's capsules may not.
    let mut f = FootConfig::c_walk();
    f.contact_radius_m = 0.0002;
    assert!(f
        .validate()
        .unwrap_err()
        .to_string()
        .contains("contact_radius_m"));
}
