//! The 1 kHz path does not allocate: a counting global allocator around IK, FK,
//! the leg controller and full platform ticks (pass-through and QP-limited;
//! the latter bounded by clarabel's own per-solve allocation, see below).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector3;
use stewart::{
    FkSettings, Geometry, LegController, LegMeasurement, LegSetpoint, LimiterStatus,
    PlatformController, Pose, QpSolver, StewartConfig,
};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether allocations of this thread are counted: only the thread running the code under
    /// test counts, so the test harness's own threads (output capture, timers) cannot add to it.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counted() {
    // try_with: thread-local storage may already be gone while a thread exits.
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        counted();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        counted();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by this thread while `f` runs.
fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCS.load(Ordering::SeqCst) - before)
}

// One test function only: the counter is shared by the threads that count.
#[test]
fn control_path_does_not_allocate() {
    let cfg = StewartConfig::default();
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let home = g.neutral_pose();
    let pose = Pose::from_translation_m(home.translation_m + Vector3::new(0.02, 0.01, 0.03));

    // The counter itself works: one allocation on this thread is one count.
    let (_, n) = count(|| std::hint::black_box(vec![0u8; 8]));
    assert_eq!(n, 1, "the counting allocator does not count");

    let (_, n) = count(|| g.inverse_kinematics(&pose).unwrap());
    assert_eq!(n, 0, "IK allocates");
    let l = g.leg_lengths_m(&pose);
    let (_, n) = count(|| {
        g.forward_kinematics(&l, &home, &FkSettings::default())
            .unwrap()
    });
    assert_eq!(n, 0, "FK allocates");

    let mut c = LegController::new(&cfg.controller, &g.limits, 6.0).unwrap();
    let (_, n) = count(|| {
        for _ in 0..100 {
            c.update(&LegSetpoint::default(), &LegMeasurement::default());
        }
    });
    assert_eq!(n, 0, "leg controller allocates");

    let mut ctl = PlatformController::new(&cfg, &home).unwrap();
    let measured = g.leg_lengths_m(&home).map(|l| LegMeasurement {
        position_m: l,
        velocity_mps: 0.0,
    });
    let near = Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, 1e-6));
    let (_, n) = count(|| ctl.tick(&near, &measured));
    assert_eq!(n, 0, "pass-through tick allocates");

    let far = Pose::from_translation_m(home.translation_m + Vector3::new(0.0, 0.0, 0.1));
    for qp_solver in [QpSolver::ActiveSetFirst, QpSolver::Clarabel] {
        let mut ctl = PlatformController::new(&cfg, &home).unwrap();
        ctl.limiter_mut().set_qp_solver(qp_solver);
        ctl.tick(&far, &measured); // warm-up
        let solves_before = ctl.limiter().solve_count();
        let clarabel_before = ctl.limiter().clarabel_solve_count();
        let (out, n) = count(|| {
            let mut last = None;
            for _ in 0..100 {
                last = Some(ctl.tick(&far, &measured));
            }
            last.unwrap()
        });
        let solves = ctl.limiter().solve_count() - solves_before;
        let clarabel = ctl.limiter().clarabel_solve_count() - clarabel_before;
        assert!(matches!(out.limited.status, LimiterStatus::Limited { .. }));
        assert!(solves >= 100, "every tick is QP-limited: {solves} solves");
        // Our code allocates nothing (the active-set step works on the stack); clarabel
        // 0.11's `solve()` makes one small heap allocation per call (its HashMap-based
        // timers, reset at every solve). A QP-limited tick runs 1 + (re-linearisations)
        // solves; any allocation of our own would push the count above clarabel's solves.
        assert!(
            n as u64 <= clarabel,
            "{qp_solver:?}: QP-limited ticks allocate more than clarabel's timers: {n} \
             allocations for {clarabel} clarabel solves ({solves} in all)"
        );
        eprintln!(
            "{qp_solver:?}: QP-limited ticks: {n} allocations for {solves} solves ({clarabel} by \
             clarabel) in 100 ticks"
        );
    }

    // A braking hold (solver failing while moving) runs the forward kinematics:
    // also no allocation beyond the failed solves.
    for _ in 0..100 {
        ctl.tick(&far, &measured); // moving toward `far`
    }
    ctl.limiter_mut().set_max_iterations(1);
    ctl.limiter_mut().set_qp_solver(QpSolver::Clarabel);
    ctl.tick(&far, &measured); // clarabel's first solve here (the active-set step had answered)
    let solves_before = ctl.limiter().solve_count();
    let ((out, braked), n) = count(|| {
        let mut last = None;
        let mut braked = 0;
        for _ in 0..100 {
            let t = ctl.tick(&far, &measured);
            braked += t.limited.leg_speeds_mps.iter().any(|v| *v != 0.0) as usize;
            last = Some(t);
        }
        (last.unwrap(), braked)
    });
    let solves = ctl.limiter().solve_count() - solves_before;
    assert!(out.limited.is_held());
    assert!(braked >= 10, "braked over {braked} ticks");
    assert_eq!(solves, 100, "one failed solve per held tick");
    assert!(
        n as u64 <= solves,
        "held ticks allocate more than clarabel's timers: {n} allocations for {solves} solves"
    );
    eprintln!("held ticks: {n} allocations for {solves} solves in 100 ticks");
}
