//! The study's figures (plotters, PNG) and its one self-contained HTML page (the tables and
//! the figures embedded).
//!
//! - `cycle_<signal>.png`: GRF_y, GRF_x, hip torque, CoM height, trunk pitch and the interface
//!   force over the prosthetic gait cycle (touch-down to touch-down, 0-100 %), mean +- 1 sd
//!   over every cycle the statistics use (all seeds), one colour per condition; also as
//!   `cycle_<signal>.svg`.
//! - `metric_<metric>.png`: the metric per condition: each run's mean (dots) and the
//!   condition's mean with its 95 % CI (bar).

use crate::draw::{register_font, PALETTE};
use crate::report::{DrawError, ReportError};
use crate::study::{
    comparisons_csv, conditions_csv, sig, strides_csv, write_text, Comparison, Moments, StudyData,
};
use base64::Engine as _;
use hil_study::metrics::{CURVES, CYCLE_POINTS, METRICS};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (900, 560);

/// One condition's band over the gait cycle: cycles counted, mean and sd per point.
pub struct Band {
    /// The condition's name.
    pub name: String,
    /// Cycles averaged.
    pub cycles: usize,
    /// Mean per point.
    pub mean: Vec<f64>,
    /// Sd per point (0 for one cycle).
    pub sd: Vec<f64>,
}

/// The bands of curve `k`, one per condition with at least one cycle.
pub fn bands(d: &StudyData, k: usize) -> Vec<Band> {
    let skip = d.index.skip_strides as usize;
    (0..d.index.conditions.len())
        .filter_map(|c| {
            let cycles: Vec<&Vec<f64>> = d
                .index
                .runs
                .iter()
                .zip(&d.results)
                .filter(|(r, _)| r.condition == c)
                .filter_map(|(_, res)| res.as_ref())
                .flat_map(|res| res.cycles.iter().skip(skip).map(|cyc| &cyc[k]))
                .collect();
            if cycles.is_empty() {
                return None;
            }
            let (mean, sd) = (0..CYCLE_POINTS)
                .map(|p| {
                    let m = Moments::of(&cycles.iter().map(|c| c[p]).collect::<Vec<_>>());
                    (m.mean, if m.sd.is_finite() { m.sd } else { 0.0 })
                })
                .unzip();
            Some(Band {
                name: d.index.conditions[c].name.clone(),
                cycles: cycles.len(),
                mean,
                sd,
            })
        })
        .collect()
}

fn plot_err(path: &Path) -> impl Fn(DrawError) -> ReportError + '_ {
    move |source| ReportError::Plot {
        path: path.to_path_buf(),
        source,
    }
}

fn draw_bands<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    y_label: &str,
    bands: &[Band],
) -> Result<(), DrawError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(DrawError::of)?;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for b in bands {
        for (m, s) in b.mean.iter().zip(&b.sd) {
            lo = lo.min(m - s);
            hi = hi.max(m + s);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-6);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..100.0, (lo - pad)..(hi + pad))
        .map_err(DrawError::of)?;
    chart
        .configure_mesh()
        .x_desc("gait cycle, prosthetic touch-down to touch-down [%]")
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(DrawError::of)?;
    let x = |p: usize| 100.0 * p as f64 / (CYCLE_POINTS - 1) as f64;
    for (i, b) in bands.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        let mut poly: Vec<(f64, f64)> = (0..CYCLE_POINTS)
            .map(|p| (x(p), b.mean[p] + b.sd[p]))
            .collect();
        poly.extend((0..CYCLE_POINTS).rev().map(|p| (x(p), b.mean[p] - b.sd[p])));
        chart
            .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.22).filled())))
            .map_err(DrawError::of)?;
        chart
            .draw_series(LineSeries::new(
                (0..CYCLE_POINTS).map(|p| (x(p), b.mean[p])),
                c.stroke_width(2),
            ))
            .map_err(DrawError::of)?
            .label(format!("{} (mean +- 1 sd, {} cycles)", b.name, b.cycles))
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.6).filled())
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(DrawError::of)?;
    root.present().map_err(DrawError::of)
}

