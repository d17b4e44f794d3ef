//! Serde configuration of the virtual bench (`configs/bench-default.toml`) and of
//! the prosthetic feet (`configs/feet/*.toml`).
//!
//! Every key carries its unit in its name (`_m`, `_n`, `_nm`, `_kg`, `_hz`,
//! `_n_per_m` = N/m, `_n_s_per_m` = N s/m, `_n_m_per_rad` = N m/rad, `_mps` = m/s). All structs use
//! `#[serde(deny_unknown_fields)]`; [`BenchConfig::validate`] and
//! [`FootConfig::validate`] refuse out-of-range values with an error naming the
//! key, the value and the valid range.

use serde::{Deserialize, Serialize};
use vpp_model::params::{check, ParamError, Range};

/// A configuration that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// Malformed TOML, an unknown key or a wrong type.
    #[error("invalid config: {0}")]
    Parse(String),
    /// A value outside its valid range, NaN or infinite: the workspace's one range check
    /// ([`vpp_model::params::check`]) and its error, read like every config error: the key,
    /// the value, the valid range with its unit.
    #[error(transparent)]
    Invalid(#[from] ParamError),
    /// The stewart platform configuration was refused.
    #[error("stewart config: {0}")]
    Stewart(#[from] stewart::GeometryError),
    /// A key that must be given is absent, or one that must be absent is given.
    #[error("`{key}`: {reason}")]
    Inconsistent {
        /// Full key, e.g. `heel_stiffness_n_per_m`.
        key: String,
        /// Why the combination is refused.
        reason: String,
    },
}

/// Checks a point-like test weight (`payload.mass_kg` in (0, 500] kg, each
/// `payload.position_m[i]` in [-0.5, 0.5] m), for the bench and the test rig.
pub(crate) fn check_payload(mass_kg: f64, position_m: [f64; 3]) -> Result<(), ConfigError> {
    check("payload.mass_kg", mass_kg, Range::positive(500.0, "kg"))?;
    for (i, &p) in position_m.iter().enumerate() {
        let key = format!("payload.position_m[{i}]");
        check(&key, p, Range::closed(-0.5, 0.5, "m"))?;
    }
    Ok(())
}

/// Checks `(key, value, range)` rows in order with [`check`]: a config section as a table.
fn check_rows<K: AsRef<str>>(rows: &[(K, f64, Range)]) -> Result<(), ConfigError> {
    for (key, value, range) in rows {
        check(key.as_ref(), *value, *range)?;
    }
    Ok(())
}

/// The springs of a sprung foot (see [`FootConfig`]), all linear at the contact
/// point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootSprings {
    /// Heel spring, N/m.
    pub heel_stiffness_n_per_m: f64,
    /// Forefoot spring, N/m.
    pub forefoot_stiffness_n_per_m: f64,
    /// Heel damping, N s/m.
    pub heel_damping_n_s_per_m: f64,
    /// Forefoot damping, N s/m.
    pub forefoot_damping_n_s_per_m: f64,
    /// End stop: maximum deflection at the contact point, m.
    pub max_deflection_m: f64,
}

/// The sole of an axial foot (`[axial]` in a foot config, see [`FootConfig`]):
/// the numerical twin's analytic foot (`vpp_model::AnalyticFoot`) on the bench.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxialSole {
    /// Spring along the pylon axis between the keel and the sole point, N/m.
    pub stiffness_n_per_m: f64,
    /// Damping along the pylon axis, N s/m.
    pub damping_n_s_per_m: f64,
    /// Mass of the sole point (the body below the spring), kg.
    pub sole_mass_kg: f64,
}

/// Root of `configs/bench-default.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchConfig {
    /// Solver settings.
    pub physics: PhysicsConfig,
    /// Where the platform hangs above the ground plate.
    pub mount: MountConfig,
    /// Leg drives (plant side; the controller's model is in the stewart config).
    pub drives: DriveConfig,
    /// Leg encoders.
    pub encoders: EncoderConfig,
    /// Force-torque sensor.
    pub sensor: SensorConfig,
    /// Ground plate.
    pub ground: GroundConfig,
}

