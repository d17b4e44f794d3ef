//! `hil-cli study report DIR`: the study's statistics as gait labs read them.
//!
//! - `strides.csv`: one row per stride per run, every gait metric, units in the header; the
//!   column `in_stats` is 1 for the strides the statistics use (after each run's first
//!   `skip_strides`).
//! - `conditions.csv`: per condition and metric: the strides' n, mean and sd (the
//!   stride-to-stride variation), the runs' n, the mean and sd of the per-run means, and the
//!   95 % CI of the condition's mean from the per-run means (Student t, n_runs - 1 degrees of
//!   freedom; `ci_basis = runs`). With one run per condition, or runs that do not vary (the
//!   twin's repeats: no sensor noise), the CI falls back to the strides (`ci_basis = strides`),
//!   which treats them as independent and is too narrow.
//! - `comparisons.csv`: per factor, per pair of conditions that differ in that factor only,
//!   per metric: the difference of the means (a - b), its 95 % CI and the p-value of Welch's t
//!   on the per-run means (`basis = runs`), and Hedges' g on the strides.
//!
//! Why per-run means: the strides of one run are not independent (each starts from where the
//! last ended; the stride-to-stride map carries errors over), so a t test over strides
//! counts every stride as a fresh sample and overstates the evidence. The seeds are the
//! independent repeats: a run's mean is one observation, and Welch's t (unequal variances,
//! Welch-Satterthwaite degrees of freedom) compares the two conditions' runs. Hedges' g
//! (the difference over the pooled stride sd, small-sample corrected) says how large a
//! difference is against the stride-to-stride variation that a gait lab sees.

use crate::report::ReportError;
use hil_run::output::AtomicFile;
use hil_study::folder::{self, RunResult, StudyIndex};
use hil_study::metrics::METRICS;
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// The study folder read back: its index and each run's result (`None`: not there).
#[derive(Debug, Clone)]
pub struct StudyData {
    /// `study.json`.
    pub index: StudyIndex,
    /// Per run (index order), its result.
    pub results: Vec<Option<RunResult>>,
}

/// Mean and sample sd of some values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// How many.
    pub n: usize,
    /// Mean (NaN for none).
    pub mean: f64,
    /// Sample sd, n - 1 (NaN for fewer than two).
    pub sd: f64,
}

impl Moments {
    /// Of `v`.
    pub fn of(v: &[f64]) -> Moments {
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            f64::NAN
        };
        Moments { n, mean, sd }
    }
}

/// The two-sided 95 % Student t quantile with `df` degrees of freedom.
pub fn t975(df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df)
        .map(|t| t.inverse_cdf(0.975))
        .unwrap_or(f64::NAN)
}

/// One condition's statistics of one metric.
#[derive(Debug, Clone)]
pub struct ConditionStat {
    /// The strides (all runs pooled).
    pub strides: Moments,
    /// The per-run means.
    pub runs: Moments,
    /// The 95 % CI of the mean.
    pub ci95: (f64, f64),
    /// `runs` or `strides` (one run only).
    pub basis: &'static str,
}

/// A comparison of two conditions on one metric.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The factor that differs.
    pub factor: String,
    /// Condition a, b (indices).
    pub condition_a: usize,
    /// Condition b.
    pub condition_b: usize,
    /// The other factors' levels, `key=value; ...`.
    pub at: String,
    /// Metric index.
    pub metric: usize,
    /// mean_a - mean_b (of the per-run means for basis runs).
    pub difference: f64,
    /// Its 95 % CI.
    pub ci95: (f64, f64),
    /// Welch-Satterthwaite degrees of freedom.
    pub df: f64,
    /// Welch's t.
    pub t: f64,
    /// Two-sided p.
    pub p_value: f64,
    /// Hedges' g on the strides.
    pub hedges_g: f64,
    /// `runs` or `strides`.
    pub basis: &'static str,
}

/// Reads a study folder.
pub fn load(dir: &Path) -> Result<StudyData, hil_study::StudyError> {
    let index = folder::read_index(dir)?;
    let results = index
        .runs
        .iter()
        .map(|r| folder::read_result(dir, &r.hash))
        .collect();
    Ok(StudyData { index, results })
}

