//! The trace at every model step as CSV: one column per quantity, the unit in each header.
//!
//! Numbers are written in Rust's shortest round-trip form (`{:?}`: exponent notation for very
//! large or small magnitudes), so a trace read back gives the same `f64` bits; golden traces in
//! `tests/golden/` are such files.

use std::io::Write;
use transfer::HilTick;
use vpp_model::{EventKind, GaitEvent, Leg, LegSample, Sample};

/// Column names, units in brackets; the last column, `events`, is text.
pub const COLUMNS: &[&str] = &[
    "tick",
    "t [s]",
    "com_x [m]",
    "com_y [m]",
    "com_vx [m/s]",
    "com_vy [m/s]",
    "pitch [rad]",
    "pitch_rate [rad/s]",
    "hip_x [m]",
    "hip_y [m]",
    "vpp_x [m]",
    "vpp_y [m]",
    "left_stance [0/1]",
    "left_fp_x [m]",
    "left_cop_x [m]",
    "left_length [m]",
    "left_angle [rad]",
    "left_gamma [rad]",
    "left_axial_force [N]",
    "left_grf_x [N]",
    "left_grf_y [N]",
    "left_hip_torque [N m]",
    "right_stance [0/1]",
    "right_fp_x [m]",
    "right_cop_x [m]",
    "right_length [m]",
    "right_angle [rad]",
    "right_gamma [rad]",
    "right_axial_force [N]",
    "right_grf_x [N]",
    "right_grf_y [N]",
    "right_hip_torque [N m]",
    "upper_length [m]",
    "upper_rate [m/s]",
    "f_int_par [N]",
    "f_int_perp [N]",
    "m_int [N m]",
    "contact [0/1]",
    "ifp_x [m]",
    "ifp_y [m]",
    "ifp_vx [m/s]",
    "ifp_vy [m/s]",
    "e_kinetic [J]",
    "e_potential [J]",
    "e_spring [J]",
    "e_damper_dissipated [J]",
    "e_mechanical [J]",
    "events",
];

fn leg(out: &mut Vec<f64>, l: &LegSample) {
    out.extend_from_slice(&[
        l.stance as u8 as f64,
        l.foot_point_x_m,
        l.cop_x_m,
        l.length_m,
        l.angle_rad(),
        l.gamma_rad(),
        l.axial_force_n,
        l.grf_n[0],
        l.grf_n[1],
        l.hip_torque_n_m,
    ]);
}

/// The numeric columns of one sample (all but `events`).
pub fn numeric_row(s: &Sample) -> Vec<f64> {
    let mut v = Vec::with_capacity(COLUMNS.len());
    v.extend_from_slice(&[
        s.tick as f64,
        s.time_s,
        s.com_m[0],
        s.com_m[1],
        s.com_velocity_mps[0],
        s.com_velocity_mps[1],
        s.pitch_rad,
        s.pitch_rate_radps,
        s.hip_m[0],
        s.hip_m[1],
        s.vpp_m[0],
        s.vpp_m[1],
    ]);
    leg(&mut v, &s.left);
    leg(&mut v, &s.right);
    let c = &s.command;
    v.extend_from_slice(&[
        s.upper_length_m,
        s.upper_rate_mps,
        s.interface.force_parallel_n,
        s.interface.force_perpendicular_n,
        s.interface.moment_n_m,
        s.interface.contact as u8 as f64,
        c.position_m[0],
        c.position_m[1],
        c.velocity_mps[0],
        c.velocity_mps[1],
        s.energy.kinetic_j,
        s.energy.potential_j,
        s.energy.spring_j,
        s.energy.damper_dissipated_j,
        s.energy.mechanical_j(),
    ]);
    v
}

/// Text of the events column, e.g. `right_touch_down;left_take_off`.
pub fn events_text(events: &[Option<GaitEvent>; 4]) -> String {
    let mut s = String::new();
    for e in events.iter().flatten() {
        if !s.is_empty() {
            s.push(';');
        }
        s.push_str(match e.leg {
            Leg::Left => "left_",
            Leg::Right => "right_",
        });
        s.push_str(match e.kind {
            EventKind::TouchDown => "touch_down",
            EventKind::TakeOff => "take_off",
        });
    }
    s
}

/// Writes the header line.
pub fn write_header(w: &mut impl Write) -> std::io::Result<()> {
    writeln!(w, "{}", COLUMNS.join(","))
}

/// The columns a HiL trace adds before `events`: the foot pose (bench frame) the model
/// commands, after delay compensation and after the limiter; the raw and the adapted sensor
/// wrench; the measured leg lengths; the limiter's status on control ticks.
pub const HIL_COLUMNS: &[&str] = &[
    "foot_cmd_x [m]",
    "foot_cmd_z [m]",
    "foot_cmd_pitch [rad]",
    "foot_desired_x [m]",
    "foot_desired_z [m]",
    "foot_desired_pitch [rad]",
    "foot_limited_x [m]",
    "foot_limited_z [m]",
    "foot_limited_pitch [rad]",
    "foot_actual_x [m]",
    "foot_actual_z [m]",
    "foot_actual_pitch [rad]",
    "force_correction [N]",
    "raw_fx [N]",
    "raw_fy [N]",
    "raw_fz [N]",
    "raw_tx [N m]",
    "raw_ty [N m]",
    "raw_tz [N m]",
    "adapted_fx [N]",
    "adapted_fy [N]",
    "adapted_fz [N]",
    "adapted_tx [N m]",
    "adapted_ty [N m]",
    "adapted_tz [N m]",
    "leg0 [m]",
    "leg1 [m]",
    "leg2 [m]",
    "leg3 [m]",
    "leg4 [m]",
    "leg5 [m]",
    "limiter [0 none/1 unchanged/2 limited/3 held]",
];

