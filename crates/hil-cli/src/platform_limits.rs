//! `hil-cli platform check --find-limits`: the smallest leg speed, acceleration and force limits
//! with which the HiL itself walks N strides.
//!
//! Each limit is found on its own, the others as configured, by bisection on in-process HiL
//! runs (lockstep: deterministic, the same stride as the four processes give). A run *walks*
//! when it completes its N strides with no fall and no safety stop. The bisection starts from
//! the configured value (which must walk; otherwise the search says so and stops) and zero,
//! and halves the interval until it is within the tolerance of its upper end: the result is
//! the smallest value seen to walk and the largest seen not to, with the stop that ended the
//! latter. It assumes that a faster platform does not walk fewer strides; every reported
//! walking value was itself run.
//!
//! What a limit sets:
//! - `speed`: the legs' speed limit `legs.max_speed_mps` and every phase bound above it
//!   (`transfer.phase_limits.*_max_speed_mps` lowered to it): the fastest the legs may move;
//! - `accel`: the same for `legs.max_accel_mps2` and the phase bounds' accelerations;
//! - `force`: the drives' force limit `legs.max_force_n` (the leg loops saturate at it).
//!
//! With phase limits the configured speed (acceleration) is the swing's bound, not the
//! platform's: above it the run does not change.

use serde::Serialize;
use vpp_model::sim::StopRule;

use hil_run::run::{run_hil, RunError, RunReport};
use hil_run::run_config::RunConfig;
use transfer::SupervisorState;

/// Which limit to find.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    /// Leg speed, m/s.
    Speed,
    /// Leg acceleration, m/s^2.
    Accel,
    /// Drive force, N.
    Force,
}

impl Limit {
    /// The config key and unit.
    pub fn key_unit(self) -> (&'static str, &'static str) {
        match self {
            Limit::Speed => ("legs.max_speed_mps", "m/s"),
            Limit::Accel => ("legs.max_accel_mps2", "m/s^2"),
            Limit::Force => ("legs.max_force_n", "N"),
        }
    }

    /// The value in force in `config`: the platform's limit, or the largest phase bound below
    /// it.
    pub fn configured(self, config: &RunConfig) -> f64 {
        let legs = &config.platform.legs;
        let phases = config.transfer.phase_limits.as_ref();
        match self {
            Limit::Speed => phases.map_or(legs.max_speed_mps, |p| {
                legs.max_speed_mps
                    .min(p.swing_max_speed_mps.max(p.stance_max_speed_mps))
            }),
            Limit::Accel => phases.map_or(legs.max_accel_mps2, |p| {
                legs.max_accel_mps2
                    .min(p.swing_max_accel_mps2.max(p.stance_max_accel_mps2))
            }),
            Limit::Force => legs.max_force_n,
        }
    }

    /// `config` with this limit at `value` (module docs).
    pub fn apply(self, config: &RunConfig, value: f64) -> RunConfig {
        let mut c = config.clone();
        let legs = &mut c.platform.legs;
        let phases = c.transfer.phase_limits.as_mut();
        match self {
            Limit::Speed => {
                legs.max_speed_mps = value;
                if let Some(p) = phases {
                    p.stance_max_speed_mps = p.stance_max_speed_mps.min(value);
                    p.swing_max_speed_mps = p.swing_max_speed_mps.min(value);
                }
            }
            Limit::Accel => {
                legs.max_accel_mps2 = value;
                if let Some(p) = phases {
                    p.stance_max_accel_mps2 = p.stance_max_accel_mps2.min(value);
                    p.swing_max_accel_mps2 = p.swing_max_accel_mps2.min(value);
                }
            }
            Limit::Force => legs.max_force_n = value,
        }
        c
    }
}

/// One run of the search.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trial {
    /// The limit's value, in its unit.
    pub value: f64,
    /// Strides completed.
    pub strides: usize,
    /// The run walked its strides.
    pub walks: bool,
    /// Why it ended (`completed`, `fell`, or the safety stop's reason).
    pub end: String,
}

/// The search for one limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FoundLimit {
    /// Which limit.
    pub limit: Limit,
    /// Its config key.
    pub key: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// The value in force in the config.
    pub configured: f64,
    /// The smallest value seen to walk (the result); `None` if the configured one does not.
    pub walks_at: Option<f64>,
    /// The largest value seen not to walk, and how that run ended.
    pub fails_at: Option<Trial>,
    /// `configured / walks_at - 1`: the configured value's margin over the smallest.
    pub margin: Option<f64>,
    /// Every run, in order.
    pub trials: Vec<Trial>,
}

