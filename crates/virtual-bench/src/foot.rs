//! Building the prosthetic foot and the force-torque sensor joint in a rapier
//! world, and reading them back (shared by [`crate::VirtualBench`] and
//! [`crate::FootRig`]).
//!
//! ```text
//!            mount body (top plate / rig mount)
//!                 |  frame1 = sensor frame S on the mount
//!   [FTS joint]  6 stiff ForceBased motor springs (x, y, z, rx, ry, rz)
//!                 |  frame2 = keel origin = foot frame F (= S at rest)
//!            keel body (adapter + sensor lower half), midfoot capsule
//!             /                                   \
//!   revolute about y, spring k_h l_h^2       revolute about y, spring k_ff l_ff^2
//!      heel segment (heel capsule)            forefoot segment (toe capsule)
//! ```
//!
//! The sensor reads the motor impulses of the FTS joint: rapier writes them
//! back unaltered (motor rows are not Gram-Schmidt orthogonalised, unlike the
//! locked rows of a fixed joint, whose impulses are not a wrench). The impulse
//! of the last substep divided by the substep length is the force; axes are
//! those of frame1 (S), the torque is about the origin of S, and it acts on the
//! mount, i.e. it is the wrench the foot exerts on the platform.

use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::prelude::*;
use transfer::Wrench;

use crate::config::{AxialSole, FootConfig, FootSprings, SensorConfig};

/// Collision group of the ground plate.
pub(crate) const GROUND_GROUP: Group = Group::GROUP_1;
/// Collision group of the foot's colliders.
pub(crate) const FOOT_GROUP: Group = Group::GROUP_2;

/// Handles of one foot and its sensor joint.
#[derive(Debug, Clone)]
pub struct FootHandles {
    /// Keel (adapter, sensor lower half, midfoot contact).
    pub keel: RigidBodyHandle,
    /// Heel spring segment.
    pub heel: RigidBodyHandle,
    /// Forefoot spring segment.
    pub forefoot: RigidBodyHandle,
    /// The colliders that touch the ground: heel, midfoot, toe (an axial foot:
    /// the sole point alone).
    pub colliders: Vec<ColliderHandle>,
    /// The force-torque sensor joint (mount = body1, keel = body2).
    pub sensor_joint: ImpulseJointHandle,
    /// Total mass of the load side (foot + sensor lower half), kg.
    pub load_mass_kg: f64,
}

fn box_inertia(m: f64, a: f64, b: f64, c: f64) -> DVec3 {
    DVec3::new(
        m * (b * b + c * c) / 12.0,
        m * (a * a + c * c) / 12.0,
        m * (a * a + b * b) / 12.0,
    )
}

fn foot_collider(foot: &FootConfig, centre: DVec3) -> ColliderBuilder {
    sole_collider(
        foot,
        ColliderBuilder::capsule_y(0.5 * foot.width_m, foot.contact_radius_m).translation(centre),
    )
}

/// A collider of the sole: massless, the foot's friction, no bounce, touching the ground only.
fn sole_collider(foot: &FootConfig, shape: ColliderBuilder) -> ColliderBuilder {
    shape
        .density(0.0)
        .friction(foot.friction)
        .friction_combine_rule(CoefficientCombineRule::Min)
        .restitution(0.0)
        .collision_groups(InteractionGroups::new(
            FOOT_GROUP,
            GROUND_GROUP,
            InteractionTestMode::And,
        ))
}

/// Inertia of a body about axes through a point, given its mass, its centre of
/// mass relative to that point and its principal inertia at the centre of mass
/// (axes parallel to the point's frame), kg m^2 (parallel-axis theorem).
fn inertia_about(m: f64, com: DVec3, at_com: DVec3) -> DVec3 {
    DVec3::new(
        at_com.x + m * (com.y * com.y + com.z * com.z),
        at_com.y + m * (com.x * com.x + com.z * com.z),
        at_com.z + m * (com.x * com.x + com.y * com.y),
    )
}

