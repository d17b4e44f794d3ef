//! `hil-cli platform check`: what a platform must do for a gait, against what it can.
//!
//! The numerical twin (the model with its analytic foot) walks the run config's gait; its
//! interface command, tick by tick, goes through the transfer's own foot path
//! ([`transfer::FootPath`]: frames, roll-over mapping, stance anchor, swing clearance and blend
//! or plan), its delay compensation and stewart's limiter with the bounds by phase
//! (`transfer.phase_limits`), with the foot where it was sent (ideal tracking), onto the
//! bench's mounting. On every control tick, per phase (the model's prosthetic stance and
//! swing), it takes the limited command's leg strokes, speeds and accelerations and the drive
//! forces from the statics `f = J^-T w` (the platform's weight and the twin's interface force at
//! the sensor) plus `M_q a` (the leg-space mass matrix times the legs' accelerations), and sets
//! them beside the bounds in force (a blend's ticks against the blend), the platform's own
//! limits, and the drives' force at that speed (back-EMF, `drives.no_load_speed_mps`); and how
//! far the limiter's command is from the mapped pose. Each swing's pitch turn is the
//! time-optimal move of the leg that travels farthest from the take-off pose to the model's
//! swing pose at the touch-down, at the swing's bounds, against the twin's swing. The gait fits
//! when every rate and force is within its bound and every turn within its swing.

use nalgebra::Vector3;
use nalgebra::Vector6;
use serde::Serialize;
use std::fmt::Write as _;
use stewart::{Geometry, LimiterOutput, WorkspaceLimiter, Wrench, LEGS};
use transfer::{DelayCompensator, FootPath, PathInput, PhaseSchedule, SagittalPose, BASE_TICK_S};
use vpp_model::foot::AnalyticFoot;
use vpp_model::sim::{RunTracker, StopRule};
use vpp_model::{Leg, Model, ModelKind, Sample};

use hil_run::run::{foot_geometry, RunError};
use hil_run::run_config::RunConfig;

/// What the legs did in one phase, the largest over the control ticks.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PhaseUse {
    /// Control ticks in the phase.
    pub control_ticks: u64,
    /// Shortest and longest leg length, m.
    pub length_min_m: f64,
    /// Longest leg length, m.
    pub length_max_m: f64,
    /// Largest leg speed, m/s.
    pub speed_mps: f64,
    /// Largest leg acceleration, m/s^2.
    pub accel_mps2: f64,
    /// Largest drive force, N.
    pub force_n: f64,
    /// Largest share of the drive force available at the leg's speed (back-EMF), 0..
    pub drive_share: f64,
    /// Largest share of the speed bound in force at the tick (the blend between phases
    /// included).
    pub speed_share: f64,
    /// Largest share of the acceleration bound in force at the tick.
    pub accel_share: f64,
    /// Largest distance between the mapped (desired) pose and the limiter's command, m.
    pub deviation_m: f64,
    /// Largest rotation between them, rad.
    pub deviation_rad: f64,
}

impl PhaseUse {
    fn empty() -> Self {
        Self {
            length_min_m: f64::INFINITY,
            length_max_m: f64::NEG_INFINITY,
            ..Self::default()
        }
    }
}

/// One limit in one phase: what the gait uses, the bound in force, the platform's limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LimitRow {
    /// `stance` or `swing`.
    pub phase: &'static str,
    /// Which limit (`stroke`, `speed`, `acceleration`, `force`, `drive force at speed`).
    pub limit: &'static str,
    /// The unit of `used`, `bound`, `platform`.
    pub unit: &'static str,
    /// What the gait uses (stroke: the largest share of the half stroke, from its middle).
    pub used: f64,
    /// The bound in force in the phase (the phase limits, else the platform's).
    pub bound: f64,
    /// The platform's limit.
    pub platform: f64,
    /// `1 - used / platform`: the margin on the platform's limit.
    pub margin: f64,
    /// `used <= bound`.
    pub fits: bool,
}

