//! A foot test rig: the same foot and sensor as on the bench, hung from a mount
//! that is either moved on a prescribed path (displacement-controlled, like a
//! materials tester) or pressed with a prescribed force (a weightless slider
//! on a vertical prismatic guide). Used for the static checks and the
//! force-deflection curves of the feet, without the platform in the load path.
//!
//! Frames: world W (z up, origin on the ground plate's surface); the mount's
//! body frame coincides with the sensor frame S and the foot frame F (level,
//! x forward). `mount_height_m` is the height of S above the ground; the sole
//! touches the ground when it equals the foot height.

use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::prelude::*;
use transfer::{Wrench, BASE_TICK_S};
use vpp_model::params::{check, Range};

use crate::config::{check_payload, BenchConfig, ConfigError, FootConfig};
use crate::foot::{attach_payload, build_foot, ground_contact, sensor_wrench, FootHandles};
use crate::scene::{configure_world, insert_ground_plate};
use crate::sensor::SensorModel;

/// What the foot stands on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RigSupport {
    /// The full ground plate (`ground.half_length_m` x `ground.half_width_m`).
    Plate,
    /// A narrow strip (x extent `2 * half_length_m`, full plate width) centred
    /// under the heel contact: only the heel is loaded.
    UnderHeel {
        /// Half length of the strip along x, m.
        half_length_m: f64,
    },
    /// A narrow strip centred under the toe contact: only the forefoot is
    /// loaded.
    UnderToe {
        /// Half length of the strip along x, m.
        half_length_m: f64,
    },
}

/// How the rig's mount is driven.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RigMode {
    /// Mount height prescribed every tick ([`FootRig::set_mount_height_m`]).
    Displacement,
    /// Mount pressed down with a force ([`FootRig::set_press_force_n`]); the
    /// mount is weightless and slides on a frictionless vertical guide with
    /// viscous damping `damping_n_s_per_m` (N s/m) to settle.
    Force {
        /// Damping of the guide, N s/m.
        damping_n_s_per_m: f64,
    },
}

/// A command for the other mode of the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the rig is not {wanted}-driven (see `RigMode`)")]
pub struct RigModeError {
    /// The mode the command needs.
    pub wanted: &'static str,
}

/// The rig.
pub struct FootRig {
    world: PhysicsWorld,
    mount: RigidBodyHandle,
    foot: FootHandles,
    foot_cfg: FootConfig,
    mode: RigMode,
    press_force_n: f64,
    sensor: SensorModel,
    reading: Wrench,
    tick: u64,
}

impl FootRig {
    /// A rig with the sole `clearance_m` above the full ground plate, using the
    /// physics, ground and sensor settings of `bench`. See [`FootRig::with_support`].
    pub fn new(
        bench: &BenchConfig,
        foot: &FootConfig,
        mode: RigMode,
        clearance_m: f64,
    ) -> Result<Self, ConfigError> {
        Self::with_support(bench, foot, mode, clearance_m, RigSupport::Plate)
    }

    /// A rig with the sole `clearance_m` above `support`.
    ///
    /// Validates `bench`, `foot`, the rig's own values (`rig.clearance_m` in
    /// [0, 0.5] m, `rig.force.damping_n_s_per_m` in (0, 1e6] N s/m,
    /// `rig.support.half_length_m` in (0, 0.1] m) and returns an error naming
    /// the offending key.
    pub fn with_support(
        bench: &BenchConfig,
        foot: &FootConfig,
        mode: RigMode,
        clearance_m: f64,
        support: RigSupport,
    ) -> Result<Self, ConfigError> {
        bench.validate()?;
        foot.validate()?;
        check("rig.clearance_m", clearance_m, Range::closed(0.0, 0.5, "m"))?;
        if let RigMode::Force { damping_n_s_per_m } = mode {
            let range = Range::positive(1e6, "N s/m");
            check("rig.force.damping_n_s_per_m", damping_n_s_per_m, range)?;
        }
        let g = &bench.ground;
        // Ground collider: half extents and centre (x) of its top surface.
        let support_range = Range::positive(0.1, "m");
        let (half_x_m, centre_x_m) = match support {
            RigSupport::Plate => (g.half_length_m, 0.0),
            RigSupport::UnderHeel { half_length_m } => {
                check("rig.support.half_length_m", half_length_m, support_range)?;
                (half_length_m, -foot.heel_length_m)
            }
            RigSupport::UnderToe { half_length_m } => {
                check("rig.support.half_length_m", half_length_m, support_range)?;
                (half_length_m, foot.forefoot_length_m)
            }
        };
        let mut world = PhysicsWorld::new();
        configure_world(&mut world, bench);
        let ground = insert_ground_plate(&mut world, g, half_x_m, centre_x_m);
        let z0 = foot.height_m + clearance_m;
        let pose = Pose::from_translation(DVec3::new(0.0, 0.0, z0));
        let mount = match mode {
            RigMode::Displacement => {
                world.insert_body(RigidBodyBuilder::kinematic_position_based().pose(pose))
            }
            RigMode::Force { damping_n_s_per_m } => {
                let m = world.insert_body(
                    RigidBodyBuilder::dynamic()
                        .pose(pose)
                        .can_sleep(false)
                        .gravity_scale(0.0)
                        .additional_mass_properties(MassProperties::new(
                            DVec3::ZERO,
                            1.0,
                            DVec3::splat(0.01),
                        )),
                );
                // Vertical guide, no rotation; damping as a velocity motor.
                let guide = PrismaticJointBuilder::new(DVec3::Z)
                    .local_anchor1(DVec3::new(0.0, 0.0, z0))
                    .local_anchor2(DVec3::ZERO)
                    .motor_model(MotorModel::ForceBased)
                    .motor_velocity(0.0, damping_n_s_per_m)
                    .contacts_enabled(false)
                    .build();
                world.insert_impulse_joint(ground, m, guide);
                m
            }
        };
        let foot_h = build_foot(&mut world, mount, Pose::IDENTITY, pose, foot, &bench.sensor);
        Ok(Self {
            world,
            mount,
            foot: foot_h,
            foot_cfg: foot.clone(),
            mode,
            press_force_n: 0.0,
            sensor: SensorModel::new(&bench.sensor),
            reading: Wrench::default(),
            tick: 0,
        })
    }

