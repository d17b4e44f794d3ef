//! The virtual bench: an inverted 6-UPS hexapod in rapier moving the foot over
//! a fixed ground plate. See `ARCHITECTURE.md`, section
//! "virtual-bench", for the drawing.
//!
//! Frames (all right-handed, SI):
//!
//! * **W, world**: fixed; origin on the ground plate's top surface, z up, x the
//!   walking direction (heel to toe), y left.
//! * **B, base**: stewart's base frame, fixed to the overhead frame. The hexapod
//!   hangs upside down: `T_WB = Trans(0, 0, z_base) * RotX(pi)`, so z_B points
//!   down toward the ground, x_B = x_W, y_B = -y_W.
//! * **P, top plate**: stewart's top-plate frame; a stewart [`Pose`] is P in B.
//!   At the neutral pose P is parallel to B (z_P down in the world).
//! * **S, sensor**: fixed on the plate, `T_PS = Trans(0, 0, sensor_offset_m) *
//!   RotX(pi)`: origin below the plate, parallel to W at the neutral pose
//!   (z_S up, x_S forward). The wrench is read in S.
//! * **F, foot**: the foot's interface frame; coincides with S (up to the
//!   sensor's micrometre deflection). Sole at `z_F = -height_m`.
//!
//! `z_base` is chosen so that the sole is `home_sole_clearance_m` above the
//! ground at the neutral pose.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::prelude::*;
use stewart::{Geometry, Pose as StewartPose, StewartConfig, LEGS};
use transfer::{Bench, BenchError, LegCommands, SensorFrame, Wrench, BASE_TICK_S};

use crate::config::{BenchConfig, ConfigError, FootConfig};
use crate::foot::{
    build_foot, flip_x, ground_contact, sensor_wrench, FootHandles, FOOT_GROUP, GROUND_GROUP,
};
use crate::sensor::SensorModel;

/// Sets the rapier parameters shared by the bench and the rig.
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

pub(crate) fn to_glam_v(v: &Vector3<f64>) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

