//! The return map the finder solves on: the model's own ([`TwinMap`]: one stride of the model
//! and its analytic foot from the config's start) or one a caller supplies through
//! [`ReturnMap`] (e.g. `hil-run`'s HiL with the virtual bench in the loop, whose map is taken
//! between two left midstances later in a run, past the bench's start).

use super::stride::{stride, SectionState, Stride, StrideError};
use crate::model::ModelKind;
use crate::params::ModelConfig;

/// Where a map's stride began, when not at the config's start state itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapStart {
    /// The section state at the left midstance the stride began from (interpolated to
    /// `x = x_FP,L`, as [`Stride::section`]).
    pub section: SectionState,
    /// The residual leg's `(l_u, dl_u/dt)` at that midstance's tick, m and m/s.
    pub upper_leg: (f64, f64),
}

/// One evaluation of a return map from a config's start state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapStride {
    /// Where the stride began: `None` at the config's start state (the model's own map; the
    /// residual is `P(z) - z`); `Some` for a map taken later in a run (the residual is the
    /// stride's end minus its beginning, and the config's start is the lead-in to it).
    pub from: Option<MapStart>,
    /// The stride, ending at the next left midstance.
    pub stride: Stride,
}

/// A return map on the left-midstance section: from model configs (their start states and
/// parameters) to the strides they walk.
pub trait ReturnMap {
    /// The stride walked from each config, in order. An implementation may evaluate them at
    /// once (e.g. on threads); the results must not depend on how.
    fn strides(&mut self, configs: &[ModelConfig]) -> Vec<Result<MapStride, StrideError>>;

    /// Whether the map is the discrete model's own, on which the tick-locked stage (an exact
    /// periodic orbit: the state after a fixed number of ticks) applies.
    fn tick_locked(&self) -> bool;
}

/// A stride's ticks at most: 5 s of model time.
pub(super) fn max_ticks(config: &ModelConfig) -> u64 {
    (5.0 / config.integration.time_step_s).ceil() as u64
}

/// The model's own return map: [`stride`] from the config's start state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinMap {
    /// The model.
    pub kind: ModelKind,
    /// A stride's ticks at most.
    pub max_ticks: u64,
}

impl TwinMap {
    /// The map of `kind` with the finder's time limit for `config`'s time step (5 s).
    pub fn new(kind: ModelKind, config: &ModelConfig) -> TwinMap {
        TwinMap {
            kind,
            max_ticks: max_ticks(config),
        }
    }
}

impl ReturnMap for TwinMap {
    fn strides(&mut self, configs: &[ModelConfig]) -> Vec<Result<MapStride, StrideError>> {
        configs
            .iter()
            .map(|c| {
                stride(c, self.kind, self.max_ticks).map(|s| MapStride {
                    from: None,
                    stride: s,
                })
            })
            .collect()
    }

    fn tick_locked(&self) -> bool {
        true
    }
}