impl StudyData {
    /// The values of metric `m` of each run of condition `c` that has any, over the strides
    /// the statistics use.
    pub fn run_values(&self, c: usize, m: usize) -> Vec<Vec<f64>> {
        let skip = self.index.skip_strides as usize;
        self.index
            .runs
            .iter()
            .zip(&self.results)
            .filter(|(r, _)| r.condition == c)
            .filter_map(|(_, res)| res.as_ref())
            .map(|res| {
                res.strides
                    .iter()
                    .skip(skip)
                    .filter_map(|s| s.as_ref().and_then(|row| row[m]))
                    .collect::<Vec<f64>>()
            })
            .filter(|v| !v.is_empty())
            .collect()
    }

    /// Condition `c`'s statistics of metric `m`.
    pub fn condition_stat(&self, c: usize, m: usize) -> ConditionStat {
        let per_run = self.run_values(c, m);
        let all: Vec<f64> = per_run.iter().flatten().copied().collect();
        let strides = Moments::of(&all);
        let means: Vec<f64> = per_run.iter().map(|v| Moments::of(v).mean).collect();
        let runs = Moments::of(&means);
        // The runs are the observations when there are two or more that vary (the twin's
        // repeats do not: it has no sensor noise).
        let (centre, sd, n, basis) = if runs.n >= 2 && runs.sd > 0.0 {
            (runs.mean, runs.sd, runs.n, "runs")
        } else {
            (strides.mean, strides.sd, strides.n, "strides")
        };
        let half = t975(n as f64 - 1.0) * sd / (n as f64).sqrt();
        ConditionStat {
            strides,
            runs,
            ci95: (centre - half, centre + half),
            basis,
        }
    }

    /// The comparisons: per factor, per pair of conditions differing in it alone, per metric.
    pub fn comparisons(&self) -> Vec<Comparison> {
        let conds = &self.index.conditions;
        let mut out = Vec::new();
        for (f, factor) in self.index.factors.iter().enumerate() {
            for a in 0..conds.len() {
                for b in a + 1..conds.len() {
                    let la = &conds[a].levels;
                    let lb = &conds[b].levels;
                    let only_f = (0..la.len()).all(|k| (k == f) != (la[k].text == lb[k].text));
                    if !only_f {
                        continue;
                    }
                    let at: Vec<String> = la
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| *k != f)
                        .map(|(_, l)| format!("{}={}", l.factor, l.text))
                        .collect();
                    for m in 0..METRICS.len() {
                        out.push(self.compare(factor, a, b, at.join("; "), m));
                    }
                }
            }
        }
        out
    }

    fn compare(&self, factor: &str, a: usize, b: usize, at: String, m: usize) -> Comparison {
        let sa = self.condition_stat(a, m);
        let sb = self.condition_stat(b, m);
        let runs_vary = sa.runs.sd > 0.0 || sb.runs.sd > 0.0;
        let (ma, mb, basis) = if sa.runs.n >= 2 && sb.runs.n >= 2 && runs_vary {
            (sa.runs, sb.runs, "runs")
        } else {
            (sa.strides, sb.strides, "strides")
        };
        let difference = ma.mean - mb.mean;
        let va = ma.sd * ma.sd / ma.n as f64;
        let vb = mb.sd * mb.sd / mb.n as f64;
        let se = (va + vb).sqrt();
        let df =
            (va + vb).powi(2) / (va * va / (ma.n as f64 - 1.0) + vb * vb / (mb.n as f64 - 1.0));
        let t = difference / se;
        let p_value = StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |d| 2.0 * d.sf(t.abs()));
        let half = t975(df) * se;
        let (na, nb) = (sa.strides.n as f64, sb.strides.n as f64);
        let pooled = (((na - 1.0) * sa.strides.sd.powi(2) + (nb - 1.0) * sb.strides.sd.powi(2))
            / (na + nb - 2.0))
            .sqrt();
        let j = 1.0 - 3.0 / (4.0 * (na + nb) - 9.0);
        Comparison {
            factor: factor.to_string(),
            condition_a: a,
            condition_b: b,
            at,
            metric: m,
            difference,
            ci95: (difference - half, difference + half),
            df,
            t,
            p_value,
            hedges_g: j * (sa.strides.mean - sb.strides.mean) / pooled,
            basis,
        }
    }
}