/// One prosthetic swing of the twin: the foot's pitch turn, the time it needs on the platform
/// and the time the swing gives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SwingTurn {
    /// The pitch turn from take-off to touch-down, rad.
    pub pitch_turn_rad: f64,
    /// The largest leg travel for it, m.
    pub leg_travel_m: f64,
    /// The time-optimal move over it at the swing's bounds, s.
    pub needed_s: f64,
    /// The twin's swing, s.
    pub available_s: f64,
}

/// The check's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlatformCheck {
    /// Twin strides checked.
    pub strides: usize,
    /// Stance, swing.
    pub phases: [PhaseUse; 2],
    /// Every limit of every phase.
    pub rows: Vec<LimitRow>,
    /// Each prosthetic swing.
    pub swings: Vec<SwingTurn>,
    /// Every limit within its bound in force and every swing's turn within the swing.
    pub fits: bool,
    /// The smallest margin on the platform's limits, and where.
    pub smallest_margin: f64,
    /// The limit with the smallest margin (`phase limit`).
    pub binding: String,
}

const PHASES: [&str; 2] = ["stance", "swing"];

/// Runs the check of `config` over `strides` twin strides.
pub fn check(config: &RunConfig, strides: u32) -> Result<PlatformCheck, RunError> {
    let model_config = &config.model;
    let mut model = Model::new(model_config, ModelKind::Amputee)
        .map_err(|e| RunError::Hil(transfer::HilError::Config(e)))?;
    let analytic = AnalyticFoot::from_config(model_config);
    let mut walk = Walk::new(config, &model)?;
    let mut tracker = RunTracker::new(StopRule::Strides(strides), model.time_step_s());
    let mut sample = Sample::default();
    let max_ticks = (hil_run::sim::MAX_MODEL_TIME_S / model_config.integration.time_step_s) as u64;
    while model.tick() < max_ticks {
        let cmd = model.interface_command();
        let input = analytic.wrench(&cmd);
        walk.tick(&model, &input);
        let events = match model.step_into(&input, &mut sample) {
            Ok(e) => e,
            Err(_) => break,
        };
        if tracker.observe(&sample, &events, model.tick()) || model.has_fallen() {
            break;
        }
    }
    let outcome = tracker.finish();
    Ok(summarise(
        config,
        walk.phases,
        walk.swings,
        outcome.gait_cycles.len(),
    ))
}

/// The twin's walk on the bench: the transfer's path, delay compensation and limiter with the
/// bounds by phase, the foot where it was sent.
struct Walk {
    geometry: Geometry,
    mounting: transfer::Mounting,
    path: FootPath,
    delay: DelayCompensator,
    limiter: WorkspaceLimiter,
    phase: Option<PhaseSchedule>,
    loads: Loads,
    period: u64,
    dt_c: f64,
    phases: [PhaseUse; 2],
    swings: Vec<SwingTurn>,
    actual: SagittalPose,
    take_off: Option<(u64, SagittalPose)>,
    last_target: SagittalPose,
}

