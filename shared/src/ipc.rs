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
//! Names are `clmr/<run_id>/<topic>`, and every iceoryx2 file and shared-memory segment of a run
//! carries the prefix `clmr_<run_id>_` ([`config`]). Either alone keeps two stacks apart; both
//! together also mean a tool listing services of one run never sees another's, and a run's
//! leftovers can be found by name ([`cleanup_stale_runs`]).
//!
//! # QoS ([`qos`]: one function for creators and openers)
//!
//! In iceoryx2 the first process creates a service with its QoS and every later one *opens* it,
//! the QoS then acting as minimum requirements (and `enable_safe_overflow` as an exact match).
//! All processes call [`open_pubsub`]/[`open_event`], which take every value from [`qos`] and use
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
//! # use shared::ipc::*;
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
//! `clmr_` prefixes ([`cleanup_stale_runs`]).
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
//!   even after a clean exit (the node-id counter); [`cleanup_stale_runs`] removes old ones.
//! * The signal handler is installed lazily on the first termination check, and the flag is
//!   cleared by every check; [`create_node`] installs it at once so a SIGINT during start-up is
//!   not fatal. Once installed it also catches SIGTSTP, SIGCONT, SIGQUIT, SIGUSR1 and others:
//!   Ctrl-Z no longer suspends the process.
//! * `WaitSet::wait_and_process_once_with_timeout` allocates a small `Vec` per call; harmless
//!   at 1 kHz but not allocation-free.

use std::cell::Cell;
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use iceoryx2::waitset::WaitSetRunResult;

pub use crate::wire::Role;
use crate::wire::{EventSample, GainSample, StateSample, TorqueSample};

pub use iceoryx2::prelude::{CallbackProgression, WaitSet, WaitSetAttachmentId};

/// The iceoryx2 service variant used by every process: inter-process, single-threaded ports.
pub type Svc = iceoryx2::service::ipc::Service;

/// A node of the stack, so processes need not name iceoryx2 types.
pub type StackNode = Node<Svc>;

/// Environment variable that sets the iceoryx2 log level (`trace`, `debug`, `info`, `warn`,
/// `error`, `fatal`). Default: `error`, because iceoryx2 warns on harmless conditions (no config
/// file, ...) and the processes' own logs are the ones to read.
pub const LOG_ENV: &str = "CLMR_IOX2_LOG";

/// First component of every service name.
pub const SERVICE_ROOT: &str = "clmr";

/// Start of every iceoryx2 file prefix; the full prefix is `clmr_<run_id>_`.
pub const PREFIX_ROOT: &str = "clmr_";

/// Longest accepted run id (iceoryx2 port names, prefixes and file names stay well in bounds).
pub const MAX_RUN_ID_LEN: usize = 48;

/// Default time the plant waits for its peers. Generous because the host stalls the VM for up to
/// 175 ms and the supervisor starts the processes one after another.
pub const DEFAULT_HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// Poll period of the handshake.
const HANDSHAKE_POLL: Duration = Duration::from_millis(2);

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

/// The id of one run of the stack; it scopes every service name and iceoryx2 file.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    /// Accepts 1 to [`MAX_RUN_ID_LEN`] ASCII letters, digits and `-`. No `_` (it delimits the
    /// run id in file prefixes, so leftovers can be attributed to their run), no `/`.
    pub fn new(id: &str) -> Result<Self, IpcError> {
        let bad = |reason| IpcError::InvalidRunId {
            id: id.to_owned(),
            reason,
        };
        if id.is_empty() {
            return Err(bad("empty"));
        }
        if id.len() > MAX_RUN_ID_LEN {
            return Err(bad("longer than 48 characters"));
        }
        if !id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
            return Err(bad("only ASCII letters, digits and '-' are allowed"));
        }
        Ok(Self(id.to_owned()))
    }

    /// A fresh id, unique on this machine: wall-clock seconds (hex) and the pid.
    pub fn generate() -> Self {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        Self(format!("{secs:x}-{}", std::process::id()))
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of this run: `clmr_<run_id>_`.
    pub fn prefix(&self) -> String {
        format!("{PREFIX_ROOT}{}_", self.0)
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::str::FromStr for RunId {
    type Err = IpcError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::new(s)
    }
}

/// The four topics of the stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// Plant state samples.
    State,
    /// Controller torque samples.
    Torque,
    /// Gain-set handovers.
    Gains,
    /// Lifecycle, fault and refusal events.
    Events,
}