fn draw_metric(path: &Path, d: &StudyData, m: usize) -> Result<(), DrawError> {
    let n = d.index.conditions.len();
    let stats: Vec<_> = (0..n).map(|c| d.condition_stat(c, m)).collect();
    let dots: Vec<Vec<f64>> = (0..n)
        .map(|c| {
            d.run_values(c, m)
                .iter()
                .map(|v| Moments::of(v).mean)
                .collect()
        })
        .collect();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (s, ds) in stats.iter().zip(&dots) {
        for v in ds.iter().chain([s.ci95.0, s.ci95.1, s.strides.mean].iter()) {
            if v.is_finite() {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.1).max(1e-9 + hi.abs() * 1e-6);
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(DrawError::of)?;
    let names: Vec<String> = d.index.conditions.iter().map(|c| c.name.clone()).collect();
    let column = METRICS[m].column;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{column} per condition"), ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), (lo - pad)..(hi + pad))
        .map_err(DrawError::of)?;
    chart
        .configure_mesh()
        .x_labels(n.max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .disable_x_mesh()
        .x_desc("condition")
        .y_desc(column)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(DrawError::of)?;
    for (c, (s, ds)) in stats.iter().zip(&dots).enumerate() {
        let col = PALETTE[c % PALETTE.len()];
        let x = c as f64;
        chart
            .draw_series(ds.iter().enumerate().map(|(k, v)| {
                let dx = 0.12 * (k as f64 - (ds.len() as f64 - 1.0) / 2.0) / ds.len().max(1) as f64;
                Circle::new((x - 0.2 + dx, *v), 4, col.filled())
            }))
            .map_err(DrawError::of)?;
        if s.ci95.0.is_finite() {
            chart
                .draw_series(std::iter::once(ErrorBar::new_vertical(
                    x,
                    s.ci95.0,
                    if s.basis == "runs" {
                        s.runs.mean
                    } else {
                        s.strides.mean
                    },
                    s.ci95.1,
                    col.stroke_width(2),
                    14,
                )))
                .map_err(DrawError::of)?;
        } else if s.strides.mean.is_finite() {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (x, s.strides.mean),
                    6,
                    col.stroke_width(2),
                )))
                .map_err(DrawError::of)?;
        }
    }
    chart
        .draw_series(Vec::<Circle<(f64, f64), i32>>::new())
        .map_err(DrawError::of)?
        .label("a run's mean")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
    chart
        .draw_series(Vec::<PathElement<(f64, f64)>>::new())
        .map_err(DrawError::of)?
        .label("condition mean, 95 % CI")
        .legend(|(x, y)| {
            PathElement::new([(x + 10, y - 7), (x + 10, y + 7)], BLACK.stroke_width(2))
        });
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(DrawError::of)?;
    root.present().map_err(DrawError::of)
}