pub(crate) fn to_na_v(v: DVec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn to_glam_pose(p: &StewartPose) -> Pose {
    let q = p.rotation.quaternion();
    Pose::from_parts(
        to_glam_v(&p.translation_m),
        DQuat::from_xyzw(q.i, q.j, q.k, q.w).normalize(),
    )
}

fn to_stewart_pose(p: &Pose) -> StewartPose {
    let q = p.rotation;
    StewartPose::new(
        to_na_v(p.translation),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

#[derive(Debug, Clone)]
struct Leg {
    cylinder: RigidBodyHandle,
    piston: RigidBodyHandle,
    base_world: DVec3,
}

/// The virtual bench (implements [`transfer::Bench`]).
pub struct VirtualBench {
    world: PhysicsWorld,
    geometry: Geometry,
    t_wb: Pose,
    legs: [Leg; LEGS],
    plate: RigidBodyHandle,
    foot: FootHandles,
    max_force_n: f64,
    no_load_speed_mps: Option<f64>,
    damping_n_s_per_m: f64,
    encoder_resolution_m: f64,
    command_n: [f64; LEGS],
    applied_n: [f64; LEGS],
    sensor: SensorModel,
    true_wrench: Wrench,
    frame: SensorFrame,
    tick: u64,
}

fn rod_inertia(m: f64, len: f64, radius: f64) -> DVec3 {
    let perp = m * (len * len / 12.0 + radius * radius / 4.0);
    DVec3::new(0.5 * m * radius * radius, perp, perp)
}

impl VirtualBench {
    /// Builds the bench at the platform's neutral pose, at rest.
    pub fn new(
        stewart: &StewartConfig,
        bench: &BenchConfig,
        foot: &FootConfig,
    ) -> Result<Self, ConfigError> {
        bench.validate()?;
        foot.validate()?;
        let geometry = Geometry::new(&stewart.geometry, &stewart.legs)
            .map_err(|e| ConfigError::Stewart(e.to_string()))?;
        let d = &bench.drives;
        let max_force_n = d.max_force_n.unwrap_or(geometry.limits.max_force_n);
        let piston_mass = d.piston_mass_kg.unwrap_or(geometry.leg_moving_mass_kg);
        let plate_mass = d.top_plate_mass_kg.unwrap_or(geometry.platform_mass_kg);

        let mut world = PhysicsWorld::new();
        configure_world(&mut world, bench);

        // Ground plate, top surface at z = 0.
        let g = &bench.ground;
        let ground = world.insert_body(RigidBodyBuilder::fixed());
        world.insert_collider(
            ColliderBuilder::cuboid(g.half_length_m, g.half_width_m, 0.01)
                .translation(DVec3::new(0.0, 0.0, -0.01))
                .friction(g.friction)
                .collision_groups(InteractionGroups::new(
                    GROUND_GROUP,
                    FOOT_GROUP,
                    InteractionTestMode::And,
                )),
            Some(ground),
        );

        let m = &bench.mount;
        let z_base =
            m.home_sole_clearance_m + foot.height_m + m.sensor_offset_m + geometry.neutral_height_m;
        let t_wb = Pose::from_parts(DVec3::new(0.0, 0.0, z_base), flip_x());
        let t_wp = t_wb * to_glam_pose(&geometry.neutral_pose());
        let t_ps = Pose::from_parts(DVec3::new(0.0, 0.0, m.sensor_offset_m), flip_x());

        // Top plate: a disk, CoM at the P origin.
        let r = m.top_plate_radius_m;
        let plate = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(t_wp)
                .can_sleep(false)
                .additional_mass_properties(MassProperties::new(
                    DVec3::ZERO,
                    plate_mass,
                    DVec3::new(
                        0.25 * plate_mass * r * r,
                        0.25 * plate_mass * r * r,
                        0.5 * plate_mass * r * r,
                    ),
                )),
        );

        let frame_body = world.insert_body(RigidBodyBuilder::fixed());
        let lmin = geometry.limits.stroke_min_length_m;
        let lmax = geometry.limits.stroke_max_length_m;
        let legs: [Leg; LEGS] = std::array::from_fn(|i| {
            let a = t_wb * to_glam_v(&geometry.base_anchors_m[i]);
            let p = t_wp * to_glam_v(&geometry.top_anchors_m[i]);
            let len = (p - a).length();
            let u = (p - a) / len;
            let q = DQuat::from_rotation_arc(DVec3::X, u);
            let cyl_len = 0.5 * lmin;
            let cylinder = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(Pose::from_parts(a, q))
                    .can_sleep(false)
                    .additional_mass_properties(MassProperties::new(
                        DVec3::new(0.5 * cyl_len, 0.0, 0.0),
                        d.cylinder_mass_kg,
                        rod_inertia(d.cylinder_mass_kg, cyl_len, 0.05),
                    )),
            );
            let rod_len = 0.5 * lmin;
            let piston = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(Pose::from_parts(p, q))
                    .can_sleep(false)
                    .additional_mass_properties(MassProperties::new(
                        DVec3::new(-0.5 * rod_len, 0.0, 0.0),
                        piston_mass,
                        rod_inertia(piston_mass, rod_len, 0.02),
                    )),
            );
            // Universal joint at the base: all translations and the twist about
            // the leg axis locked.
            let universal =
                GenericJointBuilder::new(JointAxesMask::LIN_AXES | JointAxesMask::ANG_X)
                    .local_frame1(Pose::from_parts(a, q))
                    .local_frame2(Pose::IDENTITY)
                    .contacts_enabled(false)
                    .build();
            world.insert_impulse_joint(frame_body, cylinder, universal);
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
                .local_anchor2(to_glam_v(&geometry.top_anchors_m[i]))
                .contacts_enabled(false)
                .build();
            world.insert_impulse_joint(piston, plate, spherical);
            Leg {
                cylinder,
                piston,
                base_world: a,
            }
        });

        let foot_h = build_foot(&mut world, plate, t_ps, t_wp * t_ps, foot, &bench.sensor);

        let mut bench_out = Self {
            world,
            geometry,
            t_wb,
            legs,
            plate,
            foot: foot_h,
            max_force_n,
            no_load_speed_mps: d.no_load_speed_mps,
            damping_n_s_per_m: d.viscous_damping_n_s_per_m,
            encoder_resolution_m: bench.encoders.resolution_m,
            command_n: [0.0; LEGS],
            applied_n: [0.0; LEGS],
            sensor: SensorModel::new(&bench.sensor),
            true_wrench: Wrench::default(),
            frame: SensorFrame::default(),
            tick: 0,
        };
        bench_out.frame = bench_out.sample_frame(false);
        Ok(bench_out)
    }

    /// The validated hexapod geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The neutral pose of the top plate (P in B).
    pub fn neutral_pose(&self) -> StewartPose {
        self.geometry.neutral_pose()
    }

    /// Ground truth: the top plate's pose P in B.
    pub fn plate_pose(&self) -> StewartPose {
        let t_wp = *self.world.bodies[self.plate].position();
        to_stewart_pose(&(self.t_wb.inverse() * t_wp))
    }

    /// The base frame in the world (`T_WB`): translation, m, and rotation.
    pub fn world_from_base(&self) -> StewartPose {
        to_stewart_pose(&self.t_wb)
    }

    /// Ground truth: true leg lengths (joint centre to joint centre), m.
    pub fn true_leg_lengths_m(&self) -> [f64; LEGS] {
        std::array::from_fn(|i| self.leg_state(i).0)
    }

    /// Ground truth: the wrench the foot exerted on the platform over the last
    /// tick, sensor frame (no noise, filter, bias, quantisation).
    pub fn true_wrench(&self) -> Wrench {
        self.true_wrench
    }

    /// Ground reaction on the foot (normal part, world frame, N) and the deepest
    /// penetration of a foot collider into the ground plate, m.
    pub fn ground_contact(&self) -> (Vector3<f64>, f64) {
        let (f, d) = ground_contact(&self.world, &self.foot);
        (to_na_v(f), d)
    }

    /// Height of the foot frame origin (interface) above the ground, m.
    pub fn foot_interface_height_m(&self) -> f64 {
        self.world.bodies[self.foot.keel].translation().z
    }

    /// Ground truth: velocity of the foot frame origin (the interface point,
    /// = sensor origin) in the world frame W, m/s (x forward, z up).
    pub fn foot_interface_velocity_mps(&self) -> Vector3<f64> {
        let keel = &self.world.bodies[self.foot.keel];
        to_na_v(keel.velocity_at_point(keel.translation()))
    }

    /// Clamps a point-like test weight of `mass_kg` to the keel at `position_m`
    /// in the foot frame F. Returns the new load mass, kg. Errors name
    /// `payload.mass_kg` (in (0, 500] kg) or `payload.position_m[i]` (+-0.5 m).
    pub fn add_payload(&mut self, mass_kg: f64, position_m: [f64; 3]) -> Result<f64, ConfigError> {
        crate::config::check_pos("payload.mass_kg", mass_kg, 500.0)?;
        for (i, &p) in position_m.iter().enumerate() {
            crate::config::check(&format!("payload.position_m[{i}]"), p, -0.5, 0.5)?;
        }
        Ok(crate::foot::attach_payload(
            &mut self.world,
            &mut self.foot,
            mass_kg,
            position_m,
        ))
    }

    /// Drive force limit, N.
    pub fn drive_max_force_n(&self) -> f64 {
        self.max_force_n
    }

    /// Mass below the sensor (foot + sensor lower half), kg.
    pub fn load_mass_kg(&self) -> f64 {
        self.foot.load_mass_kg
    }

    fn leg_state(&self, i: usize) -> (f64, f64, DVec3) {
        let leg = &self.legs[i];
        let piston = &self.world.bodies[leg.piston];
        let p = piston.translation();
        let d = p - leg.base_world;
        let len = d.length();
        let u = d / len;
        let v = piston.velocity_at_point(p).dot(u);
        (len, v, u)
    }

    fn drive_force(&self, i: usize, speed: f64) -> f64 {
        let mut f = self.command_n[i].clamp(-self.max_force_n, self.max_force_n);
        if let Some(v0) = self.no_load_speed_mps {
            if f * speed > 0.0 {
                let avail = self.max_force_n * (1.0 - speed.abs() / v0).max(0.0);
                f = f.clamp(-avail, avail);
            }
        }
        f
    }

    fn sample_frame(&mut self, sample_sensor: bool) -> SensorFrame {
        let mut len = [0.0; LEGS];
        let mut spd = [0.0; LEGS];
        for (i, (l, s)) in len.iter_mut().zip(spd.iter_mut()).enumerate() {
            let (li, si, _) = self.leg_state(i);
            *l = if self.encoder_resolution_m > 0.0 {
                (li / self.encoder_resolution_m).round() * self.encoder_resolution_m
            } else {
                li
            };
            *s = si;
        }
        let wrench = if sample_sensor {
            self.sensor.sample(&self.true_wrench)
        } else {
            Wrench::default()
        };
        SensorFrame {
            tick: self.tick,
            leg_length_m: len,
            leg_speed_mps: spd,
            drive_force_n: self.applied_n,
            wrench,
        }
    }

    fn check_finite(&self) -> Result<(), BenchError> {
        for (_, b) in self.world.bodies.iter() {
            let t = b.translation();
            if !(t.is_finite() && b.linvel().is_finite() && b.angvel().is_finite())
                || t.length() > 100.0
            {
                return Err(BenchError::Diverged {
                    tick: self.tick,
                    what: format!("rigid body state {t:?} is not finite or left the scene"),
                });
            }
        }
        if !self.true_wrench.is_finite() {
            return Err(BenchError::Diverged {
                tick: self.tick,
                what: "sensor wrench is not finite".into(),
            });
        }
        Ok(())
    }
}

