//! The fixed-point problem as the finder solves it: the unknowns (section state and free
//! parameters, scaled), the map's evaluations (averaged and tick-locked), their Jacobians and
//! the bounded, damped steps.

use nalgebra::{DMatrix, DVector};

use super::map::{MapStride, ReturnMap};
use super::parameters::{self, STABILISER_GAIN_KEY};
use super::settings::{FindError, FinderSettings, FreeParameter, MovedParameter, Progress};
use super::stride::{
    section_scale, start_of, state_at_tick, stride, with_start, SectionState, Stride, StrideError,
    SECTION_KEYS,
};
use crate::model::ModelKind;
use crate::params::{ModelConfig, StabiliserConfig};

/// The unknowns: the section state (Froude units) and the free parameters (fractions of their
/// ranges), with the map evaluations.
pub(super) struct Problem<'a> {
    /// The return map solved on.
    pub(super) map: &'a mut dyn ReturnMap,
    pub(super) base: ModelConfig,
    pub(super) kind: ModelKind,
    pub(super) free: &'a [(String, f64, f64)],
    pub(super) scale: SectionState,
    /// Bounds of the section coordinates, Froude units (equal: held).
    pub(super) state_bounds: [(f64, f64); 5],
    /// The held section coordinates' values, SI (exactly as given).
    pub(super) held: [Option<f64>; 5],
    pub(super) max_ticks: u64,
    pub(super) strides: usize,
}