/// Builds the foot hanging from `mount` through the sensor joint.
///
/// `sensor_on_mount` is the sensor frame S in the mount's body frame;
/// `foot_pose_world` is the world pose of S (= F) at build time, consistent with
/// the mount's pose.
///
/// A sprung foot is three bodies (keel, heel and forefoot segment, joined by
/// sprung revolute joints). A rigid foot (`rigid_keel`) is one body: the heel,
/// midfoot and toe colliders and all three masses are on the keel (one body
/// rather than three welded by fixed joints, whose iterative solve would yield
/// under the drives' full force).
pub fn build_foot(
    world: &mut PhysicsWorld,
    mount: RigidBodyHandle,
    sensor_on_mount: Pose,
    foot_pose_world: Pose,
    foot: &FootConfig,
    sensor: &SensorConfig,
) -> FootHandles {
    let h = foot.height_m;
    let r = foot.contact_radius_m;
    let pivot = DVec3::new(0.0, 0.0, -h + r);

    let (keel, keel_mass, mut load_inertia_kg_m2) =
        insert_keel(world, foot_pose_world, foot, sensor);
    let (heel, forefoot, colliders, load_mass_kg) = match foot.axial {
        Some(axial) => {
            let (sole, sole_col) = insert_axial_sole(
                world,
                keel,
                foot,
                &axial,
                foot_pose_world,
                &mut load_inertia_kg_m2,
            );
            (sole, sole, vec![sole_col], keel_mass + axial.sole_mass_kg)
        }
        None => {
            let mid = world.insert_collider(
                foot_collider(
                    foot,
                    DVec3::new(foot.midfoot_x_m, 0.0, -h + r + foot.midfoot_clearance_m),
                ),
                Some(keel),
            );
            let (heel, heel_col, forefoot, toe_col) = match foot.springs() {
                None => {
                    let [heel_col, toe_col] =
                        insert_rigid_segments(world, keel, foot, pivot, &mut load_inertia_kg_m2);
                    (keel, heel_col, keel, toe_col)
                }
                Some(springs) => {
                    let seg_pose = foot_pose_world * Pose::from_translation(pivot);
                    let [(heel, heel_col), (forefoot, toe_col)] = insert_sprung_segments(
                        world,
                        keel,
                        foot,
                        &springs,
                        seg_pose,
                        pivot,
                        &mut load_inertia_kg_m2,
                    );
                    (heel, heel_col, forefoot, toe_col)
                }
            };
            let load_mass_kg = keel_mass + foot.heel_mass_kg + foot.forefoot_mass_kg;
            (heel, forefoot, vec![heel_col, mid, toe_col], load_mass_kg)
        }
    };

    let sensor_joint = insert_sensor_joint(
        world,
        mount,
        keel,
        sensor_on_mount,
        sensor,
        load_mass_kg,
        load_inertia_kg_m2,
    );
    FootHandles {
        keel,
        heel,
        forefoot,
        colliders,
        sensor_joint,
        load_mass_kg,
    }
}

/// Inserts the keel (adapter + sensor lower half; CoM halfway down the pylon) at
/// `foot_pose_world`. Returns its handle, its mass, kg, and its inertia about the
/// sensor origin (axes of S), kg m^2: the start of the load inertia that sets the
/// sensor element's rotational damping.
fn insert_keel(
    world: &mut PhysicsWorld,
    foot_pose_world: Pose,
    foot: &FootConfig,
    sensor: &SensorConfig,
) -> (RigidBodyHandle, f64, DVec3) {
    let h = foot.height_m;
    let keel_mass = foot.keel_mass_kg + sensor.lower_mass_kg;
    let keel_com = DVec3::new(0.0, 0.0, -0.5 * h);
    let keel_inertia = box_inertia(keel_mass, 0.08, 0.06, h);
    let keel = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(foot_pose_world)
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(keel_com, keel_mass, keel_inertia)),
    );
    (
        keel,
        keel_mass,
        inertia_about(keel_mass, keel_com, keel_inertia),
    )
}

