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
//!
//! # Fidelity (`physics.fidelity`)
//!
//! The sensor joint, the foot, the ground plate, the sensor model, the solver
//! settings, the drive law (`F = clamp(F_cmd, +-F_max)`, limited in the
//! direction of motion to `F_max (1 - |v| / v_0)`, minus viscous friction) and
//! the encoders are the same code in both; the platform differs:
//!
//! * **full** (the default when the key is absent): per leg a cylinder body
//!   on a universal joint at the base (twist locked), a piston body on a
//!   prismatic joint in it, end stops
//!   as the prismatic joint's limits, a spherical joint to the 25 kg top plate;
//!   the drive force acts between piston and cylinder. 16 dynamic bodies and 21
//!   joints, the foot's included.
//! * **lean** (the shipped bench configs' choice): the top plate is the
//!   platform's one dynamic body (4 dynamic bodies and 3 joints, the foot's
//!   included). Each leg is a
//!   force element from its fixed base anchor to its top anchor: the drive
//!   force and viscous friction at the top anchor along the unit vector base
//!   -> top anchor, the reaction into the fixed frame; the end stops are stiff
//!   one-sided spring-dampers (2e7 N/m, 1e4 N s/m) while a leg is outside
//!   `[stroke_min, stroke_max]` (0.01 mm deep at rest under a 150 N drive;
//!   the full scene's limits are rigid constraints). The piston's mass is a
//!   point mass at the top anchor; the weights of cylinder and piston put on
//!   the top joint the sideways force they put there in the full scene (a
//!   rigid leg pivoting at the base), so the statics are the full scene's.
//!   Leg lengths and speeds come from the plate's pose and twist by exact
//!   geometry (`|top anchor - base anchor|`, the top anchor's velocity along
//!   the leg), quantised by the same encoders. About a third of full's cost
//!   per tick; the rest is the foot, the sensor joint and the contacts, which
//!   both share (the foot rig alone costs 92 % of a lean tick).
//!
//! What lean leaves out, and why that is small: the legs' inertia about their
//! base joints (a leg rotating sideways is worth ~1.8 kg at its top anchor,
//! lean puts the piston's 2.5 kg there, in every direction: along the leg
//! exact, sideways ~0.7 kg per leg too heavy, on a ~41 kg platform), the
//! gyroscopic and Coriolis terms of the rotating legs (quadratic in the leg
//! rates, below 0.5 m/s), the joints' compliance (rapier's joint constraints
//! yield by um) and any joint friction (the full scene has none either: its
//! joints are ideal; the drives' viscous friction is in both). Measured against
//! full (`tests/lean.rs`): on a 2 Hz, 20 mm sine in the air the plates stay
//! within 0.001 mm and the true force within 0.03 N; pressing the foot 5 mm
//! and rolling it +-10 deg, within 0.012 mm, 0.03 mrad and 4.3 N (1.5 % of the
//! 294 N body weight); a 10 mm sideways step overshoots 9.0 % (full 7.1 %).
//! Per tick (foot in contact): lean 14 us, full 43 us on the project's 2-core
//! machine with the other core busy (183k vs 593k instructions).

use nalgebra::Vector3;
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::prelude::*;
use stewart::{Geometry, Pose as StewartPose, StewartConfig, LEGS};
use transfer::{Bench, BenchError, LegCommands, SensorFrame, Wrench};

use crate::config::{BenchConfig, ConfigError, Fidelity, FootConfig};
use crate::foot::{build_foot, ground_contact, sensor_wrench, FootHandles};
use crate::legs::{insert_full_legs, LeanLegs, LegBodies, LegMasses};
use crate::mount::MountFrames;
use crate::scene::{configure_world, insert_ground_plate, to_glam_v, to_na_v, to_stewart_pose};
use crate::sensor::SensorModel;

/// The legs in the scene, per fidelity.
#[derive(Debug, Clone)]
enum Legs {
    /// Cylinder and piston bodies on joints.
    Full([LegBodies; LEGS]),
    /// Force elements on the plate.
    Lean(LeanLegs),
}

/// The drives' plant parameters.
#[derive(Debug, Clone, Copy)]
struct Drives {
    max_force_n: f64,
    no_load_speed_mps: Option<f64>,
    damping_n_s_per_m: f64,
}

