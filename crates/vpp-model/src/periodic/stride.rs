//! One stride of the model from a left-midstance state: the return map on the left-midstance
//! section.

use crate::foot::AnalyticFoot;
use crate::model::{InterfaceWrench, Model, ModelKind, Sample, StepError};
use crate::params::{ModelConfig, ParamError};

/// The section coordinates, in this order: CoM height, forward and vertical CoM speed, trunk
/// pitch and pitch rate (the forward position is free: the section is `x = x_FP,L`).
pub const SECTION_NAMES: [&str; 5] = ["y_m", "vx_mps", "vy_mps", "pitch_rad", "pitch_rate_radps"];

/// The config keys of the section coordinates (`[model.initial]`).
pub const SECTION_KEYS: [&str; 5] = [
    "model.initial.y_m",
    "model.initial.vx_mps",
    "model.initial.vy_mps",
    "model.initial.pitch_rad",
    "model.initial.pitch_rate_radps",
];

/// A state on the left-midstance section: `[y_m, vx_mps, vy_mps, pitch_rad, pitch_rate_radps]`.
pub type SectionState = [f64; 5];

/// The section state a config starts from (its `[model.initial]`, without `x_m`).
pub fn start_of(config: &ModelConfig) -> SectionState {
    let i = &config.initial;
    [i.y_m, i.vx_mps, i.vy_mps, i.pitch_rad, i.pitch_rate_radps]
}

/// `config` starting from `z` at `x = 0` (left foot point under the CoM); the residual leg's
/// start is the config's.
pub fn with_start(config: &ModelConfig, z: &SectionState) -> ModelConfig {
    let mut c = config.clone();
    let i = &mut c.initial;
    i.x_m = 0.0;
    [i.y_m, i.vx_mps, i.vy_mps, i.pitch_rad, i.pitch_rate_radps] = *z;
    c
}

/// The scale each section coordinate is measured in (Froude units of the leg length `l_0` and
/// gravity `g`): `[l_0, sqrt(g l_0), sqrt(g l_0), 1 rad, sqrt(g / l_0)]`.
pub fn section_scale(config: &ModelConfig) -> SectionState {
    let l0 = config.leg.rest_length_m;
    let g = config.body.gravity_mps2;
    let v = (g * l0).sqrt();
    [l0, v, v, 1.0, (g / l0).sqrt()]
}

/// Where the next left midstance was met.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stride {
    /// The section state at the crossing, interpolated linearly between the last tick before
    /// and the first tick after `x = x_FP,L` (the Poincare map: no tick quantisation of the
    /// section itself).
    pub section: SectionState,
    /// The state at the tick the run's midstance detection counts (the first with
    /// `x >= x_FP,L`): where a multi-stride run's next gait cycle starts.
    pub tick_state: SectionState,
    /// `x - x_FP,L` at that tick, m (in `[0, vx dT)`).
    pub tick_offset_m: f64,
    /// That tick: the stride's duration in ticks.
    pub ticks: u64,
    /// Forward speed at the right leg's midstance (CoM over the right foot point), interpolated
    /// like `section`, m/s; None if the right leg had none.
    pub right_midstance_speed_mps: Option<f64>,
    /// The residual leg's state at that tick, `(l_u, dl_u/dt)`, m and m/s (the amputee; NaN
    /// for the VPP model).
    pub upper_leg: (f64, f64),
}

/// The state at a fixed tick (the exact, tick-locked map).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickState {
    /// The section coordinates at the tick.
    pub state: SectionState,
    /// `x - x_FP,L` at the tick, m.
    pub offset_m: f64,
    /// The residual leg's `(l_u, dl_u/dt)` at the tick, m and m/s (NaN for the VPP model).
    pub upper_leg: (f64, f64),
}