impl Bench for VirtualBench {
    fn apply_leg_commands(&mut self, commands: &LegCommands) -> Result<(), BenchError> {
        for (leg, &value) in commands.force_n.iter().enumerate() {
            if !value.is_finite() {
                return Err(BenchError::NonFiniteCommand { leg, value });
            }
        }
        self.command_n = commands.force_n;
        Ok(())
    }

    fn step(&mut self) -> Result<(), BenchError> {
        for i in 0..LEGS {
            let (_, speed, u) = self.leg_state(i);
            let f = self.drive_force(i, speed);
            self.applied_n[i] = f;
            let total = f - self.damping_n_s_per_m * speed;
            let (cyl, pis) = (self.legs[i].cylinder, self.legs[i].piston);
            let b = &mut self.world.bodies[pis];
            b.reset_forces(false);
            b.add_force(u * total, true);
            let c = &mut self.world.bodies[cyl];
            c.reset_forces(false);
            c.add_force(-u * total, true);
        }
        self.world.step();
        self.tick += 1;
        self.true_wrench = sensor_wrench(&self.world, self.foot.sensor_joint);
        self.check_finite()?;
        self.frame = self.sample_frame(true);
        Ok(())
    }

    fn read_frame(&self) -> SensorFrame {
        self.frame
    }
}
