//! The fixed-point search on the left-midstance return map.
//!
//! The map is only piecewise continuous: gait events fall on 0.2 ms ticks, so a state change
//! that moves an event by one tick makes the next section state jump (by up to ~1e-3 m/s in
//! vertical speed for the default twin). The search therefore runs in two stages:
//!
//! 1. **Averaged map.** Levenberg-Marquardt on `P(z; p) - z`, the section state interpolated to
//!    `x = x_FP,L`, with a Jacobian fitted by least squares to the map at `2 m` points spread
//!    over `+-h` in each unknown (`h` = 2e-3 in Froude units: ~10 times the width of the
//!    map's tick-sized pieces, so the fitted slope is that of the map averaged over the tick
//!    sawtooth, not of one piece). It converges to the level of the jumps.
//! 2. **Tick-locked refinement.** With the stride's tick count `N` held, Newton (minimum-norm,
//!    within the bounds) on the state after exactly `N` ticks: `z_N - z = 0` and
//!    `x_N - x_FP,L = eps` (the next midstance falls on tick `N`, just past the foot point).
//!    Inside one piece this map is smooth, so Newton converges quadratically; a step that
//!    does not lower the residual is cut to a quarter, up to six times. When the piece's own
//!    solution lies outside it (the step keeps meeting a tick boundary), the refinement is
//!    restarted from points around the averaged solution, along its solution set
//!    (deterministic seeds), until one converges. Its solution is an exact periodic orbit of
//!    the discrete model; for the amputee the residual leg's state is then carried around the
//!    orbit (`model.initial.upper_length_m`, `upper_rate_mps`) and the orbit refined again, so
//!    a multi-stride run repeats it stride after stride. Six equations need six unknowns: with
//!    the forward speed held (the default) at least two parameters; with fewer the result is
//!    the averaged map's fixed point, flagged as not tick-exact.
//!
//! The eigenvalues are those of the averaged map's Jacobian in the section state (parameters
//! held), the stride-to-stride stability of the gait.
//!
//! [`find_on`] solves on any [`ReturnMap`]. On a map taken later in a run (its strides report
//! where they began, [`MapStride::from`]: e.g. the HiL between its first and second left
//! midstance, past the bench's start) the unknowns are the config's start state and
//! parameters, the residual is the stride's end minus its beginning (the start is the lead-in
//! to the cycle), the map's Jacobian is `J_end J_begin^-1` (both fitted on the same points),
//! stage 2 does not apply (the averaged stage's residual is the result), and after the
//! stabiliser's gain is chosen stage 1 runs again with it on, since its law moves the lead-in
//! (not the cycle: its references are the cycle's own speeds).

use nalgebra::{Complex, DMatrix, DVector};

use super::map::{max_ticks, MapStride, ReturnMap, TwinMap};
use super::parameters::{self};
use super::problem::{bounded_step, lcg, max_abs, moved_parameters};
use super::problem::{Checked, Problem, Unknowns};
use super::settings::{FindError, FinderSettings, FixedPoint, FreeParameter, Progress, Stabilised};
use super::stride::{section_scale, start_of, state_at_tick, SectionState, StrideError};
use crate::model::ModelKind;
use crate::params::{ModelConfig, StabiliserConfig};

/// Eigenvalues of the averaged map's Jacobian in the section state (parameters of `config`
/// held) at `z`, sorted by decreasing modulus, and the spectral radius.
pub fn stability(
    config: &ModelConfig,
    kind: ModelKind,
    z: &SectionState,
    settings: &FinderSettings,
) -> Result<(Vec<Complex<f64>>, f64, usize), StrideError> {
    stability_on(&mut TwinMap::new(kind, config), config, kind, z, settings)
}

