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

use nalgebra::{Complex, DMatrix, DVector};

use super::parameters::{self, STABILISER_GAIN_KEY};
use super::stride::{
    section_scale, start_of, state_at_tick, stride, with_start, SectionState, Stride, StrideError,
    SECTION_KEYS,
};
use crate::model::ModelKind;
use crate::params::{ModelConfig, ParamError, StabiliserConfig};

/// A parameter the search may move, within `[lo, hi]` (the stabiliser's gain: the range its
/// gain is chosen in).
#[derive(Debug, Clone, PartialEq)]
pub struct FreeParameter {
    /// Full config key, e.g. `model.cop_shift.heel_length_m`.
    pub key: String,
    /// Lower bound, in the key's unit.
    pub lo: f64,
    /// Upper bound, in the key's unit.
    pub hi: f64,
}

/// The search's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct FinderSettings {
    /// Levenberg-Marquardt iterations of stage 1 at most.
    pub max_iterations: usize,
    /// Newton iterations of stage 2 at most.
    pub max_refinements: usize,
    /// Half-width of the slope fit, Froude units (a parameter: fraction of its range).
    pub slope_step: f64,
    /// Points on each side in the slope fit.
    pub slope_points: usize,
    /// Largest residual of stage 1 that stage 2 starts from, Froude units.
    pub handover_residual: f64,
    /// Stage 2's restarts at most.
    pub refine_attempts: usize,
    /// Stage 2 converged: largest residual, Froude units (the state; the offset in leg
    /// lengths).
    pub tolerance: f64,
    /// `eps`: where the next midstance tick lies past the foot point, m.
    pub end_offset_m: f64,
    /// The stabiliser's largest change of the angle of attack, deg.
    pub max_angle_change_deg: f64,
}

impl Default for FinderSettings {
    fn default() -> Self {
        FinderSettings {
            max_iterations: 60,
            max_refinements: 12,
            refine_attempts: 60,
            slope_step: 2e-3,
            slope_points: 4,
            handover_residual: 3e-3,
            tolerance: 1e-11,
            end_offset_m: 1e-10,
            max_angle_change_deg: 10.0,
        }
    }
}

/// What the search is doing, for a progress display.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// Stage 1, one accepted (or rejected) step.
    Averaged {
        /// Iteration.
        iteration: usize,
        /// Largest residual, Froude units.
        residual: f64,
        /// Strides simulated so far.
        strides: usize,
    },
    /// Stage 2, one Newton step.
    TickLocked {
        /// Iteration.
        iteration: usize,
        /// Largest residual.
        residual: f64,
        /// Strides simulated so far.
        strides: usize,
    },
    /// The stabiliser's gain tried and the spectral radius it gives.
    Stabiliser {
        /// Gain, deg/(m/s).
        gain_deg_per_mps: f64,
        /// Spectral radius.
        spectral_radius: f64,
    },
}

/// A parameter the search moved.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MovedParameter {
    /// Config key.
    pub key: String,
    /// Value in the given config.
    pub old: f64,
    /// Value at the fixed point.
    pub new: f64,
    /// The bounds it was searched in.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// The stabiliser chosen for the gait.
#[derive(Debug, Clone, PartialEq)]
pub struct Stabilised {
    /// k_v, deg/(m/s).
    pub gain_deg_per_mps: f64,
    /// v_ref at left and right midstance: the gait's own speeds there, m/s.
    pub reference_mps: [f64; 2],
    /// Eigenvalues of the stabilised map.
    pub eigenvalues: Vec<Complex<f64>>,
    /// Their largest modulus.
    pub spectral_radius: f64,
}

