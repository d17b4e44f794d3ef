//! Whether this process may take what the bench's real-time set-up asks for
//! ([`crate::realtime::setup`]): SCHED_FIFO at the bench's priority, and `mlockall`. Each is
//! tried and undone at once.
#![allow(unsafe_code)]

use serde::Serialize;

/// The bench's SCHED_FIFO priority (as [`crate::realtime::setup`] asks).
pub const BENCH_PRIORITY: i32 = 80;

/// What was granted; `Err` holds the system's reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Privileges {
    /// SCHED_FIFO at [`BENCH_PRIORITY`].
    pub sched_fifo: Result<(), String>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub mlockall: Result<(), String>,
}

/// Tries SCHED_FIFO (on a thread of its own, which then ends) and `mlockall` (undone with
/// `munlockall`).
pub fn probe() -> Privileges {
    let sched_fifo = std::thread::spawn(|| {
        let param = libc::sched_param {
            sched_priority: BENCH_PRIORITY,
        };
        // SAFETY: sets the calling thread's policy with a valid parameter; the thread ends
        // right after, and is set back to SCHED_OTHER before that all the same.
        let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if r != 0 {
            return Err(std::io::Error::last_os_error().to_string());
        }
        let other = libc::sched_param { sched_priority: 0 };
        // SAFETY: as above.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &other) };
        Ok(())
    })
    .join()
    .unwrap_or_else(|_| Err("the probing thread panicked".into()));
    // SAFETY: plain libc calls on this process; munlockall undoes a granted mlockall.
    let mlockall = unsafe {
        if libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) == 0 {
            libc::munlockall();
            Ok(())
        } else {
            Err(std::io::Error::last_os_error().to_string())
        }
    };
    Privileges {
        sched_fifo,
        mlockall,
    }
}