/// rapier solver settings. The step is always one base tick (0.2 ms).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    /// rapier substeps (`num_solver_iterations`) per base tick, 1..=32.
    pub substeps: usize,
    /// PGS iterations per substep (`num_internal_pgs_iterations`), 1..=32.
    pub pgs_iterations: usize,
    /// Penetration the contact solver leaves uncorrected (rapier's allowed linear
    /// error), m.
    pub allowed_penetration_m: f64,
    /// Gravitational acceleration, m/s^2, acting along -z of the world frame.
    pub gravity_mps2: f64,
    /// Natural frequency of rapier's contact regularisation, Hz. rapier's
    /// contacts are soft with a stiffness of about `m_eff (2 pi f)^2`; the
    /// default 30/60 Hz would let a 60 g heel segment sink into the ground, so
    /// the bench uses a far stiffer value.
    pub contact_natural_frequency_hz: f64,
    /// Damping ratio of rapier's contact regularisation, -.
    pub contact_damping_ratio: f64,
    /// How the hexapod's legs are simulated (`"full"` or `"lean"`; absent:
    /// `"full"`). See [`Fidelity`].
    #[serde(default)]
    pub fidelity: Fidelity,
}

/// Fidelity of the platform in the rapier scene (`physics.fidelity`). The
/// sensor joint, the foot, the ground and the sensor model are the same in
/// both; see the module docs of [`crate::bench`] for what lean leaves out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fidelity {
    /// Every leg is a cylinder and a piston body on a universal, a prismatic
    /// (with the end stops as joint limits) and a spherical joint.
    #[default]
    Full,
    /// The legs are force elements between the fixed base anchors and the top
    /// plate, the plate the one dynamic body of the platform, the pistons'
    /// masses lumped into it at the top anchors, the end stops stiff one-sided
    /// spring-dampers: about a third of full's cost per tick.
    Lean,
}

/// Mounting of the inverted hexapod above the ground plate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountConfig {
    /// Height of the sole above the ground plate in the platform's neutral pose,
    /// m. The base height follows from it and the foot height.
    pub home_sole_clearance_m: f64,
    /// Distance from the top-plate frame origin to the sensor origin along the
    /// plate normal (toward the foot), m.
    pub sensor_offset_m: f64,
    /// Radius of the top plate (for its inertia), m.
    pub top_plate_radius_m: f64,
}

/// Leg drives: force-limited linear actuators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveConfig {
    /// Stall force limit of a drive, N. Absent: `legs.max_force_n` of the stewart
    /// config.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_force_n: Option<f64>,
    /// No-load speed of the drive, m/s (maximum motor voltage): the force
    /// available in the direction of motion falls linearly from `max_force_n` at
    /// rest to 0 at this speed; braking force stays at `max_force_n`. Absent: no
    /// speed dependence.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_load_speed_mps: Option<f64>,
    /// Viscous friction of a drive, N s/m.
    pub viscous_damping_n_s_per_m: f64,
    /// Mass of the cylinder housing (rotates with the leg, does not translate
    /// along it), kg.
    pub cylinder_mass_kg: f64,
    /// Moving mass of the piston, kg. Absent: `legs.leg_moving_mass_kg`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub piston_mass_kg: Option<f64>,
    /// Mass of the top plate with the sensor's upper half, kg. Absent:
    /// `legs.platform_mass_kg`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_plate_mass_kg: Option<f64>,
}

/// Leg length encoders.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// Length resolution, m (0 = ideal).
    pub resolution_m: f64,
}

