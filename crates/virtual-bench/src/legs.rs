//! The hexapod's six legs in the two fidelities of the bench
//! ([`crate::config::Fidelity`]; what each models: module docs of
//! [`crate::bench`]).
//!
//! * **Full** ([`insert_full_legs`]): per leg a cylinder body on a universal
//!   joint at the base anchor (twist locked), a piston body on a prismatic joint
//!   in it (end stops as joint limits), a spherical joint from the piston to
//!   the plate. The drive force acts between piston and cylinder.
//! * **Lean** ([`LeanLegs`]): no leg bodies or joints. Each leg is a force
//!   element between its fixed base anchor and its top anchor on the plate;
//!   the piston's mass is lumped into the plate at the top anchor, and the
//!   sideways force the legs' weights put on the top joints is applied there.

use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::prelude::*;
use stewart::{Geometry, LEGS};

use crate::scene::to_glam_v;

/// Radius of the cylinder housing (for its inertia), m.
const CYLINDER_RADIUS_M: f64 = 0.05;
/// Radius of the piston rod (for its inertia), m.
const PISTON_RADIUS_M: f64 = 0.02;

/// End-stop stiffness of a lean leg, N/m: a leg 0.2 mm past its stop at the
/// drives' full 4 kN. On the ~8 to ~11 kg a leg moves at its top anchor (its
/// share of the plate in heave; one leg alone) the stop rings at ~215 to ~250
/// Hz, `omega dt` <= 0.32 at the 0.2 ms tick at which the force is updated
/// (explicit, stable below 2).
pub(crate) const LEAN_END_STOP_STIFFNESS_N_PER_M: f64 = 2e7;
/// End-stop damping of a lean leg, N s/m: damping ratio ~0.35 to ~0.4 on the
/// masses above, `c dt / m` <= 0.25 (explicit, stable).
pub(crate) const LEAN_END_STOP_DAMPING_N_S_PER_M: f64 = 1e4;

/// The masses of one leg's moving parts.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LegMasses {
    /// Cylinder housing with the motor: rotates about the base joint, kg.
    pub cylinder_kg: f64,
    /// Piston (rod, nut, rod end): slides in the cylinder and rotates with it, kg.
    pub piston_kg: f64,
}

/// Length of the cylinder housing and of the piston rod (for their mass
/// properties): half the minimum stroke length each, m.
fn body_length_m(geometry: &Geometry) -> f64 {
    0.5 * geometry.limits.stroke_min_length_m
}

fn rod_inertia(m: f64, len: f64, radius: f64) -> DVec3 {
    let perp = m * (len * len / 12.0 + radius * radius / 4.0);
    DVec3::new(0.5 * m * radius * radius, perp, perp)
}

/// A full leg's bodies.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LegBodies {
    /// Cylinder housing, body origin at the base joint, x along the leg.
    pub cylinder: RigidBodyHandle,
    /// Piston, body origin at the top joint, x along the leg.
    pub piston: RigidBodyHandle,
}

/// Inserts the full scene's legs (a fixed frame body first, then per leg its
/// cylinder, piston and three joints) for the plate at `t_wp`. `base_world`:
/// the base anchors in the world.
pub(crate) fn insert_full_legs(
    world: &mut PhysicsWorld,
    plate: RigidBodyHandle,
    geometry: &Geometry,
    base_world: &[DVec3; LEGS],
    t_wp: Pose,
    masses: LegMasses,
) -> [LegBodies; LEGS] {
    let frame_body = world.insert_body(RigidBodyBuilder::fixed());
    std::array::from_fn(|i| {
        let top_local = to_glam_v(&geometry.top_anchors_m[i]);
        let ends = LegEnds {
            frame_body,
            base_world: base_world[i],
            plate,
            top_world: t_wp * top_local,
            top_local,
        };
        insert_full_leg(world, &ends, geometry, masses)
    })
}

/// Where a full leg is attached.
struct LegEnds {
    /// The fixed frame body (the overhead frame).
    frame_body: RigidBodyHandle,
    /// Base joint centre in the world, m.
    base_world: DVec3,
    /// The top plate.
    plate: RigidBodyHandle,
    /// Top joint centre in the world, m.
    top_world: DVec3,
    /// Top joint centre in the plate's frame P, m.
    top_local: DVec3,
}

