//! Blocking on a [`WaitSet`] and termination (module docs, *Waiting, draining and
//! termination*): one wait turn classified as a [`Turn`], and the process-wide termination latch
//! that survives iceoryx2 consuming its signal flag.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use super::error::{iox, IpcError};
use super::services::Svc;

/// A WaitSet that reports SIGINT/SIGTERM (iceoryx2's default signal handling).
pub fn waitset() -> Result<WaitSet<Svc>, IpcError> {
    WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<Svc>()
        .map_err(iox("create waitset"))
}

/// Outcome of one [`wait_turn`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// At least one attachment fired and the callback ran.
    Handled,
    /// The timeout passed without any event.
    TimedOut,
    /// SIGINT or SIGTERM: finish the loop, publish a final sample/event, drop the ports.
    Terminate,
    /// The callback returned `CallbackProgression::Stop`.
    Stopped,
}

/// The termination latch: set on the first SIGINT/SIGTERM seen (or [`request_termination`]),
/// never cleared, because iceoryx2 forgets a signal once it has reported it.
pub(super) static TERMINATION: AtomicBool = AtomicBool::new(false);

/// Waits once on `ws` for at most `timeout`, running `on_event` for every fired attachment
/// (which must drain what fired, see [`Inlet::drain`](super::Inlet::drain)), and classifies the outcome.
///
/// A termination request is latched, so [`termination_requested`] stays true afterwards (iceoryx2
/// itself forgets the signal once it has reported it). An `Interrupt` from some other signal is
/// not a termination: it is reported as `TimedOut` (spurious wake-up) after checking the flag.
pub fn wait_turn<F>(
    ws: &WaitSet<Svc>,
    node: &Node<Svc>,
    timeout: Duration,
    mut on_event: F,
) -> Result<Turn, IpcError>
where
    F: FnMut(WaitSetAttachmentId<Svc>) -> CallbackProgression,
{
    if TERMINATION.load(Ordering::Relaxed) {
        return Ok(Turn::Terminate);
    }
    let mut fired = false;
    let result = ws
        .wait_and_process_once_with_timeout(
            |id| {
                fired = true;
                on_event(id)
            },
            timeout,
        )
        .map_err(iox("wait on waitset"))?;
    Ok(match result {
        WaitSetRunResult::TerminationRequest => {
            TERMINATION.store(true, Ordering::Relaxed);
            Turn::Terminate
        }
        WaitSetRunResult::Interrupt => {
            if termination_requested(node) {
                Turn::Terminate
            } else if fired {
                Turn::Handled
            } else {
                Turn::TimedOut
            }
        }
        WaitSetRunResult::StopRequest => Turn::Stopped,
        WaitSetRunResult::AllEventsHandled if fired => Turn::Handled,
        WaitSetRunResult::AllEventsHandled => Turn::TimedOut,
    })
}

/// Sticky check for SIGINT/SIGTERM; cheap (no syscall), so a loop that sleeps by other means
/// (the plant's absolute-deadline sleep) calls it once per cycle.
pub fn termination_requested(node: &Node<Svc>) -> bool {
    if TERMINATION.load(Ordering::Relaxed) {
        return true;
    }
    // wait(ZERO) checks iceoryx2's (consumed-on-read) signal flag and does not sleep.
    if let Err(NodeWaitFailure::TerminationRequest) = node.wait(Duration::ZERO) {
        TERMINATION.store(true, Ordering::Relaxed);
    }
    TERMINATION.load(Ordering::Relaxed)
}

/// Marks the process as terminating, as if SIGTERM had arrived (e.g. on a fatal input error,
/// so every loop takes its normal shutdown path).
pub fn request_termination() {
    TERMINATION.store(true, Ordering::Relaxed);
}
