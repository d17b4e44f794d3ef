//! Reference test of the rigid-body mass matrix `M_x` (off-diagonal CoM blocks
//! and the rotated inertia) against an independent point-cloud model of plate
//! and payload, and of the leg-space mass matrix against `M_x`.

use nalgebra::{Matrix3, Matrix3x6, Matrix6, SymmetricEigen, UnitQuaternion, Vector3, Vector6};
use stewart::{Geometry, Pose, StewartConfig};

/// Plate with a CoM offset and anisotropic inertia, plus an off-centre payload.
fn config() -> StewartConfig {
    let mut c = StewartConfig::default();
    c.legs.platform_mass_kg = 25.0;
    c.legs.platform_inertia_kg_m2 = [0.9, 1.1, 1.6];
    c.legs.platform_com_m = [0.03, -0.02, 0.04];
    c.legs.payload_mass_kg = 4.0;
    c.legs.payload_com_m = [-0.05, 0.08, 0.12];
    c
}

/// Point masses (kg, plate-frame position) with the plate's mass, CoM and
/// inertia: six points `m/6` at `c +- a_k e_k`, `e_k` the eigenvectors of the
/// second moment about the CoM `S = tr(I_C)/2 I - I_C`, `a_k = sqrt(3 s_k / m)`;
/// `I_C = I_O + m [c]x^2` (parallel axes). Plus the payload point.
fn point_cloud(c: &StewartConfig) -> Vec<(f64, Vector3<f64>)> {
    let l = &c.legs;
    let m = l.platform_mass_kg;
    let com = Vector3::from(l.platform_com_m);
    let i_o = Matrix3::from_diagonal(&Vector3::from(l.platform_inertia_kg_m2));
    let s = com.cross_matrix();
    let i_c = i_o + m * s * s;
    let second = Matrix3::identity() * (0.5 * i_c.trace()) - i_c;
    let eig = SymmetricEigen::new(second);
    let mut pts = Vec::new();
    for k in 0..3 {
        let sk = eig.eigenvalues[k];
        assert!(sk > 0.0, "test body not physical");
        let a = (3.0 * sk / m).sqrt();
        let e = eig.eigenvectors.column(k).into_owned();
        pts.push((m / 6.0, com + e * a));
        pts.push((m / 6.0, com - e * a));
    }
    pts.push((l.payload_mass_kg, Vector3::from(l.payload_com_m)));
    pts
}

/// `sum_j m_j A_j^T A_j`, `A_j = [I, -[R r_j]x]` (point velocity `v + w x R r_j`).
fn reference_mass_matrix(pts: &[(f64, Vector3<f64>)], pose: &Pose) -> Matrix6<f64> {
    let r = pose.rotation.to_rotation_matrix();
    let mut out = Matrix6::zeros();
    for (m, p) in pts {
        let rho = r * p;
        let mut a = Matrix3x6::zeros();
        a.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        a.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-rho.cross_matrix()));
        out += a.transpose() * a * *m;
    }
    out
}

fn pose() -> Pose {
    Pose::new(
        Vector3::new(0.04, -0.03, 0.72),
        UnitQuaternion::from_euler_angles(0.15, -0.1, 0.4),
    )
}

#[test]
fn point_cloud_reproduces_the_body() {
    let c = config();
    let pts = point_cloud(&c);
    let plate = &pts[..6];
    let m: f64 = plate.iter().map(|p| p.0).sum();
    let com = plate.iter().fold(Vector3::zeros(), |a, p| a + p.1 * p.0) / m;
    let i_o = plate.iter().fold(Matrix3::zeros(), |a, (mj, r)| {
        a + (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * *mj
    });
    assert!((m - c.legs.platform_mass_kg).abs() < 1e-12);
    assert!((com - Vector3::from(c.legs.platform_com_m)).norm() < 1e-14);
    let want = Matrix3::from_diagonal(&Vector3::from(c.legs.platform_inertia_kg_m2));
    assert!((i_o - want).norm() < 1e-13, "{i_o}");
}

#[test]
fn platform_mass_matrix_matches_a_point_cloud_at_a_rotated_pose() {
    let c = config();
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let pose = pose();
    let m_x = g.platform_mass_matrix(&pose);
    let m_ref = reference_mass_matrix(&point_cloud(&c), &pose);
    let rel = (m_x - m_ref).norm() / m_ref.norm();
    eprintln!("M_x vs point cloud: relative error {rel:e}");
    assert!(rel <= 1e-12, "relative error {rel:e}\n{m_x}\n{m_ref}");
    // the off-diagonal blocks and the rotated inertia are not trivial here
    assert!(m_ref.fixed_view::<3, 3>(0, 3).norm() > 0.5);
    let r = pose.rotation.to_rotation_matrix();
    let unrotated = Matrix3::from_diagonal(&Vector3::from(c.legs.platform_inertia_kg_m2));
    let rotated = r.matrix() * unrotated * r.matrix().transpose();
    assert!((rotated - unrotated).norm() > 0.05);
}

#[test]
fn leg_space_mass_matrix_maps_leg_accelerations_to_the_platform_wrench() {
    let c = config();
    let g = Geometry::new(&c.geometry, &c.legs).unwrap();
    let pose = pose();
    let ik = g.inverse_kinematics(&pose).unwrap();
    let m_x = g.platform_mass_matrix(&pose);
    let m_q = g.leg_space_mass_matrix(&pose, &ik.jacobian).unwrap();
    let m_leg = Matrix6::identity() * g.leg_moving_mass_kg;
    // deterministic pseudo-random twist accelerations
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut worst = 0.0f64;
    for _ in 0..100 {
        let twistdot = Vector6::from_fn(|k, _| if k < 3 { rnd() * 10.0 } else { rnd() * 30.0 });
        let qdd = ik.jacobian * twistdot;
        let lhs = ik.jacobian.transpose() * ((m_q - m_leg) * qdd);
        let rhs = m_x * twistdot;
        worst = worst.max((lhs - rhs).norm() / rhs.norm());
    }
    eprintln!("J^T (M_q - m_leg I) J twistdot vs M_x twistdot: worst relative error {worst:e}");
    assert!(worst <= 1e-12, "{worst:e}");
}