/// [`stability`] on the return map `map`, started from `z`: on a map taken later in a run,
/// the eigenvalues of `J_end J_begin^-1`, the Jacobians of the stride's end and beginning in
/// the start state (the cycle's own map, the lead-in factored out).
pub fn stability_on(
    map: &mut dyn ReturnMap,
    config: &ModelConfig,
    kind: ModelKind,
    z: &SectionState,
    settings: &FinderSettings,
) -> Result<(Vec<Complex<f64>>, f64, usize), StrideError> {
    let mut p = Problem {
        map,
        base: config.clone(),
        kind,
        free: &[],
        scale: section_scale(config),
        state_bounds: [(f64::NEG_INFINITY, f64::INFINITY); 5],
        held: [None; 5],
        max_ticks: max_ticks(config),
        strides: 0,
    };
    let u: Vec<f64> = (0..5).map(|i| z[i] / p.scale[i]).collect();
    let s0 = p.eval(&u)?;
    let cols: Vec<usize> = (0..5).collect();
    let (h, m) = (settings.slope_step, settings.slope_points);
    let jac = if s0.from.is_none() {
        let r0 = p.residual(&u, &s0);
        let (jac, _) = p.slope_jacobian(&u, &r0, &cols, h, m);
        jac + DMatrix::identity(5, 5)
    } else {
        let y0 = section_ends(&p, &u, &s0);
        let (jac, _) = p.slope_fit(&u, &y0, &cols, h, m, section_ends);
        let begin = jac.rows(0, 5).into_owned();
        let end = jac.rows(5, 5).into_owned();
        let inverse = begin
            .pseudo_inverse(1e-12)
            .map_err(|why| StrideError::Ended {
                why: format!("the map's Jacobian cannot be formed: {why}"),
            })?;
        end * inverse
    };
    let mut ev: Vec<Complex<f64>> = jac.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    let rho = ev.first().map_or(0.0, |e| e.norm());
    Ok((ev, rho, p.strides))
}

/// The section states where the stride `s` began and ended, scaled: `[begin; end]`.
fn section_ends(p: &Problem, _: &[f64], s: &MapStride) -> DVector<f64> {
    let from = s.from.map_or([f64::NAN; 5], |f| f.section);
    DVector::from_fn(10, |i, _| {
        if i < 5 {
            from[i] / p.scale[i]
        } else {
            s.stride.section[i - 5] / p.scale[i - 5]
        }
    })
}

/// Finds a fixed point of the left-midstance return map of `config`'s model, free in the
/// section state and in `free` (a section coordinate named there, `model.initial.*`, is held
/// within its bounds; the stabiliser's gain is chosen afterwards for the smallest spectral
/// radius).
pub fn find(
    config: &ModelConfig,
    kind: ModelKind,
    free: &[FreeParameter],
    settings: &FinderSettings,
    progress: impl FnMut(&Progress),
) -> Result<FixedPoint, FindError> {
    find_on(
        &mut TwinMap::new(kind, config),
        config,
        kind,
        free,
        settings,
        progress,
    )
}