/// Why a stride did not reach the next left midstance.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StrideError {
    /// The config was refused.
    #[error(transparent)]
    Config(#[from] ParamError),
    /// The model met its fall criteria.
    #[error("the model fell at t = {time_s:.3} s")]
    Fell {
        /// Time of the fall, s.
        time_s: f64,
    },
    /// The state became non-finite.
    #[error(transparent)]
    Diverged(#[from] StepError),
    /// No left midstance within the time limit.
    #[error("no next left midstance within {ticks} ticks")]
    NoMidstance {
        /// The limit.
        ticks: u64,
    },
    /// A map's run ended before the strides it needs (e.g. the HiL's safety supervisor
    /// stopped it); why, as the run tells it.
    #[error("{why}")]
    Ended {
        /// What ended the run.
        why: String,
    },
}

/// The model of `config` with its foot (the analytic one for the amputee).
struct Walker {
    model: Model,
    foot: Option<AnalyticFoot>,
    sample: Sample,
}

impl Walker {
    fn new(config: &ModelConfig, kind: ModelKind) -> Result<Walker, ParamError> {
        if kind == ModelKind::Amputee {
            config.check_analytic_foot_stability()?;
        }
        Ok(Walker {
            model: Model::new(config, kind)?,
            foot: (kind == ModelKind::Amputee).then(|| AnalyticFoot::from_config(config)),
            sample: Sample::default(),
        })
    }

    /// One step; the sample (state at the step's start) is in `self.sample`.
    fn step(&mut self) -> Result<(), StrideError> {
        let input = match &self.foot {
            None => InterfaceWrench::default(),
            Some(f) => f.wrench(&self.model.interface_command()),
        };
        self.model.step_into(&input, &mut self.sample)?;
        Ok(())
    }
}

/// The section state of a sample (the coordinates of [`SECTION_NAMES`]).
pub fn section_state(s: &Sample) -> SectionState {
    [
        s.com_m[1],
        s.com_velocity_mps[0],
        s.com_velocity_mps[1],
        s.pitch_rad,
        s.pitch_rate_radps,
    ]
}

/// A crossing of `x - x_FP` from below zero to zero or above between two samples.
fn crossing(prev: f64, now: f64) -> Option<f64> {
    (prev < 0.0 && now >= 0.0).then(|| -prev / (now - prev))
}

/// Runs `config` (which starts at left midstance) to the next left midstance, at most
/// `max_ticks`.
pub fn stride(
    config: &ModelConfig,
    kind: ModelKind,
    max_ticks: u64,
) -> Result<Stride, StrideError> {
    let mut w = Walker::new(config, kind)?;
    let mut prev: Option<(Sample, [Option<f64>; 2])> = None;
    let mut right_mid = None;
    while w.model.tick() <= max_ticks {
        w.step()?;
        let s = &w.sample;
        let offsets = [
            s.left.stance.then(|| s.com_m[0] - s.left.foot_point_x_m),
            s.right.stance.then(|| s.com_m[0] - s.right.foot_point_x_m),
        ];
        if let Some((p, [pl, pr])) = &prev {
            let lerp = |theta: f64| {
                let (a, b) = (section_state(p), section_state(s));
                core::array::from_fn(|i| a[i] + theta * (b[i] - a[i]))
            };
            if let (Some(a), Some(b)) = (pr, offsets[1]) {
                if let Some(theta) = crossing(*a, b) {
                    right_mid = Some(lerp(theta)[1]);
                }
            }
            if let (Some(a), Some(b)) = (pl, offsets[0]) {
                if let Some(theta) = crossing(*a, b) {
                    return Ok(Stride {
                        section: lerp(theta),
                        tick_state: section_state(s),
                        tick_offset_m: b,
                        ticks: s.tick,
                        right_midstance_speed_mps: right_mid,
                        upper_leg: (s.upper_length_m, s.upper_rate_mps),
                    });
                }
            }
        }
        if w.model.has_fallen() {
            return Err(StrideError::Fell {
                time_s: w.model.time_s(),
            });
        }
        prev = Some((*s, offsets));
    }
    Err(StrideError::NoMidstance { ticks: max_ticks })
}

/// Runs `config` for exactly `ticks` ticks and returns the state at the last one with the
/// left leg's `x - x_FP,L` (NaN if the left leg is in swing there).
pub fn state_at_tick(
    config: &ModelConfig,
    kind: ModelKind,
    ticks: u64,
) -> Result<TickState, StrideError> {
    let mut w = Walker::new(config, kind)?;
    loop {
        w.step()?;
        if w.sample.tick == ticks {
            let s = &w.sample;
            return Ok(TickState {
                state: section_state(s),
                offset_m: if s.left.stance {
                    s.com_m[0] - s.left.foot_point_x_m
                } else {
                    f64::NAN
                },
                upper_leg: (s.upper_length_m, s.upper_rate_mps),
            });
        }
        if w.model.has_fallen() {
            return Err(StrideError::Fell {
                time_s: w.model.time_s(),
            });
        }
    }
}

/// Finds the left-midstance section states in a run's samples (fed one per tick, in order):
/// the state interpolated to `x = x_FP,L`, as [`stride`] does.
#[derive(Debug, Clone, Default)]
pub struct SectionDetector {
    prev: Option<(SectionState, Option<f64>)>,
}

impl SectionDetector {
    /// Feeds one sample; the section state if the CoM passed over the left foot point between
    /// the previous sample and this one.
    pub fn update(&mut self, s: &Sample) -> Option<SectionState> {
        let offset = s.left.stance.then(|| s.com_m[0] - s.left.foot_point_x_m);
        let now = section_state(s);
        let hit = match &self.prev {
            Some((a, Some(prev))) => offset.and_then(|d| {
                crossing(*prev, d)
                    .map(|theta| core::array::from_fn(|i| a[i] + theta * (now[i] - a[i])))
            }),
            _ => None,
        };
        self.prev = Some((now, offset));
        hit
    }
}
