//! The signals that end a run cleanly: every signal a user can send whose default action
//! would kill the process at once (SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM
//! and the rest of POSIX's terminating signals) only sets a flag, which the drive loop (or a
//! campaign's pool) polls: it then stops the robot, flushes its logs and writes its metrics, as
//! for Ctrl-C.
//!
//! Left out on purpose: SIGKILL and SIGSTOP (they cannot be caught), the fault signals
//! (SIGSEGV, SIGBUS, SIGILL, SIGFPE, SIGTRAP, SIGSYS, SIGABRT: the process is broken, a flag
//! would hide it), and SIGPIPE, which Rust's runtime ignores from the start (a write to a
//! closed pipe is an error the writer sees, never a death). Linux's own SIGPWR and SIGSTKFLT
//! are left out too: their numbers differ between architectures and signal-hook names neither.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use signal_hook::consts::signal as sig;

/// A signal that could not be caught.
#[derive(Debug, thiserror::Error)]
#[error("cannot catch {name}: {source}")]
pub struct StopSignalError {
    /// The signal's name (`SIGQUIT`).
    pub name: &'static str,
    /// Why.
    pub source: std::io::Error,
}

/// The signals ctrlc's `termination` feature catches (Ctrl-C, SIGTERM, SIGHUP).
#[cfg(unix)]
pub const CTRLC_SIGNALS: &[(i32, &str)] = &[
    (sig::SIGINT, "SIGINT"),
    (sig::SIGTERM, "SIGTERM"),
    (sig::SIGHUP, "SIGHUP"),
];

/// Every other signal whose default action kills the process and that a user can send
/// (`kill -QUIT`, `kill -USR1`, a shell's `timeout -s ALRM`, a CPU or file size limit).
#[cfg(unix)]
pub const OTHER_ENDING_SIGNALS: &[(i32, &str)] = &[
    (sig::SIGQUIT, "SIGQUIT"),
    (sig::SIGUSR1, "SIGUSR1"),
    (sig::SIGUSR2, "SIGUSR2"),
    (sig::SIGALRM, "SIGALRM"),
    (sig::SIGVTALRM, "SIGVTALRM"),
    (sig::SIGPROF, "SIGPROF"),
    (sig::SIGXCPU, "SIGXCPU"),
    // With a handler, a write past the file size limit fails (EFBIG) and the drive ends on
    // that error, metrics written, instead of dying mid-write.
    (sig::SIGXFSZ, "SIGXFSZ"),
    (sig::SIGIO, "SIGIO"),
];

/// The signals ctrlc catches on other systems.
#[cfg(not(unix))]
pub const CTRLC_SIGNALS: &[(i32, &str)] = &[(sig::SIGINT, "SIGINT"), (sig::SIGTERM, "SIGTERM")];

/// No other catchable ending signals off Unix.
#[cfg(not(unix))]
pub const OTHER_ENDING_SIGNALS: &[(i32, &str)] = &[];

/// Set `flag` on each of `signals` from now on (for the life of the process); the signal then
/// no longer kills. Several flags may share a signal: each is set.
pub fn set_on(
    flag: &Arc<AtomicBool>,
    signals: &[(i32, &'static str)],
) -> Result<(), StopSignalError> {
    for &(s, name) in signals {
        signal_hook::flag::register(s, flag.clone())
            .map_err(|source| StopSignalError { name, source })?;
    }
    Ok(())
}

/// A flag set by any ending signal from now on: [`CTRLC_SIGNALS`] and
/// [`OTHER_ENDING_SIGNALS`].
pub fn stop_flag() -> Result<Arc<AtomicBool>, StopSignalError> {
    let flag = Arc::new(AtomicBool::new(false));
    set_on(&flag, CTRLC_SIGNALS)?;
    set_on(&flag, OTHER_ENDING_SIGNALS)?;
    Ok(flag)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ending_signals_are_catchable_and_each_named_once() {
        let all: Vec<_> = CTRLC_SIGNALS.iter().chain(OTHER_ENDING_SIGNALS).collect();
        for (k, (s, name)) in all.iter().enumerate() {
            assert!(!signal_hook::consts::FORBIDDEN.contains(s), "{name}");
            assert!(all[..k].iter().all(|(t, _)| t != s), "{name} twice");
        }
        assert!(all.iter().all(|(s, _)| *s != sig::SIGPIPE));
    }
}