/// [`find`] on the return map `map` (the model `kind`'s; see the module's notes for a map
/// taken later in a run).
pub fn find_on(
    map: &mut dyn ReturnMap,
    config: &ModelConfig,
    kind: ModelKind,
    free: &[FreeParameter],
    settings: &FinderSettings,
    mut progress: impl FnMut(&Progress),
) -> Result<FixedPoint, FindError> {
    let unknowns = Unknowns::new(config, free)?;
    let mut p = Problem {
        map,
        scale: unknowns.scale,
        state_bounds: unknowns.state_bounds,
        held: unknowns.held,
        max_ticks: max_ticks(&unknowns.base),
        base: unknowns.base,
        kind,
        free: &unknowns.params,
        strides: 0,
    };
    let u = p.start_point(config);
    let cols = p.columns();
    let (mut u, jac, mut it1) = p.averaged_stage(u, &cols, settings, &mut progress)?;
    let own_map = p.map.tick_locked();
    let (locked, it2) = if own_map {
        p.tick_locked_stage(&u, &jac, &cols, settings, &mut progress)
    } else {
        (None, 0)
    };
    let mut tick_exact = false;
    let mut locked_ticks = 0;
    if let Some((v, ticks)) = locked {
        u = v;
        tick_exact = true;
        locked_ticks = ticks;
    }
    if tick_exact && kind == ModelKind::Amputee {
        tick_exact = p.carry_upper_leg(&mut u, locked_ticks, settings, &mut progress)?;
    }

    let mut checked = p.check(&u, tick_exact, locked_ticks, settings)?;
    let found = checked.config.clone();
    let z = checked.state;
    // The cycle's section state: the start itself on the model's own map.
    let cycle = checked.from.map_or(z, |f| f.section);
    let right_mid = checked.stride.right_midstance_speed_mps.unwrap_or(f64::NAN);
    let (eigenvalues, spectral_radius, n) =
        stability_on(&mut *p.map, &found, kind, &z, settings).map_err(FindError::StartFails)?;
    p.strides += n;

    let (stabilised, n) = stabilise(
        &mut *p.map,
        &found,
        kind,
        (&z, &cycle),
        unknowns.gain_range,
        right_mid,
        settings,
        &mut progress,
    )?;
    p.strides += n;
    let mut result_config = found.clone();
    if let Some(st) = &stabilised {
        result_config.stabiliser = stabiliser_config(st, settings);
        if !own_map {
            // The law moves the lead-in stride (its first angle of attack is set from the
            // start's speed): the start solved again with the stabiliser on.
            // If that search stalls, the start stays where it was (the residual checked
            // with the stabiliser on says how far its lead-in lands from the cycle).
            p.base.stabiliser = result_config.stabiliser;
            if let Ok((v, _, it)) = p.averaged_stage(u.clone(), &cols, settings, &mut progress) {
                it1 += it;
                u = v;
            }
            checked = p.check(&u, false, 0, settings)?;
            result_config = checked.config.clone();
        }
    }
    let s = checked.stride;
    let z = checked.state;
    let cycle = checked.from.map_or(z, |f| f.section);
    Ok(FixedPoint {
        kind,
        config: result_config,
        state: cycle,
        start: z,
        parameters: moved_parameters(config, &checked.config, &unknowns.params, free),
        residual: checked.residual,
        upper_leg_residual: checked.upper_leg_residual,
        residual_scaled: checked.residual_scaled,
        ticks: s.ticks,
        tick_exact: checked.tick_exact,
        right_midstance_speed_mps: right_mid,
        eigenvalues,
        spectral_radius,
        stabilised,
        strides: p.strides,
        iterations: (it1, it2),
    })
}

/// The stabiliser of the gait at `z` (config `found`) if its gain is free (in `gain_range`):
/// the gain with the smallest spectral radius, the references at the gait's own midstance
/// speeds (`right_mid_mps` at right midstance); with the strides it simulated.
#[allow(clippy::too_many_arguments)]
fn stabilise(
    map: &mut dyn ReturnMap,
    found: &ModelConfig,
    kind: ModelKind,
    (z, cycle): (&SectionState, &SectionState),
    gain_range: Option<(f64, f64)>,
    right_mid_mps: f64,
    settings: &FinderSettings,
    progress: &mut impl FnMut(&Progress),
) -> Result<(Option<Stabilised>, usize), FindError> {
    let Some((lo, hi)) = gain_range else {
        return Ok((None, 0));
    };
    // On the model's own map the cycle is the start (at tick 0 the model takes the start
    // speed as the left-midstance speed).
    let reference_mps = [cycle[1], right_mid_mps];
    let (st, n) = choose_gain(
        map,
        found,
        kind,
        z,
        (lo, hi),
        reference_mps,
        settings,
        progress,
    )
    .map_err(FindError::StartFails)?;
    Ok((Some(st), n))
}