/// Force-torque sensor (the paper's Kistler 9129AA): its mechanics and its
/// signal chain. The signal chain per channel is
/// `quantise(saturate(lowpass(x) + bias + noise))`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Seed of the noise generator (ChaCha8).
    pub seed: u64,
    /// Standard deviation of the white noise on each force channel, N.
    pub noise_force_std_n: f64,
    /// Standard deviation of the white noise on each torque channel, N m.
    pub noise_torque_std_nm: f64,
    /// Constant offset per force channel, N.
    pub bias_force_n: [f64; 3],
    /// Constant offset per torque channel, N m.
    pub bias_torque_nm: [f64; 3],
    /// Measuring range per force channel (symmetric), N.
    pub range_force_n: [f64; 3],
    /// Measuring range per torque channel (symmetric), N m.
    pub range_torque_nm: [f64; 3],
    /// Quantisation step of the force channels, N (0 = none).
    pub resolution_force_n: f64,
    /// Quantisation step of the torque channels, N m (0 = none).
    pub resolution_torque_nm: f64,
    /// Bandwidth of the first-order low-pass (charge amplifier), Hz (0 = none).
    pub cutoff_hz: f64,
    /// Translational stiffness of the sensor element, N/m.
    pub stiffness_force_n_per_m: f64,
    /// Rotational stiffness of the sensor element, N m/rad.
    pub stiffness_torque_n_m_per_rad: f64,
    /// Damping ratio of the sensor element, -.
    pub damping_ratio: f64,
    /// Mass of the sensor's lower half (moves with the foot), kg.
    pub lower_mass_kg: f64,
}

/// The ground plate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundConfig {
    /// Friction coefficient of the plate surface (combined with the foot's by
    /// taking the minimum), -.
    pub friction: f64,
    /// Half length (x) of the plate, m.
    pub half_length_m: f64,
    /// Half width (y) of the plate, m.
    pub half_width_m: f64,
}

impl SensorConfig {
    /// The noiseless, ideal signal chain (no noise, bias, quantisation, range or
    /// filter), keeping the mechanical values of `self`.
    pub fn ideal(&self) -> Self {
        Self {
            noise_force_std_n: 0.0,
            noise_torque_std_nm: 0.0,
            bias_force_n: [0.0; 3],
            bias_torque_nm: [0.0; 3],
            range_force_n: [f64::MAX; 3],
            range_torque_nm: [f64::MAX; 3],
            resolution_force_n: 0.0,
            resolution_torque_nm: 0.0,
            cutoff_hz: 0.0,
            ..self.clone()
        }
    }

    /// Validates the sensor keys (`prefix` is prepended to each key name).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        use Range as R;
        let k = |s: &str| format!("{prefix}{s}");
        let ki = |s: &str, i: usize| format!("{prefix}{s}[{i}]");
        #[rustfmt::skip]
        let noise = [
            (k("noise_force_std_n"), self.noise_force_std_n, R::closed(0.0, 1e4, "N")),
            (k("noise_torque_std_nm"), self.noise_torque_std_nm, R::closed(0.0, 1e3, "N m")),
        ];
        check_rows(&noise)?;
        for i in 0..3 {
            #[rustfmt::skip]
            let channel = [
                (ki("bias_force_n", i), self.bias_force_n[i], R::closed(-1e5, 1e5, "N")),
                (ki("bias_torque_nm", i), self.bias_torque_nm[i], R::closed(-1e4, 1e4, "N m")),
                (ki("range_force_n", i), self.range_force_n[i], R::greater_than(0.0, "N")),
                (ki("range_torque_nm", i), self.range_torque_nm[i], R::greater_than(0.0, "N m")),
            ];
            check_rows(&channel)?;
        }
        // The filter is discretised at 0.2 ms; above Nyquist (2.5 kHz) it is meaningless.
        #[rustfmt::skip]
        let rest = [
            (k("resolution_force_n"), self.resolution_force_n, R::closed(0.0, 1e3, "N")),
            (k("resolution_torque_nm"), self.resolution_torque_nm, R::closed(0.0, 1e2, "N m")),
            (k("cutoff_hz"), self.cutoff_hz, R::closed(0.0, 2500.0, "Hz")),
            (k("stiffness_force_n_per_m"), self.stiffness_force_n_per_m, R::closed(1e5, 1e11, "N/m")),
            (k("stiffness_torque_n_m_per_rad"), self.stiffness_torque_n_m_per_rad,
                R::closed(1e3, 1e9, "N m/rad")),
            (k("damping_ratio"), self.damping_ratio, R::closed(0.0, 10.0, "(dimensionless)")),
            (k("lower_mass_kg"), self.lower_mass_kg, R::positive(100.0, "kg")),
        ];
        check_rows(&rest)
    }
}