impl Topic {
    /// Every topic.
    pub const ALL: [Topic; 4] = [Topic::State, Topic::Torque, Topic::Gains, Topic::Events];

    /// Last component of the service name.
    pub const fn as_str(self) -> &'static str {
        match self {
            Topic::State => "state",
            Topic::Torque => "torque",
            Topic::Gains => "gains",
            Topic::Events => "events",
        }
    }
}

/// The service name of `topic` in `run`: `clmr/<run_id>/<topic>` (pub-sub and event service).
pub fn service_name(run: &RunId, topic: Topic) -> String {
    format!("{SERVICE_ROOT}/{}/{}", run.as_str(), topic.as_str())
}

/// Every QoS value of one topic's pair of services. See the module docs for the reasoning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a publisher keeps for subscribers that connect later.
    pub history_size: usize,
    /// Samples a subscriber can queue.
    pub subscriber_max_buffer_size: usize,
    /// Samples a subscriber can hold at once (we copy out at once: small).
    pub subscriber_max_borrowed_samples: usize,
    /// Overwrite the oldest sample of a full subscriber instead of blocking or failing.
    pub enable_safe_overflow: bool,
    /// Samples a publisher can loan at once.
    pub publisher_max_loaned_samples: usize,
    /// Publishers of the pub-sub service.
    pub max_publishers: usize,
    /// Subscribers of the pub-sub service.
    pub max_subscribers: usize,
    /// Nodes that can open the pub-sub service and the event service.
    pub max_nodes: usize,
    /// Listeners of the event service.
    pub max_listeners: usize,
    /// Notifiers of the event service.
    pub max_notifiers: usize,
}

/// The QoS of `topic`: the only place any QoS value is set, used by creators and openers alike.
pub const fn qos(topic: Topic) -> Qos {
    let base = Qos {
        history_size: 0,
        subscriber_max_buffer_size: 1024,
        subscriber_max_borrowed_samples: 4,
        enable_safe_overflow: true,
        publisher_max_loaned_samples: 2,
        max_publishers: 2,
        max_subscribers: 8,
        max_nodes: 16,
        max_listeners: 8,
        max_notifiers: 8,
    };
    match topic {
        Topic::State => base,
        // A restarted controller's publisher may overlap its dead predecessor's stale one.
        Topic::Torque => Qos {
            max_publishers: 4,
            ..base
        },
        Topic::Gains => Qos {
            history_size: 1,
            subscriber_max_buffer_size: 256,
            ..base
        },
        Topic::Events => Qos {
            history_size: 8,
            subscriber_max_buffer_size: 256,
            max_publishers: 8,
            ..base
        },
    }
}

/// Sets the iceoryx2 log level from [`LOG_ENV`] (default `error`). Call once, first thing.
pub fn init_logging() {
    let level = match std::env::var(LOG_ENV)
        .map(|s| s.to_ascii_lowercase())
        .as_deref()
    {
        Ok("trace") => LogLevel::Trace,
        Ok("debug") => LogLevel::Debug,
        Ok("info") => LogLevel::Info,
        Ok("warn") | Ok("warning") => LogLevel::Warn,
        Ok("fatal") => LogLevel::Fatal,
        _ => LogLevel::Error,
    };
    set_log_level(level);
}

/// The iceoryx2 config of `run`: defaults (not a config file found on the machine, so every
/// process and CI behave alike) with the run's prefix and dead-node cleanup switched on.
pub fn config(run: &RunId) -> Result<Config, IpcError> {
    config_for_prefix(&run.prefix())
}

