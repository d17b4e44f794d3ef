//! The paper's figures redrawn from recordings (`hil-cli report --plots DIR`), PNG and SVG,
//! with `plotters`: Figure 7 (CoM trajectory), 8a (trunk angle), 8b (speed), 9a (GRF_y with
//! the body-weight line), 9b (GRF_x), 10 (normalised hip torque). Several recordings share the
//! axes, one colour each.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

use crate::draw::{register_font, PALETTE};
use crate::report::{DrawError, Loaded, ReportError};

struct Figure {
    stem: &'static str,
    title: &'static str,
    x_label: &'static str,
    y_label: &'static str,
    series: Vec<(String, Vec<(f64, f64)>)>,
    hline: Option<(f64, String)>,
}

fn range(
    figs: &[(String, Vec<(f64, f64)>)],
    extra: Option<f64>,
    pick: fn(&(f64, f64)) -> f64,
) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for (_, pts) in figs {
        for p in pts {
            let v = pick(p);
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if let Some(e) = extra {
        lo = lo.min(e);
        hi = hi.max(e);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> Result<(), DrawError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(DrawError::of)?;
    let (x0, x1) = range(&f.series, None, |p| p.0);
    let (y0, y1) = range(&f.series, f.hline.as_ref().map(|h| h.0), |p| p.1);
    let mut chart = ChartBuilder::on(&root)
        .caption(f.title, ("sans-serif", 26))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(DrawError::of)?;
    chart
        .configure_mesh()
        .x_desc(f.x_label)
        .y_desc(f.y_label)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(DrawError::of)?;
    for (i, (label, pts)) in f.series.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        // Break the line at non-finite values (a leg in swing).
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for p in pts {
            if p.0.is_finite() && p.1.is_finite() {
                segments.last_mut().expect("one").push(*p);
            } else if !segments.last().expect("one").is_empty() {
                segments.push(Vec::new());
            }
        }
        let mut first = true;
        for seg in segments.into_iter().filter(|s| !s.is_empty()) {
            let s = chart
                .draw_series(LineSeries::new(seg, c.stroke_width(2)))
                .map_err(DrawError::of)?;
            if first {
                s.label(label.clone()).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
                });
                first = false;
            }
        }
    }
    if let Some((y, label)) = &f.hline {
        chart
            .draw_series(LineSeries::new([(x0, *y), (x1, *y)], BLACK.stroke_width(1)))
            .map_err(DrawError::of)?
            .label(label.clone())
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(DrawError::of)?;
    root.present().map_err(DrawError::of)?;
    Ok(())
}

/// `value` while the right leg is in stance, else NaN (a gap in the line).
fn in_right_stance(s: &vpp_model::Sample, value: f64) -> f64 {
    if s.right.stance {
        value
    } else {
        f64::NAN
    }
}

fn figures(runs: &[Loaded]) -> Vec<Figure> {
    let series = |f: &dyn Fn(&vpp_model::Sample) -> (f64, f64)| -> Vec<(String, Vec<(f64, f64)>)> {
        runs.iter()
            .map(|r| (r.label(), r.samples.iter().map(f).collect()))
            .collect()
    };
    let bw = runs.first().map_or(f64::NAN, |r| r.body_weight_n);
    let same_bw = runs.iter().all(|r| r.body_weight_n == bw);
    let torque_scale = |r: &Loaded| r.body_weight_n * r.model.leg.rest_length_m;
    let hip: Vec<(String, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|r| {
            let k = torque_scale(r);
            (
                r.label(),
                r.samples
                    .iter()
                    .map(|s| (s.time_s, in_right_stance(s, s.right.hip_torque_n_m / k)))
                    .collect(),
            )
        })
        .collect();
    vec![
        Figure {
            stem: "fig7_com_trajectory",
            title: "Fig. 7: CoM trajectory",
            x_label: "CoM x [m]",
            y_label: "CoM y [m]",
            series: series(&|s| (s.com_m[0], s.com_m[1])),
            hline: None,
        },
        Figure {
            stem: "fig8a_trunk_angle",
            title: "Fig. 8a: trunk angle",
            x_label: "time [s]",
            y_label: "trunk pitch phi_VPP [rad] (+ forward)",
            series: series(&|s| (s.time_s, s.pitch_rad)),
            hline: None,
        },
        Figure {
            stem: "fig8b_speed",
            title: "Fig. 8b: forward speed",
            x_label: "time [s]",
            y_label: "CoM speed v_x [m/s]",
            series: series(&|s| (s.time_s, s.com_velocity_mps[0])),
            hline: None,
        },
        Figure {
            stem: "fig9a_grf_y",
            title: "Fig. 9a: vertical GRF, right (prosthetic) leg",
            x_label: "time [s]",
            y_label: "GRF_R,y [N]",
            series: series(&|s| (s.time_s, in_right_stance(s, s.right.grf_n[1]))),
            hline: same_bw.then(|| (bw, format!("body weight {bw:.0} N"))),
        },
        Figure {
            stem: "fig9b_grf_x",
            title: "Fig. 9b: horizontal GRF, right (prosthetic) leg",
            x_label: "time [s]",
            y_label: "GRF_R,x [N]",
            series: series(&|s| (s.time_s, in_right_stance(s, s.right.grf_n[0]))),
            hline: Some((0.0, "0 N".to_string())),
        },
        Figure {
            stem: "fig10_hip_torque",
            title: "Fig. 10: normalised hip torque, right leg (stance)",
            x_label: "time [s]",
            y_label: "tau_h,R / (m g l_0) [-]",
            series: hip,
            hline: Some((0.0, "0".to_string())),
        },
    ]
}

/// Draws the figures of `runs` into `dir` as PNG and SVG; returns the files written.
pub fn write_plots(runs: &[Loaded], dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    register_font();
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for f in figures(runs) {
        let png = dir.join(format!("{}.png", f.stem));
        draw(
            BitMapBackend::new(&png, (1000, 640)).into_drawing_area(),
            &f,
        )
        .map_err(|source| ReportError::Plot {
            path: png.clone(),
            source,
        })?;
        out.push(png);
        let svg = dir.join(format!("{}.svg", f.stem));
        draw(SVGBackend::new(&svg, (1000, 640)).into_drawing_area(), &f).map_err(|source| {
            ReportError::Plot {
                path: svg.clone(),
                source,
            }
        })?;
        out.push(svg);
    }
    Ok(out)
}