impl Problem<'_> {
    /// The search's start: `config`'s section state (Froude units) and parameter values
    /// (fractions of their ranges), clamped into the bounds.
    fn start_point(&self, config: &ModelConfig) -> Vec<f64> {
        let z0 = start_of(config);
        let mut u: Vec<f64> = (0..5)
            .map(|i| (z0[i] / self.scale[i]).clamp(self.state_bounds[i].0, self.state_bounds[i].1))
            .collect();
        for (key, lo, hi) in self.free {
            let v = parameters::get(config, key).expect("a known key");
            u.push(((v - lo) / (hi - lo)).clamp(0.0, 1.0));
        }
        u
    }

    /// Stage 1: Levenberg-Marquardt on the averaged map from `u` in the unknowns `cols`, steps
    /// from the residual averaged over the slope fit's points. Returns the point, the last
    /// fitted Jacobian and the iterations; an error if the residual stays above the handover
    /// level.
    fn averaged_stage(
        &mut self,
        mut u: Vec<f64>,
        cols: &[usize],
        settings: &FinderSettings,
        progress: &mut impl FnMut(&Progress),
    ) -> Result<(Vec<f64>, DMatrix<f64>, usize), FindError> {
        let (mut r, _) = self.averaged(&u).map_err(FindError::StartFails)?;
        let mut mu = 1e-6;
        let mut it1 = 0;
        let (mut jac, mut r_mean) =
            self.slope_jacobian(&u, &r, cols, settings.slope_step, settings.slope_points);
        while it1 < settings.max_iterations && max_abs(&r) > settings.handover_residual * 0.01 {
            it1 += 1;
            let next = bounded_step(self, &jac, &r_mean, &u, cols, mu);
            match self.averaged(&next) {
                Ok((rn, _)) if rn.norm() < r.norm() => {
                    u = next;
                    r = rn;
                    mu = (mu * 0.1).max(1e-9);
                    (jac, r_mean) = self.slope_jacobian(
                        &u,
                        &r,
                        cols,
                        settings.slope_step,
                        settings.slope_points,
                    );
                }
                _ => {
                    mu *= 10.0;
                    if mu > 1e4 {
                        break;
                    }
                }
            }
            progress(&Progress::Averaged {
                iteration: it1,
                residual: max_abs(&r),
                strides: self.strides,
            });
        }
        let coarse = max_abs(&r).min(max_abs(&r_mean));
        if coarse > settings.handover_residual {
            return Err(FindError::NoFixedPoint {
                residual: coarse,
                tolerance: settings.handover_residual,
                why: format!(
                    "{it1} Levenberg-Marquardt iterations on the averaged map{}",
                    bound_note(self, &u)
                ),
            });
        }
        Ok((u, jac, it1))
    }

    /// Stage 2: Newton on the tick-locked map, restarted from points around the averaged
    /// solution `u` (along the averaged map's solution set, from its Jacobian `jac`, where it
    /// has one) until one converges inside its piece. Returns the converged point and its
    /// stride's tick count (`None`: none converged) and the attempts made.
    fn tick_locked_stage(
        &mut self,
        u: &[f64],
        jac: &DMatrix<f64>,
        cols: &[usize],
        settings: &FinderSettings,
        progress: &mut impl FnMut(&Progress),
    ) -> (Option<(Vec<f64>, u64)>, usize) {
        let mut it2 = 0;
        let mut best: Option<(Vec<f64>, f64, u64)> = None;
        // Six equations: a solution needs six unknowns (or a family of gaits).
        let attempts = if cols.len() >= 6 {
            settings.refine_attempts
        } else {
            1
        };
        let svd = jac.clone().svd(false, true);
        let row_space = svd.v_t.expect("v_t requested");
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        for attempt in 0..attempts {
            let start = if attempt == 0 {
                u.to_vec()
            } else {
                self.restart_point(u, cols, &row_space, attempt, &mut seed, settings)
            };
            it2 += 1;
            if let Some((v, res, ticks)) = self.refine(start, settings, progress) {
                if best.as_ref().is_none_or(|b| res < b.1) {
                    best = Some((v, res, ticks));
                }
            }
            if best.as_ref().is_some_and(|b| b.1 < settings.tolerance) {
                break;
            }
        }
        let converged = best
            .filter(|(_, res, _)| *res < settings.tolerance)
            .map(|(v, _, ticks)| (v, ticks));
        (converged, it2)
    }

    /// Restart `attempt` of stage 2: a deterministic pseudo-random point around `u` in the
    /// unknowns `cols` (with more than five, along the solution set: the Jacobian's row space
    /// `row_space` removed), at a radius that doubles from attempt to attempt over a cycle of
    /// six, clamped into the bounds.
    fn restart_point(
        &self,
        u: &[f64],
        cols: &[usize],
        row_space: &DMatrix<f64>,
        attempt: usize,
        seed: &mut u64,
        settings: &FinderSettings,
    ) -> Vec<f64> {
        let mut w = DVector::from_fn(cols.len(), |_, _| lcg(seed));
        if cols.len() > 5 {
            // Along the solution set: remove the row space of the Jacobian.
            let along = &row_space.transpose() * (row_space * &w);
            w -= along;
        }
        let radius = settings.slope_step * 0.05 * f64::from(1 << (attempt % 6));
        let w = w.normalize() * radius;
        let mut v = u.to_vec();
        for (c, &j) in cols.iter().enumerate() {
            let (lo, hi) = self.bounds(j);
            v[j] = (v[j] + w[c]).clamp(lo, hi);
        }
        v
    }

    /// The amputee's residual leg is part of the orbit too: starts it where the orbit from
    /// `u` ends (after `locked_ticks`) and refines `u` again, three times. Returns whether
    /// every refinement converged on the same tick count (the orbit is still tick-exact).
    fn carry_upper_leg(
        &mut self,
        u: &mut Vec<f64>,
        locked_ticks: u64,
        settings: &FinderSettings,
        progress: &mut impl FnMut(&Progress),
    ) -> Result<bool, FindError> {
        // The leg's state decays by ~1e-6 over a swing, so this converges at once.
        for _ in 0..3 {
            let c = self.config(u).map_err(FindError::StartFails)?;
            let end = state_at_tick(&c, self.kind, locked_ticks).map_err(FindError::StartFails)?;
            self.base.initial.upper_length_m = Some(end.upper_leg.0);
            self.base.initial.upper_rate_mps = Some(end.upper_leg.1);
            match self.refine(u.clone(), settings, progress) {
                Some((v, res, ticks)) if res < settings.tolerance && ticks == locked_ticks => {
                    *u = v
                }
                _ => return Ok(false),
            }
        }
        Ok(true)
    }

    /// The found point `u` checked by an ordinary stride from its config: the residual of the
    /// tick-locked map if the point is `tick_exact` and the stride ends on `locked_ticks`,
    /// else that of the averaged map (and the point is not tick-exact); for the amputee the
    /// residual leg's state after the stride against its start.
    fn check(
        &mut self,
        u: &[f64],
        tick_exact: bool,
        locked_ticks: u64,
        settings: &FinderSettings,
    ) -> Result<Checked, FindError> {
        let eps = settings.end_offset_m;
        let found = self.config(u).map_err(FindError::StartFails)?;
        let z = self.state(u);
        // Not counted in `strides` (the check's stride as before).
        let ms = self
            .map
            .strides(std::slice::from_ref(&found))
            .pop()
            .expect("one stride per config")
            .map_err(FindError::StartFails)?;
        let s = ms.stride;
        let from = ms.from;
        let begin = from.map_or(z, |f| f.section);
        let l0 = found.leg.rest_length_m;
        let tick_exact = tick_exact && s.ticks == locked_ticks;
        let (residual, residual_scaled) = if tick_exact {
            let res: [f64; 6] = core::array::from_fn(|i| {
                if i < 5 {
                    s.tick_state[i] - z[i]
                } else {
                    s.tick_offset_m - eps
                }
            });
            let scaled = (0..6)
                .map(|i| (res[i] / if i < 5 { self.scale[i] } else { l0 }).abs())
                .fold(0.0, f64::max);
            (res, scaled)
        } else {
            let res: [f64; 6] =
                core::array::from_fn(|i| if i < 5 { s.section[i] - begin[i] } else { 0.0 });
            let scaled = (0..5)
                .map(|i| (res[i] / self.scale[i]).abs())
                .fold(0.0, f64::max);
            (res, scaled)
        };
        let amputee = self.kind == ModelKind::Amputee;
        let upper_leg_residual = match (found.initial.upper_length_m, found.initial.upper_rate_mps)
        {
            _ if amputee && from.is_some() => {
                let b = from.map_or((f64::NAN, f64::NAN), |f| f.upper_leg);
                [s.upper_leg.0 - b.0, s.upper_leg.1 - b.1]
            }
            (Some(l), Some(v)) if amputee => [s.upper_leg.0 - l, s.upper_leg.1 - v],
            _ if amputee => [
                s.upper_leg.0 - found.amputated_leg.upper_rest_length_m,
                s.upper_leg.1,
            ],
            _ => [0.0; 2],
        };
        let residual_scaled = residual_scaled
            .max((upper_leg_residual[0] / l0).abs())
            .max((upper_leg_residual[1] / self.scale[1]).abs());
        Ok(Checked {
            config: found,
            state: z,
            from,
            stride: s,
            residual,
            upper_leg_residual,
            residual_scaled,
            tick_exact,
        })
    }
}