fn config_for_prefix(prefix: &str) -> Result<Config, IpcError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(iox(format!("prefix {prefix:?} is not a valid file name")))?;
    cfg.global.node.cleanup_dead_nodes_on_creation = true;
    cfg.global.node.cleanup_dead_nodes_on_destruction = true;
    cfg.global.service.cleanup_dead_nodes_on_open = true;
    Ok(cfg)
}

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
    let _ = cleanup_stale_runs(Some(run));
    Ok(node)
}

/// What [`cleanup_stale_runs`] removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StaleCleanup {
    /// Dead nodes whose resources were removed.
    pub dead_nodes: u64,
    /// Dead nodes that could not be removed (permissions, another process cleaning).
    pub failed: u64,
    /// Orphaned per-prefix management segments removed from /dev/shm.
    pub segments: u64,
}

/// Removes what killed processes of *other* runs left behind (their prefix differs, so iceoryx2's
/// own cleanup at node creation never sees them): dead nodes of every `clmr_` prefix found in
/// the iceoryx2 node directory, through iceoryx2's `Node::list` / `DeadNodeView`, and then the
/// persistent `global_mgmt` segment of prefixes that have no node and no other segment left and
/// are older than a minute (so a run that is just starting is never touched).
///
/// Best effort and Linux-specific (/dev/shm); never fails, returns what it did.
pub fn cleanup_stale_runs(own: Option<&RunId>) -> StaleCleanup {
    let mut out = StaleCleanup::default();
    let own_prefix = own.map(RunId::prefix);
    let node_dir = Config::default().global.node_dir();
    let node_dir = std::path::PathBuf::from(node_dir.as_string().to_string());

    let mut prefixes_with_nodes = std::collections::BTreeSet::new();
    if let Ok(entries) = std::fs::read_dir(&node_dir) {
        for entry in entries.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if let Some(prefix) = run_prefix_of(&name) {
                prefixes_with_nodes.insert(prefix.to_owned());
            }
        }
    }
    for prefix in &prefixes_with_nodes {
        if Some(prefix) == own_prefix.as_ref() {
            continue;
        }
        let Ok(cfg) = config_for_prefix(prefix) else {
            continue;
        };
        let _ = Node::<Svc>::list(&cfg, |state| {
            if let NodeState::Dead(view) = state {
                match view.try_remove_stale_resources() {
                    Ok(()) => out.dead_nodes += 1,
                    Err(_) => out.failed += 1,
                }
            }
            CallbackProgression::Continue
        });
    }

    // Per-prefix management segments: remove those of runs that have nothing else left.
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return out;
    };
    let mut segments: std::collections::BTreeMap<String, Vec<(String, bool)>> = Default::default();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(prefix) = run_prefix_of(&name) {
            let old = entry
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age > Duration::from_secs(60));
            segments
                .entry(prefix.to_owned())
                .or_default()
                .push((name, old));
        }
    }
    let still_has_nodes = |prefix: &str| {
        std::fs::read_dir(&node_dir).is_ok_and(|mut it| {
            it.any(|e| e.is_ok_and(|e| e.file_name().to_string_lossy().starts_with(prefix)))
        })
    };
    for (prefix, files) in segments {
        if Some(&prefix) == own_prefix.as_ref() || still_has_nodes(&prefix) {
            continue;
        }
        if let [(name, true)] = files.as_slice() {
            if name.ends_with(".global_mgmt") {
                if let Ok(c) = std::ffi::CString::new(format!("/{name}")) {
                    // SAFETY: a valid NUL-terminated name; shm_unlink has no memory effects.
                    if unsafe { libc::shm_unlink(c.as_ptr()) } == 0 {
                        out.segments += 1;
                    }
                }
            }
        }
    }
    out
}

/// `clmr_<run>_` if `file_name` starts with a run prefix.
fn run_prefix_of(file_name: &str) -> Option<&str> {
    let rest = file_name.strip_prefix(PREFIX_ROOT)?;
    let end = rest.find('_')?;
    RunId::new(&rest[..end]).ok()?;
    Some(&file_name[..PREFIX_ROOT.len() + end + 1])
}