/// One full leg: cylinder, piston and their three joints.
fn insert_full_leg(
    world: &mut PhysicsWorld,
    ends: &LegEnds,
    geometry: &Geometry,
    masses: LegMasses,
) -> LegBodies {
    let (a, p) = (ends.base_world, ends.top_world);
    let lmin = geometry.limits.stroke_min_length_m;
    let lmax = geometry.limits.stroke_max_length_m;
    let len = (p - a).length();
    let u = (p - a) / len;
    let q = DQuat::from_rotation_arc(DVec3::X, u);
    let cyl_len = body_length_m(geometry);
    let cylinder = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(Pose::from_parts(a, q))
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                DVec3::new(0.5 * cyl_len, 0.0, 0.0),
                masses.cylinder_kg,
                rod_inertia(masses.cylinder_kg, cyl_len, CYLINDER_RADIUS_M),
            )),
    );
    let rod_len = body_length_m(geometry);
    let piston = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(Pose::from_parts(p, q))
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                DVec3::new(-0.5 * rod_len, 0.0, 0.0),
                masses.piston_kg,
                rod_inertia(masses.piston_kg, rod_len, PISTON_RADIUS_M),
            )),
    );
    // Universal joint at the base: all translations and the twist about the
    // leg axis locked.
    let universal = GenericJointBuilder::new(JointAxesMask::LIN_AXES | JointAxesMask::ANG_X)
        .local_frame1(Pose::from_parts(a, q))
        .local_frame2(Pose::IDENTITY)
        .contacts_enabled(false)
        .build();
    world.insert_impulse_joint(ends.frame_body, cylinder, universal);
    // Prismatic drive with end stops at the stroke limits.
    let prismatic = PrismaticJointBuilder::new(DVec3::X)
        .local_anchor1(DVec3::new(len, 0.0, 0.0))
        .local_anchor2(DVec3::ZERO)
        .limits([lmin - len, lmax - len])
        .contacts_enabled(false)
        .build();
    world.insert_impulse_joint(cylinder, piston, prismatic);
    // Spherical joint at the top plate.
    let spherical = SphericalJointBuilder::new()
        .local_anchor1(DVec3::ZERO)
        .local_anchor2(ends.top_local)
        .contacts_enabled(false)
        .build();
    world.insert_impulse_joint(piston, ends.plate, spherical);
    LegBodies { cylinder, piston }
}

/// The lean legs: force elements from the base anchors to the plate, their
/// moving masses lumped into the plate.
///
/// Per leg, at the top anchor (a point of the plate):
///
/// * **mass**: the piston's `m_p` as a point mass. The cylinder adds no mass:
///   it does not move along the leg, and sideways (rotating about the base
///   joint) a full leg is worth `I_base / l^2` at the anchor, ~1.8 kg with the
///   defaults (piston 1.63 kg: its centre of mass `L/2` = 0.155 m inboard of
///   the anchor; cylinder 0.17 kg: `m_c (L^2/3 + r^2/4)` about the base joint,
///   `L` = half the minimum stroke, `r` = 50 mm; at the neutral length
///   `l_0` = 0.764 m), less than the piston's 2.5 kg already put there. A
///   share of the cylinder would add to the error sideways and along the leg
///   (the lean plate is ~0.7 kg per leg too heavy sideways: the leg inertia
///   about the base joints lean leaves out).
/// * **gravity**: the piston's weight acts at the anchor; the force
///   [`LeanLegs::gravity_correction_n`] adds the sideways force the
///   cylinder's weight (CoM `L/2` from the base) puts on the top joint of a
///   rigid leg pivoting at the base, and corrects the piston's for its CoM
///   lying `L/2` inboard of the anchor. The weights' parts along the leg go
///   into the base (cylinder) or the drive (piston), as in the full scene.
///   So the static leg forces equal the full scene's (a test checks it).
/// * **force**: the drive, the viscous friction and the end stop along the
///   unit vector base -> top anchor ([`LeanLegs::end_stop_force_n`]); the
///   reaction goes into the fixed frame.
#[derive(Debug, Clone)]
pub(crate) struct LeanLegs {
    /// Top anchors in the plate's body frame P, m.
    top_local: [DVec3; LEGS],
    stroke_min_m: f64,
    stroke_max_m: f64,
    /// Mass lumped at each top anchor, kg.
    lumped_kg: f64,
    /// `(m_c - m_p) (L/2) g`: the moments of the cylinder's weight (CoM `L/2`
    /// from the base) and of the piston's (CoM `L/2` inboard of the top
    /// anchor) about the base joint, beyond the piston's weight at the anchor,
    /// per unit of leg direction, N m.
    moment_weight_n_m: DVec3,
    /// Centre of mass of the plate with the lumped masses, plate frame P, m.
    plate_com_local: DVec3,
}

