//! The error of every IPC call, and the adapter that keeps iceoryx2's error as its source.

/// Errors of this module. iceoryx2 errors are kept as the source, with what was being done.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// A run id that cannot be used in service names and file prefixes.
    #[error("invalid run id {id:?}: {reason}")]
    InvalidRunId {
        /// The offending id.
        id: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {context}: {source}")]
    Iceoryx {
        /// What was being done.
        context: String,
        /// The iceoryx2 error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// The peers did not show up in time.
    #[error(
        "handshake timed out after {waited_ms} ms on run {run:?}; missing: {}",
        missing.join(", ")
    )]
    HandshakeTimeout {
        /// The run.
        run: String,
        /// How long it waited.
        waited_ms: u64,
        /// Every missing port, as `<role> <kind> on <service>`.
        missing: Vec<String>,
    },
    /// SIGINT or SIGTERM arrived while waiting.
    #[error("termination requested (SIGINT/SIGTERM)")]
    Terminated,
}

/// Wraps an iceoryx2 error with what was being done: `.map_err(iox("open state"))`.
/// The context is converted only on error, so the hot path (send, receive) never allocates.
pub fn iox<E, C>(context: C) -> impl FnOnce(E) -> IpcError
where
    E: std::error::Error + Send + Sync + 'static,
    C: Into<String>,
{
    move |e| IpcError::Iceoryx {
        context: context.into(),
        source: Box::new(e),
    }
}