/// The heel and forefoot segments: signed length (heel < 0, toe > 0), m, and mass,
/// kg.
fn segments(foot: &FootConfig) -> [(f64, f64); 2] {
    [
        (-foot.heel_length_m, foot.heel_mass_kg),
        (foot.forefoot_length_m, foot.forefoot_mass_kg),
    ]
}

/// A segment's mass properties in the segment's frame (origin at the pivot, same
/// orientation as F), for its signed length `len_signed`, m, and `mass`, kg: the
/// centre of mass, m, and the principal inertia there, kg m^2.
fn segment_mass(foot: &FootConfig, len_signed: f64, mass: f64) -> (DVec3, DVec3) {
    let len = len_signed.abs();
    (
        DVec3::new(0.5 * len_signed, 0.0, 0.0),
        box_inertia(mass, len, foot.width_m, 2.0 * foot.contact_radius_m),
    )
}

/// A rigid foot: the segments' masses and contact colliders on the keel (their
/// inertia about S added to `load_inertia_kg_m2`). Returns the heel and toe
/// colliders.
fn insert_rigid_segments(
    world: &mut PhysicsWorld,
    keel: RigidBodyHandle,
    foot: &FootConfig,
    pivot: DVec3,
    load_inertia_kg_m2: &mut DVec3,
) -> [ColliderHandle; 2] {
    let r = foot.contact_radius_m;
    let mut cols = Vec::with_capacity(2);
    for (len_signed, mass) in segments(foot) {
        let (com, inertia) = segment_mass(foot, len_signed, mass);
        let com_f = pivot + com;
        *load_inertia_kg_m2 += inertia_about(mass, com_f, inertia);
        let collider = ColliderBuilder::ball(r)
            .mass_properties(MassProperties::new(com_f - pivot, mass, inertia))
            .translation(pivot)
            .collision_groups(InteractionGroups::none());
        world.insert_collider(collider, Some(keel));
        cols.push(world.insert_collider(
            foot_collider(foot, pivot + DVec3::new(len_signed, 0.0, 0.0)),
            Some(keel),
        ));
    }
    [cols[0], cols[1]]
}

/// A sprung foot: the heel and forefoot segments as bodies at `seg_pose` (the
/// pivot's world pose), each joined to the keel by a revolute joint about y whose
/// motor spring is the segment's linear spring at its contact, `k l^2` (and
/// damping `d l^2`), with end stops at the maximum deflection (their inertia about
/// S added to `load_inertia_kg_m2`). Returns the heel's and the forefoot's body
/// and collider.
fn insert_sprung_segments(
    world: &mut PhysicsWorld,
    keel: RigidBodyHandle,
    foot: &FootConfig,
    springs: &FootSprings,
    seg_pose: Pose,
    pivot: DVec3,
    load_inertia_kg_m2: &mut DVec3,
) -> [(RigidBodyHandle, ColliderHandle); 2] {
    let params = [
        (
            springs.heel_stiffness_n_per_m,
            springs.heel_damping_n_s_per_m,
        ),
        (
            springs.forefoot_stiffness_n_per_m,
            springs.forefoot_damping_n_s_per_m,
        ),
    ];
    let mut out = Vec::with_capacity(2);
    for ((len_signed, mass), (k_lin_n_per_m, d_lin_n_s_per_m)) in
        segments(foot).into_iter().zip(params)
    {
        let len = len_signed.abs();
        let (com, inertia) = segment_mass(foot, len_signed, mass);
        *load_inertia_kg_m2 += inertia_about(mass, pivot + com, inertia);
        let body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(seg_pose)
                .can_sleep(false)
                .additional_mass_properties(MassProperties::new(com, mass, inertia)),
        );
        let col = world.insert_collider(
            foot_collider(foot, DVec3::new(len_signed, 0.0, 0.0)),
            Some(body),
        );
        let theta_max_rad = (springs.max_deflection_m / len).min(0.5);
        // Linear stiffness / damping at the contact -> torsional: k l^2.
        let joint = RevoluteJointBuilder::new(DVec3::Y)
            .local_anchor1(pivot)
            .local_anchor2(DVec3::ZERO)
            .contacts_enabled(false)
            .motor_model(MotorModel::ForceBased)
            .motor_position(0.0, k_lin_n_per_m * len * len, d_lin_n_s_per_m * len * len)
            .limits([-theta_max_rad, theta_max_rad])
            .build();
        world.insert_impulse_joint(keel, body, joint);
        out.push((body, col));
    }
    [out[0], out[1]]
}

