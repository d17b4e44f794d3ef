//! `hil-cli gait find`: a periodic gait of the walking model ([`vpp_model::periodic::find`]),
//! reported and written as a model config that `sim --config` and `run --model-config` take.

use crate::config::SimConfig;
use serde::Serialize;
use std::fmt::Write as _;
use vpp_model::periodic::{FixedPoint, FreeParameter, SECTION_KEYS, SECTION_NAMES};
use vpp_model::{ModelKind, StabiliserConfig};

/// Parses `KEY=LO..HI` (`KEY` a config key, `model.` may be left out; `LO..HI` in the key's
/// unit; `KEY=V` holds it at `V`).
pub fn parse_free(arg: &str) -> Result<FreeParameter, String> {
    let (key, range) = arg.split_once('=').ok_or_else(|| {
        format!("`{arg}`: expected KEY=LO..HI (e.g. cop_shift.heel_length_m=0.03..0.1)")
    })?;
    let number = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("`{arg}`: `{s}` is not a number; expected KEY=LO..HI"))
    };
    let (lo, hi) = match range.split_once("..") {
        Some((lo, hi)) => (number(lo)?, number(hi)?),
        None => {
            let v = number(range)?;
            (v, v)
        }
    };
    Ok(FreeParameter {
        key: key.trim().to_string(),
        lo,
        hi,
    })
}

/// How the fixed point was found, for the config's header and the report.
pub const METHOD: &str = "\
Levenberg-Marquardt on the left-midstance return map with the section interpolated to \
x = x_FP,L and a Jacobian fitted by least squares over +-2e-3 (Froude units) in each unknown, \
which averages out the map's jumps of up to ~1e-3 when an event moves by one 0.2 ms tick; \
then Newton on the map over a fixed number of ticks (events on the same ticks: a smooth \
piece), restarted along the solution set until one converges inside its piece: an exact \
periodic orbit of the discrete model, the residual leg's state included. Eigenvalues: of the \
fitted Jacobian in the section state.";

/// How a gait was found on the HiL (`gait find --bench`), for its config's header and the
/// report.
pub const BENCH_METHOD: &str = "\
Levenberg-Marquardt on the HiL's own left-midstance return map, the virtual bench in the loop \
(lockstep, in one process): each evaluation one HiL run of the run config with the model's \
start state and parameters set; the map taken between the run's last two left midstances \
(the first stride, from the bench's start, is the lead-in), the section interpolated to \
x = x_FP,L; a Jacobian fitted by least squares over +-1e-2 (Froude units) in each unknown \
(five points, wider than the twin's: the HiL's map scatters by ~1e-3 from run to run). \
The unknowns are the start state (the lead-in) and the freed parameters, the residual the \
last stride's section state minus the one before: the config walks on the HiL's cycle from \
its first left midstance on. The tick-locked stage does not apply to the HiL (the bench is \
not a discrete map with its events on fixed ticks): the averaged stage's residual is the \
result. Eigenvalues: of J_end J_begin^-1 in the section state (the cycle's own map).";

/// Which return map a gait was found on.
#[derive(Debug, Clone, PartialEq)]
pub enum GaitMap {
    /// The numerical twin's: the model and its analytic foot.
    Twin,
    /// The HiL's, the virtual bench in the loop (`gait find --bench`).
    Bench {
        /// The foot on the bench.
        foot: String,
        /// HiL strides per evaluation (the map between the last two left midstances).
        strides: u32,
    },
}

impl GaitMap {
    fn method(&self) -> &'static str {
        match self {
            GaitMap::Twin => METHOD,
            GaitMap::Bench { .. } => BENCH_METHOD,
        }
    }
}

/// What a search on the HiL adds to the summary.
#[derive(Debug, Serialize)]
pub struct BenchSummary {
    /// The foot on the bench.
    pub foot: String,
    /// HiL strides per evaluation.
    pub strides_per_run: u32,
    /// HiL runs made (each `strides_per_run` strides).
    pub hil_runs: usize,
    /// The config's start state: the lead-in whose first stride lands on the cycle.
    pub start_state: Vec<(&'static str, f64)>,
}

/// A complex number for the summary.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Eigenvalue {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
    /// Modulus.
    pub modulus: f64,
}

fn eigenvalues(ev: &[nalgebra::Complex<f64>]) -> Vec<Eigenvalue> {
    ev.iter()
        .map(|e| Eigenvalue {
            re: e.re,
            im: e.im,
            modulus: e.norm(),
        })
        .collect()
}