impl LeanLegs {
    /// The lean legs of `geometry` with `masses` under `gravity_mps2` (world).
    pub(crate) fn new(geometry: &Geometry, masses: LegMasses, gravity_mps2: DVec3) -> Self {
        let half_m = 0.5 * body_length_m(geometry);
        Self {
            top_local: std::array::from_fn(|i| to_glam_v(&geometry.top_anchors_m[i])),
            stroke_min_m: geometry.limits.stroke_min_length_m,
            stroke_max_m: geometry.limits.stroke_max_length_m,
            lumped_kg: masses.piston_kg,
            moment_weight_n_m: (masses.cylinder_kg - masses.piston_kg) * half_m * gravity_mps2,
            plate_com_local: DVec3::ZERO,
        }
    }

    /// The point masses at the six top anchors, in the plate's body frame.
    pub(crate) fn lumped_mass_properties(&self) -> MassProperties {
        self.top_local
            .iter()
            .map(|&a| MassProperties::new(a, self.lumped_kg, DVec3::ZERO))
            .sum()
    }

    /// Sets the centre of mass of the plate with the lumped masses (plate
    /// frame P), about which the legs' forces are summed.
    pub(crate) fn set_plate_com(&mut self, com_local: DVec3) {
        self.plate_com_local = com_local;
    }

    /// The plate's centre of mass in the world for the plate at `t_wp`, m.
    pub(crate) fn plate_com_world(&self, t_wp: &Pose) -> DVec3 {
        t_wp * self.plate_com_local
    }

    /// Top anchor `i` in the world for the plate at `t_wp`, m.
    pub(crate) fn top_anchor_world(&self, t_wp: &Pose, i: usize) -> DVec3 {
        t_wp * self.top_local[i]
    }

    /// The end stop's force along the leg (positive extends), N: a one-sided
    /// spring-damper ([`LEAN_END_STOP_STIFFNESS_N_PER_M`],
    /// [`LEAN_END_STOP_DAMPING_N_S_PER_M`]) while the leg is shorter than the
    /// stroke's minimum (it pushes out) or longer than its maximum (it pulls
    /// in); it never pulls the leg into the stop. Zero inside the stroke.
    pub(crate) fn end_stop_force_n(&self, length_m: f64, speed_mps: f64) -> f64 {
        let (k, c) = (
            LEAN_END_STOP_STIFFNESS_N_PER_M,
            LEAN_END_STOP_DAMPING_N_S_PER_M,
        );
        if length_m < self.stroke_min_m {
            (k * (self.stroke_min_m - length_m) - c * speed_mps).max(0.0)
        } else if length_m > self.stroke_max_m {
            (-k * (length_m - self.stroke_max_m) - c * speed_mps).min(0.0)
        } else {
            0.0
        }
    }

    /// The gravity correction at a top anchor for the leg along `u` of
    /// `length_m` (see the type's docs): `P_u (m_c - m_p) (L/2) g / l`, `P_u`
    /// the projection perpendicular to the leg, N.
    pub(crate) fn gravity_correction_n(&self, u: DVec3, length_m: f64) -> DVec3 {
        let w = self.moment_weight_n_m;
        (w - w.dot(u) * u) / length_m
    }
}
