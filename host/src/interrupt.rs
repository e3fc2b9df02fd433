//! SIGINT / SIGTERM / SIGHUP while the device holds state for this host.
//!
//! The CLI calls [`install`] once at start. A signal that arrives while no [`Guard`]
//! is alive ends the process at once with exit code 128 + the signal number (what
//! the default action shows a shell: 130 for Ctrl-C, 143 for SIGTERM). While a guard
//! is alive (the [`Client`](crate::Client) holds one from `InjectBegin` until the
//! frame's features arrive) the first signal only marks the process interrupted: the
//! client sees it within one port read (at most 50 ms), sends `InjectAbort` so that
//! the device is idle again, and returns [`HostError::Interrupted`](crate::HostError);
//! the CLI then exits 128 + signal. A second signal, or [`GRACE`] without the process
//! having exited, ends it at once.
//!
//! SIGKILL cannot be caught: a killed host leaves its injection open until the next
//! session's `Hello` or the device's inactivity timeout
//! ([`INJECT_IDLE_TIMEOUT_MS`](threadcam_protocol::INJECT_IDLE_TIMEOUT_MS)) ends it.

use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};
use std::time::Duration;

/// How long a guarded process may take to clean up after the first signal.
pub const GRACE: Duration = Duration::from_secs(3);

/// The first signal received while guarded (0: none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// Live [`Guard`]s.
static GUARDS: AtomicUsize = AtomicUsize::new(0);

/// Handles SIGINT, SIGTERM and SIGHUP as the module docs say, on a thread of its
/// own. Call once; without it signals keep their default action (the library's
/// clients then never see an interruption).
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])?;
    std::thread::Builder::new()
        .name("threadcam-signals".into())
        .spawn(move || {
            for sig in signals.forever() {
                let guarded = GUARDS.load(Ordering::SeqCst) > 0;
                if guarded
                    && SIGNAL
                        .compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst)
                        .is_ok()
                {
                    std::thread::spawn(move || {
                        std::thread::sleep(GRACE);
                        std::process::exit(128 + sig);
                    });
                    continue;
                }
                eprintln!("threadcam: interrupted by signal {sig}");
                std::process::exit(128 + sig);
            }
        })?;
    Ok(())
}

/// The signal that interrupted a guarded operation, if one did.
pub fn pending() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// While alive, a signal interrupts instead of killing (see the module docs).
#[derive(Debug)]
pub struct Guard(());

impl Guard {
    /// Takes a guard.
    pub fn new() -> Guard {
        GUARDS.fetch_add(1, Ordering::SeqCst);
        Guard(())
    }
}

impl Default for Guard {
    fn default() -> Self {
        Guard::new()
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        GUARDS.fetch_sub(1, Ordering::SeqCst);
    }
}