/// Opens or creates the pub-sub service of `topic` with [`qos`].
pub fn open_pubsub<T>(
    node: &Node<Svc>,
    run: &RunId,
    topic: Topic,
) -> Result<publish_subscribe::PortFactory<Svc, T, ()>, IpcError>
where
    T: ZeroCopySend + Debug + 'static,
{
    let q = qos(topic);
    let name = service_name(run, topic);
    let service_name: ServiceName = name.as_str().try_into().map_err(iox("service name"))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .history_size(q.history_size)
        .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
        .subscriber_max_borrowed_samples(q.subscriber_max_borrowed_samples)
        .enable_safe_overflow(q.enable_safe_overflow)
        .max_publishers(q.max_publishers)
        .max_subscribers(q.max_subscribers)
        .max_nodes(q.max_nodes)
        .open_or_create()
        .map_err(iox(format!("open or create pub-sub service {name}")))
}

/// Opens or creates the event service of `topic` with [`qos`].
pub fn open_event(
    node: &Node<Svc>,
    run: &RunId,
    topic: Topic,
) -> Result<event::PortFactory<Svc>, IpcError> {
    let q = qos(topic);
    let name = service_name(run, topic);
    let service_name: ServiceName = name.as_str().try_into().map_err(iox("service name"))?;
    node.service_builder(&service_name)
        .event()
        .max_listeners(q.max_listeners)
        .max_notifiers(q.max_notifiers)
        .max_nodes(q.max_nodes)
        .open_or_create()
        .map_err(iox(format!("open or create event service {name}")))
}

fn port_name(role: Role) -> Result<PortName, IpcError> {
    PortName::new(role.as_str()).map_err(iox("port name"))
}

/// A wire type: knows its sequence field and publish stamp, which [`Outlet::send`] fills in.
pub trait WireSample: ZeroCopySend + Copy + Debug + 'static {
    /// The sequence number of the first sample of a publisher.
    const FIRST_SEQ: u64 = 0;
    /// The sequence number.
    fn seq(&self) -> u64;
    /// Sets the sequence number and the CLOCK_MONOTONIC publish stamp.
    fn stamp(&mut self, seq: u64, publish_ns: u64);
}

impl WireSample for StateSample {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp(&mut self, seq: u64, publish_ns: u64) {
        self.seq = seq;
        self.publish_ns = publish_ns;
    }
}

impl WireSample for TorqueSample {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp(&mut self, seq: u64, publish_ns: u64) {
        self.seq = seq;
        self.publish_ns = publish_ns;
    }
}

impl WireSample for EventSample {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp(&mut self, seq: u64, publish_ns: u64) {
        self.seq = seq;
        self.publish_ns = publish_ns;
    }
}

/// The gain-set id is the sequence number; it starts at 1 because id 0 names the controller's
/// built-in initial gain set (from its command line or scenario).
impl WireSample for GainSample {
    const FIRST_SEQ: u64 = 1;
    fn seq(&self) -> u64 {
        self.id
    }
    fn stamp(&mut self, seq: u64, publish_ns: u64) {
        self.id = seq;
        self.publish_ns = publish_ns;
    }
}

/// Sending end of a topic: a publisher plus the notifier that wakes the readers.
#[derive(Debug)]
pub struct Outlet<T: WireSample> {
    publisher: Publisher<Svc, T, ()>,
    notifier: Notifier<Svc>,
    next_seq: Cell<u64>,
}

