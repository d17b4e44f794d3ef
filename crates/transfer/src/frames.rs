//! From the sagittal model to the bench's 3-D frames and back (Fig. 2 of the paper: the
//! "transfer" of motion and force between the numerical and the experimental part).
//!
//! Frames (see ARCHITECTURE.md, "transfer"):
//!
//! * **Model** (vpp-model): `x` forward, `y` up, ground `y = 0`, `z` out of the page, which is
//!   the walker's right side. Angles counter-clockwise positive about `z`.
//! * **W, bench world**: `x` forward, `y` left, `z` up, ground plate surface `z = 0`. The model's
//!   sagittal plane is W's `x-z` plane: model `x -> x_W`, model `y -> z_W`, model `z -> -y_W`.
//!   Out-of-plane motion (`y_W`, roll, yaw) is held at neutral.
//! * **Ground anchor**: the bench's range is a hexapod's stroke, so the bench sees the ground in
//!   a frame anchored at the model's foot point: `x_W = x_IFP - x_FP,R + ground_origin_x_m`.
//!   In stance `x_FP,R` is fixed where the foot landed; in swing it is the point where the
//!   swing axis (held at alpha_0) meets the ground, the landing point the model predicts, so
//!   the anchor moves with the hip until the foot lands and is fixed again at each touch-down.
//! * **S, sensor** (= the foot's interface frame F on the virtual bench): its origin is the
//!   interface point, `z_S` along the pylon (the leg axis, upwards), `x_S` forward, `y_S = y_W`.
//!   The foot pose is `T_WS = Trans(x, 0, z) RotY(pitch)` with `pitch = alpha_R - pi/2`
//!   (`alpha_R` of Appendix A: the pylon leans back, top behind, at touch-down).
//! * **B, P**: stewart's base and top-plate frames; the [`Mounting`] gives `T_WB` and `T_PS`, so
//!   the stewart pose is `T_BP = T_WB^-1 T_WS T_PS^-1`.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use stewart::Pose;
use vpp_model::{InterfaceCommand, InterfaceWrench};

use crate::bench::Wrench;

/// The foot's pose in the bench's sagittal plane: the interface point (sensor origin) in W and
/// the pylon's tilt about `y_W`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SagittalPose {
    /// Interface point, forward, m (W frame).
    pub x_m: f64,
    /// Interface point height above the ground plate, m.
    pub z_m: f64,
    /// Rotation of the sensor frame about `y_W`, rad; `alpha_R - pi/2` (negative: the pylon's
    /// top leans back).
    pub pitch_rad: f64,
}

impl SagittalPose {
    /// As an array `[x, z, pitch]` (m, m, rad).
    pub fn to_array(&self) -> [f64; 3] {
        [self.x_m, self.z_m, self.pitch_rad]
    }

    /// From `[x, z, pitch]` (m, m, rad).
    pub fn from_array(a: [f64; 3]) -> Self {
        Self {
            x_m: a[0],
            z_m: a[1],
            pitch_rad: a[2],
        }
    }

    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    /// The foot pose the model commands, in the bench frame anchored at its foot point (module
    /// docs): `x = x_IFP - x_FP,R + ground_origin_x_m`, `z = y_IFP`,
    /// `pitch = atan2(e_up,x, e_up,y)` with `e_up = -axis_down`, i.e. `alpha_R - pi/2`.
    pub fn from_command(command: &InterfaceCommand, ground_origin_x_m: f64) -> Self {
        let up = [-command.axis_down[0], -command.axis_down[1]];
        Self {
            x_m: command.position_m[0] - command.foot_point_x_m + ground_origin_x_m,
            z_m: command.position_m[1],
            pitch_rad: up[0].atan2(up[1]),
        }
    }

    /// `T_WS` as an isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.x_m, 0.0, self.z_m),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.pitch_rad),
        )
    }

    /// The sagittal part of a sensor pose in W (its out-of-plane part is dropped).
    pub fn from_isometry(t_ws: &Isometry3<f64>) -> Self {
        let z_s = t_ws.rotation * Vector3::z();
        Self {
            x_m: t_ws.translation.vector.x,
            z_m: t_ws.translation.vector.z,
            pitch_rad: z_s.x.atan2(z_s.z),
        }
    }
}

