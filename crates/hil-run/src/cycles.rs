//! A run's gait cycles (left midstance to left midstance) and their metrics, computed off the
//! loop's thread.
//!
//! The loop hands every model sample to [`Cycles::push`]. Its allocation contract: the samples
//! of a cycle go into buffers allocated before the run ([`CYCLE_BUFFER_S`] of ticks each, three
//! of them: the cycle filling, the first cycle kept for the first-cycle metrics, one in the
//! worker), so a push allocates nothing while the cycles fit ([`Cycles::grown`] counts the
//! pushes that did not fit) but, at a cycle's end, the channel's block of 31 messages once in
//! 31 cycles. A finished cycle goes to a worker thread, which computes its
//! [`gait_metrics`] and hands the buffer back. Before, both happened on the loop: a buffer
//! growing by doubling (a copy of up to 2 MB, its pages locked and zeroed at once under the
//! real-time set-up's `mlockall`) and the metrics of a whole cycle, each costing the real-time
//! clock 200-600 us of command latency at fixed ticks of every run (docs/PERFORMANCE.md).
//!
//! The worker's thread starts below the loop: the real-time set-up of a transfer process
//! (`hil_ipc::realtime::setup`) asks that threads it creates do not inherit SCHED_FIFO, so the
//! worker never holds the loop off its core. The metrics are the same as computed on the loop,
//! in the same order (`tests` below; the golden traces and the multi-stride tests of the run
//! check the reports).

use std::sync::mpsc;
use std::thread::JoinHandle;

use vpp_model::metrics::{gait_metrics, GaitMetrics, MetricsError};
use vpp_model::sim::{MidstanceDetector, RunOutcome};
use vpp_model::Sample;

/// The longest gait cycle, s, whose samples a buffer holds without growing (the shipped
/// configs' cycles are 0.6-1.0 s).
pub const CYCLE_BUFFER_S: f64 = 2.5;

/// Cycle buffers allocated before the run besides the one filling: the first cycle's (kept)
/// and one in the worker.
const SPARE_BUFFERS: usize = 2;

/// What [`Cycles::finish`] returns: the metrics of every cycle in order (`None`: not
/// computable), and the first cycle's over the window asked for (`None`: none asked).
type Done = (
    Vec<Option<GaitMetrics>>,
    Option<Result<GaitMetrics, MetricsError>>,
);

/// The window (start and end tick) of a run's first gait cycle, for [`Cycles::finish`].
pub fn first_window(outcome: &RunOutcome) -> Option<(u64, u64)> {
    outcome
        .gait_cycles
        .first()
        .map(|c| (c.start_tick, c.end_tick))
}

/// What the loop sends the worker.
enum Job {
    /// A finished cycle: its metrics, then its buffer back (the first cycle's is kept).
    Cycle(Vec<Sample>),
    /// The run is over: the first cycle's metrics over this window, the answer at once, then
    /// these buffers freed on the worker.
    Finish(Option<(u64, u64)>, Vec<Vec<Sample>>),
}

/// The first cycle as the worker keeps it: its window, its metrics, its samples.
struct First {
    start: u64,
    end: u64,
    metrics: Result<GaitMetrics, MetricsError>,
    samples: Vec<Sample>,
}

impl First {
    /// Its metrics over `start..=end`: those computed when it ended if that is its own window
    /// (a run's first gait cycle is, by the same midstance rule), else computed now.
    fn over(
        &self,
        (start, end): (u64, u64),
        body_weight_n: f64,
    ) -> Result<GaitMetrics, MetricsError> {
        if (start, end) == (self.start, self.end) {
            self.metrics.clone()
        } else {
            gait_metrics(&self.samples, start, end, body_weight_n)
        }
    }
}