impl<T: WireSample> Outlet<T> {
    /// Creates the publisher and notifier of `topic`, both named after `role`.
    pub fn open(node: &Node<Svc>, run: &RunId, topic: Topic, role: Role) -> Result<Self, IpcError> {
        let q = qos(topic);
        let name = port_name(role)?;
        let what = format!("{role} publisher on {}", service_name(run, topic));
        let notifier = open_event(node, run, topic)?
            .notifier_builder()
            .name(&name)
            .create()
            .map_err(iox(format!("{what}: notifier")))?;
        let publisher = open_pubsub::<T>(node, run, topic)?
            .publisher_builder()
            .name(&name)
            .max_loaned_samples(q.publisher_max_loaned_samples)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(iox(what))?;
        Ok(Self {
            publisher,
            notifier,
            next_seq: Cell::new(T::FIRST_SEQ),
        })
    }

    /// Stamps `sample` with the next `seq` and `publish_ns`, sends it and wakes the readers.
    /// Never blocks (safe overflow). Returns the sample as sent.
    pub fn send(&self, mut sample: T) -> Result<T, IpcError> {
        let seq = self.next_seq.get();
        let slot = self.publisher.loan_uninit().map_err(iox("loan sample"))?;
        sample.stamp(seq, crate::wire::monotonic_ns());
        slot.write_payload(sample)
            .send()
            .map_err(iox("send sample"))?;
        self.next_seq.set(seq + 1);
        self.notifier.notify().map_err(iox("notify"))?;
        Ok(sample)
    }

    /// The `seq` the next sample will get.
    pub fn next_seq(&self) -> u64 {
        self.next_seq.get()
    }

    /// Connects subscribers that appeared since the last send and hands them the history.
    /// Cheap (compares a change counter) unless something changed; call it once per loop turn in
    /// a process that sends rarely (supervisor's gains/events) so late readers get the history.
    pub fn refresh(&self) -> Result<(), IpcError> {
        self.publisher
            .update_connections()
            .map_err(iox("update connections"))
    }
}

/// Receive statistics of an [`Inlet`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InletStats {
    /// Samples taken.
    pub received: u64,
    /// Samples missing in the `seq` sequences (overwritten in a full buffer, or a publisher that
    /// did not start at its first seq because we connected late).
    pub lost: u64,
    /// Distinct publishers seen (a restarted controller is a new publisher).
    pub publishers: u64,
}

/// Receiving end of a topic: a subscriber plus the listener a [`WaitSet`] blocks on.
///
/// An `Inlet` can be attached to a WaitSet directly (`waitset.attach_notification(&inlet)`).
#[derive(Debug)]
pub struct Inlet<T: WireSample> {
    listener: Listener<Svc>,
    subscriber: Subscriber<Svc, T, ()>,
    last_seq: std::cell::RefCell<Vec<(UniquePublisherId, u64)>>,
    stats: Cell<InletStats>,
}

impl<T: WireSample> Inlet<T> {
    /// Creates the listener, then the subscriber, of `topic`, both named after `role`.
    /// The listener comes first so that a subscriber visible to the handshake implies a listener.
    pub fn open(node: &Node<Svc>, run: &RunId, topic: Topic, role: Role) -> Result<Self, IpcError> {
        let name = port_name(role)?;
        let what = format!("{role} subscriber on {}", service_name(run, topic));
        let listener = open_event(node, run, topic)?
            .listener_builder()
            .name(&name)
            .create()
            .map_err(iox(format!("{what}: listener")))?;
        let subscriber = open_pubsub::<T>(node, run, topic)?
            .subscriber_builder()
            .name(&name)
            .create()
            .map_err(iox(what))?;
        Ok(Self {
            listener,
            subscriber,
            last_seq: Default::default(),
            stats: Cell::new(InletStats::default()),
        })
    }

    /// The listener, for callers that want to wait on it themselves.
    pub fn listener(&self) -> &Listener<Svc> {
        &self.listener
    }

    /// Consumes pending wake-ups; returns how many notifications there were.
    pub fn drain_wakeups(&self) -> Result<u64, IpcError> {
        self.listener
            .try_wait(|_| {})
            .map_err(iox("drain listener"))
    }