/// The columns of a HiL trace: the model's, then [`HIL_COLUMNS`], then `events`.
pub fn hil_columns() -> Vec<&'static str> {
    let n = COLUMNS.len() - 1;
    COLUMNS[..n]
        .iter()
        .chain(HIL_COLUMNS)
        .chain(&COLUMNS[n..])
        .copied()
        .collect()
}

/// Writes the HiL header line.
pub fn write_hil_header(w: &mut impl Write) -> std::io::Result<()> {
    writeln!(w, "{}", hil_columns().join(","))
}

/// Writes one HiL tick as a line.
pub fn write_hil_row(w: &mut impl Write, t: &HilTick) -> std::io::Result<()> {
    for x in numeric_row(t.sample) {
        write!(w, "{x:?},")?;
    }
    let status = t.control.map_or(0.0, |c| match c.limited.status {
        stewart::LimiterStatus::Unchanged => 1.0,
        stewart::LimiterStatus::Limited { .. } => 2.0,
        stewart::LimiterStatus::Held(_) => 3.0,
    });
    let hil = t
        .foot_command
        .to_array()
        .into_iter()
        .chain(t.foot_desired.to_array())
        .chain(t.foot_limited.to_array())
        .chain(t.foot_actual.to_array())
        .chain([t.force_correction_n])
        .chain(t.frame.wrench.to_array())
        .chain(t.adapted.wrench.to_array())
        .chain(t.frame.leg_length_m)
        .chain([status]);
    for x in hil {
        write!(w, "{x:?},")?;
    }
    writeln!(w, "{}", events_text(t.events))
}

/// Writes one sample as a line.
pub fn write_row(
    w: &mut impl Write,
    s: &Sample,
    events: &[Option<GaitEvent>; 4],
) -> std::io::Result<()> {
    for x in numeric_row(s) {
        write!(w, "{x:?},")?;
    }
    writeln!(w, "{}", events_text(events))
}

/// A trace read back from CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Header names.
    pub columns: Vec<String>,
    /// Numeric values, one row per sample.
    pub rows: Vec<Vec<f64>>,
    /// The events column.
    pub events: Vec<String>,
}

/// Why a trace could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// The header is not this program's.
    #[error("trace header does not match this version's columns (line 1)")]
    Header,
    /// A line is malformed.
    #[error("trace line {line}: {what}")]
    Line {
        /// 1-based line.
        line: usize,
        /// What is wrong.
        what: String,
    },
}

/// Parses a CSV trace written by [`write_header`] and [`write_row`].
pub fn parse(text: &str) -> Result<Trace, TraceError> {
    parse_with(text, COLUMNS)
}

/// Parses a CSV trace with the given columns (the last one the events text), e.g.
/// [`hil_columns`].
pub fn parse_with(text: &str, columns: &[&str]) -> Result<Trace, TraceError> {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or(TraceError::Header)?
        .split(',')
        .map(str::to_string)
        .collect();
    if header != columns {
        return Err(TraceError::Header);
    }
    let mut rows = Vec::new();
    let mut events = Vec::new();
    for (i, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != columns.len() {
            return Err(TraceError::Line {
                line: i + 2,
                what: format!("{} fields, expected {}", fields.len(), columns.len()),
            });
        }
        let mut row = Vec::with_capacity(fields.len() - 1);
        for (c, f) in fields[..fields.len() - 1].iter().enumerate() {
            row.push(f.parse::<f64>().map_err(|_| TraceError::Line {
                line: i + 2,
                what: format!("column `{}`: `{f}` is not a number", columns[c]),
            })?);
        }
        rows.push(row);
        events.push(fields[fields.len() - 1].to_string());
    }
    Ok(Trace {
        columns: header,
        rows,
        events,
    })
}

/// The first difference between two traces beyond `abs_tol + rel_tol * |expected|`, as text;
/// NaN equals NaN (swing-phase columns). `None` when they agree at every sample.
pub fn first_difference(
    actual: &Trace,
    expected: &Trace,
    abs_tol: f64,
    rel_tol: f64,
) -> Option<String> {
    if actual.rows.len() != expected.rows.len() {
        return Some(format!(
            "{} samples, expected {}",
            actual.rows.len(),
            expected.rows.len()
        ));
    }
    for (r, (a, e)) in actual.rows.iter().zip(&expected.rows).enumerate() {
        for (c, (x, y)) in a.iter().zip(e).enumerate() {
            let same = (x.is_nan() && y.is_nan()) || (x - y).abs() <= abs_tol + rel_tol * y.abs();
            if !same {
                return Some(format!(
                    "sample {r} (tick {}), column `{}`: {x} vs expected {y}",
                    e[0], expected.columns[c]
                ));
            }
        }
        if actual.events[r] != expected.events[r] {
            return Some(format!(
                "sample {r}: events `{}` vs expected `{}`",
                actual.events[r], expected.events[r]
            ));
        }
    }
    None
}