/// A fixed point of the return map.
#[derive(Debug, Clone)]
pub struct FixedPoint {
    /// The model.
    pub kind: ModelKind,
    /// The config walking the periodic gait: the start at the fixed point, the moved parameters,
    /// the stabiliser when chosen.
    pub config: ModelConfig,
    /// The section state `[y, vx, vy, pitch, pitch rate]`.
    pub state: SectionState,
    /// The moved parameters with their old and new values.
    pub parameters: Vec<MovedParameter>,
    /// `z_N - z` (SI) and the offset of the next midstance tick minus eps (m).
    pub residual: [f64; 6],
    /// The residual leg's `l_u` and `dl_u/dt` at the next midstance tick minus at the start,
    /// m and m/s (the amputee; zero for the VPP model).
    pub upper_leg_residual: [f64; 2],
    /// The residual's largest component in Froude units.
    pub residual_scaled: f64,
    /// Stride duration, ticks.
    pub ticks: u64,
    /// Whether stage 2 converged (an exact periodic orbit of the discrete model).
    pub tick_exact: bool,
    /// Forward speed at right midstance, m/s.
    pub right_midstance_speed_mps: f64,
    /// Eigenvalues of the averaged map's Jacobian, without the stabiliser.
    pub eigenvalues: Vec<Complex<f64>>,
    /// Their largest modulus.
    pub spectral_radius: f64,
    /// The stabiliser, if its gain was free.
    pub stabilised: Option<Stabilised>,
    /// Strides simulated.
    pub strides: usize,
    /// Iterations of the two stages.
    pub iterations: (usize, usize),
}

/// Why there is no fixed point.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FindError {
    /// The given config is invalid.
    #[error(transparent)]
    Config(#[from] ParamError),
    /// `--free` names no movable parameter.
    #[error("`{key}` cannot be freed; valid: {valid}")]
    UnknownParameter {
        /// The name given.
        key: String,
        /// The valid keys.
        valid: String,
    },
    /// Bounds that are not an interval.
    #[error("`{key}`: bounds {lo}..{hi} are not an interval of finite numbers with lo <= hi")]
    BadBounds {
        /// Key.
        key: String,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// The start does not walk a stride.
    #[error("the start state does not walk a stride: {0}")]
    StartFails(StrideError),
    /// The search ended without a fixed point.
    #[error(
        "no fixed point within the bounds: the search stalled at a residual of {residual:.3e} \
         (Froude units; near a fixed point it falls below {tolerance:.0e}); {why}"
    )]
    NoFixedPoint {
        /// The smallest residual reached.
        residual: f64,
        /// The residual of the averaged map the search needs to reach near a fixed point.
        tolerance: f64,
        /// Where it stalled.
        why: String,
    },
}

/// The unknowns: the section state (Froude units) and the free parameters (fractions of their
/// ranges), with the map evaluations.
struct Problem<'a> {
    base: ModelConfig,
    kind: ModelKind,
    free: &'a [(String, f64, f64)],
    scale: SectionState,
    /// Bounds of the section coordinates, Froude units (equal: held).
    state_bounds: [(f64, f64); 5],
    /// The held section coordinates' values, SI (exactly as given).
    held: [Option<f64>; 5],
    max_ticks: u64,
    strides: usize,
}