    /// Takes the oldest queued sample (copied out of shared memory), if any.
    pub fn take(&self) -> Result<Option<T>, IpcError> {
        let Some(sample) = self.subscriber.receive().map_err(iox("receive"))? else {
            return Ok(None);
        };
        let value = *sample.payload();
        let origin = sample.origin();
        drop(sample);
        self.account(origin, value.seq());
        Ok(Some(value))
    }

    /// What to call in the WaitSet callback: drains the wake-ups first, then hands every queued
    /// sample to `f` in order. Returns the number of samples.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<usize, IpcError> {
        self.drain_wakeups()?;
        let mut n = 0;
        while let Some(v) = self.take()? {
            f(v);
            n += 1;
        }
        Ok(n)
    }

    /// Drains the wake-ups and the queue and returns only the newest sample with the number of
    /// older ones it superseded (a realtime controller answers the newest state only).
    pub fn take_latest(&self) -> Result<Option<(T, usize)>, IpcError> {
        let mut latest = None;
        let n = self.drain(|v| latest = Some(v))?;
        Ok(latest.map(|v| (v, n - 1)))
    }

    /// Whether samples are queued (does not consume wake-ups).
    pub fn has_samples(&self) -> Result<bool, IpcError> {
        self.subscriber.has_samples().map_err(iox("has_samples"))
    }

    /// Counts so far.
    pub fn stats(&self) -> InletStats {
        self.stats.get()
    }

    fn account(&self, origin: UniquePublisherId, seq: u64) {
        let mut s = self.stats.get();
        s.received += 1;
        let mut last = self.last_seq.borrow_mut();
        match last.iter_mut().find(|(p, _)| *p == origin) {
            Some((_, prev)) => {
                s.lost += seq.saturating_sub(*prev + 1);
                *prev = seq;
            }
            None => {
                s.publishers += 1;
                s.lost += seq.saturating_sub(T::FIRST_SEQ);
                last.push((origin, seq));
            }
        }
        self.stats.set(s);
    }
}

impl<T: WireSample> FileDescriptorBased for Inlet<T> {
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl<T: WireSample> SynchronousMultiplexing for Inlet<T> {}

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

static TERMINATION: AtomicBool = AtomicBool::new(false);

/// Waits once on `ws` for at most `timeout`, running `on_event` for every fired attachment
/// (which must drain what fired, see [`Inlet::drain`]), and classifies the outcome.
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

/// The plant's ports: publishes `state` and `events`, reads `torque`.
#[derive(Debug)]
pub struct PlantPorts {
    /// Torque from the controller (attach to the plant's WaitSet in lockstep mode).
    pub torque: Inlet<TorqueSample>,
    /// The plant's states.
    pub state: Outlet<StateSample>,
    /// The plant's events.
    pub events: Outlet<EventSample>,
    run: RunId,
}

impl PlantPorts {
    /// Creates every port of the plant (readers first).
    pub fn open(node: &Node<Svc>, run: &RunId) -> Result<Self, IpcError> {
        let role = Role::Plant;
        Ok(Self {
            torque: Inlet::open(node, run, Topic::Torque, role)?,
            state: Outlet::open(node, run, Topic::State, role)?,
            events: Outlet::open(node, run, Topic::Events, role)?,
            run: run.clone(),
        })
    }

    /// Publishes `PlantReady`.
    pub fn announce_ready(&self) -> Result<EventSample, IpcError> {
        self.events.send(EventSample::ready(Role::Plant))
    }

    /// Waits until every peer in `peers` (normally controller and supervisor) can receive.
    pub fn await_peers(
        &self,
        node: &Node<Svc>,
        peers: &[Role],
        timeout: Duration,
    ) -> Result<(), IpcError> {
        await_peers(node, &self.run, peers, timeout)
    }
}

/// The controller's ports: reads `state` and `gains`, publishes `torque` and `events`.
#[derive(Debug)]
pub struct ControllerPorts {
    /// States from the plant.
    pub state: Inlet<StateSample>,
    /// Gain sets from the supervisor (history 1: the current set arrives on connect).
    pub gains: Inlet<GainSample>,
    /// Torque answers.
    pub torque: Outlet<TorqueSample>,
    /// The controller's events (gain set applied/refused, ...).
    pub events: Outlet<EventSample>,
}

impl ControllerPorts {
    /// Creates every port of the controller (readers first).
    pub fn open(node: &Node<Svc>, run: &RunId) -> Result<Self, IpcError> {
        let role = Role::Controller;
        Ok(Self {
            state: Inlet::open(node, run, Topic::State, role)?,
            gains: Inlet::open(node, run, Topic::Gains, role)?,
            torque: Outlet::open(node, run, Topic::Torque, role)?,
            events: Outlet::open(node, run, Topic::Events, role)?,
        })
    }