/// The summary of a search (`--summary-json`).
#[derive(Debug, Serialize)]
pub struct GaitSummary {
    /// The model.
    pub model: ModelKind,
    /// Section state names and values at the fixed point.
    pub state: Vec<(&'static str, f64)>,
    /// Moved parameters.
    pub parameters: Vec<vpp_model::periodic::MovedParameter>,
    /// Residual: the five section coordinates, SI; the next midstance tick's offset minus its
    /// target, m.
    pub residual: [f64; 6],
    /// The residual leg's length and rate after a stride minus at its start.
    pub upper_leg_residual: [f64; 2],
    /// Largest residual component, Froude units.
    pub residual_scaled: f64,
    /// An exact periodic orbit of the discrete model.
    pub tick_exact: bool,
    /// Stride duration, s.
    pub stride_s: f64,
    /// Eigenvalues of the return map without the stabiliser.
    pub eigenvalues: Vec<Eigenvalue>,
    /// Their spectral radius.
    pub spectral_radius: f64,
    /// The stabiliser's gain, if chosen, deg/(m/s).
    pub stabiliser_gain_deg_per_mps: Option<f64>,
    /// Eigenvalues with the stabiliser.
    pub stabilised_eigenvalues: Option<Vec<Eigenvalue>>,
    /// Their spectral radius.
    pub stabilised_spectral_radius: Option<f64>,
    /// Strides simulated.
    pub strides_simulated: usize,
    /// Iterations of the two stages.
    pub iterations: (usize, usize),
    /// Wall time of the search, s (not in the written config).
    pub wall_time_s: f64,
    /// How it was found.
    pub method: &'static str,
    /// The HiL's map (`--bench`); absent for the twin's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bench: Option<BenchSummary>,
}

/// The summary of `fp`, found on `map`.
pub fn summary(fp: &FixedPoint, wall_time_s: f64, map: &GaitMap) -> GaitSummary {
    GaitSummary {
        model: fp.kind,
        state: SECTION_NAMES.iter().copied().zip(fp.state).collect(),
        parameters: fp.parameters.clone(),
        residual: fp.residual,
        upper_leg_residual: fp.upper_leg_residual,
        residual_scaled: fp.residual_scaled,
        tick_exact: fp.tick_exact,
        stride_s: fp.ticks as f64 * fp.config.integration.time_step_s,
        eigenvalues: eigenvalues(&fp.eigenvalues),
        spectral_radius: fp.spectral_radius,
        stabiliser_gain_deg_per_mps: fp.stabilised.as_ref().map(|s| s.gain_deg_per_mps),
        stabilised_eigenvalues: fp.stabilised.as_ref().map(|s| eigenvalues(&s.eigenvalues)),
        stabilised_spectral_radius: fp.stabilised.as_ref().map(|s| s.spectral_radius),
        strides_simulated: fp.strides,
        iterations: fp.iterations,
        wall_time_s,
        method: map.method(),
        bench: match map {
            GaitMap::Twin => None,
            GaitMap::Bench { foot, strides } => Some(BenchSummary {
                foot: foot.clone(),
                strides_per_run: *strides,
                hil_runs: fp.strides,
                start_state: SECTION_NAMES.iter().copied().zip(fp.start).collect(),
            }),
        },
    }
}

fn eig_text(ev: &[nalgebra::Complex<f64>]) -> String {
    ev.iter()
        .map(|e| {
            if e.im.abs() < 1e-12 {
                format!("{:.4}", e.re)
            } else {
                format!("{:.4}{:+.4}i (|{:.4}|)", e.re, e.im, e.norm())
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The report printed after a search on `map`.
pub fn report_text(fp: &FixedPoint, wall_time_s: f64, map: &GaitMap) -> String {
    let mut s = String::new();
    let dt = fp.config.integration.time_step_s;
    if let GaitMap::Bench { foot, strides } = map {
        let _ = writeln!(
            s,
            "fixed point of the HiL's return map on the left-midstance section (the virtual \
             bench in the loop, lockstep, foot {foot}; the map between left midstances {} and \
             {strides} of each run; of the averaged map: the tick-locked stage does not apply \
             to the HiL):",
            strides - 1
        );
        for (name, v) in SECTION_NAMES.iter().zip(fp.state) {
            let _ = writeln!(s, "  {name:<18} {v:.9}");
        }
        let _ = writeln!(
            s,
            "start (model.initial), the lead-in whose first HiL stride lands on the cycle:"
        );
        for (name, v) in SECTION_NAMES.iter().zip(fp.start) {
            let _ = writeln!(s, "  {name:<18} {v:.9}");
        }
    } else {
        let _ = writeln!(
            s,
            "fixed point of the {} model's return map on the left-midstance section ({}):",
            match fp.kind {
                ModelKind::Vpp => "VPP",
                ModelKind::Amputee => "amputee (analytic foot)",
            },
            if fp.tick_exact {
                "an exact periodic orbit of the discrete model"
            } else {
                "of the averaged map only, residual at the level of the tick jumps"
            }
        );
        for (name, v) in SECTION_NAMES.iter().zip(fp.state) {
            let _ = writeln!(s, "  {name:<18} {v:.9}");
        }
    }
    let _ = writeln!(
        s,
        "  stride {} ticks = {:.4} s; residual {:.2e} (largest component, Froude units)",
        fp.ticks,
        fp.ticks as f64 * dt,
        fp.residual_scaled
    );
    if fp.parameters.is_empty() {
        let _ = writeln!(s, "parameters moved: none");
    } else {
        let _ = writeln!(s, "parameters moved (old -> new, bounds):");
        for p in &fp.parameters {
            let _ = writeln!(
                s,
                "  {:<42} {} -> {:.6} [{}, {}]",
                p.key, p.old, p.new, p.lo, p.hi
            );
        }
    }
    let _ = writeln!(
        s,
        "eigenvalues without the stabiliser: {}; spectral radius {:.4}{}",
        eig_text(&fp.eigenvalues),
        fp.spectral_radius,
        if fp.spectral_radius > 1.0 {
            " (unstable)"
        } else {
            ""
        }
    );
    if let Some(st) = &fp.stabilised {
        let _ = writeln!(
            s,
            "with the stabiliser (k_v = {:.3} deg/(m/s), v_ref = {:.6} / {:.6} m/s at left / right midstance): {}; spectral radius {:.4}",
            st.gain_deg_per_mps,
            st.reference_mps[0],
            st.reference_mps[1],
            eig_text(&st.eigenvalues),
            st.spectral_radius
        );
    }
    match map {
        GaitMap::Twin => {
            let _ = writeln!(
                s,
                "{} strides simulated, iterations {} + {}, wall time {:.2} s",
                fp.strides, fp.iterations.0, fp.iterations.1, wall_time_s
            );
        }
        GaitMap::Bench { strides, .. } => {
            let _ = writeln!(
                s,
                "{} HiL runs of {strides} strides ({} HiL strides), {} Levenberg-Marquardt \
                 iterations, wall time {:.1} s",
                fp.strides,
                fp.strides * *strides as usize,
                fp.iterations.0,
                wall_time_s
            );
        }
    }
    s
}

/// The found config as TOML: a header saying how it was found, and a comment with the old value
/// on every line the search changed. It parses back with [`SimConfig::from_toml_str`] to
/// exactly `fp.config`.
pub fn config_toml(original: &SimConfig, fp: &FixedPoint, origin: &str, map: &GaitMap) -> String {
    let found = SimConfig {
        model: fp.config.clone(),
    };
    let body = toml::to_string(&found).expect("a model config serialises");
    let old = old_values(original, fp);
    let mut out = config_header(fp, origin, map);
    let mut section = String::new();
    for line in body.lines() {
        let t = line.trim();
        if t.starts_with('[') && t.ends_with(']') {
            section = t.trim_matches(|c| c == '[' || c == ']').to_string();
            let _ = writeln!(out, "{line}");
            continue;
        }
        let Some((key, value)) = t.split_once(" = ") else {
            let _ = writeln!(out, "{line}");
            continue;
        };
        let full = format!("{section}.{key}");
        let same = |was: &str| {
            let was = was.strip_prefix("was ").unwrap_or(was);
            match (was.parse::<f64>(), value.parse::<f64>()) {
                (Ok(a), Ok(b)) => a == b,
                _ => was == value,
            }
        };
        let changed = old
            .iter()
            .find(|(k, _)| *k == full)
            .filter(|(_, was)| !same(was.split(" (").next().unwrap_or(was)));
        match changed {
            Some((_, was)) => {
                let _ = writeln!(out, "{line}  # gait find: {was}");
            }
            None => {
                let _ = writeln!(out, "{line}");
            }
        }
    }
    out
}

/// The old value of every key the search may have written (`was ...`, for the comments of
/// [`config_toml`]): the moved parameters with their bounds, the start state, the residual
/// leg's start, the stabiliser's kind if it was chosen.
fn old_values(original: &SimConfig, fp: &FixedPoint) -> Vec<(String, String)> {
    let o = &original.model;
    let mut old: Vec<(String, String)> = fp
        .parameters
        .iter()
        .map(|p| {
            (
                p.key.clone(),
                format!("was {} (searched in [{}, {}])", p.old, p.lo, p.hi),
            )
        })
        .collect();
    let start = vpp_model::periodic::start_of(o);
    for (i, key) in SECTION_KEYS.iter().enumerate() {
        old.push((key.to_string(), format!("was {}", start[i])));
    }
    old.push(("model.initial.x_m".into(), format!("was {}", o.initial.x_m)));
    for (key, was) in [
        ("model.initial.upper_length_m", o.initial.upper_length_m),
        ("model.initial.upper_rate_mps", o.initial.upper_rate_mps),
    ] {
        old.push((
            key.to_string(),
            match was {
                Some(v) => format!("was {v}"),
                None => "was absent (at rest)".to_string(),
            },
        ));
    }
    if fp.stabilised.is_some() {
        let was = match o.stabiliser {
            StabiliserConfig::None => "was none".to_string(),
            StabiliserConfig::FootPlacement { .. } => "was foot_placement".to_string(),
        };
        old.push(("model.stabiliser.kind".into(), was));
    }
    old
}

/// The comment lines at the head of [`config_toml`]: the model and where the search started
/// (`origin`), the method, the result and its eigenvalues.
fn config_header(fp: &FixedPoint, origin: &str, map: &GaitMap) -> String {
    let mut out = String::new();
    match map {
        GaitMap::Twin => {
            let _ = writeln!(
                out,
                "# A periodic gait of the {} model, found by `hil-cli gait find` from {origin}.",
                match fp.kind {
                    ModelKind::Vpp => "VPP",
                    ModelKind::Amputee => "amputee",
                }
            );
        }
        GaitMap::Bench { foot, strides } => {
            let _ = writeln!(
                out,
                "# A periodic gait of the HiL (the amputee model with the virtual bench in the loop, \
                 foot {foot}), found by `hil-cli gait find --bench --strides {strides}` from {origin}."
            );
        }
    }
    for line in wrap(map.method(), 96) {
        let _ = writeln!(out, "# {line}");
    }
    let _ = writeln!(
        out,
        "# Result: {}; residual {:.2e} (Froude units); stride {} ticks = {:.4} s.",
        if fp.tick_exact {
            "an exact periodic orbit"
        } else if matches!(map, GaitMap::Bench { .. }) {
            "a fixed point of the HiL's map (the averaged stage)"
        } else {
            "a fixed point of the averaged map (not tick-exact)"
        },
        fp.residual_scaled,
        fp.ticks,
        fp.ticks as f64 * fp.config.integration.time_step_s
    );
    if matches!(map, GaitMap::Bench { .. }) {
        let cycle: Vec<String> = SECTION_NAMES
            .iter()
            .zip(fp.state)
            .map(|(n, v)| format!("{n} = {v:.6}"))
            .collect();
        for line in wrap(
            &format!(
                "The cycle's left-midstance section state: {}; the start below is the lead-in \
                 to it.",
                cycle.join(", ")
            ),
            96,
        ) {
            let _ = writeln!(out, "# {line}");
        }
    }
    let mut eig = format!(
        "Eigenvalues of the return map: {} (spectral radius {:.4}).",
        eig_text(&fp.eigenvalues),
        fp.spectral_radius
    );
    if let Some(st) = &fp.stabilised {
        eig.push_str(&format!(
            " With the stabiliser (k_v = {:.3} deg/(m/s)): {} (spectral radius {:.4}).",
            st.gain_deg_per_mps,
            eig_text(&st.eigenvalues),
            st.spectral_radius
        ));
    }
    for line in wrap(&eig, 96) {
        let _ = writeln!(out, "# {line}");
    }
    let _ = writeln!(out, "# Values the search changed carry their old value.");
    let _ = writeln!(out);
    out
}

/// Breaks `text` into lines of at most `width` characters.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![String::new()];
    for word in text.split_whitespace() {
        let last = lines.last_mut().expect("one line");
        if !last.is_empty() && last.len() + 1 + word.len() > width {
            lines.push(word.to_string());
        } else {
            if !last.is_empty() {
                last.push(' ');
            }
            last.push_str(word);
        }
    }
    lines
}