impl BenchConfig {
    /// The shipped default (`configs/bench-default.toml`, embedded).
    pub fn default_config() -> Self {
        Self::from_toml_str(include_str!("../../../configs/bench-default.toml"))
            .expect("the shipped bench-default.toml is valid")
    }

    /// Parses and validates a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: Self = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Refuses out-of-range values; the error names key, value and valid range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use Range as R;
        let (p, m, d, g) = (&self.physics, &self.mount, &self.drives, &self.ground);
        let dimensionless = "(dimensionless)";
        #[rustfmt::skip]
        let rows = [
            ("physics.substeps", p.substeps as f64, R::closed(1.0, 32.0, "substeps per base tick")),
            ("physics.pgs_iterations", p.pgs_iterations as f64, R::closed(1.0, 32.0, "iterations per substep")),
            ("physics.allowed_penetration_m", p.allowed_penetration_m, R::closed(0.0, 0.005, "m")),
            ("physics.gravity_mps2", p.gravity_mps2, R::closed(0.0, 100.0, "m/s^2")),
            ("physics.contact_natural_frequency_hz", p.contact_natural_frequency_hz, R::positive(1e5, "Hz")),
            ("physics.contact_damping_ratio", p.contact_damping_ratio, R::closed(0.0, 100.0, dimensionless)),
            ("mount.home_sole_clearance_m", m.home_sole_clearance_m, R::closed(0.0, 0.5, "m")),
            ("mount.sensor_offset_m", m.sensor_offset_m, R::closed(0.0, 0.5, "m")),
            ("mount.top_plate_radius_m", m.top_plate_radius_m, R::positive(2.0, "m")),
            ("drives.viscous_damping_n_s_per_m", d.viscous_damping_n_s_per_m, R::closed(0.0, 1e5, "N s/m")),
            ("drives.cylinder_mass_kg", d.cylinder_mass_kg, R::positive(1e3, "kg")),
            ("encoders.resolution_m", self.encoders.resolution_m, R::closed(0.0, 1e-3, "m")),
            ("ground.friction", g.friction, R::closed(0.0, 5.0, dimensionless)),
            ("ground.half_length_m", g.half_length_m, R::positive(10.0, "m")),
            ("ground.half_width_m", g.half_width_m, R::positive(10.0, "m")),
        ];
        check_rows(&rows)?;
        #[rustfmt::skip]
        let optional = [
            ("drives.max_force_n", d.max_force_n, R::positive(1e6, "N")),
            ("drives.no_load_speed_mps", d.no_load_speed_mps, R::positive(100.0, "m/s")),
            ("drives.piston_mass_kg", d.piston_mass_kg, R::positive(1e3, "kg")),
            ("drives.top_plate_mass_kg", d.top_plate_mass_kg, R::positive(1e4, "kg")),
        ];
        for (key, value, range) in optional {
            if let Some(v) = value {
                check(key, v, range)?;
            }
        }
        self.sensor.validate("sensor.")?;
        Ok(())
    }
}