/// The worker: each cycle's metrics, the buffers back, the answer to [`Job::Finish`].
fn work(
    inbox: mpsc::Receiver<Job>,
    give_back: mpsc::Sender<Vec<Sample>>,
    answer: mpsc::Sender<Done>,
    body_weight_n: f64,
) {
    let mut per_stride = Vec::new();
    let mut first: Option<First> = None;
    for job in inbox {
        match job {
            Job::Cycle(mut cycle) => {
                let (start, end) = (cycle[0].tick, cycle[cycle.len() - 1].tick);
                let metrics = gait_metrics(&cycle, start, end, body_weight_n);
                per_stride.push(metrics.clone().ok());
                if first.is_none() {
                    first = Some(First {
                        start,
                        end,
                        metrics,
                        samples: cycle,
                    });
                } else {
                    cycle.clear();
                    // The loop may have ended: then the buffer is just freed.
                    let _ = give_back.send(cycle);
                }
            }
            Job::Finish(window, buffers) => {
                let first_metrics = window.map(|w| match &first {
                    Some(f) => f.over(w, body_weight_n),
                    None => gait_metrics(&[], w.0, w.1, body_weight_n),
                });
                let _ = answer.send((std::mem::take(&mut per_stride), first_metrics));
                // Freed here, after the answer, off the loop's thread.
                drop((buffers, first));
                return;
            }
        }
    }
}

/// A run's gait cycles, cut at every left midstance, their metrics computed on a worker.
pub struct Cycles {
    midstance: MidstanceDetector,
    cycle: Vec<Sample>,
    spares: Vec<Vec<Sample>>,
    returned: mpsc::Receiver<Vec<Sample>>,
    jobs: mpsc::Sender<Job>,
    answer: mpsc::Receiver<Done>,
    worker: JoinHandle<()>,
    capacity: usize,
    grown: u64,
}

impl Cycles {
    /// The cycles of a model stepping every `time_step_s`, of body weight `body_weight_n` (N),
    /// with their buffers allocated and the worker started (the error: the system refused the
    /// thread).
    pub fn new(time_step_s: f64, body_weight_n: f64) -> std::io::Result<Self> {
        let capacity = (CYCLE_BUFFER_S / time_step_s).ceil() as usize;
        let (jobs, inbox) = mpsc::channel();
        let (give_back, returned) = mpsc::channel();
        let (answer_tx, answer) = mpsc::channel();
        let worker = std::thread::Builder::new()
            .name("gait-metrics".into())
            .spawn(move || work(inbox, give_back, answer_tx, body_weight_n))?;
        Ok(Self {
            midstance: MidstanceDetector::default(),
            cycle: Vec::with_capacity(capacity),
            spares: (0..SPARE_BUFFERS)
                .map(|_| Vec::with_capacity(capacity))
                .collect(),
            returned,
            jobs,
            answer,
            worker,
            capacity,
            grown: 0,
        })
    }

    /// One model sample. A left midstance ends the cycle before it (the midstance sample is
    /// the last of that cycle and the first of the next; tick 0 of a run counts) and sends it
    /// to the worker. Samples before the first midstance belong to no cycle.
    pub fn push(&mut self, s: &Sample) {
        let hit = self.midstance.update(s);
        if hit || !self.cycle.is_empty() {
            self.keep(s);
        }
        if hit && self.cycle.len() > 1 {
            let next = self.spare();
            let done = std::mem::replace(&mut self.cycle, next);
            // A worker that panicked is reported by `finish`.
            let _ = self.jobs.send(Job::Cycle(done));
            self.keep(s);
        }
    }

    fn keep(&mut self, s: &Sample) {
        if self.cycle.len() == self.cycle.capacity() {
            self.grown += 1;
        }
        self.cycle.push(*s);
    }

    /// An empty buffer: one the worker gave back, else one allocated before the run, else
    /// (more cycles in the worker than the spares cover) a new one.
    fn spare(&mut self) -> Vec<Sample> {
        self.returned
            .try_recv()
            .ok()
            .or_else(|| self.spares.pop())
            .unwrap_or_else(|| Vec::with_capacity(self.capacity))
    }

    /// Pushes that found their buffer full and grew it (an allocation on the loop): none while
    /// every cycle is shorter than [`CYCLE_BUFFER_S`].
    pub fn grown(&self) -> u64 {
        self.grown
    }

