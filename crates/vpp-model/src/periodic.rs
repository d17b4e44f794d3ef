//! Periodic gaits: the stride-to-stride return map on the left-midstance section and its fixed
//! points (README, "Periodic gaits").

mod find;
mod map;
mod parameters;
mod problem;
mod settings;
mod stride;

pub use find::{find, find_on, stability, stability_on};
pub use map::{MapStart, MapStride, ReturnMap, TwinMap};
pub use parameters::{canonical_key, get as parameter, parameter_keys, STABILISER_GAIN_KEY};
pub use settings::{
    FindError, FinderSettings, FixedPoint, FreeParameter, MovedParameter, Progress, Stabilised,
};
pub use stride::{
    section_scale, section_state, start_of, state_at_tick, stride, with_start, SectionDetector,
    SectionState, Stride, StrideError, TickState, SECTION_KEYS, SECTION_NAMES,
};