/// Draws the figures into `dir`; the files, in page order.
pub fn write_figures(d: &StudyData, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    register_font();
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    for (k, c) in CURVES.iter().enumerate() {
        let path = dir.join(format!("cycle_{}.png", c.key));
        let title = c.label.split(" [").next().unwrap_or(c.label);
        let b = bands(d, k);
        draw_bands(
            BitMapBackend::new(&path, SIZE).into_drawing_area(),
            title,
            c.label,
            &b,
        )
        .map_err(plot_err(&path))?;
        files.push(path);
        // The same figure as SVG (its series and legend readable as text).
        let svg = dir.join(format!("cycle_{}.svg", c.key));
        draw_bands(
            SVGBackend::new(&svg, SIZE).into_drawing_area(),
            title,
            c.label,
            &b,
        )
        .map_err(plot_err(&svg))?;
    }
    for (m, def) in METRICS.iter().enumerate() {
        let path = dir.join(format!("metric_{}.png", def.key));
        draw_metric(&path, d, m).map_err(plot_err(&path))?;
        files.push(path);
    }
    Ok(files)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The HTML page: the study, each run's end, the conditions' and the comparisons' tables, the
/// figures (embedded as PNG data).
pub fn html(
    d: &StudyData,
    comps: &[Comparison],
    figures: &[PathBuf],
) -> Result<String, ReportError> {
    let ix = &d.index;
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>study {name}</title>\n<style>\
         body{{font-family:sans-serif;margin:2em;max-width:1200px}}table{{border-collapse:collapse;margin:1em 0}}\
         td,th{{border:1px solid #bbb;padding:2px 6px;font-size:13px;text-align:right}}\
         th{{background:#eee}}td.l{{text-align:left}}tr.yes{{background:#fde8c8}}img{{max-width:100%}}\
         </style></head><body>\n<h1>Study {name}</h1>\n<p>{mode} runs, {strides} strides each, \
         statistics over the strides after the first {skip} of each run; {nc} conditions x {ns} \
         seeds (the sensor noise) = {nr} runs, {nd} with a result.</p>\n",
        name = esc(&ix.name),
        mode = if ix.mode == hil_study::study::Mode::Hil { "HiL" } else { "twin (sim)" },
        strides = ix.strides,
        skip = ix.skip_strides,
        nc = ix.conditions.len(),
        ns = ix.runs.len() / ix.conditions.len().max(1),
        nr = ix.runs.len(),
        nd = d.results.iter().filter(|r| r.is_some()).count(),
    );
    s.push_str("<h2>Runs</h2>\n<table><tr><th>run</th><th>condition</th><th>seed</th><th>outcome</th><th>gait cycles</th><th>end</th></tr>\n");
    for (r, res) in ix.runs.iter().zip(&d.results) {
        let (o, g, e) = match res {
            Some(x) => (
                format!("{:?}", x.outcome),
                x.gait_cycles.to_string(),
                x.end.clone(),
            ),
            None => ("missing".into(), String::new(), String::new()),
        };
        let _ = writeln!(
            s,
            "<tr><td class=l>{}</td><td class=l>{}</td><td>{}</td><td class=l>{o}</td><td>{g}</td><td class=l>{}</td></tr>",
            r.hash,
            esc(&ix.conditions[r.condition].name),
            r.seed,
            esc(&e)
        );
    }
    s.push_str("</table>\n<h2>Conditions</h2>\n<p>mean +- sd over the strides (n strides); 95 % CI of the mean from the per-run means (conditions.csv).</p>\n<table><tr><th>metric</th>");
    for c in &ix.conditions {
        let _ = write!(s, "<th>{}</th>", esc(&c.name));
    }
    s.push_str("</tr>\n");
    for (m, def) in METRICS.iter().enumerate() {
        let _ = write!(s, "<tr><td class=l>{}</td>", esc(def.column));
        for c in 0..ix.conditions.len() {
            let st = d.condition_stat(c, m);
            if st.strides.n == 0 {
                s.push_str("<td>-</td>");
            } else {
                let _ = write!(
                    s,
                    "<td>{} +- {} (n {})<br>CI {} .. {}</td>",
                    sig(st.strides.mean),
                    sig(st.strides.sd),
                    st.strides.n,
                    sig(st.ci95.0),
                    sig(st.ci95.1)
                );
            }
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</table>\n<h2>Comparisons</h2>\n<p>difference of the means (a - b), its 95 % CI and p from Welch's t on the per-run means; Hedges' g on the strides; highlighted: p &lt; 0.05 (comparisons.csv).</p>\n<table><tr><th>factor</th><th>a</th><th>b</th><th>at</th><th>metric</th><th>a - b</th><th>95 % CI</th><th>p</th><th>g</th><th>basis</th></tr>\n");
    for c in comps {
        let f = ix.factors.iter().position(|x| *x == c.factor).unwrap_or(0);
        let _ = writeln!(
            s,
            "<tr class={}><td class=l>{}</td><td class=l>{}</td><td class=l>{}</td><td class=l>{}</td><td class=l>{}</td><td>{}</td><td>{} .. {}</td><td>{}</td><td>{}</td><td class=l>{}</td></tr>",
            if c.p_value < 0.05 { "yes" } else { "no" },
            esc(&c.factor),
            esc(&ix.conditions[c.condition_a].levels[f].text),
            esc(&ix.conditions[c.condition_b].levels[f].text),
            esc(&c.at),
            esc(METRICS[c.metric].column),
            sig(c.difference),
            sig(c.ci95.0),
            sig(c.ci95.1),
            if c.p_value.is_finite() { format!("{:.2e}", c.p_value) } else { "-".into() },
            sig(c.hedges_g),
            c.basis
        );
    }
    s.push_str("</table>\n<h2>Figures</h2>\n");
    for f in figures {
        let bytes = std::fs::read(f).map_err(|source| ReportError::Write {
            path: f.clone(),
            source,
        })?;
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "<figure><img alt=\"{name}\" src=\"data:image/png;base64,{}\"><figcaption>{name}</figcaption></figure>",
            base64::engine::general_purpose::STANDARD.encode(bytes)
        );
    }
    s.push_str("</body></html>\n");
    Ok(s)
}

/// Writes the report of the study in `dir` into `out` (CSVs, figures, `index.html`); the
/// files written.
pub fn write_report(d: &StudyData, out: &Path) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(out).map_err(|source| ReportError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    let comps = d.comparisons();
    let mut files = Vec::new();
    for (name, text) in [
        ("strides.csv", strides_csv(d)),
        ("conditions.csv", conditions_csv(d)),
        ("comparisons.csv", comparisons_csv(d, &comps)),
    ] {
        let p = out.join(name);
        write_text(&p, text.as_bytes())?;
        files.push(p);
    }
    let figures = write_figures(d, &out.join("figures"))?;
    files.extend(figures.iter().cloned());
    let page = out.join("index.html");
    write_text(&page, html(d, &comps, &figures)?.as_bytes())?;
    files.push(page);
    Ok(files)
}
