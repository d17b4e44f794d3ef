//! `hil-cli compare`: the HiL run with several feet, one thread per foot (at most one per
//! core), and the stride-to-stride statistics of each gait metric: does a change of foot show
//! in the gait beyond the stride-to-stride variation?

use hil_run::run::{end_text, run_hil, RunError, RunReport};
use hil_run::run_config::RunConfig;
use serde::Serialize;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use virtual_bench::FootConfig;
use vpp_model::metrics::GaitMetrics;
use vpp_model::sim::StopRule;

/// Strides left out of the statistics at the start of a run (the start transient).
pub const SKIPPED_STRIDES: usize = 2;

/// A difference counts when the means of two feet are further apart than this many pooled
/// standard deviations of their stride-to-stride variation.
pub const SIGMAS: f64 = 3.0;

/// How to read one metric from one stride (None: the stride does not have it).
pub type Metric = fn(&GaitMetrics) -> Option<f64>;

/// The gait metrics compared, by name with unit, and how to read each from one stride.
pub const METRICS: &[(&str, Metric)] = &[
    ("gait cycle [s]", |m| Some(m.gait_cycle_s)),
    ("stance R [%]", |m| Some(m.stance_right_pct)),
    ("stance L [%]", |m| Some(m.stance_left_pct)),
    ("single support R [%]", |m| Some(m.single_support_right_pct)),
    ("double support [%]", |m| Some(m.double_support_pct)),
    ("CoM oscillation [m]", |m| Some(m.com_oscillation_m)),
    ("speed mean [m/s]", |m| Some(m.speed_mean_mps)),
    ("speed start [m/s]", |m| Some(m.speed_start_mps)),
    ("GRF_y 1st peak [% BW]", |m| {
        m.grf_right_y_peaks_bw.first().copied()
    }),
    ("GRF_y 2nd peak [% BW]", |m| {
        (m.grf_right_y_peaks_bw.len() > 1).then(|| m.grf_right_y_peaks_bw[1])
    }),
    ("GRF_x min [N]", |m| Some(m.grf_right_x_min_n)),
    ("GRF_x max [N]", |m| Some(m.grf_right_x_max_n)),
    ("damper energy [%]", |m| Some(m.damper_energy_pct)),
    ("trunk pitch change [rad]", |m| {
        Some(m.trunk_pitch_change_rad)
    }),
];

/// Mean and standard deviation of one metric over the strides after the first
/// [`SKIPPED_STRIDES`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Strides that have the metric.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1); 0 for one stride.
    pub std: f64,
}

impl Stat {
    fn of(values: &[f64]) -> Option<Stat> {
        let n = values.len();
        if n == 0 {
            return None;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Some(Stat {
            n,
            mean,
            std: var.sqrt(),
        })
    }
}

/// One foot's run and its statistics.
#[derive(Debug, Serialize)]
pub struct FootResult {
    /// The foot's name (from its config).
    pub foot: String,
    /// Gait cycles completed.
    pub strides: usize,
    /// How the run ended.
    pub end: String,
    /// Whether the supervisor stopped it for a safety reason.
    pub safety_stop: bool,
    /// Per metric (in [`METRICS`] order): its statistics over the strides after the first two,
    /// None if there are none.
    pub stats: Vec<(&'static str, Option<Stat>)>,
    /// Why the run could not happen (or its recording failed), if it could not.
    pub error: Option<String>,
    /// The run's recording, with `record_dir`.
    pub recording: Option<std::path::PathBuf>,
}

/// Two feet whose means of a metric differ by more than [`SIGMAS`] pooled standard deviations.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    /// The metric.
    pub metric: &'static str,
    /// One foot.
    pub a: String,
    /// The other.
    pub b: String,
    /// mean_a - mean_b.
    pub delta: f64,
    /// The pooled standard deviation `sqrt((s_a^2 + s_b^2) / 2)`.
    pub pooled_std: f64,
}

/// Everything `compare` produced.
#[derive(Debug, Serialize)]
pub struct Comparison {
    /// Strides asked for per foot.
    pub strides: u32,
    /// Strides left out at the start.
    pub skipped: usize,
    /// Threads used.
    pub threads: usize,
    /// Each foot.
    pub feet: Vec<FootResult>,
    /// The differences beyond the stride-to-stride variation.
    pub differences: Vec<Difference>,
}

fn stats_of(report: &RunReport) -> Vec<(&'static str, Option<Stat>)> {
    let strides: Vec<&GaitMetrics> = report
        .sim
        .per_stride
        .iter()
        .skip(SKIPPED_STRIDES)
        .flatten()
        .collect();
    METRICS
        .iter()
        .map(|(name, get)| {
            let values: Vec<f64> = strides.iter().filter_map(|m| get(m)).collect();
            (*name, Stat::of(&values))
        })
        .collect()
}

/// Runs the HiL of `config` with each of `feet` for `strides` gait cycles, on at most
/// `threads` threads, and compares the feet; with `record_dir`, each foot's run is recorded
/// there as `<foot>.mcap` (`hil-cli report` draws several recordings on the same axes).
pub fn compare(
    config: &RunConfig,
    feet: &[FootConfig],
    strides: u32,
    threads: usize,
    record_dir: Option<&std::path::Path>,
    progress: impl Fn(&str) + Sync,
) -> Comparison {
    let threads = threads.clamp(1, feet.len().max(1));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<FootResult>>> =
        Mutex::new((0..feet.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(foot) = feet.get(k) else {
                    break;
                };
                let mut c = config.clone();
                c.foot = foot.clone();
                progress(&format!("  {}: started", foot.name));
                let result = run_foot(&c, strides, record_dir);
                progress(&format!(
                    "  {}: {} stride(s), {}",
                    result.foot, result.strides, result.end
                ));
                results.lock().expect("no thread panicked")[k] = Some(result);
            });
        }
    });
    let feet: Vec<FootResult> = results
        .into_inner()
        .expect("no thread panicked")
        .into_iter()
        .map(|r| r.expect("every foot ran"))
        .collect();
    let differences = differences(&feet);
    Comparison {
        strides,
        skipped: SKIPPED_STRIDES,
        threads,
        feet,
        differences,
    }
}

