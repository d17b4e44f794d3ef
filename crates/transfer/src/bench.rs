//! The bench interface: what the transfer system needs from a test bench, virtual or real.
//!
//! A bench advances in base ticks of [`BASE_TICK_S`] = 0.2 ms (the paper's `dT_hat`, at which
//! the interface forces are sampled). Leg `i` is leg `i` of `stewart::Geometry`. A leg force is
//! positive when it **extends** the leg, N. The sensor [`Wrench`] is what the **load side** (the
//! foot) exerts on the **platform side** of the force-torque sensor, in the sensor frame, torque
//! about the sensor origin: a hanging foot reads its weight pulling away from the platform, a
//! pressed foot the ground reaction pushing toward it.

/// Number of legs of the hexapod.
pub const LEGS: usize = 6;

/// Base tick of every bench, s (0.2 ms, the paper's `dT_hat`).
pub const BASE_TICK_S: f64 = 2e-4;

/// Base ticks per leg-controller period (1 ms / 0.2 ms).
pub const TICKS_PER_CONTROL_PERIOD: u64 = 5;

/// Command for the six leg drives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct LegCommands {
    /// Drive force per leg, N, positive extends the leg. The bench clamps it to
    /// its drive limit (a real drive does the same); the applied value is
    /// reported in [`SensorFrame::drive_force_n`].
    pub force_n: [f64; LEGS],
}

/// A force-torque pair.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Wrench {
    /// Force, N (x, y, z of the frame it is expressed in).
    pub force_n: [f64; 3],
    /// Torque, N m, about the frame origin.
    pub torque_nm: [f64; 3],
}

impl Wrench {
    /// The wrench as `[Fx, Fy, Fz, Tx, Ty, Tz]` (N, N m).
    pub fn to_array(&self) -> [f64; 6] {
        let f = self.force_n;
        let t = self.torque_nm;
        [f[0], f[1], f[2], t[0], t[1], t[2]]
    }

    /// A wrench from `[Fx, Fy, Fz, Tx, Ty, Tz]` (N, N m).
    pub fn from_array(a: [f64; 6]) -> Self {
        Self {
            force_n: [a[0], a[1], a[2]],
            torque_nm: [a[3], a[4], a[5]],
        }
    }

    /// True if all six components are finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// What the bench's sensors report at the end of a base tick.
///
/// `#[repr(C)]` (plain `u64` and `f64` fields), so a bench driver in another process or
/// language can fill it in shared memory (hil-cli's iceoryx2 coupling sends it as it is).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct SensorFrame {
    /// Number of base ticks completed when this frame was sampled (0 before the
    /// first [`Bench::step`]). Time = `tick * BASE_TICK_S`.
    pub tick: u64,
    /// Leg lengths (joint centre to joint centre) as measured by the leg
    /// encoders, m.
    pub leg_length_m: [f64; LEGS],
    /// Leg speeds as measured by the encoders, m/s, positive extending.
    pub leg_speed_mps: [f64; LEGS],
    /// Drive force actually applied during the tick (after the drive limit),
    /// as reported by the drive electronics, N.
    pub drive_force_n: [f64; LEGS],
    /// Force-torque sensor reading (see the crate docs for sign and frame).
    pub wrench: Wrench,
}

/// Why a bench refused a command or stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BenchError {
    /// A leg command is NaN or infinite; nothing was applied.
    #[error("leg {leg}: force command {value} N is not finite")]
    NonFiniteCommand {
        /// Leg index, 0..6.
        leg: usize,
        /// Offending value, N.
        value: f64,
    },
    /// The bench state became non-finite or left its physical bounds; the bench
    /// must be rebuilt (a real bench would trip its safety chain here).
    #[error("bench diverged at tick {tick}: {what}")]
    Diverged {
        /// Tick at which the divergence was detected.
        tick: u64,
        /// What went wrong.
        what: String,
    },
    /// A real bench lost its hardware link or its safety chain opened.
    #[error("bench hardware fault: {0}")]
    Hardware(String),
    /// The bench runs in another process, which died or stopped answering.
    #[error("the bench process died or stopped answering: {0}")]
    Lost(String),
}

/// A HiL test bench as the transfer system drives it: six force-commanded leg
/// drives, leg encoders and a force-torque sensor, advanced in base ticks of
/// [`BASE_TICK_S`].
///
/// Implementations must be deterministic for the same sequence of calls (the
/// virtual bench is bitwise deterministic).
pub trait Bench {
    /// Sets the drive force commands, held (zero-order hold) until the next
    /// call. Refuses non-finite values without applying anything.
    fn apply_leg_commands(&mut self, commands: &LegCommands) -> Result<(), BenchError>;

    /// Advances the bench by one base tick ([`Bench::base_tick_s`]) and samples
    /// the sensors at its end.
    fn step(&mut self) -> Result<(), BenchError>;

    /// The latest sensor frame (the one sampled at the end of the last
    /// [`Bench::step`], or the initial one before any step).
    fn read_frame(&self) -> SensorFrame;

    /// Length of one base tick, s. Always [`BASE_TICK_S`] for a conforming bench.
    fn base_tick_s(&self) -> f64 {
        BASE_TICK_S
    }

    /// The loop stops driving the model and parks the platform from here on ([`crate::park`]).
    /// A bench behind a link (another process, a real bench's driver) waits from now on for a
    /// slow answer instead of giving it up after its usual timeout: the park must complete,
    /// and only a bench that is gone counts as lost. Nothing to do for a bench in this
    /// process (the default).
    fn parking(&mut self) {}
}

/// A borrowed bench is a bench (the loop can run over a bench its caller keeps, e.g. a proxy
/// of a bench process that is shut down after the run).
impl<B: Bench + ?Sized> Bench for &mut B {
    fn apply_leg_commands(&mut self, commands: &LegCommands) -> Result<(), BenchError> {
        (**self).apply_leg_commands(commands)
    }

    fn step(&mut self) -> Result<(), BenchError> {
        (**self).step()
    }

    fn read_frame(&self) -> SensorFrame {
        (**self).read_frame()
    }

    fn base_tick_s(&self) -> f64 {
        (**self).base_tick_s()
    }

    fn parking(&mut self) {
        (**self).parking()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrench_array_round_trip() {
        let w = Wrench::from_array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(w.force_n, [1.0, 2.0, 3.0]);
        assert_eq!(w.torque_nm, [4.0, 5.0, 6.0]);
        assert_eq!(Wrench::from_array(w.to_array()), w);
        assert!(w.is_finite());
        assert!(!Wrench::from_array([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).is_finite());
    }

    #[test]
    fn control_period_is_one_millisecond() {
        let dt = BASE_TICK_S * TICKS_PER_CONTROL_PERIOD as f64;
        assert!((dt - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn error_messages_name_the_leg_and_value() {
        let e = BenchError::NonFiniteCommand {
            leg: 3,
            value: f64::INFINITY,
        };
        let s = e.to_string();
        assert!(s.contains("leg 3") && s.contains("inf"), "{s}");
    }
}
