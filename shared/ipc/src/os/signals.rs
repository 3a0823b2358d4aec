//! SIGINT and SIGTERM counted, for a process that opens no iceoryx2 node. A process with a node
//! takes them through iceoryx2's handler instead (the crate docs, *Waiting, draining and
//! termination*): that handler replaces this one when the first node is created, reports a
//! signal once and not how many arrived, and also catches SIGTSTP, so Ctrl-Z would no longer
//! suspend. A process that only starts and watches others (the soak, whose runs are child
//! processes) needs the count, the first signal meaning "finish" and the second "stop now".

use std::sync::atomic::{AtomicU32, Ordering};

use nix::errno::Errno;
use nix::sys::signal::{sigaction, SaFlags, SigAction, SigHandler, SigSet, Signal};

/// SIGINT and SIGTERM received since [`count_termination_signals`].
static RECEIVED: AtomicU32 = AtomicU32::new(0);

extern "C" fn count(_: std::ffi::c_int) {
    RECEIVED.fetch_add(1, Ordering::SeqCst);
}

/// The handler for a signal could not be installed.
#[derive(Debug, thiserror::Error)]
#[error("cannot install the {signal} handler")]
pub struct SignalHandlerError {
    pub signal: Signal,
    #[source]
    pub source: Errno,
}

/// From now on SIGINT and SIGTERM no longer end the process: each is counted
/// ([`termination_signals`]). SA_RESTART, as signal(3) sets it: the system calls a signal
/// interrupts resume.
pub fn count_termination_signals() -> Result<(), SignalHandlerError> {
    let action = SigAction::new(
        SigHandler::Handler(count),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    for signal in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: `count` only increments an atomic, which is async-signal-safe; the handlers
        // it replaces are the default ones, which nothing in a process without an iceoryx2
        // node relies on.
        unsafe { sigaction(signal, &action) }
            .map_err(|source| SignalHandlerError { signal, source })?;
    }
    Ok(())
}

/// How many SIGINT and SIGTERM arrived since [`count_termination_signals`].
pub fn termination_signals() -> u32 {
    RECEIVED.load(Ordering::SeqCst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    const CHILD_ENV: &str = "CLMR_SIGNAL_COUNT_CHILD";

    /// The child of `signals_are_counted_not_fatal`: counts, then sends itself both signals.
    #[test]
    #[ignore = "run as a child process by signals_are_counted_not_fatal"]
    fn signal_child() {
        if std::env::var_os(CHILD_ENV).is_none() {
            return;
        }
        count_termination_signals().unwrap();
        for signal in [Signal::SIGINT, Signal::SIGTERM, Signal::SIGINT] {
            nix::sys::signal::raise(signal).unwrap();
        }
        println!("counted {}", termination_signals());
    }

    /// In a process of its own: a test binary's other tests may create iceoryx2 nodes, whose
    /// handler would take the signals.
    #[test]
    fn signals_are_counted_not_fatal() {
        let out = Command::new(std::env::current_exe().unwrap())
            .args([
                "os::signals::tests::signal_child",
                "--exact",
                "--ignored",
                "--nocapture",
            ])
            .env(CHILD_ENV, "1")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{:?}: {stdout}", out.status);
        assert!(stdout.contains("counted 3"), "{stdout}");
    }
}