/// Which free parameters sit at a bound, for the "no fixed point" message.
fn bound_note(p: &Problem, u: &[f64]) -> String {
    let at: Vec<String> = p
        .free
        .iter()
        .enumerate()
        .filter(|(k, _)| u[5 + k] <= 1e-9 || u[5 + k] >= 1.0 - 1e-9)
        .map(|(k, (key, lo, hi))| {
            format!(
                "{key} at its bound {}",
                if u[5 + k] <= 0.5 { lo } else { hi }
            )
        })
        .collect();
    if at.is_empty() {
        String::new()
    } else {
        format!(" ({})", at.join(", "))
    }
}

/// The stabiliser config of a chosen gain.
fn stabiliser_config(st: &Stabilised, settings: &FinderSettings) -> StabiliserConfig {
    StabiliserConfig::FootPlacement {
        speed_gain_deg_per_mps: st.gain_deg_per_mps,
        left_midstance_speed_mps: st.reference_mps[0],
        right_midstance_speed_mps: st.reference_mps[1],
        max_angle_change_deg: settings.max_angle_change_deg,
    }
}

/// The gain in `[lo, hi]` with the smallest spectral radius: a scan of
/// `settings.gain_points + 1` gains (21), then a golden-section search around the best
/// (`settings.gain_refinements` steps at most, 12).
#[allow(clippy::too_many_arguments)]
fn choose_gain(
    map: &mut dyn ReturnMap,
    config: &ModelConfig,
    kind: ModelKind,
    z: &SectionState,
    (lo, hi): (f64, f64),
    reference_mps: [f64; 2],
    settings: &FinderSettings,
    progress: &mut impl FnMut(&Progress),
) -> Result<(Stabilised, usize), StrideError> {
    let mut strides = 0;
    let mut eval = |gain: f64| -> Result<Stabilised, StrideError> {
        let mut c = config.clone();
        let st = Stabilised {
            gain_deg_per_mps: gain,
            reference_mps,
            eigenvalues: Vec::new(),
            spectral_radius: f64::INFINITY,
        };
        c.stabiliser = stabiliser_config(&st, settings);
        let r = stability_on(&mut *map, &c, kind, z, settings);
        let (ev, rho, n) = match r {
            Ok(v) => v,
            Err(StrideError::Config(e)) => return Err(StrideError::Config(e)),
            Err(_) => (Vec::new(), f64::INFINITY, 0),
        };
        strides += n;
        progress(&Progress::Stabiliser {
            gain_deg_per_mps: gain,
            spectral_radius: rho,
        });
        Ok(Stabilised {
            eigenvalues: ev,
            spectral_radius: rho,
            ..st
        })
    };
    let n = settings.gain_points.max(1);
    let mut best: Option<Stabilised> = None;
    for k in 0..=n {
        let g = lo + (hi - lo) * k as f64 / n as f64;
        let s = eval(g)?;
        if best
            .as_ref()
            .is_none_or(|b| s.spectral_radius < b.spectral_radius)
        {
            best = Some(s);
        }
    }
    let mut best = best.expect("21 gains tried");
    let step = (hi - lo) / n as f64;
    let (mut a, mut b) = (
        (best.gain_deg_per_mps - step).max(lo),
        (best.gain_deg_per_mps + step).min(hi),
    );
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..settings.gain_refinements {
        if b - a < 1e-3 * (hi - lo).max(1e-9) {
            break;
        }
        let c = b - phi * (b - a);
        let d = a + phi * (b - a);
        let (sc, sd) = (eval(c)?, eval(d)?);
        if sc.spectral_radius < sd.spectral_radius {
            b = d;
            if sc.spectral_radius < best.spectral_radius {
                best = sc;
            }
        } else {
            a = c;
            if sd.spectral_radius < best.spectral_radius {
                best = sd;
            }
        }
    }
    Ok((best, strides))
}
