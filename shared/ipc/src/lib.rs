//! Inter-process plumbing: run isolation, service names, QoS, nodes, typed ports, the start-up
//! handshake and termination, all on iceoryx2 0.10 (zero-copy shared memory, `ipc::Service`).
//!
//! # Services
//!
//! Four topics, each a publish-subscribe service with an event service of the *same name* beside
//! it (iceoryx2 keys services by name and messaging pattern, so the two do not clash). A sender
//! publishes the sample and then notifies; a receiver blocks on a [`WaitSet`] attached to the
//! event service's listener, so nobody polls.
//!
//! | topic    | payload                         | publishers              | subscribers               |
//! |----------|---------------------------------|-------------------------|---------------------------|
//! | `state`  | [`StateSample`]                 | plant                   | controller, supervisor    |
//! | `torque` | [`TorqueSample`]                | controller              | plant, supervisor         |
//! | `gains`  | [`GainSample`]                  | supervisor              | controller                |
//! | `events` | [`EventSample`]                 | plant, controller, supervisor | supervisor          |
//!
//! [`StateSample`]: wire::StateSample
//! [`TorqueSample`]: wire::TorqueSample
//! [`GainSample`]: wire::GainSample
//! [`EventSample`]: wire::EventSample
//!
//! Names are `clmr/<run_id>/<topic>`, and every iceoryx2 file and shared-memory segment of a run
//! carries the prefix `clmr_<run_id>_` ([`config`]). Either alone keeps two stacks apart; both
//! together also mean a tool listing services of one run never sees another's, and a run's
//! leftovers can be found by name ([`cleanup_stale_runs`]).
//!
//! # QoS ([`qos()`]: one function for creators and openers)
//!
//! In iceoryx2 the first process creates a service with its QoS and every later one *opens* it,
//! the QoS then acting as minimum requirements (and `enable_safe_overflow` as an exact match).
//! All processes call [`open_pubsub`]/[`open_event`], which take every value from [`qos()`] and use
//! `open_or_create`, so start order never matters and a mismatch is impossible by construction.
//!
//! * **Safe overflow on, everywhere.** A full subscriber buffer overwrites its *oldest* sample;
//!   the publisher never blocks and never fails. The plant is the loop's clock and must not stall
//!   because a reader (the supervisor writing MCAP, a stalled VM) is slow: a slow reader loses
//!   samples instead, and counts them by `seq` ([`InletStats::lost`]). Publishers are also set to
//!   `BackpressureStrategy::DiscardData` so that even a future non-overflowing service would drop
//!   rather than block.
//! * **`state`/`torque`: buffer 1024, history 0.** 1024 samples are ~1 s at 1 kHz: the supervisor
//!   may be several host stalls (80-175 ms each) late without losing a sample. History 0 because a
//!   late-joining or restarted controller must never act on an old state; the handshake below
//!   guarantees no sample is sent before the regular readers exist.
//! * **`gains`: buffer 256, history 1.** A controller that starts (or is restarted) after the
//!   supervisor's last handover still gets the current gain set. The controller applies the
//!   newest and drops the rest, so overflow there is harmless.
//! * **`events`: buffer 256, history 8.** Events are rare; history lets a late supervisor read the
//!   lifecycle events published before it connected (delivered on the sender's next send or
//!   [`Outlet::refresh`]).
//! * **Port counts** leave room for a dead process's ports that are not yet cleaned up while its
//!   replacement starts (the supervisor restarts a hung controller) and for tools: 8 subscribers,
//!   2-8 publishers, 16 nodes, 8 listeners and 8 notifiers per event service.
//!
//! # Start-up handshake
//!
//! With history 0 a sample published before a subscriber exists is lost to it, so the plant must
//! not publish its first state before its readers are connected. Every port is created with the
//! process's [`Role`] as its iceoryx2 port name, which the service's dynamic configuration (shared
//! memory) lists; readiness is therefore observable without the peer's cooperation:
//!
//! 1. Each process creates its node ([`create_node`]) and all its ports ([`PlantPorts::open`],
//!    [`ControllerPorts::open`], [`SupervisorPorts::open`]): listeners before subscribers, so a
//!    visible subscriber implies its wake-up listener exists too.
//! 2. It publishes its ready event (`EventKind::{Plant,Controller,Supervisor}Ready`) on `events`
//!    (`announce_ready`) for the record; the supervisor logs them.
//! 3. The plant calls [`PlantPorts::await_peers`] (generally [`await_ports`]): it polls the
//!    dynamic configuration every 2 ms until every port of every required peer ([`role_ports`])
//!    is present, re-checks after removing dead nodes (a killed process's stale port must not pass
//!    for a live one), and fails after the timeout with [`IpcError::HandshakeTimeout`] naming each
//!    missing port. SIGINT/SIGTERM during the wait returns [`IpcError::Terminated`].
//! 4. The plant publishes `Started`, then its first state.
//!
//! Since a publisher connects to every subscriber listed in the dynamic configuration on each
//! send, and a notifier to every listener on each notify, "listed" means "will receive". This
//! works in any start order; the controller and supervisor need no waiting of their own (their
//! publishers connect on their first send).
//!
//! # Waiting, draining and termination
//!
//! A [`WaitSet`] only reports that a listener's fd is readable; it does not consume the
//! notification. The callback must drain the listener or the next wait returns at once (a busy
//! loop). [`Inlet::drain`] drains the wake-ups *first* and then takes every sample, so a sample
//! that arrives in between is never stranded without a wake-up.
//!
//! With the default `SignalHandlingMode::HandleTerminationRequests`, iceoryx2 installs a handler
//! for SIGINT/SIGTERM (and other non-fatal signals, see gotchas below) and reports them as
//! `WaitSetRunResult::TerminationRequest` (or `Interrupt` when the signal broke the wait) and as
//! `NodeWaitFailure::TerminationRequest` from `Node::wait`. iceoryx2's flag is *consumed* by the
//! check, so this module latches it: [`wait_turn`] maps every outcome to a [`Turn`], and
//! [`termination_requested`] is a sticky check the plant's sleep loop calls once per cycle.
//!
//! ```no_run
//! # use ipc::*;
//! # fn main() -> Result<(), IpcError> {
//! let run = RunId::new("demo")?;
//! init_logging();
//! let node = create_node(&run, Role::Controller)?;
//! let ports = ControllerPorts::open(&node, &run)?;
//! ports.announce_ready()?;
//! let ws = waitset()?;
//! let state_guard = ws.attach_notification(&ports.state).map_err(iox("attach state"))?;
//! loop {
//!     let turn = wait_turn(&ws, &node, std::time::Duration::from_millis(500), |id| {
//!         if id.has_event_from(&state_guard) {
//!             let _ = ports.state.drain(|s| { /* compute and send a torque */ let _ = s; });
//!         }
//!         CallbackProgression::Continue
//!     })?;
//!     match turn {
//!         Turn::Handled | Turn::TimedOut => {}
//!         Turn::Terminate | Turn::Stopped => break,
//!     }
//! }
//! # Ok(()) }
//! ```
//!
//! # Stale resources
//!
//! A process killed with SIGKILL leaves its node, ports and segments behind. [`create_node`] has
//! iceoryx2 remove dead nodes of the same prefix (`cleanup_dead_nodes_on_creation`), and, because
//! a new run has a new prefix and would never see them, also sweeps the dead nodes of *other*
//! `clmr_` prefixes ([`cleanup_stale_runs`]); the segments such a run leaves in /dev/shm go
//! once none of its nodes is left and they are older than [`STALE_RUN_AGE`] (60 s;
//! `CLMR_STALE_AGE_S` overrides it). A run that ends cleanly leaves nothing: the supervisor
//! removes its prefix's management segment ([`remove_run_leftovers`]) after the last node of the
//! run is gone, and a visitor that finds no process of the run (`supervisor gains` on a run that
//! has ended) removes what its own node re-created ([`remove_leftovers_if_ended`]). Every file of a run is user-only: [`create_node`] narrows the management
//! segment, which iceoryx2 creates 0666, to 0600.
//!
//! # iceoryx2 0.10 gotchas
//!
//! * `Listener::try_wait(|EventActivation { id, count }| ..)` (and `timed_wait`,
//!   `blocking_wait`) replace 0.9's `try_wait_all(|EventId| ..)`/`try_wait_one()`.
//! * Dead-node cleanup is a method of a live node: `node.try_cleanup_dead_nodes()` /
//!   `node.blocking_cleanup_dead_nodes(timeout)` (0.9: `Node::try_cleanup_dead_nodes(&config)`,
//!   0.8: `Node::cleanup_dead_nodes(&config)`); `NodeBuilder::create` runs it when
//!   `global.node.cleanup_dead_nodes_on_creation` is set (the default), for its own prefix only.
//! * Ports have names (`.name(&PortName)` on every port builder, new in 0.10) and the dynamic
//!   config lists them (`list_subscribers`, `list_listeners`, ... with `*_name` and `node_id`).
//! * Payloads must be `ZeroCopySend` (the derive insists on `#[repr(C)]`; `#[type_name(..)]`
//!   fixes the cross-process type name); publishers take `backpressure_strategy` (0.9+, formerly
//!   `unable_to_deliver_strategy`).
//! * History reaches a late subscriber only when the *publisher* next updates its connections
//!   (on send or `update_connections()`), never on the subscriber's side: see [`Outlet::refresh`].
//! * Each prefix leaves a persistent 16-byte `..._node.0_10_0.global_mgmt` segment in /dev/shm
//!   even after a clean exit (the node-id counter), created with global access (0666):
//!   [`remove_run_leftovers`] removes a finished run's, [`cleanup_stale_runs`] old ones.
//! * The signal handler is installed lazily on the first termination check, and the flag is
//!   cleared by every check; [`create_node`] installs it at once so a SIGINT during start-up is
//!   not fatal. Once installed it also catches SIGTSTP, SIGCONT, SIGQUIT, SIGUSR1 and others:
//!   Ctrl-Z no longer suspends the process.
//! * `WaitSet::wait_and_process_once_with_timeout` allocates a small `Vec` per call; harmless
//!   at 1 kHz but not allocation-free.

