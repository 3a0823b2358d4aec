//! The node every process creates first, in its run.

use std::sync::atomic::Ordering;
use std::time::Duration;

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;

use super::error::{iox, IpcError};
use super::services::{config, RunId, Svc, SERVICE_ROOT};
use super::stale::{cleanup_stale_runs, restrict_management_segment};
use super::waiting::TERMINATION;
use wire::Role;

/// Creates the node of `role` in `run`.
///
/// Besides creating the node this removes stale resources of dead processes (same run by
/// iceoryx2 itself, other runs by [`cleanup_stale_runs`]) and installs iceoryx2's termination
/// signal handler right away, so SIGINT during start-up is reported instead of killing the
/// process with its resources half created.
pub fn create_node(run: &RunId, role: Role) -> Result<Node<Svc>, IpcError> {
    let cfg = config(run)?;
    let name =
        NodeName::new(&format!("{SERVICE_ROOT}-{}", role.as_str())).map_err(iox("node name"))?;
    let node = NodeBuilder::new()
        .name(&name)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<Svc>()
        .map_err(iox(format!("create {role} node for run {run}")))?;
    // Installs the signal handler (lazy in iceoryx2) without sleeping: wait(ZERO) only checks.
    if let Err(NodeWaitFailure::TerminationRequest) = node.wait(Duration::ZERO) {
        TERMINATION.store(true, Ordering::Relaxed);
    }
    restrict_management_segment(run);
    let _ = cleanup_stale_runs(Some(run));
    Ok(node)
}