    /// The metrics of every complete cycle in order, and the first cycle's over
    /// `first_window` (see [`first_window`]). Only small results cross back: the worker keeps
    /// the samples and frees every buffer after it answered, since freeing megabytes of locked
    /// memory costs the real-time set-up's process about a millisecond, which a free-running
    /// bench would count against the run until its shutdown. A panic in the worker is resumed
    /// here.
    pub fn finish(mut self, first_window: Option<(u64, u64)>) -> Done {
        let mut buffers = std::mem::take(&mut self.spares);
        buffers.extend(self.returned.try_iter());
        buffers.push(std::mem::take(&mut self.cycle));
        let _ = self.jobs.send(Job::Finish(first_window, buffers));
        match self.answer.recv() {
            Ok(done) => done,
            Err(_) => match self.worker.join() {
                Err(panic) => std::panic::resume_unwind(panic),
                Ok(()) => unreachable!("the worker answers before it ends"),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;

    /// Samples of the VPP biped's walk over six strides (enough for the worker to hand
    /// buffers back and the loop to take them again).
    fn walk() -> (Vec<Sample>, f64, f64) {
        let cfg = SimConfig::load(None).unwrap();
        let mut samples = Vec::new();
        crate::sim::simulate_with(
            &cfg,
            vpp_model::ModelKind::Vpp,
            vpp_model::sim::StopRule::Strides(6),
            None,
            |s, _| samples.push(*s),
        )
        .unwrap();
        let bw = cfg.model.body.mass_kg * cfg.model.body.gravity_mps2;
        (samples, cfg.model.integration.time_step_s, bw)
    }

    #[test]
    fn the_worker_gives_the_metrics_computed_on_the_loop_in_order_without_growing_a_buffer() {
        let (samples, dt, bw) = walk();
        // The loop's way before this module: cut at every midstance, metrics at once.
        let mut midstance = MidstanceDetector::default();
        let (mut cycle, mut first, mut inline) = (Vec::new(), Vec::new(), Vec::new());
        for s in &samples {
            let hit = midstance.update(s);
            if hit || !cycle.is_empty() {
                cycle.push(*s);
            }
            if hit && cycle.len() > 1 {
                inline.push(gait_metrics(&cycle, cycle[0].tick, s.tick, bw).ok());
                if first.is_empty() {
                    first = std::mem::take(&mut cycle);
                } else {
                    cycle.clear();
                }
                cycle.push(*s);
            }
        }
        assert_eq!(inline.len(), 6);
        let mut cycles = Cycles::new(dt, bw).unwrap();
        for s in &samples {
            cycles.push(s);
        }
        assert_eq!(cycles.grown(), 0, "every cycle fits its buffer");
        let (start, end) = (first[0].tick, first[first.len() - 1].tick);
        let (per_stride, first_metrics) = cycles.finish(Some((start, end)));
        assert_eq!(per_stride, inline);
        assert_eq!(first_metrics, Some(gait_metrics(&first, start, end, bw)));
        assert_eq!(
            first_metrics.unwrap().ok(),
            inline[0],
            "its own window: the first stride's"
        );
    }

    #[test]
    fn the_first_cycle_over_another_window_is_computed_from_its_samples() {
        let (samples, dt, bw) = walk();
        let mut cycles = Cycles::new(dt, bw).unwrap();
        for s in &samples {
            cycles.push(s);
        }
        let mut midstance = MidstanceDetector::default();
        let hits: Vec<u64> = samples
            .iter()
            .filter(|s| midstance.update(s))
            .map(|s| s.tick)
            .collect();
        let first: Vec<Sample> = samples
            .iter()
            .filter(|s| s.tick >= hits[0] && s.tick <= hits[1])
            .copied()
            .collect();
        let window = (hits[0], hits[1] - 500);
        let (_, first_metrics) = cycles.finish(Some(window));
        assert_eq!(
            first_metrics,
            Some(gait_metrics(&first, window.0, window.1, bw))
        );
        assert_ne!(
            first_metrics.unwrap().ok(),
            gait_metrics(&first, hits[0], hits[1], bw).ok()
        );
    }

    #[test]
    fn a_cycle_longer_than_the_buffer_grows_it_and_is_counted() {
        let (samples, _, bw) = walk();
        // Buffers of 0.1 s: every cycle outgrows them.
        let mut cycles = Cycles::new(CYCLE_BUFFER_S / 0.1 * 2e-4, bw).unwrap();
        for s in &samples {
            cycles.push(s);
        }
        assert!(cycles.grown() > 0);
        let (per_stride, _) = cycles.finish(None);
        assert_eq!(per_stride.len(), 6);
    }

    #[test]
    fn no_midstance_no_cycle() {
        let (_, dt, bw) = walk();
        let (per_stride, first) = Cycles::new(dt, bw).unwrap().finish(None);
        assert!(per_stride.is_empty() && first.is_none());
    }
}