impl Walk {
    fn new(config: &RunConfig, model: &Model) -> Result<Self, RunError> {
        let hil_err = RunError::Hil;
        let mounting = virtual_bench::mounting(&config.platform, &config.bench, &config.foot)?;
        let geometry = Geometry::new(&config.platform.geometry, &config.platform.legs)
            .map_err(|e| hil_err(transfer::HilError::Platform(e.into())))?;
        let foot = foot_geometry(&config.foot);
        let mut path = FootPath::new(&config.model, &config.transfer, foot, mounting, BASE_TICK_S);
        path.set_stance(model.interface_command().stance);
        let period = u64::from(config.transfer.control_period_ticks);
        let dt_c = period as f64 * BASE_TICK_S;
        // The start pose, where the run's approach ends (HilLoop::start asks the path once).
        let start = path
            .target(&PathInput {
                command: &model.interface_command(),
                left: model.phase(Leg::Left),
                tick: 0,
                actual: SagittalPose::default(),
                geometry: &geometry,
            })
            .0;
        let start_pose = mounting.plate_pose(&start);
        transfer::start_reachable(&geometry, &start_pose).map_err(hil_err)?;
        let limiter = WorkspaceLimiter::new(&geometry, &config.platform.limiter, dt_c, &start_pose)
            .map_err(|e| hil_err(transfer::HilError::Platform(e.into())))?;
        let legs = &config.platform.legs;
        Ok(Self {
            phase: config
                .transfer
                .phase_limits
                .map(|p| PhaseSchedule::new(&p, path.in_stance())),
            loads: Loads {
                weight_n: (legs.platform_mass_kg + legs.payload_mass_kg)
                    * config.model.body.gravity_mps2,
                drive_max_n: config.bench.drives.max_force_n.unwrap_or(legs.max_force_n),
                no_load_speed_mps: config.bench.drives.no_load_speed_mps,
                com_m: Vector3::from(legs.platform_com_m),
            },
            delay: DelayCompensator::new(&config.transfer.delay, dt_c),
            geometry,
            mounting,
            path,
            limiter,
            period,
            dt_c,
            phases: [PhaseUse::empty(); 2],
            swings: Vec::new(),
            actual: start,
            take_off: None,
            last_target: start,
        })
    }

    /// One model tick with the twin's interface force `wrench`.
    fn tick(&mut self, model: &Model, wrench: &vpp_model::InterfaceWrench) {
        let cmd = model.interface_command();
        let tick = model.tick();
        let (target, changed) = self.path.target(&PathInput {
            command: &cmd,
            left: model.phase(Leg::Left),
            tick,
            actual: self.actual,
            geometry: &self.geometry,
        });
        if changed {
            self.delay.reset();
            self.phase_changed(&cmd, tick);
        }
        self.last_target = target;
        if tick % self.period != 0 {
            return;
        }
        if let Some(ph) = self.phase.as_mut() {
            // Within the platform's capability: checked with the config.
            let _ = self
                .limiter
                .set_motion_bounds(ph.update(self.path.in_stance(), self.dt_c));
        }
        let desired = self.mounting.plate_pose(&self.delay.compensate(&target));
        let out = self.limiter.limit(&desired);
        let p = &mut self.phases[usize::from(!self.path.in_stance())];
        p.add(
            &self.geometry,
            &out,
            &desired,
            &self.loads,
            &self.mounting,
            wrench,
            &cmd,
        );
        let bound = self.limiter.motion_bounds();
        for i in 0..LEGS {
            p.speed_share = p
                .speed_share
                .max(out.leg_speeds_mps[i].abs() / bound.max_speed_mps);
            p.accel_share = p
                .accel_share
                .max(out.leg_accels_mps2[i].abs() / bound.max_accel_mps2);
        }
        self.actual = self.mounting.foot_pose(&out.pose);
    }

    /// A take-off starts a swing; a touch-down ends it: the pitch turn from the take-off pose
    /// to the model's own swing pose at the touch-down, the time it needs, the time it had.
    fn phase_changed(&mut self, cmd: &vpp_model::InterfaceCommand, tick: u64) {
        if !cmd.stance {
            self.take_off = Some((tick, self.last_target));
            return;
        }
        if let Some((t0, from)) = self.take_off.take() {
            let to = self.path.mapped(cmd);
            let m = self.path.swing_move(&self.geometry, &from, &to);
            self.swings.push(SwingTurn {
                pitch_turn_rad: (to.pitch_rad - from.pitch_rad).abs(),
                leg_travel_m: m.distance_m,
                needed_s: m.duration_s(),
                available_s: (tick - t0) as f64 * BASE_TICK_S,
            });
        }
    }
}

/// What loads the legs besides the motion.
struct Loads {
    weight_n: f64,
    drive_max_n: f64,
    no_load_speed_mps: Option<f64>,
    com_m: Vector3<f64>,
}