/// A number for the CSVs: Rust's shortest exact form; empty for NaN or infinite.
pub fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// A CSV field, quoted when it must be.
pub fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn factor_header(index: &StudyIndex) -> String {
    index
        .factors
        .iter()
        .map(|f| field(f))
        .collect::<Vec<_>>()
        .join(",")
}

fn levels(index: &StudyIndex, c: usize) -> String {
    index.conditions[c]
        .levels
        .iter()
        .map(|l| field(&l.text))
        .collect::<Vec<_>>()
        .join(",")
}

/// A comma before `s` unless it is empty (a study without factors).
fn then(s: String) -> String {
    if s.is_empty() {
        s
    } else {
        format!("{s},")
    }
}

/// `strides.csv`.
pub fn strides_csv(d: &StudyData) -> String {
    let mut s = format!(
        "condition,{}seed,run,outcome,stride,in_stats",
        then(factor_header(&d.index))
    );
    for m in METRICS {
        let _ = write!(s, ",{}", field(m.column));
    }
    s.push('\n');
    for (r, res) in d.index.runs.iter().zip(&d.results) {
        let Some(res) = res else { continue };
        let cond = then(levels(&d.index, r.condition));
        let outcome = serde_json::to_value(res.outcome)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        for (k, row) in res.strides.iter().enumerate() {
            let _ = write!(
                s,
                "{},{cond}{},{},{outcome},{k},{}",
                field(&d.index.conditions[r.condition].name),
                r.seed,
                r.hash,
                u8::from(k >= d.index.skip_strides as usize)
            );
            for m in 0..METRICS.len() {
                let v = row
                    .as_ref()
                    .and_then(|row| row[m])
                    .map_or(String::new(), num);
                let _ = write!(s, ",{v}");
            }
            s.push('\n');
        }
    }
    s
}

/// `conditions.csv`.
pub fn conditions_csv(d: &StudyData) -> String {
    let mut s = format!(
        "condition,{}metric,n_strides,mean,sd,n_runs,mean_of_runs,sd_of_runs,ci95_low,ci95_high,ci_basis\n",
        then(factor_header(&d.index))
    );
    for c in 0..d.index.conditions.len() {
        for (m, def) in METRICS.iter().enumerate() {
            let st = d.condition_stat(c, m);
            let _ = writeln!(
                s,
                "{},{}{},{},{},{},{},{},{},{},{},{}",
                field(&d.index.conditions[c].name),
                then(levels(&d.index, c)),
                field(def.column),
                st.strides.n,
                num(st.strides.mean),
                num(st.strides.sd),
                st.runs.n,
                num(st.runs.mean),
                num(st.runs.sd),
                num(st.ci95.0),
                num(st.ci95.1),
                if st.strides.n == 0 { "" } else { st.basis },
            );
        }
    }
    s
}

/// `comparisons.csv`.
pub fn comparisons_csv(d: &StudyData, comps: &[Comparison]) -> String {
    let mut s = String::from(
        "factor,level_a,level_b,at,metric,difference,ci95_low,ci95_high,df,t,p_value,hedges_g,basis,differs\n",
    );
    for c in comps {
        let f = d
            .index
            .factors
            .iter()
            .position(|x| *x == c.factor)
            .unwrap_or(0);
        let differs = if c.p_value.is_finite() {
            if c.p_value < 0.05 {
                "yes"
            } else {
                "no"
            }
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            field(&c.factor),
            field(&d.index.conditions[c.condition_a].levels[f].text),
            field(&d.index.conditions[c.condition_b].levels[f].text),
            field(&c.at),
            field(METRICS[c.metric].column),
            num(c.difference),
            num(c.ci95.0),
            num(c.ci95.1),
            num(c.df),
            num(c.t),
            num(c.p_value),
            num(c.hedges_g),
            c.basis,
            differs
        );
    }
    s
}

