//! # hil-report
//!
//! What a recording says: `report` (the metrics of each file side by side, CSVs, the replay
//! that reproduces a recording bit for bit), `plots` (the paper's Figures 7-10; `draw`: what
//! all figures share), `study` and `study_page` (a study's statistics, figures and HTML page,
//! from the folder `hil-study` wrote). Reads recordings through `hil-record`, runs through
//! `hil-run`.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod draw;
pub mod plots;
pub mod report;
pub mod study;
pub mod study_page;