/// The top plate's own mass properties: a disk of `mass_kg` and `radius_m`,
/// CoM at the P origin.
fn plate_disk(mass_kg: f64, radius_m: f64) -> MassProperties {
    let (m, r) = (mass_kg, radius_m);
    MassProperties::new(
        DVec3::ZERO,
        m,
        DVec3::new(0.25 * m * r * r, 0.25 * m * r * r, 0.5 * m * r * r),
    )
}

/// Inserts the top plate at `t_wp` with `mass`.
fn insert_plate(world: &mut PhysicsWorld, t_wp: Pose, mass: MassProperties) -> RigidBodyHandle {
    world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(t_wp)
            .can_sleep(false)
            .additional_mass_properties(mass),
    )
}

/// Inserts the top plate and the legs in `bench.physics.fidelity`: full, the
/// plate (a disk) and the leg bodies and joints; lean, the plate with the legs'
/// lumped masses.
fn insert_platform(
    world: &mut PhysicsWorld,
    bench: &BenchConfig,
    geometry: &Geometry,
    base_world: &[DVec3; LEGS],
    frames: &MountFrames,
) -> (RigidBodyHandle, Legs) {
    let d = &bench.drives;
    let masses = LegMasses {
        cylinder_kg: d.cylinder_mass_kg,
        piston_kg: d.piston_mass_kg.unwrap_or(geometry.leg_moving_mass_kg),
    };
    let disk = plate_disk(
        d.top_plate_mass_kg.unwrap_or(geometry.platform_mass_kg),
        bench.mount.top_plate_radius_m,
    );
    match bench.physics.fidelity {
        Fidelity::Full => {
            let plate = insert_plate(world, frames.t_wp, disk);
            let legs = insert_full_legs(world, plate, geometry, base_world, frames.t_wp, masses);
            (plate, Legs::Full(legs))
        }
        Fidelity::Lean => {
            let mut lean = LeanLegs::new(geometry, masses, world.gravity);
            let mass = disk + lean.lumped_mass_properties();
            lean.set_plate_com(mass.local_com);
            (insert_plate(world, frames.t_wp, mass), Legs::Lean(lean))
        }
    }
}

/// The virtual bench (implements [`transfer::Bench`]).
pub struct VirtualBench {
    world: PhysicsWorld,
    geometry: Geometry,
    fidelity: Fidelity,
    t_wb: Pose,
    /// Base anchors in the world, m.
    base_world: [DVec3; LEGS],
    legs: Legs,
    plate: RigidBodyHandle,
    foot: FootHandles,
    drives: Drives,
    encoder_resolution_m: f64,
    command_n: [f64; LEGS],
    applied_n: [f64; LEGS],
    sensor: SensorModel,
    true_wrench: Wrench,
    frame: SensorFrame,
    tick: u64,
}