/// The sole of the foot on the bench, in the sensor frame S: what a bench knows of its foot's
/// roll-over (its lowest sole points). The model's foot is a point `h_f` below the interface
/// point along the leg axis; a real foot rests on its heel or its toe when tilted, which lifts
/// the interface point (at 15 deg, a heel 55 mm behind the axis by 14 mm, a toe 130 mm ahead by
/// 34 mm). [`FootGeometry::bench_height_m`] maps the model's axial compression onto the foot
/// below its unloaded contact height at the same pitch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FootGeometry {
    /// Heel contact point behind the pylon axis, m (>= 0; 0: on the axis, an axial foot).
    pub heel_length_m: f64,
    /// Toe contact point ahead of the pylon axis, m (>= 0; 0: on the axis, an axial foot).
    pub forefoot_length_m: f64,
    /// Sole below the interface point, m (> 0).
    pub height_m: f64,
    /// The foot's axial stiffness pressed flat, N/m, as characterised on a stiffness test
    /// (`None`: unknown or rigid). The force correction's default estimate.
    pub axial_stiffness_n_per_m: Option<f64>,
}

impl FootGeometry {
    /// Height of the interface point above the ground when the unloaded foot, tilted by
    /// `pitch_rad` about `y_W`, just touches it with its lowest sole point (heel, toe or the
    /// flat sole between), m.
    pub fn contact_height_m(&self, pitch_rad: f64) -> f64 {
        let (s, c) = pitch_rad.sin_cos();
        // A sole point (x, -h) in S lies x sin(pitch) + h cos(pitch) below the interface point.
        let heel = -self.heel_length_m * s + self.height_m * c;
        let toe = self.forefoot_length_m * s + self.height_m * c;
        heel.max(toe)
    }

    /// The foot's compression along the pylon at the bench pose `pose`, m: how far below its
    /// unloaded contact height at that pitch the interface point is, along the pylon,
    /// `(contact_height(pitch) - z) / cos(pitch)` (negative: in the air). For a sole point on
    /// the axis (an axial foot) this is the analytic foot's `h_f - z / cos(pitch)`.
    pub fn axial_compression_m(&self, pose: &SagittalPose) -> f64 {
        (self.contact_height_m(pose.pitch_rad) - pose.z_m) / pose.pitch_rad.cos()
    }

    /// The bench height of the interface point for a model command: the model's compression
    /// along its leg axis, `c = h_f - y_IFP / sin(alpha)` (the analytic foot's), taken off the
    /// foot's unloaded contact height at the same pitch: `z = contact_height(pitch) - c`. At a
    /// vertical pylon this is `y_IFP`.
    pub fn bench_height_m(&self, command: &InterfaceCommand, model_foot_height_m: f64) -> f64 {
        let down_y = -command.axis_down[1];
        let along_axis = command.position_m[1] / down_y.max(1e-6);
        let pitch = (-command.axis_down[0]).atan2(-command.axis_down[1]);
        self.contact_height_m(pitch) - (model_foot_height_m - along_axis)
    }
}

/// Where the platform sits in the bench world: the calibration a bench reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mounting {
    /// `T_WB`: stewart's base frame in the bench world.
    pub world_from_base: Isometry3<f64>,
    /// `T_PS`: the sensor frame (interface point, pylon axis) in the top-plate frame.
    pub plate_from_sensor: Isometry3<f64>,
}

impl Mounting {
    /// The stewart pose (P in B) that puts the sensor frame at `foot`:
    /// `T_BP = T_WB^-1 T_WS T_PS^-1`.
    pub fn plate_pose(&self, foot: &SagittalPose) -> Pose {
        let t_bp =
            self.world_from_base.inverse() * foot.to_isometry() * self.plate_from_sensor.inverse();
        Pose::from_isometry(&t_bp)
    }