/// The result of `--find-limits`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FoundLimits {
    /// Strides each run must walk.
    pub strides: u32,
    /// The bisection stops when its interval is within this share of its upper end.
    pub tolerance: f64,
    /// Each limit searched.
    pub limits: Vec<FoundLimit>,
}

/// Whether `report`'s run walked its strides, and how it ended.
fn walked(report: &RunReport, strides: u32) -> (bool, usize, String) {
    let n = report.sim.outcome.gait_cycles.len();
    let end = match report.hil.supervisor {
        SupervisorState::Safe { reason: None, .. } if report.sim.outcome.fell => "fell".into(),
        SupervisorState::Safe { reason: None, .. } => "completed".into(),
        SupervisorState::Safe {
            reason: Some(r), ..
        } => r.to_string(),
        other => format!("{other:?}"),
    };
    let walks = report.sim.outcome.completed
        && !report.sim.outcome.fell
        && !report.safety_stop()
        && n == strides as usize;
    (walks, n, end)
}

/// One run of `config` with `limit` at `value`.
fn trial(config: &RunConfig, limit: Limit, value: f64, strides: u32) -> Result<Trial, RunError> {
    let report = run_hil(
        &limit.apply(config, value),
        StopRule::Strides(strides),
        |_| {},
    )?;
    let (walks, strides, end) = walked(&report, strides);
    Ok(Trial {
        value,
        strides,
        walks,
        end,
    })
}

/// Finds each of `limits` by bisection (module docs); every run goes to `progress`.
pub fn find_limits(
    config: &RunConfig,
    limits: &[Limit],
    strides: u32,
    tolerance: f64,
    mut progress: impl FnMut(Limit, &Trial),
) -> Result<FoundLimits, RunError> {
    let mut found = Vec::new();
    for &limit in limits {
        let (key, unit) = limit.key_unit();
        let configured = limit.configured(config);
        let mut trials = Vec::new();
        let mut run = |value: f64, trials: &mut Vec<Trial>| -> Result<bool, RunError> {
            let t = trial(config, limit, value, strides)?;
            progress(limit, &t);
            let walks = t.walks;
            trials.push(t);
            Ok(walks)
        };
        let mut walks_at = None;
        if run(configured, &mut trials)? {
            let (mut lo, mut hi) = (0.0, configured);
            while hi - lo > tolerance * hi {
                let mid = 0.5 * (lo + hi);
                if run(mid, &mut trials)? {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            walks_at = Some(hi);
        }
        let fails_at = trials
            .iter()
            .filter(|t| !t.walks)
            .max_by(|a, b| a.value.total_cmp(&b.value))
            .cloned();
        found.push(FoundLimit {
            limit,
            key,
            unit,
            configured,
            walks_at,
            fails_at,
            margin: walks_at.map(|w| configured / w - 1.0),
            trials,
        });
    }
    Ok(FoundLimits {
        strides,
        tolerance,
        limits: found,
    })
}

/// The table printed after the check.
pub fn limits_text(f: &FoundLimits) -> String {
    let mut out = format!(
        "smallest limits with which the HiL walks {} strides (each on its own, the others as \
         configured; bisection to {:.0} %, lockstep runs):\n",
        f.strides,
        100.0 * f.tolerance
    );
    for l in &f.limits {
        let runs = l.trials.len();
        match (l.walks_at, &l.fails_at) {
            (Some(w), fails) => {
                out.push_str(&format!(
                    "  {:<20} walks at {:.4} {} (configured {:.4}: margin {:.0} %)",
                    l.key,
                    w,
                    l.unit,
                    l.configured,
                    100.0 * l.margin.unwrap_or(0.0)
                ));
                if let Some(t) = fails {
                    out.push_str(&format!(
                        "; at {:.4} {}: {} after {} strides",
                        t.value, l.unit, t.end, t.strides
                    ));
                }
                out.push_str(&format!(" ({runs} runs)\n"));
            }
            (None, _) => out.push_str(&format!(
                "  {:<20} the configured {:.4} {} does not walk {} strides: {}\n",
                l.key,
                l.configured,
                l.unit,
                f.strides,
                l.trials.first().map_or("", |t| t.end.as_str())
            )),
        }
    }
    out
}