    /// Publishes `ControllerReady`.
    pub fn announce_ready(&self) -> Result<EventSample, IpcError> {
        self.events.send(EventSample::ready(Role::Controller))
    }
}

/// The supervisor's ports: reads `state`, `torque` and `events`, publishes `gains` and `events`.
#[derive(Debug)]
pub struct SupervisorPorts {
    /// States (recorded, fed to the fuzzy scheduler).
    pub state: Inlet<StateSample>,
    /// Torques (recorded, latency).
    pub torque: Inlet<TorqueSample>,
    /// Everyone's events (the supervisor's own included).
    pub events_in: Inlet<EventSample>,
    /// Every gain set handed over (its own and those of `supervisor gains`), for the record.
    pub gains_in: Inlet<GainSample>,
    /// Gain-set handovers.
    pub gains: Outlet<GainSample>,
    /// The supervisor's events (faults injected, restarts, ...).
    pub events: Outlet<EventSample>,
}

impl SupervisorPorts {
    /// Creates every port of the supervisor (readers first).
    pub fn open(node: &Node<Svc>, run: &RunId) -> Result<Self, IpcError> {
        let role = Role::Supervisor;
        Ok(Self {
            state: Inlet::open(node, run, Topic::State, role)?,
            torque: Inlet::open(node, run, Topic::Torque, role)?,
            events_in: Inlet::open(node, run, Topic::Events, role)?,
            gains_in: Inlet::open(node, run, Topic::Gains, role)?,
            gains: Outlet::open(node, run, Topic::Gains, role)?,
            events: Outlet::open(node, run, Topic::Events, role)?,
        })
    }

    /// Publishes `SupervisorReady`.
    pub fn announce_ready(&self) -> Result<EventSample, IpcError> {
        self.events.send(EventSample::ready(Role::Supervisor))
    }