/// A prosthetic foot: a rigid keel (pyramid adapter, pylon interface, midfoot)
/// with a heel and a forefoot spring, each a segment joined to the keel by a
/// sprung revolute joint about the foot's lateral (y) axis.
///
/// Foot frame F: origin at the interface (sensor origin), x forward (toward the
/// toe), y left, z up along the pylon axis; the sole is at `z = -height_m`.
/// Both spring pivots sit on the pylon axis at the height of the contact-capsule
/// centres; the heel contact lies `heel_length_m` behind the axis, the toe
/// contact `forefoot_length_m` ahead of it.
///
/// Stiffnesses are given as the **linear vertical stiffness at the contact
/// point** (small deflection); the joint's torsional stiffness is
/// `k * length^2`. Pressed flat (heel and toe loaded, keel held level) the foot's
/// vertical stiffness is `heel_stiffness_n_per_m + forefoot_stiffness_n_per_m`;
/// loaded under the heel only (toe only) it is the heel (forefoot) value.
///
/// **Rigid foot** (`rigid_keel = true`): keel, heel and forefoot are one rigid
/// body (the heel, midfoot and toe colliders are all on the keel); there are no
/// springs, so the spring keys (`heel_/forefoot_stiffness_n_per_m`,
/// `heel_/forefoot_damping_n_s_per_m`, `max_deflection_m`) must be absent and
/// validation refuses them. The only compliances left in the load path are the
/// sensor element and rapier's contact regularisation (measured at the keel:
/// > 5e7 N/m flat, heel only and toe only). For a sprung foot those five keys are required.
///
/// **Axial foot** (`[axial]`): the numerical twin's analytic foot on the bench,
/// for checking the coupling against the twin. A sole point (a ball of
/// `contact_radius_m`, its lowest point `height_m` below the interface point) on
/// the pylon axis, joined to the keel by a prismatic spring along the axis
/// (`axial.stiffness_n_per_m`, `axial.damping_n_s_per_m`), with its end stop at
/// `max_deflection_m`. With `friction = 0` the ground pushes the sole only
/// normally, so the force along the pylon is the spring's, `k` times the
/// compression along the axis: the analytic foot's law. The heel and forefoot
/// spring keys must be absent and `rigid_keel` false; the heel and toe lengths
/// only draw the keel (they touch nothing); the midfoot contact is not built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FootConfig {
    /// Short name.
    pub name: String,
    /// What it models.
    pub description: String,
    /// Interface (sensor origin) to sole, m.
    pub height_m: f64,
    /// Heel contact behind the pylon axis, m.
    pub heel_length_m: f64,
    /// Toe contact ahead of the pylon axis, m.
    pub forefoot_length_m: f64,
    /// Width of the contact capsules (lateral), m.
    pub width_m: f64,
    /// Radius of the contact capsules, m.
    pub contact_radius_m: f64,
    /// Heel spring, linear at the heel contact, N/m (sprung foot only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heel_stiffness_n_per_m: Option<f64>,
    /// Forefoot spring, linear at the toe contact, N/m (sprung foot only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forefoot_stiffness_n_per_m: Option<f64>,
    /// Heel damping, linear at the heel contact, N s/m (sprung foot only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heel_damping_n_s_per_m: Option<f64>,
    /// Forefoot damping, linear at the toe contact, N s/m (sprung foot only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forefoot_damping_n_s_per_m: Option<f64>,
    /// Spring end stop: maximum deflection at the contact point, m (sprung foot
    /// only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_deflection_m: Option<f64>,
    /// Position of the midfoot contact ahead of the pylon axis, m.
    pub midfoot_x_m: f64,
    /// Gap between the midfoot contact and the ground when the springs are
    /// unloaded, m (it bottoms out beyond this deflection).
    pub midfoot_clearance_m: f64,
    /// Friction coefficient of the sole, -.
    pub friction: f64,
    /// Mass of the keel with the adapter, kg.
    pub keel_mass_kg: f64,
    /// Mass of the heel segment, kg.
    pub heel_mass_kg: f64,
    /// Mass of the forefoot segment, kg.
    pub forefoot_mass_kg: f64,
    /// A rigid foot: keel, heel and forefoot are one body, no springs; the
    /// spring keys must then be absent (see the type's docs).
    #[serde(default)]
    pub rigid_keel: bool,
    /// An axial foot (see the type's docs); absent: a heel-and-toe foot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axial: Option<AxialSole>,
}