    /// The foot's sagittal pose for a plate pose (P in B): `T_WS = T_WB T_BP T_PS`.
    pub fn foot_pose(&self, plate: &Pose) -> SagittalPose {
        SagittalPose::from_isometry(
            &(self.world_from_base * plate.to_isometry() * self.plate_from_sensor),
        )
    }
}

/// The sensor wrench in the model's leg frame (Eq. (8) and (12) take these components).
///
/// The sensor frame is the leg frame: `z_S` is the pylon axis, upwards, so the model's
/// `parallel` direction (hip -> foot) is `-z_S`, its `perpendicular` direction (the axis turned
/// +90 deg about the model's `z`) is `+x_S`, and the model's `z` is `-y_S`:
///
/// * `F_int,par = -F_z,S`: negative when the ground pushes the foot up (loaded), the sign
///   Eq. (8) `m_IFP l_u'' = F_int,par - F_u` expects of a force pushing the interface point
///   toward the hip;
/// * `F_int,perp = +F_x,S` (Eq. (12) adds it to the hip controller's `F_tau,R`);
/// * `M_int = -T_y,S`, the moment about the interface point (logged, not used, as in the paper).
///
/// `contact` is not set here (that is the contact detector's job).
pub fn interface_wrench(sensor: &Wrench) -> InterfaceWrench {
    InterfaceWrench {
        force_parallel_n: -sensor.force_n[2],
        force_perpendicular_n: sensor.force_n[0],
        moment_n_m: -sensor.torque_nm[1],
        contact: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::FRAC_PI_2;

    fn mounting() -> Mounting {
        // The virtual bench's: base 0.99 m up, flipped; sensor 40 mm below the plate, flipped.
        let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI);
        Mounting {
            world_from_base: Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.99), flip),
            plate_from_sensor: Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.04), flip),
        }
    }

    #[test]
    fn command_at_touch_down_leans_the_pylon_back() {
        // alpha = 75 deg: axis_down = (cos 75, -sin 75); hip behind, foot ahead.
        let a = 75f64.to_radians();
        let cmd = InterfaceCommand {
            position_m: [10.0 - 0.16 * a.cos(), 0.16 * a.sin()],
            axis_down: [a.cos(), -a.sin()],
            foot_point_x_m: 10.0,
            ..Default::default()
        };
        let s = SagittalPose::from_command(&cmd, 0.0);
        assert!((s.x_m + 0.16 * a.cos()).abs() < 1e-12, "{s:?}");
        assert!((s.z_m - 0.16 * a.sin()).abs() < 1e-12);
        assert!((s.pitch_rad - (a - FRAC_PI_2)).abs() < 1e-12);
        // The pylon's top (z_S) points back and up: the hip side.
        let z_s = s.to_isometry().rotation * Vector3::z();
        assert!((z_s.x + a.cos()).abs() < 1e-12 && (z_s.z - a.sin()).abs() < 1e-12);
    }

    #[test]
    fn plate_pose_round_trip_and_neutral() {
        let m = mounting();
        // Sensor 0.99 - 0.7 - 0.04 = 0.25 m above the ground at the neutral plate pose.
        let neutral = Pose::from_translation_m(Vector3::new(0.0, 0.0, 0.7));
        let s = m.foot_pose(&neutral);
        assert!(s.x_m.abs() < 1e-12 && (s.z_m - 0.25).abs() < 1e-12 && s.pitch_rad.abs() < 1e-12);
        let foot = SagittalPose {
            x_m: 0.03,
            z_m: 0.15,
            pitch_rad: -0.2,
        };
        let p = m.plate_pose(&foot);
        let back = m.foot_pose(&p);
        for (a, b) in back.to_array().iter().zip(foot.to_array()) {
            assert!((a - b).abs() < 1e-12, "{back:?}");
        }
        // Hand-computed: the plate origin is 40 mm above the sensor along the tilted pylon,
        // i.e. at W (0.03 + 0.04 sin(-0.2), 0.15 + 0.04 cos(-0.2)); B = flipped about x, 0.99 up.
        let px = 0.03 + 0.04 * (-0.2f64).sin();
        let pz = 0.15 + 0.04 * (-0.2f64).cos();
        assert!((p.translation_m.x - px).abs() < 1e-12);
        assert!((p.translation_m.y).abs() < 1e-12);
        assert!((p.translation_m.z - (0.99 - pz)).abs() < 1e-12);
    }

    #[test]
    fn an_axial_foot_s_compression_is_the_analytic_foot_s() {
        // A sole point on the axis: `h_f - z / cos(pitch)`, the distance to the ground along the
        // axis taken off the foot's height.
        let f = FootGeometry {
            heel_length_m: 0.0,
            forefoot_length_m: 0.0,
            height_m: 0.16,
            axial_stiffness_n_per_m: Some(60_000.0),
        };
        for pitch in [-0.3, 0.0, 0.25, 0.4] {
            for z in [0.14, 0.155, 0.17] {
                let pose = SagittalPose {
                    x_m: 0.02,
                    z_m: z,
                    pitch_rad: pitch,
                };
                let analytic = 0.16 - z / f64::cos(pitch);
                assert!((f.axial_compression_m(&pose) - analytic).abs() < 1e-15);
            }
        }
        // A heel-and-toe foot at a flat pylon: its contact height less the height.
        let heel_toe = FootGeometry {
            heel_length_m: 0.055,
            forefoot_length_m: 0.13,
            ..f
        };
        let flat = SagittalPose {
            x_m: 0.0,
            z_m: 0.155,
            pitch_rad: 0.0,
        };
        assert!((heel_toe.axial_compression_m(&flat) - 0.005).abs() < 1e-15);
    }

    #[test]
    fn rollover_height_of_heel_and_toe() {
        let f = FootGeometry {
            heel_length_m: 0.055,
            forefoot_length_m: 0.13,
            height_m: 0.16,
            axial_stiffness_n_per_m: None,
        };
        assert!((f.contact_height_m(0.0) - 0.16).abs() < 1e-15);
        let b = 15f64.to_radians();
        // Heel strike (pylon top back, pitch -15 deg): the heel is lower by l_h sin 15 deg.
        let heel = 0.055 * b.sin() + 0.16 * b.cos();
        assert!((f.contact_height_m(-b) - heel).abs() < 1e-15);
        // Toe-off: on the toe, 0.13 sin 15 deg = 34 mm higher than the point foot's circle.
        let toe = 0.13 * b.sin() + 0.16 * b.cos();
        assert!((f.contact_height_m(b) - toe).abs() < 1e-15);
        // The model's foot just touching (compression 0) at alpha = 75 deg maps to the heel just
        // touching; 3 mm of model compression to 3 mm below it.
        let a = 75f64.to_radians();
        for c in [0.0, 0.003] {
            let cmd = InterfaceCommand {
                position_m: [0.0, (0.16 - c) * a.sin()],
                axis_down: [a.cos(), -a.sin()],
                ..Default::default()
            };
            let z = f.bench_height_m(&cmd, 0.16);
            assert!((z - (heel - c)).abs() < 1e-12, "{z} vs {}", heel - c);
        }
    }

    #[test]
    fn loaded_foot_gives_negative_parallel_force() {
        // Ground pushes the foot up (+z_S) with 300 N and back (-x_S) with 20 N; a CoP ahead of
        // the interface point gives a moment about -y_S... i.e. T_y,S < 0 for a force up ahead.
        let w = Wrench {
            force_n: [-20.0, 0.0, 300.0],
            torque_nm: [0.0, -6.0, 0.0],
        };
        let i = interface_wrench(&w);
        assert_eq!(i.force_parallel_n, -300.0);
        assert_eq!(i.force_perpendicular_n, -20.0);
        // r = (0.02, 0, -0.16) x F = (0, 0, 300): T_y = -(0.02 * 300) = -6; model z = -y_S: +6
        // (counter-clockwise: the force pushes the toe side up).
        assert_eq!(i.moment_n_m, 6.0);
        assert!(!i.contact);
    }
}
