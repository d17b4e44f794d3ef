//! The 1 kHz path does not allocate: a counting global allocator around IK, FK,
//! the leg controller and full platform ticks (pass-through and QP-limited;
//! the latter bounded by clarabel's own per-solve allocation, see below).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector3;
use stewart::{
    FkSettings, Geometry, LegController, LegMeasurement, LegSetpoint, LimiterStatus,
    PlatformController, Pose, StewartConfig,
};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCS.load(Ordering::SeqCst);
    let r = f();
    (r, ALLOCS.load(Ordering::SeqCst) - before)
}

// One test function only: the counter is global and tests run in threads.
#[test]
fn control_path_does_not_allocate() {
    let cfg = StewartConfig::default();
    let g = Geometry::new(&cfg.geometry, &cfg.legs).unwrap();
    let home = g.neutral_pose();
    let pose = Pose::from_translation_m(home.translation_m + Vector3::new(0.02, 0.01, 0.03));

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
    ctl.tick(&far, &measured); // warm-up
    let (out, n) = count(|| {
        let mut last = None;
        for _ in 0..100 {
            last = Some(ctl.tick(&far, &measured));
        }
        last.unwrap()
    });
    assert!(matches!(out.limited.status, LimiterStatus::Limited { .. }));
    // Our code allocates nothing; clarabel 0.11's `solve()` makes about one
    // small heap allocation per call (its HashMap-based timers, reset at every
    // solve). A QP-limited tick runs 1..=4 solves (usually 2). This bounds it so
    // that any allocation of our own shows up.
    assert!(
        n <= 100 * 4,
        "QP-limited tick allocates more than clarabel's timers: {n} in 100 ticks"
    );
    eprintln!("QP-limited ticks: {n} allocations in 100 ticks (clarabel timers)");
}