    /// Clamps a point-like test weight of `mass_kg` to the keel at
    /// `position_m` in the foot frame F (x forward, y left, z up, origin at the
    /// sensor origin). Returns the new load mass (everything below the sensor),
    /// kg. Errors name `payload.mass_kg` (in (0, 500] kg) or
    /// `payload.position_m[i]` (within +-0.5 m).
    pub fn add_payload(&mut self, mass_kg: f64, position_m: [f64; 3]) -> Result<f64, ConfigError> {
        check_payload(mass_kg, position_m)?;
        Ok(attach_payload(
            &mut self.world,
            &mut self.foot,
            mass_kg,
            position_m,
        ))
    }

    /// Prescribes the mount height for the next tick (displacement mode), m. A force-driven
    /// rig refuses it (nothing changes).
    pub fn set_mount_height_m(&mut self, z_m: f64) -> Result<(), RigModeError> {
        if self.mode != RigMode::Displacement {
            return Err(RigModeError {
                wanted: "displacement",
            });
        }
        self.world.bodies[self.mount].set_next_kinematic_translation(DVec3::new(0.0, 0.0, z_m));
        Ok(())
    }

    /// Prescribes the mount pose for the next tick (displacement mode): its
    /// height above the ground, m, and its pitch about the world's y axis, rad
    /// (the pylon tilted, as the platform tilts it in a gait). A force-driven rig
    /// refuses it (nothing changes).
    pub fn set_mount_pose(&mut self, z_m: f64, pitch_rad: f64) -> Result<(), RigModeError> {
        if self.mode != RigMode::Displacement {
            return Err(RigModeError {
                wanted: "displacement",
            });
        }
        let pose = Pose::from_parts(
            DVec3::new(0.0, 0.0, z_m),
            DQuat::from_axis_angle(DVec3::Y, pitch_rad),
        );
        self.world.bodies[self.mount].set_next_kinematic_position(pose);
        Ok(())
    }

    /// Sets the downward press force on the mount (force mode), N. A displacement-driven rig
    /// refuses it (nothing changes).
    pub fn set_press_force_n(&mut self, f_n: f64) -> Result<(), RigModeError> {
        if !matches!(self.mode, RigMode::Force { .. }) {
            return Err(RigModeError { wanted: "force" });
        }
        self.press_force_n = f_n;
        Ok(())
    }

    /// Advances one base tick.
    pub fn step(&mut self) {
        if matches!(self.mode, RigMode::Force { .. }) {
            let b = &mut self.world.bodies[self.mount];
            b.reset_forces(false);
            b.add_force(DVec3::new(0.0, 0.0, -self.press_force_n), true);
        }
        self.world.step();
        self.tick += 1;
        let w = self.true_wrench();
        self.reading = self.sensor.sample(&w);
    }

    /// Mount (sensor origin) height above the ground, m.
    pub fn mount_height_m(&self) -> f64 {
        self.world.bodies[self.mount].translation().z
    }

    /// Keel origin (foot frame F) height above the ground, m.
    pub fn keel_height_m(&self) -> f64 {
        self.world.bodies[self.foot.keel].translation().z
    }

    /// True wrench on the mount, sensor frame (here parallel to the world).
    pub fn true_wrench(&self) -> Wrench {
        sensor_wrench(&self.world, self.foot.sensor_joint)
    }

    /// The sensor model's reading of the last tick.
    pub fn reading(&self) -> Wrench {
        self.reading
    }

    /// Ground reaction on the foot (normal part, world, N) and the deepest
    /// penetration, m.
    pub fn ground_contact(&self) -> (DVec3, f64) {
        ground_contact(&self.world, &self.foot)
    }

    /// Mass of everything below the sensor, kg.
    pub fn load_mass_kg(&self) -> f64 {
        self.foot.load_mass_kg
    }

    /// The foot config.
    pub fn foot(&self) -> &FootConfig {
        &self.foot_cfg
    }

    /// Ticks done.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Time simulated, s.
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * BASE_TICK_S
    }

    /// Gravity magnitude, m/s^2.
    pub fn gravity_mps2(&self) -> f64 {
        -self.world.gravity.z
    }
}