impl VirtualBench {
    /// Builds the bench at the platform's neutral pose, at rest, in the
    /// fidelity `bench.physics.fidelity`.
    pub fn new(
        stewart: &StewartConfig,
        bench: &BenchConfig,
        foot: &FootConfig,
    ) -> Result<Self, ConfigError> {
        bench.validate()?;
        foot.validate()?;
        let geometry = Geometry::new(&stewart.geometry, &stewart.legs)?;
        let d = &bench.drives;
        let drives = Drives {
            max_force_n: d.max_force_n.unwrap_or(geometry.limits.max_force_n),
            no_load_speed_mps: d.no_load_speed_mps,
            damping_n_s_per_m: d.viscous_damping_n_s_per_m,
        };
        let mut world = PhysicsWorld::new();
        configure_world(&mut world, bench);
        let g = &bench.ground;
        insert_ground_plate(&mut world, g, g.half_length_m, 0.0);
        let frames = MountFrames::new(&geometry, &bench.mount, foot);
        let base_world: [DVec3; LEGS] =
            std::array::from_fn(|i| frames.t_wb * to_glam_v(&geometry.base_anchors_m[i]));
        let (plate, legs) = insert_platform(&mut world, bench, &geometry, &base_world, &frames);
        let foot_h = build_foot(
            &mut world,
            plate,
            frames.t_ps,
            frames.t_wp * frames.t_ps,
            foot,
            &bench.sensor,
        );
        let mut bench_out = Self {
            world,
            geometry,
            fidelity: bench.physics.fidelity,
            t_wb: frames.t_wb,
            base_world,
            legs,
            plate,
            foot: foot_h,
            drives,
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

    /// The fidelity the bench simulates the platform in.
    pub fn fidelity(&self) -> Fidelity {
        self.fidelity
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
        crate::config::check_payload(mass_kg, position_m)?;
        Ok(crate::foot::attach_payload(
            &mut self.world,
            &mut self.foot,
            mass_kg,
            position_m,
        ))
    }

    /// Drive force limit, N.
    pub fn drive_max_force_n(&self) -> f64 {
        self.drives.max_force_n
    }

    /// Mass below the sensor (foot + sensor lower half), kg.
    pub fn load_mass_kg(&self) -> f64 {
        self.foot.load_mass_kg
    }

    /// Leg `i`'s length (base to top joint centre), speed (positive extending)
    /// and unit vector base -> top anchor, in the world; `p` its top anchor.
    fn leg_state_at(&self, i: usize) -> (f64, f64, DVec3, DVec3) {
        let (body, p) = match &self.legs {
            Legs::Full(bodies) => {
                let piston = &self.world.bodies[bodies[i].piston];
                (piston, piston.translation())
            }
            Legs::Lean(lean) => {
                let plate = &self.world.bodies[self.plate];
                (plate, lean.top_anchor_world(plate.position(), i))
            }
        };
        let d = p - self.base_world[i];
        let len = d.length();
        let u = d / len;
        let v = body.velocity_at_point(p).dot(u);
        (len, v, u, p)
    }

    fn leg_state(&self, i: usize) -> (f64, f64, DVec3) {
        let (len, v, u, _) = self.leg_state_at(i);
        (len, v, u)
    }

    fn drive_force(&self, i: usize, speed: f64) -> f64 {
        let max = self.drives.max_force_n;
        let mut f = self.command_n[i].clamp(-max, max);
        if let Some(v0) = self.drives.no_load_speed_mps {
            if f * speed > 0.0 {
                let avail = max * (1.0 - speed.abs() / v0).max(0.0);
                f = f.clamp(-avail, avail);
            }
        }
        f
    }

    /// Full scene: each drive's force (plus viscous friction) on its piston,
    /// the reaction on its cylinder.
    fn apply_full_leg_forces(&mut self, bodies: &[LegBodies; LEGS]) {
        for (i, leg) in bodies.iter().enumerate() {
            let (_, speed, u) = self.leg_state(i);
            let f = self.drive_force(i, speed);
            self.applied_n[i] = f;
            let total = f - self.drives.damping_n_s_per_m * speed;
            let b = &mut self.world.bodies[leg.piston];
            b.reset_forces(false);
            b.add_force(u * total, true);
            let c = &mut self.world.bodies[leg.cylinder];
            c.reset_forces(false);
            c.add_force(-u * total, true);
        }
    }

    /// Lean scene: each leg's drive force, viscous friction and end stop along
    /// the leg at its top anchor, plus the legs' gravity correction
    /// ([`LeanLegs`]), on the plate; the reactions go into the fixed frame.
    fn apply_lean_leg_forces(&mut self) {
        let Legs::Lean(lean) = &self.legs else {
            unreachable!("lean legs")
        };
        // About the plate's centre of mass, from its pose: rapier's own
        // world CoM is not set before the first step.
        let com = lean.plate_com_world(self.world.bodies[self.plate].position());
        let (mut force, mut torque) = (DVec3::ZERO, DVec3::ZERO);
        let mut applied_n = [0.0; LEGS];
        for (i, a) in applied_n.iter_mut().enumerate() {
            let (len, speed, u, p) = self.leg_state_at(i);
            let f = self.drive_force(i, speed);
            *a = f;
            let along =
                f - self.drives.damping_n_s_per_m * speed + lean.end_stop_force_n(len, speed);
            let leg = u * along + lean.gravity_correction_n(u, len);
            force += leg;
            torque += (p - com).cross(leg);
        }
        self.applied_n = applied_n;
        let plate = &mut self.world.bodies[self.plate];
        plate.reset_forces(false);
        plate.reset_torques(false);
        plate.add_force(force, true);
        plate.add_torque(torque, true);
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
        match &self.legs {
            Legs::Full(bodies) => {
                let bodies = *bodies;
                self.apply_full_leg_forces(&bodies);
            }
            Legs::Lean(_) => self.apply_lean_leg_forces(),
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
