//! Typed ports: [`Outlet`] (publisher and notifier) and [`Inlet`] (listener and subscriber) of
//! one topic, and the port sets of the three processes, each port named after its [`Role`] so
//! the handshake can find it (module docs, *Start-up handshake*).

use std::cell::Cell;
use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use super::error::{iox, IpcError};
use super::handshake::await_peers;
use super::provenance::{Provenance, PublisherRule};
use super::qos::{open_event, open_pubsub, qos};
use super::services::{service_name, RunId, Svc, Topic};
use wire::admission::Origin;
use wire::Role;
use wire::{EventSample, GainSample, StateSample, TorqueSample};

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
        sample.stamp(seq, crate::os::clock::monotonic_ns());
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
    /// The service, whose dynamic configuration names the publishers ([`Inlet::drain_judged`]).
    service: publish_subscribe::PortFactory<Svc, T, ()>,
    last_seq: std::cell::RefCell<Vec<(UniquePublisherId, u64)>>,
    stats: Cell<InletStats>,
    /// The verdicts of [`Inlet::drain_judged`] on the publishers seen so far.
    provenance: std::cell::RefCell<Option<Provenance>>,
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
        let service = open_pubsub::<T>(node, run, topic)?;
        let subscriber = service
            .subscriber_builder()
            .name(&name)
            .create()
            .map_err(iox(what))?;
        Ok(Self {
            listener,
            subscriber,
            service,
            last_seq: Default::default(),
            stats: Cell::new(InletStats::default()),
            provenance: Default::default(),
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
        Ok(self.take_with_origin()?.map(|(value, _)| value))
    }

    /// [`Inlet::take`] with the sample's publisher, from its iceoryx2 header.
    fn take_with_origin(&self) -> Result<Option<(T, UniquePublisherId)>, IpcError> {
        let Some(sample) = self.subscriber.receive().map_err(iox("receive"))? else {
            return Ok(None);
        };
        let value = *sample.payload();
        let origin = sample.origin();
        drop(sample);
        self.account(origin, value.seq());
        Ok(Some((value, origin)))
    }

    /// [`Inlet::drain`] that tells `f` where each sample comes from: its publisher, and whether
    /// that is the peer `rule` describes or a stranger. Each publisher is looked up once, in the
    /// service's dynamic configuration (its port name and node pid), without allocating.
    pub fn drain_judged(
        &self,
        rule: PublisherRule,
        mut f: impl FnMut(T, Origin),
    ) -> Result<usize, IpcError> {
        self.drain_wakeups()?;
        let mut provenance = self.provenance.borrow_mut();
        let provenance = match &mut *provenance {
            Some(p) if p.rule() == rule => p,
            other => other.insert(Provenance::new(rule)),
        };
        let mut n = 0;
        while let Some((value, origin)) = self.take_with_origin()? {
            let trusted = provenance.judge(origin, |rule| self.look_up(origin, rule));
            f(
                value,
                Origin {
                    publisher: origin.value(),
                    trusted,
                },
            );
            n += 1;
        }
        Ok(n)
    }

    /// Whether `rule` admits `publisher`; `None` if the service no longer lists it.
    fn look_up(&self, publisher: UniquePublisherId, rule: &PublisherRule) -> Option<bool> {
        let mut verdict = None;
        self.service.dynamic_config().list_publishers(|details| {
            if details.publisher_id != publisher {
                return CallbackProgression::Continue;
            }
            let pid = details.node_id.pid::<Svc>().map(|p| p.value()).ok();
            verdict =
                Some(pid.is_some_and(|pid| rule.admits(details.publisher_name.as_bytes(), pid)));
            CallbackProgression::Stop
        });
        verdict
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
    use crate::node::create_node;
    use crate::services::init_logging;
    use crate::waiting::{wait_turn, waitset, Turn};
    use iceoryx2::prelude::CallbackProgression;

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