impl Problem<'_> {
    fn dim(&self) -> usize {
        5 + self.free.len()
    }

    /// The unknowns the search moves: the section coordinates not held, every parameter.
    fn columns(&self) -> Vec<usize> {
        (0..self.dim())
            .filter(|&j| {
                let (lo, hi) = self.bounds(j);
                lo < hi
            })
            .collect()
    }

    /// The section state of `u` (held coordinates exactly as given).
    fn state(&self, u: &[f64]) -> SectionState {
        core::array::from_fn(|i| self.held[i].unwrap_or(u[i] * self.scale[i]))
    }

    fn config(&self, u: &[f64]) -> Result<ModelConfig, StrideError> {
        let z = self.state(u);
        let mut c = with_start(&self.base, &z);
        for (k, (key, lo, hi)) in self.free.iter().enumerate() {
            parameters::set(&mut c, key, lo + u[5 + k] * (hi - lo));
        }
        c.validate()?;
        Ok(c)
    }

    fn bounds(&self, j: usize) -> (f64, f64) {
        if j < 5 {
            self.state_bounds[j]
        } else {
            (0.0, 1.0)
        }
    }

    /// Stage 1's residual: `(P(z) - z) / scale`.
    fn averaged(&mut self, u: &[f64]) -> Result<(DVector<f64>, u64), StrideError> {
        let c = self.config(u)?;
        self.strides += 1;
        let s = stride(&c, self.kind, self.max_ticks)?;
        Ok((
            DVector::from_fn(5, |i, _| s.section[i] / self.scale[i] - u[i]),
            s.ticks,
        ))
    }

    /// Stage 2's residual after exactly `ticks`: `(z_N - z) / scale` and
    /// `(x_N - x_FP,L - eps) / l_0`.
    fn locked(&mut self, u: &[f64], ticks: u64, eps: f64) -> Result<DVector<f64>, StrideError> {
        let c = self.config(u)?;
        self.strides += 1;
        let t = state_at_tick(&c, self.kind, ticks)?;
        let l0 = c.leg.rest_length_m;
        Ok(DVector::from_fn(6, |i, _| {
            if i < 5 {
                t.state[i] / self.scale[i] - u[i]
            } else {
                (t.offset_m - eps) / l0
            }
        }))
    }

    /// The averaged map's Jacobian in the unknowns `cols` and the residual averaged over the
    /// same points: a least-squares line through `2 m` points spread over `+-h` (shifted inside
    /// the bounds) around `u` (residual `r0`) in each unknown.
    fn slope_jacobian(
        &mut self,
        u: &[f64],
        r0: &DVector<f64>,
        cols: &[usize],
        h: f64,
        m: usize,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let mut jac = DMatrix::zeros(r0.len(), cols.len());
        let mut mean = r0.clone();
        let mut fits = 1.0;
        for (c, &j) in cols.iter().enumerate() {
            let (lo, hi) = self.bounds(j);
            // Stencil [a, a + 2h] containing 0, shifted inside the bounds.
            let a = (-h).max(lo - u[j]).min(hi - u[j] - 2.0 * h).min(0.0);
            let mut ts = vec![0.0];
            let mut ys = vec![r0.clone()];
            for k in 0..=2 * m {
                let t = a + 2.0 * h * k as f64 / (2 * m) as f64;
                if t.abs() < 1e-15 {
                    continue;
                }
                let mut v = u.to_vec();
                v[j] += t;
                if let Ok((r, _)) = self.averaged(&v) {
                    ts.push(t);
                    ys.push(r);
                }
            }
            if ts.len() < 2 {
                continue;
            }
            let n = ts.len() as f64;
            let t_mean = ts.iter().sum::<f64>() / n;
            let y_mean = ys.iter().fold(DVector::zeros(r0.len()), |acc, y| acc + y) / n;
            let stt: f64 = ts.iter().map(|t| (t - t_mean).powi(2)).sum();
            let mut col = DVector::zeros(r0.len());
            for (t, y) in ts.iter().zip(&ys) {
                col += (y - &y_mean) * ((t - t_mean) / stt);
            }
            // The fitted line at u: the residual averaged over the stencil.
            mean += &y_mean - &col * t_mean;
            fits += 1.0;
            jac.set_column(c, &col);
        }
        (jac, mean / fits)
    }

    /// Forward-difference Jacobian of the tick-locked map in `cols` (steps far inside one
    /// piece).
    fn locked_jacobian(
        &mut self,
        u: &[f64],
        r0: &DVector<f64>,
        cols: &[usize],
        ticks: u64,
        eps: f64,
    ) -> Option<DMatrix<f64>> {
        let h = 1e-8;
        let mut jac = DMatrix::zeros(r0.len(), cols.len());
        for (c, &j) in cols.iter().enumerate() {
            let (_, hi) = self.bounds(j);
            let step = if u[j] + h > hi { -h } else { h };
            let mut v = u.to_vec();
            v[j] += step;
            let r = self.locked(&v, ticks, eps).ok()?;
            jac.set_column(c, &((r - r0) / step));
        }
        Some(jac)
    }

    /// Newton on the tick-locked map from `u` (the stride's tick count held); the point and its
    /// residual, converged or the best reached.
    fn refine(
        &mut self,
        mut u: Vec<f64>,
        settings: &FinderSettings,
        progress: &mut impl FnMut(&Progress),
    ) -> Option<(Vec<f64>, f64, u64)> {
        let eps = settings.end_offset_m;
        let ticks = stride(&self.config(&u).ok()?, self.kind, self.max_ticks)
            .ok()?
            .ticks;
        let cols = self.columns();
        let mut r = self.locked(&u, ticks, eps).ok()?;
        for iteration in 1..=settings.max_refinements {
            if max_abs(&r) < settings.tolerance {
                break;
            }
            let jac = self.locked_jacobian(&u, &r, &cols, ticks, eps)?;
            let full = bounded_step(self, &jac, &r, &u, &cols, 0.0);
            let mut accepted = false;
            let mut alpha = 1.0;
            for _ in 0..6 {
                let trial: Vec<f64> = u
                    .iter()
                    .zip(&full)
                    .map(|(a, b)| a + alpha * (b - a))
                    .collect();
                if let Ok(rt) = self.locked(&trial, ticks, eps) {
                    if rt.norm() < r.norm() {
                        u = trial;
                        r = rt;
                        accepted = true;
                        break;
                    }
                }
                alpha *= 0.25;
            }
            progress(&Progress::TickLocked {
                iteration,
                residual: max_abs(&r),
                strides: self.strides,
            });
            if !accepted {
                break;
            }
        }
        Some((u, max_abs(&r), ticks))
    }
}