impl Problem<'_> {
    pub(super) fn dim(&self) -> usize {
        5 + self.free.len()
    }

    /// The unknowns the search moves: the section coordinates not held, every parameter.
    pub(super) fn columns(&self) -> Vec<usize> {
        (0..self.dim())
            .filter(|&j| {
                let (lo, hi) = self.bounds(j);
                lo < hi
            })
            .collect()
    }

    /// The section state of `u` (held coordinates exactly as given).
    pub(super) fn state(&self, u: &[f64]) -> SectionState {
        core::array::from_fn(|i| self.held[i].unwrap_or(u[i] * self.scale[i]))
    }

    pub(super) fn config(&self, u: &[f64]) -> Result<ModelConfig, StrideError> {
        let z = self.state(u);
        let mut c = with_start(&self.base, &z);
        for (k, (key, lo, hi)) in self.free.iter().enumerate() {
            parameters::set(&mut c, key, lo + u[5 + k] * (hi - lo));
        }
        c.validate()?;
        Ok(c)
    }

    pub(super) fn bounds(&self, j: usize) -> (f64, f64) {
        if j < 5 {
            self.state_bounds[j]
        } else {
            (0.0, 1.0)
        }
    }

    /// The map's strides from the points `us`, in order (one batch for the map).
    pub(super) fn eval_many(&mut self, us: &[Vec<f64>]) -> Vec<Result<MapStride, StrideError>> {
        let configs: Vec<Result<ModelConfig, StrideError>> =
            us.iter().map(|u| self.config(u)).collect();
        let valid: Vec<ModelConfig> = configs
            .iter()
            .filter_map(|c| c.as_ref().ok().cloned())
            .collect();
        self.strides += valid.len();
        let mut out = self.map.strides(&valid).into_iter();
        configs
            .into_iter()
            .map(|c| {
                c?;
                out.next().expect("one stride per config")
            })
            .collect()
    }

    /// The map's stride from `u`.
    pub(super) fn eval(&mut self, u: &[f64]) -> Result<MapStride, StrideError> {
        self.eval_many(&[u.to_vec()])
            .pop()
            .expect("one stride per point")
    }

    /// Stage 1's residual of the stride `s` from `u`: `(P(z) - z) / scale` (the model's own
    /// map), or the stride's end minus its beginning over `scale` (a map taken later in a run).
    pub(super) fn residual(&self, u: &[f64], s: &MapStride) -> DVector<f64> {
        match &s.from {
            None => DVector::from_fn(5, |i, _| s.stride.section[i] / self.scale[i] - u[i]),
            Some(from) => DVector::from_fn(5, |i, _| {
                (s.stride.section[i] - from.section[i]) / self.scale[i]
            }),
        }
    }

    /// Stage 1's residual at `u` and the stride's ticks.
    pub(super) fn averaged(&mut self, u: &[f64]) -> Result<(DVector<f64>, u64), StrideError> {
        let s = self.eval(u)?;
        Ok((self.residual(u, &s), s.stride.ticks))
    }

    /// Stage 2's residual after exactly `ticks`: `(z_N - z) / scale` and
    /// `(x_N - x_FP,L - eps) / l_0`.
    pub(super) fn locked(
        &mut self,
        u: &[f64],
        ticks: u64,
        eps: f64,
    ) -> Result<DVector<f64>, StrideError> {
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
    pub(super) fn slope_jacobian(
        &mut self,
        u: &[f64],
        r0: &DVector<f64>,
        cols: &[usize],
        h: f64,
        m: usize,
    ) -> (DMatrix<f64>, DVector<f64>) {
        self.slope_fit(u, r0, cols, h, m, Problem::residual)
    }

    /// [`Problem::slope_jacobian`] of any function `y` of the stride (`y0` at `u`): the
    /// points of every unknown evaluated in one batch, then a line fitted per unknown.
    pub(super) fn slope_fit(
        &mut self,
        u: &[f64],
        y0: &DVector<f64>,
        cols: &[usize],
        h: f64,
        m: usize,
        y: impl Fn(&Self, &[f64], &MapStride) -> DVector<f64>,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let r0 = y0;
        let mut points: Vec<(usize, f64, Vec<f64>)> = Vec::new();
        for (c, &j) in cols.iter().enumerate() {
            let (lo, hi) = self.bounds(j);
            // Stencil [a, a + 2h] containing 0, shifted inside the bounds.
            let a = (-h).max(lo - u[j]).min(hi - u[j] - 2.0 * h).min(0.0);
            for k in 0..=2 * m {
                let t = a + 2.0 * h * k as f64 / (2 * m) as f64;
                if t.abs() < 1e-15 {
                    continue;
                }
                let mut v = u.to_vec();
                v[j] += t;
                points.push((c, t, v));
            }
        }
        let us: Vec<Vec<f64>> = points.iter().map(|(_, _, v)| v.clone()).collect();
        let strides = self.eval_many(&us);
        let mut jac = DMatrix::zeros(r0.len(), cols.len());
        let mut mean = r0.clone();
        let mut fits = 1.0;
        for c in 0..cols.len() {
            let mut ts = vec![0.0];
            let mut ys = vec![r0.clone()];
            for ((pc, t, v), s) in points.iter().zip(&strides) {
                if let (true, Ok(s)) = (*pc == c, s) {
                    ts.push(*t);
                    ys.push(y(self, v.as_slice(), s));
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
    pub(super) fn locked_jacobian(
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
    pub(super) fn refine(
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
pub(super) fn damped_step(jac: &DMatrix<f64>, r: &DVector<f64>, mu: f64) -> DVector<f64> {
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
pub(super) fn bounded_step(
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

pub(super) fn max_abs(r: &DVector<f64>) -> f64 {
    r.iter().fold(0.0, |a, v| a.max(v.abs()))
}

/// A deterministic pseudo-random number in [-1, 1) (the restarts of stage 2).
pub(super) fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// What `free` makes of the search: the config searched (held parameters set, the stabiliser
/// off), the parameters it moves, the section coordinates' bounds and held values, the
/// stabiliser's gain range.
pub(super) struct Unknowns {
    /// The config searched.
    pub(super) base: ModelConfig,
    /// The moved parameters: key, lower and upper bound in the key's unit.
    pub(super) params: Vec<(String, f64, f64)>,
    /// Froude scale of the section coordinates.
    pub(super) scale: SectionState,
    /// Bounds of the section coordinates, Froude units (equal: held).
    pub(super) state_bounds: [(f64, f64); 5],
    /// The held section coordinates' values, SI.
    pub(super) held: [Option<f64>; 5],
    /// The stabiliser's gain range, deg/(m/s), if it is free.
    pub(super) gain_range: Option<(f64, f64)>,
}

impl Unknowns {
    /// Checks `config` and the keys and bounds of `free` and sorts them into the unknowns.
    pub(super) fn new(config: &ModelConfig, free: &[FreeParameter]) -> Result<Unknowns, FindError> {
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
pub(super) struct Checked {
    /// The config of the found point.
    pub(super) config: ModelConfig,
    /// Its section state, SI.
    pub(super) state: SectionState,
    /// Where the map's stride began (`None`: at `state`).
    pub(super) from: Option<super::map::MapStart>,
    /// The stride walked from it.
    pub(super) stride: Stride,
    /// See [`FixedPoint::residual`].
    pub(super) residual: [f64; 6],
    /// See [`FixedPoint::upper_leg_residual`].
    pub(super) upper_leg_residual: [f64; 2],
    /// See [`FixedPoint::residual_scaled`].
    pub(super) residual_scaled: f64,
    /// Whether the stride ended on the locked tick count of a tick-exact point.
    pub(super) tick_exact: bool,
}

/// The moved parameters with their old and new values: those the search moved, then those
/// `free` held at a value.
pub(super) fn moved_parameters(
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
