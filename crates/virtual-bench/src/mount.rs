//! The bench's mounting: where the platform's base hangs in the world and where
//! the sensor (the foot's interface frame) sits on the top plate. A pure function
//! of the configs, so that a run, a recording's scene and the platform check read
//! the same frames without building a rapier scene (frames: [`crate::bench`]).

use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::prelude::Pose;
use stewart::{Geometry, StewartConfig};
use transfer::Mounting;

use crate::config::{BenchConfig, ConfigError, FootConfig, MountConfig};
use crate::scene::{flip_x, to_glam_pose, to_stewart_pose};

/// The mount's frames at the neutral pose: base B and top plate P in the world,
/// sensor S on the plate (rapier's poses).
pub(crate) struct MountFrames {
    /// `T_WB = Trans(0, 0, z_base) * RotX(pi)`.
    pub(crate) t_wb: Pose,
    /// `T_WP = T_WB * T_BP(neutral)`.
    pub(crate) t_wp: Pose,
    /// `T_PS = Trans(0, 0, sensor_offset_m) * RotX(pi)`.
    pub(crate) t_ps: Pose,
}

impl MountFrames {
    /// `z_base` puts the sole `home_sole_clearance_m` above the ground at the neutral pose.
    pub(crate) fn new(geometry: &Geometry, m: &MountConfig, foot: &FootConfig) -> Self {
        let z_base =
            m.home_sole_clearance_m + foot.height_m + m.sensor_offset_m + geometry.neutral_height_m;
        let t_wb = Pose::from_parts(DVec3::new(0.0, 0.0, z_base), flip_x());
        let t_wp = t_wb * to_glam_pose(&geometry.neutral_pose());
        let t_ps = Pose::from_parts(DVec3::new(0.0, 0.0, m.sensor_offset_m), flip_x());
        Self { t_wb, t_wp, t_ps }
    }

    /// The frames the transfer maps poses through (`T_WB`, `T_PS`).
    pub(crate) fn mounting(&self) -> Mounting {
        Mounting {
            world_from_base: to_stewart_pose(&self.t_wb).to_isometry(),
            plate_from_sensor: to_stewart_pose(&self.t_ps).to_isometry(),
        }
    }
}

/// The bench's mounting for these configs: `T_WB` (the base hanging upside down,
/// the sole `mount.home_sole_clearance_m` above the ground at the neutral pose) and
/// `T_PS` (the sensor `mount.sensor_offset_m` below the plate, z up). The same frames
/// [`crate::VirtualBench::new`] builds its scene from; the configs are checked as it
/// checks them.
///
/// ```
/// use virtual_bench::{mounting, BenchConfig, FootConfig};
///
/// let m = mounting(
///     &stewart::StewartConfig::default(),
///     &BenchConfig::default_config(),
///     &FootConfig::c_walk(),
/// )
/// .unwrap();
/// // The sensor frame is flipped back upright: z_S points up in the world at the neutral pose.
/// let up = (m.world_from_base * m.plate_from_sensor).rotation * nalgebra::Vector3::z();
/// assert!(up.z > 0.99);
/// ```
pub fn mounting(
    stewart: &StewartConfig,
    bench: &BenchConfig,
    foot: &FootConfig,
) -> Result<Mounting, ConfigError> {
    bench.validate()?;
    foot.validate()?;
    let geometry = Geometry::new(&stewart.geometry, &stewart.legs)?;
    Ok(MountFrames::new(&geometry, &bench.mount, foot).mounting())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::VirtualBench;

    /// The pure function gives the frames the rapier scene was built from: the base frame
    /// bit for bit, and the sensor where the scene put the foot's interface (its height at
    /// rest, before any step).
    #[test]
    fn mounting_is_the_scene_s_frames() {
        let stewart = StewartConfig::default();
        for foot in [FootConfig::c_walk(), FootConfig::rigid()] {
            let bench_config = BenchConfig::default_config();
            let m = mounting(&stewart, &bench_config, &foot).unwrap();
            let bench = VirtualBench::new(&stewart, &bench_config, &foot).unwrap();
            assert_eq!(m.world_from_base, bench.world_from_base().to_isometry());
            let sensor =
                m.world_from_base * bench.neutral_pose().to_isometry() * m.plate_from_sensor;
            let height_m = bench.foot_interface_height_m();
            assert!(
                (sensor.translation.z - height_m).abs() < 1e-12,
                "mounting puts the sensor at {} m, the scene at {height_m} m",
                sensor.translation.z
            );
            let clearance_m = bench_config.mount.home_sole_clearance_m;
            assert!((sensor.translation.z - foot.height_m - clearance_m).abs() < 1e-12);
        }
    }

    /// A config the bench refuses is refused here too, with the same error.
    #[test]
    fn a_bad_mount_is_refused() {
        let mut bench_config = BenchConfig::default_config();
        bench_config.mount.sensor_offset_m = f64::NAN;
        let stewart = StewartConfig::default();
        let foot = FootConfig::c_walk();
        let err = mounting(&stewart, &bench_config, &foot)
            .unwrap_err()
            .to_string();
        let Err(bench_err) = VirtualBench::new(&stewart, &bench_config, &foot) else {
            panic!("the bench accepted a NaN sensor offset");
        };
        assert_eq!(err, bench_err.to_string());
        assert!(err.contains("mount.sensor_offset_m"), "{err}");
    }
}