/// The damped least-squares step `-(J^T J + mu I)^-1 J^T r` (mu = 0: the minimum-norm
/// Gauss-Newton step), by SVD.
fn damped_step(jac: &DMatrix<f64>, r: &DVector<f64>, mu: f64) -> DVector<f64> {
    let svd = jac.clone().svd(true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let s_max = svd.singular_values.max();
    let mut step = DVector::zeros(jac.ncols());
    for (i, &s) in svd.singular_values.iter().enumerate() {
        if s <= 1e-12 * s_max {
            continue;
        }
        let coef = s / (s * s + mu * s_max * s_max) * u.column(i).dot(r);
        step -= vt.row(i).transpose() * coef;
    }
    step
}

/// A bounded step: unknowns that would leave their bounds are held at them and the step is
/// recomputed in the others (an active set).
fn bounded_step(
    p: &Problem,
    jac: &DMatrix<f64>,
    r: &DVector<f64>,
    u: &[f64],
    columns: &[usize],
    mu: f64,
) -> Vec<f64> {
    let mut active = vec![false; columns.len()];
    loop {
        let idx: Vec<usize> = (0..columns.len()).filter(|c| !active[*c]).collect();
        let sub = jac.select_columns(idx.iter());
        let d = damped_step(&sub, r, mu);
        let mut next = u.to_vec();
        let mut newly = false;
        for (k, &c) in idx.iter().enumerate() {
            let j = columns[c];
            let (lo, hi) = p.bounds(j);
            let v = u[j] + d[k];
            if v < lo || v > hi {
                next[j] = v.clamp(lo, hi);
                if (u[j] - lo).abs() < 1e-12 || (u[j] - hi).abs() < 1e-12 {
                    active[c] = true;
                    newly = true;
                }
            } else {
                next[j] = v;
            }
        }
        if !newly {
            return next;
        }
    }
}

fn max_abs(r: &DVector<f64>) -> f64 {
    r.iter().fold(0.0, |a, v| a.max(v.abs()))
}

/// Eigenvalues of the averaged map's Jacobian in the section state (parameters of `config`
/// held) at `z`, sorted by decreasing modulus, and the spectral radius.
pub fn stability(
    config: &ModelConfig,
    kind: ModelKind,
    z: &SectionState,
    settings: &FinderSettings,
) -> Result<(Vec<Complex<f64>>, f64, usize), StrideError> {
    let mut p = Problem {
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
    let (r0, _) = p.averaged(&u)?;
    let cols: Vec<usize> = (0..5).collect();
    let (jac, _) = p.slope_jacobian(&u, &r0, &cols, settings.slope_step, settings.slope_points);
    let jac = jac + DMatrix::identity(5, 5);
    let mut ev: Vec<Complex<f64>> = jac.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    let rho = ev.first().map_or(0.0, |e| e.norm());
    Ok((ev, rho, p.strides))
}

fn max_ticks(config: &ModelConfig) -> u64 {
    (5.0 / config.integration.time_step_s).ceil() as u64
}

/// A deterministic pseudo-random number in [-1, 1) (the restarts of stage 2).
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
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
    mut progress: impl FnMut(&Progress),
) -> Result<FixedPoint, FindError> {
    let unknowns = Unknowns::new(config, free)?;
    let mut p = Problem {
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
    let (mut u, jac, it1) = p.averaged_stage(u, &cols, settings, &mut progress)?;
    let (locked, it2) = p.tick_locked_stage(&u, &jac, &cols, settings, &mut progress);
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

    let checked = p.check(&u, tick_exact, locked_ticks, settings)?;
    let found = checked.config;
    let z = checked.state;
    let s = checked.stride;
    let right_mid = s.right_midstance_speed_mps.unwrap_or(f64::NAN);
    let (eigenvalues, spectral_radius, n) =
        stability(&found, kind, &z, settings).map_err(FindError::StartFails)?;
    p.strides += n;

    let (stabilised, n) = stabilise(
        &found,
        kind,
        &z,
        unknowns.gain_range,
        right_mid,
        settings,
        &mut progress,
    )?;
    p.strides += n;
    let mut result_config = found.clone();
    if let Some(st) = &stabilised {
        result_config.stabiliser = stabiliser_config(st, settings);
    }
    Ok(FixedPoint {
        kind,
        config: result_config,
        state: z,
        parameters: moved_parameters(config, &found, &unknowns.params, free),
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
fn stabilise(
    found: &ModelConfig,
    kind: ModelKind,
    z: &SectionState,
    gain_range: Option<(f64, f64)>,
    right_mid_mps: f64,
    settings: &FinderSettings,
    progress: &mut impl FnMut(&Progress),
) -> Result<(Option<Stabilised>, usize), FindError> {
    let Some((lo, hi)) = gain_range else {
        return Ok((None, 0));
    };
    // At tick 0 the model takes the start speed as the left-midstance speed.
    let reference_mps = [z[1], right_mid_mps];
    let (st, n) = choose_gain(found, kind, z, (lo, hi), reference_mps, settings, progress)
        .map_err(FindError::StartFails)?;
    Ok((Some(st), n))
}

/// What `free` makes of the search: the config searched (held parameters set, the stabiliser
/// off), the parameters it moves, the section coordinates' bounds and held values, the
/// stabiliser's gain range.
struct Unknowns {
    /// The config searched.
    base: ModelConfig,
    /// The moved parameters: key, lower and upper bound in the key's unit.
    params: Vec<(String, f64, f64)>,
    /// Froude scale of the section coordinates.
    scale: SectionState,
    /// Bounds of the section coordinates, Froude units (equal: held).
    state_bounds: [(f64, f64); 5],
    /// The held section coordinates' values, SI.
    held: [Option<f64>; 5],
    /// The stabiliser's gain range, deg/(m/s), if it is free.
    gain_range: Option<(f64, f64)>,
}

impl Unknowns {
    /// Checks `config` and the keys and bounds of `free` and sorts them into the unknowns.
    fn new(config: &ModelConfig, free: &[FreeParameter]) -> Result<Unknowns, FindError> {
        config.validate()?;
        let mut gain_range = None;
        let mut params: Vec<(String, f64, f64)> = Vec::new();
        let mut base = config.clone();
        // The gait is searched without the stabiliser: with its references at the gait's own
        // speeds it does not move the gait.
        base.stabiliser = StabiliserConfig::None;
        let scale = section_scale(&base);
        let z0 = start_of(config);
        let mut state_bounds = [(f64::NEG_INFINITY, f64::INFINITY); 5];
        let mut held = [None; 5];
        // The gait is searched at the config's forward speed unless `model.initial.vx_mps` is
        // freed: with it free the solutions form a family one dimension larger.
        state_bounds[1] = (z0[1] / scale[1], z0[1] / scale[1]);
        held[1] = Some(z0[1]);
        for f in free {
            let key =
                parameters::canonical_key(&f.key).ok_or_else(|| FindError::UnknownParameter {
                    key: f.key.clone(),
                    valid: parameters::parameter_keys().join(", "),
                })?;
            if !(f.lo.is_finite() && f.hi.is_finite() && f.lo <= f.hi) {
                return Err(FindError::BadBounds {
                    key: key.to_string(),
                    lo: f.lo,
                    hi: f.hi,
                });
            }
            if key == STABILISER_GAIN_KEY {
                gain_range = Some((f.lo, f.hi));
            } else if let Some(i) = SECTION_KEYS.iter().position(|k| *k == key) {
                state_bounds[i] = (f.lo / scale[i], f.hi / scale[i]);
                held[i] = (f.lo == f.hi).then_some(f.lo);
            } else if f.lo == f.hi {
                parameters::set(&mut base, key, f.lo);
            } else {
                params.push((key.to_string(), f.lo, f.hi));
            }
        }
        base.validate()?;
        Ok(Unknowns {
            base,
            params,
            scale,
            state_bounds,
            held,
            gain_range,
        })
    }
}

/// The found point checked by an ordinary stride from its config.
struct Checked {
    /// The config of the found point.
    config: ModelConfig,
    /// Its section state, SI.
    state: SectionState,
    /// The stride walked from it.
    stride: Stride,
    /// See [`FixedPoint::residual`].
    residual: [f64; 6],
    /// See [`FixedPoint::upper_leg_residual`].
    upper_leg_residual: [f64; 2],
    /// See [`FixedPoint::residual_scaled`].
    residual_scaled: f64,
    /// Whether the stride ended on the locked tick count of a tick-exact point.
    tick_exact: bool,
}

/// The moved parameters with their old and new values: those the search moved, then those
/// `free` held at a value.
fn moved_parameters(
    config: &ModelConfig,
    found: &ModelConfig,
    params: &[(String, f64, f64)],
    free: &[FreeParameter],
) -> Vec<MovedParameter> {
    params
        .iter()
        .map(|(key, lo, hi)| MovedParameter {
            key: key.clone(),
            old: parameters::get(config, key).expect("a known key"),
            new: parameters::get(found, key).expect("a known key"),
            lo: *lo,
            hi: *hi,
        })
        .chain(free.iter().filter(|f| f.lo == f.hi).filter_map(|f| {
            let key = parameters::canonical_key(&f.key)?;
            (key != STABILISER_GAIN_KEY && !SECTION_KEYS.contains(&key)).then(|| MovedParameter {
                key: key.to_string(),
                old: parameters::get(config, key).expect("a known key"),
                new: f.lo,
                lo: f.lo,
                hi: f.hi,
            })
        }))
        .collect()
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
        &self,
        u: &[f64],
        tick_exact: bool,
        locked_ticks: u64,
        settings: &FinderSettings,
    ) -> Result<Checked, FindError> {
        let eps = settings.end_offset_m;
        let found = self.config(u).map_err(FindError::StartFails)?;
        let z = self.state(u);
        let s = stride(&found, self.kind, self.max_ticks).map_err(FindError::StartFails)?;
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
                core::array::from_fn(|i| if i < 5 { s.section[i] - z[i] } else { 0.0 });
            let scaled = (0..5)
                .map(|i| (res[i] / self.scale[i]).abs())
                .fold(0.0, f64::max);
            (res, scaled)
        };
        let amputee = self.kind == ModelKind::Amputee;
        let upper_leg_residual = match (found.initial.upper_length_m, found.initial.upper_rate_mps)
        {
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

/// The gain in `[lo, hi]` with the smallest spectral radius: a scan of 21 gains, then a
/// golden-section search around the best.
fn choose_gain(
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
        let r = stability(&c, kind, z, settings);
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
    let n = 20;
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
    for _ in 0..12 {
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
