//! SIGINT and SIGTERM during a run: the first one is only recorded, so that the run loop
//! finishes the current step and stops cleanly (checkpoint, last frame, `summary.json` with
//! status `"interrupted"`); a second one of the same kind ends the process at once (the
//! handler puts the default action back).

use std::sync::atomic::{AtomicI32, Ordering};

/// The first signal received (0: none).
static RECEIVED: AtomicI32 = AtomicI32::new(0);

#[cfg(unix)]
extern "C" fn on_signal(signal: libc::c_int) {
    // only async-signal-safe calls here: an atomic store and signal(2)
    let _ = RECEIVED.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
    // SAFETY: resetting a signal's disposition to its default is async-signal-safe.
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
    }
}

/// Record SIGINT and SIGTERM instead of dying (for the `mpmice` binary; a library user
/// decides for itself).
pub fn install() {
    #[cfg(unix)]
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let handler: extern "C" fn(libc::c_int) = on_signal;
        // SAFETY: the handler only stores to an atomic and calls signal(2).
        unsafe {
            libc::signal(signal, handler as libc::sighandler_t);
        }
    }
}

/// The signal that asked the run to stop, if any.
pub fn received() -> Option<i32> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The name of a signal number (`SIGINT`, `SIGTERM`, else `signal N`).
pub fn name(signal: i32) -> String {
    match signal {
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        s => format!("signal {s}"),
    }
}