    /// Delivers history to readers that connected since the last send (see [`Outlet::refresh`]);
    /// call once per loop turn.
    pub fn refresh(&self) -> Result<(), IpcError> {
        self.gains.refresh()?;
        self.events.refresh()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids() {
        assert!(RunId::new("abc-123").is_ok());
        assert!(RunId::new("").is_err());
        assert!(RunId::new("a_b").is_err());
        assert!(RunId::new("a/b").is_err());
        assert!(RunId::new(&"x".repeat(49)).is_err());
        let g = RunId::generate();
        assert!(RunId::new(g.as_str()).is_ok());
        assert_eq!(RunId::new("r1").unwrap().prefix(), "clmr_r1_");
        assert_eq!(
            service_name(&RunId::new("r1").unwrap(), Topic::Torque),
            "clmr/r1/torque"
        );
    }

    #[test]
    fn prefix_parsing() {
        assert_eq!(run_prefix_of("clmr_r1_123.node_monitor"), Some("clmr_r1_"));
        assert_eq!(run_prefix_of("clmr_a-b_x.global_mgmt"), Some("clmr_a-b_"));
        assert_eq!(run_prefix_of("iox2_123"), None);
        assert_eq!(run_prefix_of("clmr_noend"), None);
    }

    #[test]
    fn qos_is_consistent() {
        for t in Topic::ALL {
            let q = qos(t);
            // Must hold for a non-overflowing service, keep it true anyway.
            assert!(q.subscriber_max_buffer_size >= q.history_size);
            assert!(
                q.enable_safe_overflow,
                "the plant must never block on a reader"
            );
        }
        assert!(qos(Topic::State).subscriber_max_buffer_size >= 256);
        assert!(qos(Topic::Torque).subscriber_max_buffer_size >= 256);
        assert_eq!(qos(Topic::State).history_size, 0);
        assert_eq!(qos(Topic::Gains).history_size, 1);
    }

    /// One process, all roles: samples flow, seq is stamped, gaps are counted, handshake passes.
    #[test]
    fn in_process_round_trip() {
        init_logging();
        let run = RunId::new(&format!("ut-{}", std::process::id())).unwrap();
        let node = create_node(&run, Role::Plant).unwrap();
        let plant = PlantPorts::open(&node, &run).unwrap();
        let ctrl = ControllerPorts::open(&node, &run).unwrap();
        assert!(matches!(
            plant.await_peers(
                &node,
                &[Role::Controller, Role::Supervisor],
                Duration::from_millis(30)
            ),
            Err(IpcError::HandshakeTimeout { .. })
        ));
        let sup = SupervisorPorts::open(&node, &run).unwrap();
        plant
            .await_peers(
                &node,
                &[Role::Controller, Role::Supervisor],
                Duration::from_secs(1),
            )
            .unwrap();

        for k in 0..5u64 {
            let s = plant
                .state
                .send(StateSample {
                    step: k,
                    ..Default::default()
                })
                .unwrap();
            assert_eq!(s.seq, k);
            assert!(s.publish_ns > 0);
        }
        let mut got = vec![];
        ctrl.state.drain(|s| got.push(s.step)).unwrap();
        assert_eq!(got, vec![0, 1, 2, 3, 4]);
        assert_eq!(
            sup.state.take_latest().unwrap().map(|(s, n)| (s.step, n)),
            Some((4, 4))
        );
        assert_eq!(sup.state.stats().lost, 0);
        assert_eq!(sup.state.stats().received, 5);

        let g = sup.gains.send(GainSample::default()).unwrap();
        assert_eq!(g.id, 1);
        assert_eq!(ctrl.gains.take().unwrap().map(|g| g.id), Some(1));

        // Overflow: 1030 states into a 1024 buffer lose the 6 oldest, counted by seq.
        for _ in 0..1030 {
            plant.state.send(StateSample::default()).unwrap();
        }
        let n = sup.state.drain(|_| {}).unwrap();
        assert_eq!(n, 1024);
        assert_eq!(sup.state.stats().lost, 6);
    }

    /// A controller that connects after the last handover still gets the current gain set
    /// (history 1), once the supervisor refreshes its connections; waits time out as `TimedOut`.
    #[test]
    fn late_controller_gets_current_gains() {
        init_logging();
        let run = RunId::new(&format!("ug-{}", std::process::id())).unwrap();
        let node = create_node(&run, Role::Supervisor).unwrap();
        let sup = SupervisorPorts::open(&node, &run).unwrap();
        sup.gains
            .send(GainSample {
                gains: [1.0, 2.0, 3.0, 4.0],
                ..Default::default()
            })
            .unwrap();
        sup.gains
            .send(GainSample {
                gains: [5.0, 6.0, 7.0, 8.0],
                ..Default::default()
            })
            .unwrap();
        let ctrl = ControllerPorts::open(&node, &run).unwrap();
        assert!(ctrl.gains.take().unwrap().is_none());
        sup.refresh().unwrap();
        let g = ctrl.gains.take().unwrap().unwrap();
        assert_eq!((g.id, g.gains[0]), (2, 5.0));
        assert!(ctrl.gains.take().unwrap().is_none());

        let ws = waitset().unwrap();
        let _guard = ws.attach_notification(&ctrl.state).unwrap();
        let turn = wait_turn(&ws, &node, Duration::from_millis(5), |_| {
            CallbackProgression::Continue
        })
        .unwrap();
        assert_eq!(turn, Turn::TimedOut);
    }
}
