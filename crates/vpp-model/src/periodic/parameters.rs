//! The model parameters a gait search may move, by their config key.

use super::stride::SECTION_KEYS;
use crate::params::{ModelConfig, StabiliserConfig};

type Access = for<'a> fn(&'a mut ModelConfig) -> &'a mut f64;

/// The parameters a fixed-point search may move (`--free KEY=LO..HI`), by config key.
const PARAMETERS: &[(&str, Access)] = &[
    ("model.body.mass_kg", |c| &mut c.body.mass_kg),
    ("model.body.inertia_kg_m2", |c| &mut c.body.inertia_kg_m2),
    ("model.body.vpp_distance_m", |c| &mut c.body.vpp_distance_m),
    ("model.body.hip_distance_m", |c| &mut c.body.hip_distance_m),
    ("model.leg.stiffness_n_per_m", |c| {
        &mut c.leg.stiffness_n_per_m
    }),
    ("model.leg.touchdown_angle_deg", |c| {
        &mut c.leg.touchdown_angle_deg
    }),
    // Counted in whole ticks by the model: a search holds it (`KEY=V`) rather than moves it.
    ("model.leg.min_swing_time_s", |c| {
        &mut c.leg.min_swing_time_s
    }),
    ("model.amputated_leg.upper_stiffness_n_per_m", |c| {
        &mut c.amputated_leg.upper_stiffness_n_per_m
    }),
    ("model.amputated_leg.upper_damping_n_s_per_m", |c| {
        &mut c.amputated_leg.upper_damping_n_s_per_m
    }),
    ("model.cop_shift.heel_length_m", |c| {
        &mut c.cop_shift.heel_length_m
    }),
    ("model.cop_shift.forefoot_length_m", |c| {
        &mut c.cop_shift.forefoot_length_m
    }),
    ("model.cop_shift.takeoff_angle_deg", |c| {
        &mut c.cop_shift.takeoff_angle_deg
    }),
    ("model.analytic_foot.stiffness_n_per_m", |c| {
        &mut c.analytic_foot.stiffness_n_per_m
    }),
    ("model.analytic_foot.damping_n_s_per_m", |c| {
        &mut c.analytic_foot.damping_n_s_per_m
    }),
];

/// The stabiliser's gain: not a fixed-point unknown (with its references at the gait's own
/// midstance speeds it does not move the gait), but chosen for the smallest spectral radius.
pub const STABILISER_GAIN_KEY: &str = "model.stabiliser.speed_gain_deg_per_mps";

/// The full key of `name` (`model.` may be left out), if it names a movable parameter or the
/// stabiliser's gain.
pub fn canonical_key(name: &str) -> Option<&'static str> {
    let full = if name.starts_with("model.") {
        name.to_string()
    } else {
        format!("model.{name}")
    };
    if full == STABILISER_GAIN_KEY {
        return Some(STABILISER_GAIN_KEY);
    }
    if let Some(k) = SECTION_KEYS.iter().find(|k| **k == full) {
        return Some(k);
    }
    PARAMETERS.iter().map(|(k, _)| *k).find(|k| *k == full)
}

/// Every key `--free` accepts, for error messages.
pub fn parameter_keys() -> Vec<&'static str> {
    let mut keys: Vec<&'static str> = PARAMETERS.iter().map(|(k, _)| *k).collect();
    keys.extend(SECTION_KEYS);
    keys.push(STABILISER_GAIN_KEY);
    keys
}

/// The value of a movable parameter (the stabiliser's gain: 0 when it is off).
pub fn get(config: &ModelConfig, key: &str) -> Option<f64> {
    if key == STABILISER_GAIN_KEY {
        return Some(match config.stabiliser {
            StabiliserConfig::None => 0.0,
            StabiliserConfig::FootPlacement {
                speed_gain_deg_per_mps,
                ..
            } => speed_gain_deg_per_mps,
        });
    }
    let mut c = config.clone();
    PARAMETERS
        .iter()
        .find(|(k, _)| *k == key)
        .map(|(_, access)| *access(&mut c))
}

/// Sets a movable parameter (not the stabiliser's gain); false for an unknown key.
pub fn set(config: &mut ModelConfig, key: &str, value: f64) -> bool {
    match PARAMETERS.iter().find(|(k, _)| *k == key) {
        Some((_, access)) => {
            *access(config) = value;
            true
        }
        None => false,
    }
}