impl FootConfig {
    /// Parses and validates a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: Self = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The shipped C-Walk-like foot (`configs/feet/c-walk.toml`).
    pub fn c_walk() -> Self {
        Self::from_toml_str(include_str!("../../../configs/feet/c-walk.toml"))
            .expect("shipped foot config is valid")
    }

    /// The shipped soft foot (`configs/feet/soft.toml`).
    pub fn soft() -> Self {
        Self::from_toml_str(include_str!("../../../configs/feet/soft.toml"))
            .expect("shipped foot config is valid")
    }

    /// The shipped rigid foot (`configs/feet/rigid.toml`).
    pub fn rigid() -> Self {
        Self::from_toml_str(include_str!("../../../configs/feet/rigid.toml"))
            .expect("shipped foot config is valid")
    }

    /// The twin's analytic foot on the bench (`configs/feet/twin-axial.toml`): an
    /// axial foot for checking the coupling, not a prosthetic foot (not in
    /// [`FootConfig::shipped`]).
    pub fn twin_axial() -> Self {
        Self::from_toml_str(include_str!("../../../configs/feet/twin-axial.toml"))
            .expect("shipped foot config is valid")
    }

    /// All shipped prosthetic feet.
    pub fn shipped() -> Vec<Self> {
        vec![Self::c_walk(), Self::soft(), Self::rigid()]
    }

    /// Vertical stiffness of the foot pressed flat, N/m (infinite for a rigid
    /// keel; an axial foot's along its axis).
    pub fn flat_stiffness_n_per_m(&self) -> f64 {
        if let Some(a) = self.axial {
            return a.stiffness_n_per_m;
        }
        match self.springs() {
            Some(s) => s.heel_stiffness_n_per_m + s.forefoot_stiffness_n_per_m,
            None => f64::INFINITY,
        }
    }

    /// The smallest contact radius, m: 2 mm for the heel, midfoot and toe
    /// capsules; 0.1 mm for an axial foot's sole ball, whose radius puts its
    /// contact `r (1 / cos(pitch) - 1)` off the analytic foot's along the axis.
    fn min_contact_radius_m(&self) -> f64 {
        if self.axial.is_some() {
            1e-4
        } else {
            0.002
        }
    }

    /// Where the sole touches the ground, m: the heel contact behind the pylon
    /// axis and the toe contact ahead of it (both 0 for an axial foot, whose sole
    /// point is on the axis).
    pub fn sole_lengths_m(&self) -> [f64; 2] {
        match self.axial {
            Some(_) => [0.0, 0.0],
            None => [self.heel_length_m, self.forefoot_length_m],
        }
    }

    /// The heel and forefoot springs; `None` for a rigid or an axial foot (or a
    /// sprung foot whose spring keys are missing, which validation refuses).
    pub fn springs(&self) -> Option<FootSprings> {
        if self.rigid_keel || self.axial.is_some() {
            return None;
        }
        Some(FootSprings {
            heel_stiffness_n_per_m: self.heel_stiffness_n_per_m?,
            forefoot_stiffness_n_per_m: self.forefoot_stiffness_n_per_m?,
            heel_damping_n_s_per_m: self.heel_damping_n_s_per_m?,
            forefoot_damping_n_s_per_m: self.forefoot_damping_n_s_per_m?,
            max_deflection_m: self.max_deflection_m?,
        })
    }

    /// Total mass, kg.
    pub fn mass_kg(&self) -> f64 {
        match self.axial {
            Some(a) => self.keel_mass_kg + a.sole_mass_kg,
            None => self.keel_mass_kg + self.heel_mass_kg + self.forefoot_mass_kg,
        }
    }

