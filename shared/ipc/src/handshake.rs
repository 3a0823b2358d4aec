//! The start-up handshake (module docs, *Start-up handshake*): which ports make each role ready
//! as a reader, and the wait until every one of them is listed in its service's dynamic
//! configuration.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;

use super::error::IpcError;
use super::qos::{open_event, open_pubsub};
use super::services::{service_name, RunId, Svc, Topic};
use super::waiting::{termination_requested, TERMINATION};
use wire::{EventSample, GainSample, Role, StateSample, TorqueSample};

/// Default time the plant waits for its peers. Generous because the host stalls the VM for up to
/// 175 ms and the supervisor starts the processes one after another.
pub const DEFAULT_HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// Poll period of the handshake.
const HANDSHAKE_POLL: Duration = Duration::from_millis(2);

/// Kind of port, for [`PortSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PortKind {
    /// A publisher on the pub-sub service.
    Publisher,
    /// A subscriber on the pub-sub service.
    Subscriber,
    /// A notifier on the event service.
    Notifier,
    /// A listener on the event service.
    Listener,
}

/// A port the handshake waits for: `role` has a port of `kind` on `topic`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PortSpec {
    /// Whose port (its port name).
    pub role: Role,
    /// Which topic.
    pub topic: Topic,
    /// Which kind.
    pub kind: PortKind,
}

const fn spec(role: Role, topic: Topic, kind: PortKind) -> PortSpec {
    PortSpec { role, topic, kind }
}

/// The ports that make `role` ready *as a reader*: the subscribers and listeners through which it
/// must not miss a sample. (Its publishers connect on their first send, so nobody waits for them.)
pub const fn role_ports(role: Role) -> &'static [PortSpec] {
    match role {
        Role::Plant => PLANT_READERS,
        Role::Controller => CONTROLLER_READERS,
        Role::Supervisor => SUPERVISOR_READERS,
    }
}

const PLANT_READERS: &[PortSpec] = &[
    spec(Role::Plant, Topic::Torque, PortKind::Listener),
    spec(Role::Plant, Topic::Torque, PortKind::Subscriber),
];

const CONTROLLER_READERS: &[PortSpec] = &[
    spec(Role::Controller, Topic::State, PortKind::Listener),
    spec(Role::Controller, Topic::State, PortKind::Subscriber),
    spec(Role::Controller, Topic::Gains, PortKind::Listener),
    spec(Role::Controller, Topic::Gains, PortKind::Subscriber),
];

const SUPERVISOR_READERS: &[PortSpec] = &[
    spec(Role::Supervisor, Topic::State, PortKind::Listener),
    spec(Role::Supervisor, Topic::State, PortKind::Subscriber),
    spec(Role::Supervisor, Topic::Torque, PortKind::Listener),
    spec(Role::Supervisor, Topic::Torque, PortKind::Subscriber),
    spec(Role::Supervisor, Topic::Events, PortKind::Listener),
    spec(Role::Supervisor, Topic::Events, PortKind::Subscriber),
    spec(Role::Supervisor, Topic::Gains, PortKind::Listener),
    spec(Role::Supervisor, Topic::Gains, PortKind::Subscriber),
];

/// Blocks until every port in `wanted` is listed in its service's dynamic configuration, or
/// `timeout` passes ([`IpcError::HandshakeTimeout`] naming what is missing), or SIGINT/SIGTERM
/// ([`IpcError::Terminated`]). The wire type of each topic is fixed, so any process can check.
pub fn await_ports(
    node: &Node<Svc>,
    run: &RunId,
    wanted: &[PortSpec],
    timeout: Duration,
) -> Result<(), IpcError> {
    let state = open_pubsub::<StateSample>(node, run, Topic::State)?;
    let torque = open_pubsub::<TorqueSample>(node, run, Topic::Torque)?;
    let gains = open_pubsub::<GainSample>(node, run, Topic::Gains)?;
    let events = open_pubsub::<EventSample>(node, run, Topic::Events)?;
    let ev = Topic::ALL.map(|t| open_event(node, run, t));
    let mut ev_services = Vec::with_capacity(4);
    for e in ev {
        ev_services.push(e?);
    }
    let event_of = |t: Topic| &ev_services[Topic::ALL.iter().position(|x| *x == t).unwrap_or(0)];

    let present = |p: &PortSpec| -> bool {
        let want = p.role.as_str().as_bytes();
        let mut found = false;
        let mut check = |name: &PortName| {
            if name.as_bytes() == want {
                found = true;
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        };
        match p.kind {
            PortKind::Subscriber | PortKind::Publisher => {
                macro_rules! scan {
                    ($svc:expr) => {{
                        let dc = $svc.dynamic_config();
                        if p.kind == PortKind::Subscriber {
                            dc.list_subscribers(|d| check(&d.subscriber_name));
                        } else {
                            dc.list_publishers(|d| check(&d.publisher_name));
                        }
                    }};
                }
                match p.topic {
                    Topic::State => scan!(state),
                    Topic::Torque => scan!(torque),
                    Topic::Gains => scan!(gains),
                    Topic::Events => scan!(events),
                }
            }
            PortKind::Listener => event_of(p.topic)
                .dynamic_config()
                .list_listeners(|d| check(&d.listener_name)),
            PortKind::Notifier => event_of(p.topic)
                .dynamic_config()
                .list_notifiers(|d| check(&d.notifier_name)),
        }
        found
    };

    let start = Instant::now();
    loop {
        let missing: Vec<&PortSpec> = wanted.iter().filter(|p| !present(p)).collect();
        if missing.is_empty() {
            // A port of a process killed since our node was created still looks present: remove
            // dead nodes and look once more before declaring the peers ready.
            if node.try_cleanup_dead_nodes().cleanups == 0 {
                return Ok(());
            }
            continue;
        }
        let waited = start.elapsed();
        if waited >= timeout {
            return Err(IpcError::HandshakeTimeout {
                run: run.to_string(),
                waited_ms: waited.as_millis() as u64,
                missing: missing
                    .iter()
                    .map(|p| {
                        format!("{} {:?} on {}", p.role, p.kind, service_name(run, p.topic))
                            .to_lowercase()
                    })
                    .collect(),
            });
        }
        match node.wait(HANDSHAKE_POLL) {
            Ok(()) => {}
            Err(NodeWaitFailure::TerminationRequest) => {
                TERMINATION.store(true, Ordering::Relaxed);
                return Err(IpcError::Terminated);
            }
            Err(NodeWaitFailure::Interrupt) => {
                if termination_requested(node) {
                    return Err(IpcError::Terminated);
                }
            }
        }
        if TERMINATION.load(Ordering::Relaxed) {
            return Err(IpcError::Terminated);
        }
    }
}

/// [`await_ports`] for every reader port of each role in `peers` ([`role_ports`]).
pub fn await_peers(
    node: &Node<Svc>,
    run: &RunId,
    peers: &[Role],
    timeout: Duration,
) -> Result<(), IpcError> {
    let wanted: Vec<PortSpec> = peers
        .iter()
        .flat_map(|r| role_ports(*r).iter().copied())
        .collect();
    await_ports(node, run, &wanted, timeout)
}