/// One foot's HiL run of `config` (its foot set) for `strides` gait cycles, recorded into
/// `record_dir` if given.
fn run_foot(config: &RunConfig, strides: u32, record_dir: Option<&std::path::Path>) -> FootResult {
    let foot = config.foot.name.clone();
    let failed = |end: &str, error: String| FootResult {
        foot: foot.clone(),
        strides: 0,
        end: end.into(),
        safety_stop: false,
        stats: METRICS.iter().map(|(n, _)| (*n, None)).collect(),
        error: Some(error),
        recording: None,
    };
    let path = record_dir.map(|d| d.join(format!("{}.mcap", file_stem(&foot))));
    let mut recorder =
        match hil_record::start_for_run(config, strides, path.clone(), None, false, false) {
            Ok(r) => r,
            Err(e) => return failed("not recorded", e.to_string()),
        };
    let r: Result<RunReport, RunError> = run_hil(config, StopRule::Strides(strides), |t| {
        if let Some(rec) = recorder.as_mut() {
            rec.hil_tick(t);
        }
    });
    let report = match r {
        Ok(report) => report,
        Err(e) => return failed("did not run", e.to_string()),
    };
    let closed = recorder
        .map(|rec| rec.finish(Some(&report.hil.supervisor), &report.summary_json()))
        .transpose();
    FootResult {
        foot: foot.clone(),
        strides: report.sim.outcome.gait_cycles.len(),
        end: end_text(&report.hil.supervisor, report.sim.outcome.completed),
        safety_stop: report.safety_stop(),
        stats: stats_of(&report),
        error: closed.as_ref().err().map(|e| e.to_string()),
        recording: path.filter(|_| closed.is_ok()),
    }
}

/// A foot's name as a file name: letters, digits, `-` and `_` kept, anything else `_`.
fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| match c {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '-' | '_' => c,
            _ => '_',
        })
        .collect()
}

/// Pairs of feet whose means differ by more than [`SIGMAS`] pooled standard deviations, for
/// metrics both have over at least two strides.
fn differences(feet: &[FootResult]) -> Vec<Difference> {
    let mut out = Vec::new();
    for (m, (name, _)) in METRICS.iter().enumerate() {
        for i in 0..feet.len() {
            for j in i + 1..feet.len() {
                let (Some(a), Some(b)) = (feet[i].stats[m].1, feet[j].stats[m].1) else {
                    continue;
                };
                if a.n < 2 || b.n < 2 {
                    continue;
                }
                let pooled = ((a.std * a.std + b.std * b.std) / 2.0).sqrt();
                let delta = a.mean - b.mean;
                if delta.abs() > SIGMAS * pooled {
                    out.push(Difference {
                        metric: name,
                        a: feet[i].foot.clone(),
                        b: feet[j].foot.clone(),
                        delta,
                        pooled_std: pooled,
                    });
                }
            }
        }
    }
    out
}