    /// Refuses out-of-range values; the error names key, value and valid range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use Range as R;
        #[rustfmt::skip]
        let rows = [
            ("height_m", self.height_m, R::closed(0.03, 0.5, "m")),
            ("heel_length_m", self.heel_length_m, R::closed(0.02, 0.3, "m")),
            ("forefoot_length_m", self.forefoot_length_m, R::closed(0.03, 0.4, "m")),
            ("width_m", self.width_m, R::closed(0.01, 0.2, "m")),
            ("contact_radius_m", self.contact_radius_m, R::closed(self.min_contact_radius_m(), 0.02, "m")),
        ];
        check_rows(&rows)?;
        let stiffness = R::closed(1e3, 1e7, "N/m");
        let damping = R::closed(0.0, 1e5, "N s/m");
        let spring_keys: [(&str, Option<f64>, Range); 5] = [
            (
                "heel_stiffness_n_per_m",
                self.heel_stiffness_n_per_m,
                stiffness,
            ),
            (
                "forefoot_stiffness_n_per_m",
                self.forefoot_stiffness_n_per_m,
                stiffness,
            ),
            (
                "heel_damping_n_s_per_m",
                self.heel_damping_n_s_per_m,
                damping,
            ),
            (
                "forefoot_damping_n_s_per_m",
                self.forefoot_damping_n_s_per_m,
                damping,
            ),
            (
                "max_deflection_m",
                self.max_deflection_m,
                R::closed(1e-4, 0.1, "m"),
            ),
        ];
        if let Some(a) = self.axial {
            if self.rigid_keel {
                return Err(ConfigError::Inconsistent {
                    key: "axial".into(),
                    reason: "must be absent for a rigid foot (`rigid_keel = true`)".into(),
                });
            }
            #[rustfmt::skip]
            let rows = [
                ("axial.stiffness_n_per_m", a.stiffness_n_per_m, stiffness),
                ("axial.damping_n_s_per_m", a.damping_n_s_per_m, damping),
                ("axial.sole_mass_kg", a.sole_mass_kg, R::positive(5.0, "kg")),
            ];
            check_rows(&rows)?;
        }
        // The spring keys each kind of foot takes: a sprung foot all five, an axial foot its
        // end stop only, a rigid foot none.
        let (takes, kind): (&dyn Fn(&str) -> bool, &str) = match (self.rigid_keel, self.axial) {
            (true, _) => (&|_| false, "a rigid foot (`rigid_keel = true`: no springs)"),
            (false, Some(_)) => (
                &|key| key == "max_deflection_m",
                "an axial foot (`[axial]`: one spring along the pylon, this its end stop)",
            ),
            (false, None) => (&|_| true, "a sprung foot (`rigid_keel = false`)"),
        };
        for (key, value, range) in spring_keys {
            match (takes(key), value) {
                (true, Some(v)) => check(key, v, range)?,
                (true, None) => {
                    return Err(ConfigError::Inconsistent {
                        key: key.into(),
                        reason: format!("required for {kind}"),
                    })
                }
                (false, Some(_)) => {
                    return Err(ConfigError::Inconsistent {
                        key: key.into(),
                        reason: format!("must be absent for {kind}"),
                    })
                }
                (false, None) => {}
            }
        }
        check(
            "midfoot_x_m",
            self.midfoot_x_m,
            R::closed(-self.heel_length_m, self.forefoot_length_m, "m")
                .note("from -`heel_length_m` to `forefoot_length_m`"),
        )?;
        #[rustfmt::skip]
        let rows = [
            ("midfoot_clearance_m", self.midfoot_clearance_m, R::closed(0.0, 0.1, "m")),
            ("friction", self.friction, R::closed(0.0, 5.0, "(dimensionless)")),
            ("keel_mass_kg", self.keel_mass_kg, R::positive(20.0, "kg")),
            ("heel_mass_kg", self.heel_mass_kg, R::positive(5.0, "kg")),
            ("forefoot_mass_kg", self.forefoot_mass_kg, R::positive(5.0, "kg")),
        ];
        check_rows(&rows)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_configs_parse_and_validate() {
        BenchConfig::default_config();
        assert_eq!(FootConfig::shipped().len(), 3);
    }