impl PhaseUse {
    /// One control tick's command `out` (the limiter's, toward `desired`) with the twin's
    /// interface force `wrench` at the sensor.
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        geometry: &Geometry,
        out: &LimiterOutput,
        desired: &stewart::Pose,
        loads: &Loads,
        mounting: &transfer::Mounting,
        wrench: &vpp_model::InterfaceWrench,
        cmd: &vpp_model::InterfaceCommand,
    ) {
        self.control_ticks += 1;
        let (dp, dr) = desired.distance_to(&out.pose);
        self.deviation_m = self.deviation_m.max(dp);
        self.deviation_rad = self.deviation_rad.max(dr);
        let Ok(ik) = geometry.inverse_kinematics(&out.pose) else {
            return;
        };
        for i in 0..LEGS {
            self.length_min_m = self.length_min_m.min(out.leg_lengths_m[i]);
            self.length_max_m = self.length_max_m.max(out.leg_lengths_m[i]);
            self.speed_mps = self.speed_mps.max(out.leg_speeds_mps[i].abs());
            self.accel_mps2 = self.accel_mps2.max(out.leg_accels_mps2[i].abs());
        }
        // The load in the base frame about the plate origin: the platform's weight at its CoM
        // and the foot's force at the sensor (the twin's interface force: the foot pushes the
        // plate as it pushes the interface point).
        let r_wb = mounting.world_from_base.rotation;
        let a = cmd.axis_down;
        let (fp, fq) = (wrench.force_parallel_n, wrench.force_perpendicular_n);
        let f_foot =
            r_wb.inverse() * Vector3::new(fp * a[0] - fq * a[1], 0.0, fp * a[1] + fq * a[0]);
        let g = r_wb.inverse() * Vector3::new(0.0, 0.0, -loads.weight_n);
        let sensor = out.pose.to_isometry() * mounting.plate_from_sensor;
        let r_sensor = sensor.translation.vector - out.pose.translation_m;
        let com = out.pose.rotation * loads.com_m;
        let force = f_foot + g;
        let moment = r_sensor.cross(&f_foot) + com.cross(&g);
        let external = Wrench::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
        let statics = ik.leg_forces_n(&(-external)).unwrap_or([f64::NAN; LEGS]);
        let inertia = geometry
            .leg_space_mass_matrix(&out.pose, &ik.jacobian)
            .map(|m| m * Vector6::from_column_slice(&out.leg_accels_mps2))
            .unwrap_or_else(Vector6::zeros);
        for i in 0..LEGS {
            let f = (statics[i] + inertia[i]).abs();
            self.force_n = self.force_n.max(f);
            let available = match loads.no_load_speed_mps {
                Some(v0) => loads.drive_max_n * (1.0 - out.leg_speeds_mps[i].abs() / v0).max(0.0),
                None => loads.drive_max_n,
            };
            self.drive_share = self.drive_share.max(f / available);
        }
    }
}