/// Writes `text` to `path` atomically.
pub fn write_text(path: &Path, text: &[u8]) -> Result<(), ReportError> {
    AtomicFile::create(path)
        .and_then(|mut f| {
            f.writer().write_all(text)?;
            f.commit()
        })
        .map_err(|source| ReportError::Write {
            path: path.to_path_buf(),
            source,
        })
}

/// What `study report` prints: the runs reported, the files, the differences that count.
pub fn summary_text(d: &StudyData, files: usize, out: &Path) -> String {
    let missing = d.results.iter().filter(|r| r.is_none()).count();
    let diffs = differences_text(d, &d.comparisons());
    format!(
        "study {}: {} of {} runs reported{}\nwrote {files} files in {} (index.html)\n\
         differences with p < 0.05 (Welch's t on the per-run means unless marked strides):\n{}",
        d.index.name,
        d.results.len() - missing,
        d.results.len(),
        if missing > 0 {
            " (the others are missing: `study status`)"
        } else {
            ""
        },
        out.display(),
        if diffs.is_empty() { "  none\n" } else { &diffs }
    )
}

/// The conditions side by side: per metric, each condition's mean +- sd over the strides
/// (n strides) and the 95 % CI of its mean.
pub fn conditions_table(d: &StudyData) -> String {
    let mut s = format!("{:<26}", "metric");
    for c in &d.index.conditions {
        let _ = write!(s, " {:>34}", c.name);
    }
    s.push('\n');
    for (m, def) in METRICS.iter().enumerate() {
        let _ = write!(s, "{:<26}", def.column);
        for c in 0..d.index.conditions.len() {
            let st = d.condition_stat(c, m);
            let cell = if st.strides.n == 0 {
                "-".to_string()
            } else {
                format!(
                    "{} +- {} (n={}) [{}, {}]",
                    sig(st.strides.mean),
                    sig(st.strides.sd),
                    st.strides.n,
                    sig(st.ci95.0),
                    sig(st.ci95.1)
                )
            };
            let _ = write!(s, " {cell:>34}");
        }
        s.push('\n');
    }
    s
}

/// The differences that count (p < 0.05 on the per-run means), as lines of text.
pub fn differences_text(d: &StudyData, comps: &[Comparison]) -> String {
    let mut s = String::new();
    for c in comps.iter().filter(|c| c.p_value < 0.05) {
        let f = d
            .index
            .factors
            .iter()
            .position(|x| *x == c.factor)
            .unwrap_or(0);
        let _ = writeln!(
            s,
            "  {}: {} - {}{} = {} (95 % CI {} .. {}; p = {:.2e}, g = {:.2}, {})",
            METRICS[c.metric].column,
            d.index.conditions[c.condition_a].levels[f].text,
            d.index.conditions[c.condition_b].levels[f].text,
            if c.at.is_empty() {
                String::new()
            } else {
                format!(" at {}", c.at)
            },
            sig(c.difference),
            sig(c.ci95.0),
            sig(c.ci95.1),
            c.p_value,
            c.hedges_g,
            c.basis
        );
    }
    s
}

/// Four significant digits.
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 8) as usize;
    format!("{v:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_t_quantiles_match_hand_values() {
        let m = Moments::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m.n, 4);
        assert!((m.mean - 2.5).abs() < 1e-15);
        assert!((m.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!(Moments::of(&[2.0]).sd.is_nan());
        // Student t, two-sided 95 %: tables give 12.7062, 4.3027, 2.2622 (df 1, 2, 9).
        assert!((t975(1.0) - 12.706_204_736).abs() < 1e-6);
        assert!((t975(2.0) - 4.302_652_730).abs() < 1e-6);
        assert!((t975(9.0) - 2.262_157_163).abs() < 1e-6);
    }

    #[test]
    fn csv_fields_and_numbers() {
        assert_eq!(field("c-walk"), "c-walk");
        assert_eq!(field("a,b"), "\"a,b\"");
        assert_eq!(field("say \"x\", y"), "\"say \"\"x\"\", y\"");
        assert_eq!(num(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(num(f64::NAN), "");
        assert_eq!(sig(0.012345), "0.01235");
        assert_eq!(sig(1234.5), "1234");
    }
}