    #[test]
    fn fidelity_absent_is_full_the_shipped_is_lean_others_refused() {
        let text = include_str!("../../../configs/bench-default.toml");
        assert_eq!(
            BenchConfig::default_config().physics.fidelity,
            Fidelity::Lean
        );
        let absent: String = text
            .lines()
            .filter(|l| !l.starts_with("fidelity"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(absent, text);
        let c = BenchConfig::from_toml_str(&absent).unwrap();
        assert_eq!(c.physics.fidelity, Fidelity::Full);
        let full = text.replace("fidelity = \"lean\"", "fidelity = \"full\"");
        assert_ne!(full, text);
        let c = BenchConfig::from_toml_str(&full).unwrap();
        assert_eq!(c.physics.fidelity, Fidelity::Full);
        let bad = text.replace("fidelity = \"lean\"", "fidelity = \"medium\"");
        let e = BenchConfig::from_toml_str(&bad).unwrap_err();
        assert!(matches!(e, ConfigError::Parse(_)), "{e}");
        let s = e.to_string();
        assert!(s.contains("medium") && s.contains("lean"), "{s}");
    }

    #[test]
    fn unknown_key_is_refused() {
        let text = include_str!("../../../configs/feet/c-walk.toml").to_string()
            + "\nheel_stifness = 1.0\n";
        let e = FootConfig::from_toml_str(&text).unwrap_err();
        assert!(matches!(e, ConfigError::Parse(_)), "{e}");
        assert!(e.to_string().contains("heel_stifness"), "{e}");
    }

    #[test]
    fn out_of_range_names_key_value_and_range() {
        let mut c = BenchConfig::default_config();
        c.sensor.cutoff_hz = 9000.0;
        let s = c.validate().unwrap_err().to_string();
        assert!(
            s.contains("sensor.cutoff_hz") && s.contains("9000") && s.contains("2500"),
            "{s}"
        );
        // The workspace's one form: "`key` = value is out of range; valid: a number in ...".
        assert_eq!(
            s,
            "`sensor.cutoff_hz` = 9000 is out of range; valid: a number in [0, 2500] Hz"
        );
        let mut f = FootConfig::c_walk();
        f.heel_stiffness_n_per_m = Some(f64::NAN);
        let s = f.validate().unwrap_err().to_string();
        assert!(
            s.contains("heel_stiffness_n_per_m") && s.contains("NaN"),
            "{s}"
        );
        // NaN reads as vpp-model's: not a finite number, and the valid range with its unit.
        assert_eq!(
            s,
            "`heel_stiffness_n_per_m` = NaN is not a finite number; valid: a number in \
             [1000, 10000000] N/m"
        );
        // A range with derived ends says where they come from.
        let mut f = FootConfig::c_walk();
        f.midfoot_x_m = 1.0;
        let s = f.validate().unwrap_err().to_string();
        assert!(
            s.starts_with("`midfoot_x_m` = 1 is out of range; valid: a number in [-")
                && s.ends_with(" m (from -`heel_length_m` to `forefoot_length_m`)"),
            "{s}"
        );
    }

    #[test]
    fn rigid_foot_refuses_spring_keys_and_sprung_foot_requires_them() {
        let text = include_str!("../../../configs/feet/rigid.toml").to_string()
            + "\nheel_stiffness_n_per_m = 1e6\n";
        let s = FootConfig::from_toml_str(&text).unwrap_err().to_string();
        assert!(
            s.contains("heel_stiffness_n_per_m") && s.contains("absent"),
            "{s}"
        );
        let mut f = FootConfig::c_walk();
        f.max_deflection_m = None;
        let s = f.validate().unwrap_err().to_string();
        assert!(
            s.contains("max_deflection_m") && s.contains("required"),
            "{s}"
        );
        assert!(FootConfig::rigid().springs().is_none());
        assert_eq!(
            FootConfig::c_walk()
                .springs()
                .unwrap()
                .heel_stiffness_n_per_m,
            30_000.0
        );
    }
}