/// The rows, the fit and the binding limit.
fn summarise(
    config: &RunConfig,
    phases: [PhaseUse; 2],
    swings: Vec<SwingTurn>,
    strides: usize,
) -> PlatformCheck {
    let legs = &config.platform.legs;
    let half = 0.5 * (legs.stroke_max_length_m - legs.stroke_min_length_m);
    let mid = 0.5 * (legs.stroke_max_length_m + legs.stroke_min_length_m);
    let mut rows = Vec::new();
    for (k, p) in phases.iter().enumerate() {
        let bounds =
            config
                .transfer
                .phase_limits
                .map_or((legs.max_speed_mps, legs.max_accel_mps2), |pl| {
                    let b = if k == 0 { pl.stance() } else { pl.swing() };
                    (b.max_speed_mps, b.max_accel_mps2)
                });
        let stroke = ((p.length_max_m - mid).max(mid - p.length_min_m)) / half;
        // Rates within the bounds in force at every tick (a blend's ticks against the blend).
        let within = [
            true,
            p.speed_share <= 1.0 + 1e-6,
            p.accel_share <= 1.0 + 1e-6,
        ];
        for (k2, (limit, unit, used, bound, platform)) in [
            ("stroke", "of half stroke", stroke, 1.0, 1.0),
            ("speed", "m/s", p.speed_mps, bounds.0, legs.max_speed_mps),
            (
                "acceleration",
                "m/s^2",
                p.accel_mps2,
                bounds.1,
                legs.max_accel_mps2,
            ),
            ("force", "N", p.force_n, legs.max_force_n, legs.max_force_n),
            (
                "drive force at speed",
                "of available",
                p.drive_share,
                1.0,
                1.0,
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let in_bound = match k2 {
                1 | 2 => within[k2],
                _ => used <= bound,
            };
            rows.push(LimitRow {
                phase: PHASES[k],
                limit,
                unit,
                used,
                bound,
                platform,
                margin: 1.0 - used / platform,
                fits: in_bound,
            });
        }
    }
    let turns_fit = swings.iter().all(|s| s.needed_s <= s.available_s);
    let fits = rows.iter().all(|r| r.fits) && turns_fit;
    let worst = rows
        .iter()
        .min_by(|a, b| a.margin.total_cmp(&b.margin))
        .expect("rows");
    PlatformCheck {
        strides,
        phases,
        smallest_margin: worst.margin,
        binding: format!("{} {}", worst.phase, worst.limit),
        rows,
        swings,
        fits,
    }
}

/// The check as a table.
pub fn report_text(c: &PlatformCheck) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "platform check over {} twin stride(s), per phase: what the gait uses, the bound in \
         force, the platform's limit and the margin on it",
        c.strides
    );
    let _ = writeln!(
        s,
        "{:<7} {:<21} {:>10} {:>10} {:>10} {:>8}  {:<15} fits",
        "phase", "limit", "used", "bound", "platform", "margin", "unit"
    );
    for r in &c.rows {
        let _ = writeln!(
            s,
            "{:<7} {:<21} {:>10.3} {:>10.3} {:>10.3} {:>7.0}%  {:<15} {}",
            r.phase,
            r.limit,
            r.used,
            r.bound,
            r.platform,
            100.0 * r.margin,
            r.unit,
            if r.fits { "yes" } else { "NO" }
        );
    }
    for (k, p) in c.phases.iter().enumerate() {
        let _ = writeln!(
            s,
            "{}: {} control ticks; the limiter's command within {:.2} mm and {:.4} rad of the \
             mapped pose",
            PHASES[k],
            p.control_ticks,
            1e3 * p.deviation_m,
            p.deviation_rad
        );
    }
    for (k, w) in c.swings.iter().enumerate() {
        let _ = writeln!(
            s,
            "swing {}: pitch turn {:.2} rad, leg travel {:.3} m: needs {:.3} s at the swing's \
             bounds, the swing lasts {:.3} s{}",
            k + 1,
            w.pitch_turn_rad,
            w.leg_travel_m,
            w.needed_s,
            w.available_s,
            if w.needed_s <= w.available_s {
                ""
            } else {
                ": DOES NOT FIT"
            }
        );
    }
    let worst_turn = c
        .swings
        .iter()
        .filter(|w| w.needed_s > w.available_s)
        .max_by(|a, b| (a.needed_s - a.available_s).total_cmp(&(b.needed_s - b.available_s)));
    if c.fits {
        let _ = writeln!(
            s,
            "the gait fits: smallest margin {:.0} % ({})",
            100.0 * c.smallest_margin,
            c.binding
        );
    } else {
        let over: Vec<String> = c
            .rows
            .iter()
            .filter(|r| !r.fits)
            .map(|r| {
                format!(
                    "{} {} {:.3} > {:.3} {} (x{:.2})",
                    r.phase,
                    r.limit,
                    r.used,
                    r.bound,
                    r.unit,
                    r.used / r.bound
                )
            })
            .collect();
        let _ = write!(s, "the gait does NOT fit");
        if let Some(w) = worst_turn {
            let _ = write!(
                s,
                ": the swing's pitch turn ({:.2} rad) needs {:.3} s, the swing gives {:.3} s",
                w.pitch_turn_rad, w.needed_s, w.available_s
            );
        }
        if !over.is_empty() {
            let _ = write!(s, "; beyond the bounds: {}", over.join(", "));
        }
        s.push('\n');
    }
    s
}
