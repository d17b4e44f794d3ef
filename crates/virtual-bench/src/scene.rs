//! What the bench ([`crate::VirtualBench`]) and the rig ([`crate::FootRig`])
//! share in building their rapier scenes: the world's solver settings, the
//! fixed ground plate, and the conversions between stewart's nalgebra types
//! and rapier's glam types.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::prelude::*;
use stewart::Pose as StewartPose;
use transfer::BASE_TICK_S;

use crate::config::{BenchConfig, GroundConfig};
use crate::foot::{FOOT_GROUP, GROUND_GROUP};

/// Sets the rapier parameters shared by the bench and the rig: gravity along
/// -z of the world, one base tick per step, substeps, PGS iterations, contact
/// slop and regularisation from `cfg.physics`, no contact recycling.
pub(crate) fn configure_world(world: &mut PhysicsWorld, cfg: &BenchConfig) {
    world.gravity = DVec3::new(0.0, 0.0, -cfg.physics.gravity_mps2);
    let ip = &mut world.integration_parameters;
    ip.dt = BASE_TICK_S;
    ip.num_solver_iterations = cfg.physics.substeps;
    ip.num_internal_pgs_iterations = cfg.physics.pgs_iterations;
    ip.normalized_allowed_linear_error = cfg.physics.allowed_penetration_m;
    ip.contact_recycling = false;
    ip.length_unit = 1.0;
    let soft = SpringCoefficients {
        natural_frequency: cfg.physics.contact_natural_frequency_hz,
        damping_ratio: cfg.physics.contact_damping_ratio,
    };
    ip.contact_softness = soft;
    ip.static_contact_softness = soft;
}

/// Inserts the fixed ground plate: a 20 mm thick cuboid whose top surface is
/// the plane z = 0 of the world, `half_x_m` long (x) around `centre_x_m`, the
/// full `ground.half_width_m` wide (y), with the plate's friction; it collides
/// with the foot only. Returns its (fixed) body.
pub(crate) fn insert_ground_plate(
    world: &mut PhysicsWorld,
    ground: &GroundConfig,
    half_x_m: f64,
    centre_x_m: f64,
) -> RigidBodyHandle {
    let body = world.insert_body(RigidBodyBuilder::fixed());
    world.insert_collider(
        ColliderBuilder::cuboid(half_x_m, ground.half_width_m, 0.01)
            .translation(DVec3::new(centre_x_m, 0.0, -0.01))
            .friction(ground.friction)
            .collision_groups(InteractionGroups::new(
                GROUND_GROUP,
                FOOT_GROUP,
                InteractionTestMode::And,
            )),
        Some(body),
    );
    body
}

/// Rotation about x by pi (flips z and y).
pub(crate) fn flip_x() -> DQuat {
    DQuat::from_rotation_x(std::f64::consts::PI)
}

/// nalgebra -> glam vector.
pub(crate) fn to_glam_v(v: &Vector3<f64>) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

/// glam -> nalgebra vector.
pub(crate) fn to_na_v(v: DVec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A stewart pose as a rapier pose.
pub(crate) fn to_glam_pose(p: &StewartPose) -> Pose {
    let q = p.rotation.quaternion();
    Pose::from_parts(
        to_glam_v(&p.translation_m),
        DQuat::from_xyzw(q.i, q.j, q.k, q.w).normalize(),
    )
}

/// A rapier pose as a stewart pose.
pub(crate) fn to_stewart_pose(p: &Pose) -> StewartPose {
    let q = p.rotation;
    StewartPose::new(
        to_na_v(p.translation),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}
