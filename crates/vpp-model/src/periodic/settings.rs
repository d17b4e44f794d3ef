//! The finder's vocabulary: what may move ([`FreeParameter`]), how it searches
//! ([`FinderSettings`]), what it reports on the way ([`Progress`]) and at the end
//! ([`FixedPoint`], [`FindError`]).

use nalgebra::Complex;

use super::stride::{SectionState, StrideError};
use crate::model::ModelKind;
use crate::params::{ModelConfig, ParamError};

/// A parameter the search may move, within `[lo, hi]` (the stabiliser's gain: the range its
/// gain is chosen in).
#[derive(Debug, Clone, PartialEq)]
pub struct FreeParameter {
    /// Full config key, e.g. `model.cop_shift.heel_length_m`.
    pub key: String,
    /// Lower bound, in the key's unit.
    pub lo: f64,
    /// Upper bound, in the key's unit.
    pub hi: f64,
}

/// The search's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct FinderSettings {
    /// Levenberg-Marquardt iterations of stage 1 at most.
    pub max_iterations: usize,
    /// Newton iterations of stage 2 at most.
    pub max_refinements: usize,
    /// Half-width of the slope fit, Froude units (a parameter: fraction of its range).
    pub slope_step: f64,
    /// Points on each side in the slope fit.
    pub slope_points: usize,
    /// Largest residual of stage 1 that stage 2 starts from, Froude units.
    pub handover_residual: f64,
    /// Stage 2's restarts at most.
    pub refine_attempts: usize,
    /// Stage 2 converged: largest residual, Froude units (the state; the offset in leg
    /// lengths).
    pub tolerance: f64,
    /// `eps`: where the next midstance tick lies past the foot point, m.
    pub end_offset_m: f64,
    /// The stabiliser's largest change of the angle of attack, deg.
    pub max_angle_change_deg: f64,
    /// The stabiliser's gain: intervals of the scan over its range (`+ 1` gains tried).
    pub gain_points: usize,
    /// The stabiliser's gain: golden-section steps after the scan at most.
    pub gain_refinements: usize,
}

impl Default for FinderSettings {
    fn default() -> Self {
        FinderSettings {
            max_iterations: 60,
            max_refinements: 12,
            refine_attempts: 60,
            slope_step: 2e-3,
            slope_points: 4,
            handover_residual: 3e-3,
            tolerance: 1e-11,
            end_offset_m: 1e-10,
            max_angle_change_deg: 10.0,
            gain_points: 20,
            gain_refinements: 12,
        }
    }
}

/// What the search is doing, for a progress display.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// Stage 1, one accepted (or rejected) step.
    Averaged {
        /// Iteration.
        iteration: usize,
        /// Largest residual, Froude units.
        residual: f64,
        /// Strides simulated so far.
        strides: usize,
    },
    /// Stage 2, one Newton step.
    TickLocked {
        /// Iteration.
        iteration: usize,
        /// Largest residual.
        residual: f64,
        /// Strides simulated so far.
        strides: usize,
    },
    /// The stabiliser's gain tried and the spectral radius it gives.
    Stabiliser {
        /// Gain, deg/(m/s).
        gain_deg_per_mps: f64,
        /// Spectral radius.
        spectral_radius: f64,
    },
}

/// A parameter the search moved.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MovedParameter {
    /// Config key.
    pub key: String,
    /// Value in the given config.
    pub old: f64,
    /// Value at the fixed point.
    pub new: f64,
    /// The bounds it was searched in.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// The stabiliser chosen for the gait.
#[derive(Debug, Clone, PartialEq)]
pub struct Stabilised {
    /// k_v, deg/(m/s).
    pub gain_deg_per_mps: f64,
    /// v_ref at left and right midstance: the gait's own speeds there, m/s.
    pub reference_mps: [f64; 2],
    /// Eigenvalues of the stabilised map.
    pub eigenvalues: Vec<Complex<f64>>,
    /// Their largest modulus.
    pub spectral_radius: f64,
}

/// A fixed point of the return map.
#[derive(Debug, Clone)]
pub struct FixedPoint {
    /// The model.
    pub kind: ModelKind,
    /// The config walking the periodic gait: the start at the fixed point, the moved parameters,
    /// the stabiliser when chosen.
    pub config: ModelConfig,
    /// The section state `[y, vx, vy, pitch, pitch rate]` of the periodic gait.
    pub state: SectionState,
    /// The config's start state: `state` on the model's own map; on a map taken later in a
    /// run, the lead-in whose strides up to the map's land on the gait.
    pub start: SectionState,
    /// The moved parameters with their old and new values.
    pub parameters: Vec<MovedParameter>,
    /// `z_N - z` (SI) and the offset of the next midstance tick minus eps (m).
    pub residual: [f64; 6],
    /// The residual leg's `l_u` and `dl_u/dt` at the next midstance tick minus at the start,
    /// m and m/s (the amputee; zero for the VPP model).
    pub upper_leg_residual: [f64; 2],
    /// The residual's largest component in Froude units.
    pub residual_scaled: f64,
    /// Stride duration, ticks.
    pub ticks: u64,
    /// Whether stage 2 converged (an exact periodic orbit of the discrete model).
    pub tick_exact: bool,
    /// Forward speed at right midstance, m/s.
    pub right_midstance_speed_mps: f64,
    /// Eigenvalues of the averaged map's Jacobian, without the stabiliser.
    pub eigenvalues: Vec<Complex<f64>>,
    /// Their largest modulus.
    pub spectral_radius: f64,
    /// The stabiliser, if its gain was free.
    pub stabilised: Option<Stabilised>,
    /// Strides simulated.
    pub strides: usize,
    /// Iterations of the two stages.
    pub iterations: (usize, usize),
}

/// Why there is no fixed point.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FindError {
    /// The given config is invalid.
    #[error(transparent)]
    Config(#[from] ParamError),
    /// `--free` names no movable parameter.
    #[error("`{key}` cannot be freed; valid: {valid}")]
    UnknownParameter {
        /// The name given.
        key: String,
        /// The valid keys.
        valid: String,
    },
    /// Bounds that are not an interval.
    #[error("`{key}`: bounds {lo}..{hi} are not an interval of finite numbers with lo <= hi")]
    BadBounds {
        /// Key.
        key: String,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// The start does not walk a stride.
    #[error("the start state does not walk a stride: {0}")]
    StartFails(StrideError),
    /// The search ended without a fixed point.
    #[error(
        "no fixed point within the bounds: the search stalled at a residual of {residual:.3e} \
         (Froude units; near a fixed point it falls below {tolerance:.0e}); {why}"
    )]
    NoFixedPoint {
        /// The smallest residual reached.
        residual: f64,
        /// The residual of the averaged map the search needs to reach near a fixed point.
        tolerance: f64,
        /// Where it stalled.
        why: String,
    },
}