/// An axial foot's sole (see [`FootConfig`]): a ball of `contact_radius_m` on
/// the pylon axis, its lowest point `height_m` below the interface point, a body
/// joined to the keel by a prismatic joint along the axis whose motor spring is
/// the axial spring, with its end stop at `max_deflection_m` (its inertia about S
/// added to `load_inertia_kg_m2`). Returns the sole's body and collider.
fn insert_axial_sole(
    world: &mut PhysicsWorld,
    keel: RigidBodyHandle,
    foot: &FootConfig,
    axial: &AxialSole,
    foot_pose_world: Pose,
    load_inertia_kg_m2: &mut DVec3,
) -> (RigidBodyHandle, ColliderHandle) {
    let r = foot.contact_radius_m;
    let centre = DVec3::new(0.0, 0.0, -foot.height_m + r);
    let mass = axial.sole_mass_kg;
    let inertia = DVec3::splat(0.4 * mass * r * r);
    *load_inertia_kg_m2 += inertia_about(mass, centre, inertia);
    let body = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(foot_pose_world * Pose::from_translation(centre))
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(DVec3::ZERO, mass, inertia)),
    );
    let col = world.insert_collider(sole_collider(foot, ColliderBuilder::ball(r)), Some(body));
    // Compression moves the sole up the axis (+z of F), from 0 to the end stop.
    let max_m = foot.max_deflection_m.unwrap_or(0.0);
    let joint = PrismaticJointBuilder::new(DVec3::Z)
        .local_anchor1(centre)
        .local_anchor2(DVec3::ZERO)
        .contacts_enabled(false)
        .motor_model(MotorModel::ForceBased)
        .motor_position(0.0, axial.stiffness_n_per_m, axial.damping_n_s_per_m)
        .limits([0.0, max_m])
        .build();
    world.insert_impulse_joint(keel, body, joint);
    (body, col)
}

/// Adds a point-like payload (a test weight clamped to the adapter) of
/// `mass_kg` at `position_m` in the foot frame F to the keel. Returns the new
/// load mass, kg.
pub(crate) fn attach_payload(
    world: &mut PhysicsWorld,
    foot: &mut FootHandles,
    mass_kg: f64,
    position_m: [f64; 3],
) -> f64 {
    let p = DVec3::new(position_m[0], position_m[1], position_m[2]);
    // Solid steel-like sphere of 10 mm radius: inertia 2/5 m r^2.
    let i = 0.4 * mass_kg * 0.01 * 0.01;
    let collider = ColliderBuilder::ball(0.01)
        .mass_properties(MassProperties::new(DVec3::ZERO, mass_kg, DVec3::splat(i)))
        .translation(p)
        .collision_groups(InteractionGroups::none());
    world.insert_collider(collider, Some(foot.keel));
    foot.load_mass_kg += mass_kg;
    foot.load_mass_kg
}