impl Comparison {
    /// The table: per metric, each foot's mean +- std over the strides after the first two,
    /// and the pairs that differ beyond three standard deviations (marked `*`).
    pub fn table(&self) -> String {
        let mut s = String::new();
        for f in &self.feet {
            let _ = writeln!(
                s,
                "{}: {} stride(s) of {}; {}{}",
                f.foot,
                f.strides,
                self.strides,
                f.end,
                f.error
                    .as_ref()
                    .map_or(String::new(), |e| format!(" ({e})"))
            );
        }
        let _ = writeln!(
            s,
            "mean +- std over the strides after the first {}; * = differs from another foot by more than {} pooled std",
            self.skipped, SIGMAS
        );
        let _ = write!(s, "{:<26}", "metric");
        for f in &self.feet {
            let _ = write!(s, " {:>24}", f.foot);
        }
        let _ = writeln!(s, "  differs");
        for (m, (name, _)) in METRICS.iter().enumerate() {
            let _ = write!(s, "{name:<26}");
            for f in &self.feet {
                let marked = self
                    .differences
                    .iter()
                    .any(|d| d.metric == *name && (d.a == f.foot || d.b == f.foot));
                let cell = match f.stats[m].1 {
                    None => "-".to_string(),
                    Some(st) => format!(
                        "{} +- {} (n={}){}",
                        fmt_num(st.mean),
                        fmt_num(st.std),
                        st.n,
                        if marked { "*" } else { "" }
                    ),
                };
                let _ = write!(s, " {cell:>24}");
            }
            let pairs: Vec<String> = self
                .differences
                .iter()
                .filter(|d| d.metric == *name)
                .map(|d| format!("{} vs {}", d.a, d.b))
                .collect();
            let _ = writeln!(s, "  {}", pairs.join(", "));
        }
        s
    }

    /// The table as CSV: `metric,foot,n,mean,std,differs_from`.
    pub fn csv(&self) -> String {
        let mut s = String::from("metric,foot,n,mean,std,differs_from\n");
        for (m, (name, _)) in METRICS.iter().enumerate() {
            for f in &self.feet {
                let others: Vec<&str> = self
                    .differences
                    .iter()
                    .filter(|d| d.metric == *name)
                    .filter_map(|d| {
                        if d.a == f.foot {
                            Some(d.b.as_str())
                        } else if d.b == f.foot {
                            Some(d.a.as_str())
                        } else {
                            None
                        }
                    })
                    .collect();
                let (n, mean, std) = match f.stats[m].1 {
                    Some(st) => (st.n.to_string(), st.mean.to_string(), st.std.to_string()),
                    None => ("0".into(), String::new(), String::new()),
                };
                let _ = writeln!(
                    s,
                    "\"{name}\",{},{n},{mean},{std},{}",
                    f.foot,
                    others.join(" ")
                );
            }
        }
        s
    }
}

/// A number with four significant digits.
fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.2e}")
    } else {
        let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn foot(name: &str, values: &[f64]) -> FootResult {
        FootResult {
            foot: name.into(),
            strides: values.len() + SKIPPED_STRIDES,
            end: "completed".into(),
            safety_stop: false,
            stats: METRICS
                .iter()
                .map(|(n, _)| (*n, Stat::of(values)))
                .collect(),
            error: None,
            recording: None,
        }
    }

    #[test]
    fn stats_are_mean_and_sample_std() {
        let s = Stat::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(s.n, 4);
        assert!((s.mean - 2.5).abs() < 1e-15);
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(Stat::of(&[2.0]).unwrap().std, 0.0);
        assert!(Stat::of(&[]).is_none());
    }

    #[test]
    fn differences_beyond_three_pooled_std_are_marked() {
        // std 1 each; means 10 and 13.5 differ by 3.5 > 3; 10 and 12 by 2 < 3.
        let a = foot("a", &[9.0, 10.0, 11.0]);
        let b = foot("b", &[12.5, 13.5, 14.5]);
        let c = foot("c", &[11.0, 12.0, 13.0]);
        let d = differences(&[a, b, c]);
        let pairs: Vec<(&str, &str)> = d
            .iter()
            .filter(|x| x.metric == METRICS[0].0)
            .map(|x| (x.a.as_str(), x.b.as_str()))
            .collect();
        assert_eq!(pairs, vec![("a", "b")]);
        // One stride each: no standard deviation, no verdict.
        let d = differences(&[foot("a", &[1.0]), foot("b", &[5.0])]);
        assert!(d.is_empty());
    }
}
