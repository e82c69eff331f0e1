//! SIGINT and SIGTERM (Ctrl-C; Slurm's time limit, preemption and `scancel`): a flag that
//! the long loops poll, so a training checkpoints and releases its [`super::lock::RunLock`]
//! before the process exits with the conventional code 128 + signal (130, 143).
//!
//! [`install`] (the command line calls it once) sets the handlers, which only record the
//! signal, and starts a watchdog thread: once a signal has come, the process exits after every
//! held lock is released (and one more second for the caller's own exit), after
//! [`GRACE_SECONDS`] at the latest, or at once on a second signal; the watchdog removes the
//! locks still held before it exits. Without [`install`] nothing changes.

use std::sync::atomic::{AtomicI32, AtomicU32, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The longest the watchdog waits after a signal before it exits, seconds (Slurm sends SIGKILL
/// 30 s after SIGTERM by default: `KillWait`).
pub const GRACE_SECONDS: u64 = 10;

static SIGNAL: AtomicI32 = AtomicI32::new(0);
static COUNT: AtomicU32 = AtomicU32::new(0);

/// The first SIGINT or SIGTERM this process received, if any.
pub fn received() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The name of signal `sig` (`SIGINT`, `SIGTERM`, else `signal N`).
pub fn name(sig: i32) -> String {
    match sig {
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        s => format!("signal {s}"),
    }
}

/// The conventional exit code after signal `sig`: 128 + `sig`.
pub fn exit_code(sig: i32) -> u8 {
    u8::try_from(128 + sig.clamp(0, 127)).unwrap_or(u8::MAX)
}

#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    // async-signal-safe: lock-free atomics only
    let _ = SIGNAL.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst);
    COUNT.fetch_add(1, Ordering::SeqCst);
}

/// Installs the SIGINT and SIGTERM handlers and the watchdog (module docs); later calls do
/// nothing.
pub fn install() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        #[cfg(unix)]
        for sig in [libc::SIGINT, libc::SIGTERM] {
            // SAFETY: a zeroed `sigaction` is a valid value; the handler only touches atomics,
            // which is async-signal-safe.
            unsafe {
                let mut sa: libc::sigaction = std::mem::zeroed();
                sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
                sa.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut sa.sa_mask);
                libc::sigaction(sig, &sa, std::ptr::null_mut());
            }
        }
        let _ = std::thread::Builder::new()
            .name("signal-watchdog".into())
            .spawn(watchdog);
    });
}

fn watchdog() {
    let sig = loop {
        if let Some(s) = received() {
            break s;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let t0 = Instant::now();
    let mut unlocked_since: Option<Instant> = None;
    loop {
        let unlocked = super::lock::held_locks().is_empty();
        if !unlocked {
            unlocked_since = None;
        } else if unlocked_since.is_none() {
            unlocked_since = Some(Instant::now());
        }
        if COUNT.load(Ordering::SeqCst) >= 2
            || t0.elapsed() >= Duration::from_secs(GRACE_SECONDS)
            || unlocked_since.is_some_and(|t| t.elapsed() >= Duration::from_secs(1))
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    super::lock::release_all();
    eprintln!(
        "error: interrupted by {}; run locks released, exiting with code {}",
        name(sig),
        exit_code(sig)
    );
    std::process::exit(i32::from(exit_code(sig)));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conventional_exit_codes() {
        assert_eq!(exit_code(2), 130);
        assert_eq!(exit_code(15), 143);
        assert_eq!(name(15), "SIGTERM");
    }
}