pub mod controller_env;
mod error;
mod handshake;
mod node;
mod options;
pub mod os;
mod ports;
mod provenance;
mod qos;
mod services;
mod stale;
mod waiting;

pub use error::{iox, IpcError};
pub use handshake::{
    await_peers, await_ports, role_ports, PortKind, PortSpec, DEFAULT_HANDSHAKE_TIMEOUT,
};
pub use node::create_node;
pub use options::ProcessOptions;
pub use ports::{
    ControllerPorts, Inlet, InletStats, Outlet, PlantPorts, SupervisorPorts, WireSample,
};
pub use provenance::{Launcher, Provenance, PublisherRule};
pub use qos::{open_event, open_pubsub, qos, Qos};
pub use services::{
    config, init_logging, service_name, RunId, StackNode, Svc, Topic, LOG_ENV, MAX_RUN_ID_LEN,
    PREFIX_ROOT, SERVICE_ROOT,
};
pub use stale::{
    cleanup_stale_runs, remove_leftovers_if_ended, remove_run_leftovers, run_files,
    run_has_live_nodes, stale_run_age, StaleCleanup, STALE_AGE_ENV, STALE_RUN_AGE,
};
pub use waiting::{request_termination, termination_requested, wait_turn, waitset, Turn};
pub use wire::Role;

pub use iceoryx2::prelude::{CallbackProgression, WaitSet, WaitSetAttachmentId};