/// The sensor element: six stiff ForceBased position motors between the mount
/// (frame1 = S) and the keel (frame2 = F). Damping ratio `sensor.damping_ratio`
/// on each axis: translational about the load mass, rotational about the load's
/// inertia about the sensor origin (`load_inertia_kg_m2`, per axis of S,
/// computed from the foot's bodies in [`build_foot`]).
fn insert_sensor_joint(
    world: &mut PhysicsWorld,
    mount: RigidBodyHandle,
    keel: RigidBodyHandle,
    sensor_on_mount: Pose,
    sensor: &SensorConfig,
    load_mass_kg: f64,
    load_inertia_kg_m2: DVec3,
) -> ImpulseJointHandle {
    let k_n_per_m = sensor.stiffness_force_n_per_m;
    let kt_n_m_per_rad = sensor.stiffness_torque_n_m_per_rad;
    let zeta = sensor.damping_ratio;
    let d_n_s_per_m = 2.0 * zeta * (k_n_per_m * load_mass_kg).sqrt();
    let rot_damping_n_m_s_per_rad =
        |inertia_kg_m2: f64| 2.0 * zeta * (kt_n_m_per_rad * inertia_kg_m2).sqrt();
    let mut b = GenericJointBuilder::new(JointAxesMask::empty())
        .local_frame1(sensor_on_mount)
        .local_frame2(Pose::IDENTITY)
        .contacts_enabled(false);
    for (axis, stiff, damp) in [
        (JointAxis::LinX, k_n_per_m, d_n_s_per_m),
        (JointAxis::LinY, k_n_per_m, d_n_s_per_m),
        (JointAxis::LinZ, k_n_per_m, d_n_s_per_m),
        (
            JointAxis::AngX,
            kt_n_m_per_rad,
            rot_damping_n_m_s_per_rad(load_inertia_kg_m2.x),
        ),
        (
            JointAxis::AngY,
            kt_n_m_per_rad,
            rot_damping_n_m_s_per_rad(load_inertia_kg_m2.y),
        ),
        (
            JointAxis::AngZ,
            kt_n_m_per_rad,
            rot_damping_n_m_s_per_rad(load_inertia_kg_m2.z),
        ),
    ] {
        b = b
            .motor_model(axis, MotorModel::ForceBased)
            .motor_position(axis, 0.0, stiff, damp)
            // Finite bound: keeps the rows out of the Gram-Schmidt pass.
            .motor_max_force(axis, 1e9);
    }
    world.insert_impulse_joint(mount, keel, b.build())
}

/// The true (noiseless, unfiltered) wrench the foot exerted on the mount over
/// the last step, in the sensor frame S, torque about its origin.
pub fn sensor_wrench(world: &PhysicsWorld, joint: ImpulseJointHandle) -> Wrench {
    let ip = &world.integration_parameters;
    let dt_sub = ip.dt / ip.num_solver_iterations.max(1) as f64;
    let j = world
        .impulse_joints
        .get(joint)
        .expect("sensor joint exists");
    let m = &j.data.motors;
    Wrench::from_array(std::array::from_fn(|i| m[i].impulse / dt_sub))
}

/// Ground reaction on the foot over the last step (normal part; world frame,
/// N) and the deepest penetration of a foot collider into the ground, m
/// (positive = penetrating).
pub fn ground_contact(world: &PhysicsWorld, foot: &FootHandles) -> (DVec3, f64) {
    let dt = world.integration_parameters.dt;
    let mut force = DVec3::ZERO;
    let mut depth: f64 = 0.0;
    for &c in &foot.colliders {
        for pair in world.narrow_phase.contact_pairs_with(c) {
            let sign = if pair.collider1 == c { 1.0 } else { -1.0 };
            for m in pair.manifolds() {
                for p in &m.points {
                    // `impulse` acts on collider1's body along `normal` ... pointing
                    // from collider1 to collider2; the reaction on collider1 is -normal.
                    force -= sign * m.data.normal * p.data.impulse / dt;
                    depth = depth.max(-p.dist);
                }
            }
        }
    }
    (force, depth)
}
