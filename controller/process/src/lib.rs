//! The controller process: wakes on each state sample, applies the newest valid gain set at the
//! start of the cycle, computes the law and answers with a torque sample (docs/DESIGN.md §6).
//!
//! It blocks on the state service's listener itself rather than on a WaitSet: in iceoryx2 0.10
//! `WaitSet::wait_and_process_once_with_timeout` allocates a `Vec` on every wake-up
//! (iceoryx2 src/waitset.rs), and this loop must call the system allocator not once after
//! start-up (what iceoryx2 allocates per sample comes from the block pool the loop arms). It is the same
//! wake-up (one event service, one file descriptor), without the multiplexing it does not need.

use anyhow::Context;
use contract::gains::RefusedGainSet;
use contract::{ConfigError, GainSet, Scenario};
use controller::{Controller, LawKind};
use ipc::os::clock::monotonic_ns;
use ipc::os::loop_memory::{log_pool_use, LoopMeasurement};
use ipc::os::realtime::request_realtime;
use ipc::{self, ControllerPorts, ProcessOptions, PublisherRule, Role, RunId, StackNode};
use plant::RobotState;
use std::time::Duration;
use wire::admission::{Announcements, Rejection, RejectionCounts};
use wire::{Event, EventSample, GainSample, LoopReport, StateSample, TorqueSample};

/// Everything the controller process is told: its run, its law and first gain set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerConfig {
    pub run_id: String,
    /// A built-in scenario name or a TOML file (the reference and the model parameters).
    pub scenario: String,
    pub law: LawKind,
    /// Initial gains k1,k2,t1,t2 (gain-set id 0), as `GainSet::to_list` writes them so that
    /// they survive a command line to the last bit.
    pub gains: String,
    /// Lockstep: before answering state k+1, wait for the gain set computed from state k (the
    /// online fuzzy scheduler), so the run is deterministic.
    pub await_scheduled_gains: bool,
    /// Real-time request; gain sets are taken only from its supervisor and `supervisor gains`.
    pub process: ProcessOptions,
}

impl ControllerConfig {
    /// Below the plant's: the clock preempts the law.
    pub const DEFAULT_RT_PRIORITY: i32 = 70;

    /// A controller in run `run_id` on `scenario`, everything else at its default (the `sc` law
    /// at the paper's Tab. 3 GWO/ITSE gains).
    pub fn for_run(run_id: &str, scenario: &str) -> Self {
        Self {
            run_id: run_id.to_string(),
            scenario: scenario.to_string(),
            law: LawKind::Sc,
            gains: GainSet::PAPER_DEFAULT.to_list(),
            await_scheduled_gains: false,
            process: ProcessOptions::at_priority(Self::DEFAULT_RT_PRIORITY),
        }
    }

    /// The command line of the `controller` process that parses back into this configuration:
    /// how the supervisor starts (and restarts) the controller.
    pub fn to_args(&self) -> Vec<String> {
        // Destructured, so a new field cannot be forgotten here.
        let ControllerConfig {
            run_id,
            scenario,
            law,
            gains,
            await_scheduled_gains,
            process,
        } = self;
        let mut args = vec![
            "--run-id".to_string(),
            run_id.clone(),
            "--scenario".to_string(),
            scenario.clone(),
            "--law".to_string(),
            law.name().to_string(),
            "--gains".to_string(),
            gains.clone(),
        ];
        if *await_scheduled_gains {
            args.push("--await-scheduled-gains".to_string());
        }
        process.push_args(&mut args);
        args
    }
}

/// How long to wait for a scheduled gain set before answering with the current gains.
const SCHEDULED_GAINS_TIMEOUT: Duration = Duration::from_secs(2);

pub fn run(args: &ControllerConfig) -> anyhow::Result<i32> {
    let scenario = Scenario::resolve(&args.scenario)?;
    let gains = GainSet::parse_list(&args.gains)
        .map_err(|e| ConfigError::new("command line", format!("--gains {}", e.field), e.reason))?;
    let controller = Controller::new(args.law, gains, &scenario)
        .map_err(|e| ConfigError::new("command line", format!("--gains {}", e.field), e.reason))?;
    let run = RunId::new(&args.run_id)?;
    let node = ipc::create_node(&run, Role::Controller)?;
    let ports = ControllerPorts::open(&node, &run)?;
    ports.announce_ready()?;
    if args.process.rt {
        let g = request_realtime(args.process.rt_priority, args.process.cpu);
        let text = format!(
            "controller rt: fifo={} prio={} cpu={:?} mlockall={}",
            g.sched_fifo, g.priority, g.affinity, g.mlockall
        );
        ports.events.send(EventSample::new(
            Event::Started {
                role: Role::Controller,
            },
            0.0,
            &text,
        ))?;
    }
    let mut lp = ControllerLoop {
        controller,
        ports,
        gain_set_id: 0,
        await_scheduled: args.await_scheduled_gains,
        reported_non_finite: false,
        deferred: None,
        supervisor: PublisherRule::supervisor(args.process.supervisor_pid),
        refused: RejectionCounts::default(),
        announcements: Announcements::default(),
        measurement: LoopMeasurement::default(),
    };
    let states = lp.run(&node).context("controller loop")?;
    let (memory, loop_sent) = lp.measurement.finish(lp.samples_sent());
    let report = LoopReport::Controller {
        allocations: memory.system_allocations,
        samples_sent: loop_sent,
        states_answered: states.answered,
        states_unanswered: states.unanswered,
    };
    lp.announce_tally()?;
    lp.ports.events.send(EventSample::with_args(
        Event::LoopMemory {
            role: Role::Controller,
            memory,
        },
        0.0,
        format_args!("{memory}"),
    ))?;
    lp.ports.events.send(EventSample::new(
        Event::Stopped { report },
        0.0,
        "controller stopped",
    ))?;
    tracing::info!(
        "controller: answered {} states, left {} unanswered; loop: {memory}",
        states.answered,
        states.unanswered
    );
    log_pool_use("controller");
    Ok(0)
}

/// What the loop answered of the states the plant published.
#[derive(Debug, Default)]
struct StatesAnswered {
    answered: u64,
    unanswered: u64,
}

/// Gain sets that arrived for the cycle answering state `seq`.
struct GainInbox {
    seq: u64,
    /// The newest set that may apply now.
    ready: Option<GainSample>,
    /// A set computed from state `seq` itself: it applies from the next cycle.
    future: Option<GainSample>,
}

impl GainInbox {
    fn sort(&mut self, g: GainSample) {
        if g.state_seq == GainSample::NOT_FROM_STATE || g.state_seq < self.seq {
            self.ready = Some(g);
        } else {
            self.future = Some(g);
        }
    }

    fn has_set_from(&self, state_seq: u64) -> bool {
        self.ready
            .is_some_and(|g| g.state_seq == state_seq || g.state_seq == GainSample::NOT_FROM_STATE)
    }
}

struct ControllerLoop {
    controller: Controller,
    ports: ControllerPorts,
    gain_set_id: u64,
    await_scheduled: bool,
    reported_non_finite: bool,
    /// A gain set computed from the state being answered: it applies from the next cycle.
    deferred: Option<GainSample>,
    /// Whose gain sets are the supervisor's (or `supervisor gains`'s).
    supervisor: PublisherRule,
    /// Gain sets refused because a stranger sent them.
    refused: RejectionCounts,
    announcements: Announcements,
    /// What the loop asks of the memory system, from the end of its first cycle.
    measurement: LoopMeasurement,
}

impl ControllerLoop {
    fn samples_sent(&self) -> u64 {
        self.ports.torque.next_seq() + self.ports.events.next_seq()
    }

    fn run(&mut self, node: &StackNode) -> anyhow::Result<StatesAnswered> {
        let mut states = StatesAnswered::default();
        let mut last_state_seq = None;
        loop {
            if ipc::termination_requested(node) {
                return Ok(states);
            }
            let Some((state, _superseded)) = self.ports.state.take_latest()? else {
                // An interrupted wait (a signal) is fine: the loop re-checks termination.
                let _ = self
                    .ports
                    .state
                    .listener()
                    .timed_wait(|_| {}, Duration::from_millis(100));
                continue;
            };
            let receive_ns = monotonic_ns();
            // Counted from the sequence, not from what was queued: a sample the queue dropped
            // is as unanswered as one a newer state superseded. A restarted controller counts
            // from the first state it saw.
            if let Some(last) = last_state_seq {
                states.unanswered += state.seq.saturating_sub(last + 1);
            }
            if state.is_final() {
                return Ok(states);
            }
            self.start_cycle(state.seq, last_state_seq, state.t_s, node)?;
            last_state_seq = Some(state.seq);
            self.answer(&state, receive_ns)?;
            states.answered += 1;
            let sent = self.samples_sent();
            self.measurement.cycle_done(sent)?;
        }
    }

    /// Start of the cycle answering state `seq`: the newest applicable gain set wins; an
    /// invalid one is refused and the gains kept. A set computed from state `seq` itself (the
    /// supervisor may be quicker than we are) waits for the next cycle: the scheduler's sets
    /// always act one cycle late, as in the offline loop. In lockstep with the scheduler, the set
    /// computed from the previous state must be in before the cycle starts.
    fn start_cycle(
        &mut self,
        seq: u64,
        previous: Option<u64>,
        t_s: f64,
        node: &StackNode,
    ) -> anyhow::Result<()> {
        let mut inbox = GainInbox {
            seq,
            ready: None,
            future: None,
        };
        if let Some(g) = self.deferred.take() {
            inbox.sort(g);
        }
        // A shared-memory check first: no syscall in the common case of no new gain set.
        if self.ports.gains.has_samples()? {
            self.take_gains(&mut inbox, t_s)?;
        }
        if let (true, Some(prev)) = (self.await_scheduled, previous) {
            let deadline = monotonic_ns() + SCHEDULED_GAINS_TIMEOUT.as_nanos() as u64;
            while !inbox.has_set_from(prev)
                && monotonic_ns() < deadline
                && !ipc::termination_requested(node)
            {
                let _ = self
                    .ports
                    .gains
                    .listener()
                    .timed_wait(|_| {}, Duration::from_millis(20));
                self.take_gains(&mut inbox, t_s)?;
            }
        }
        self.deferred = inbox.future;
        match inbox.ready {
            Some(g) => self.apply(&g, t_s),
            None => Ok(()),
        }
    }

    /// Sorts every queued gain set from the supervisor into `inbox`; a set from anyone else is
    /// refused, counted and announced (the first, then at most one a second).
    fn take_gains(&mut self, inbox: &mut GainInbox, t_s: f64) -> anyhow::Result<()> {
        let (ports, refused, announcements) =
            (&self.ports, &mut self.refused, &mut self.announcements);
        let mut failure = None;
        ports.gains.drain_judged(self.supervisor, |g, origin| {
            if origin.trusted {
                inbox.sort(g);
                return;
            }
            let count = refused.count(Rejection::Foreign);
            if announcements.due(Rejection::Foreign, monotonic_ns()) {
                let sent = ports.events.send(EventSample::with_args(
                    Event::SamplesRejected {
                        role: Role::Controller,
                        reason: Rejection::Foreign,
                        count,
                    },
                    t_s,
                    format_args!(
                        "gain set {} {}: refused ({count} so far)",
                        g.id,
                        Rejection::Foreign.describe()
                    ),
                ));
                if let Err(e) = sent {
                    failure.get_or_insert(e);
                }
            }
        })?;
        match failure {
            Some(e) => Err(e.into()),
            None => Ok(()),
        }
    }

    /// The final count of gain sets refused from strangers.
    fn announce_tally(&self) -> anyhow::Result<()> {
        let count = self.refused.get(Rejection::Foreign);
        if count > 0 {
            self.ports.events.send(EventSample::with_args(
                Event::SamplesRejected {
                    role: Role::Controller,
                    reason: Rejection::Foreign,
                    count,
                },
                0.0,
                format_args!(
                    "{count} gain sets {}: refused in the run",
                    Rejection::Foreign.describe()
                ),
            ))?;
        }
        Ok(())
    }

    fn apply(&mut self, sample: &GainSample, t_s: f64) -> anyhow::Result<()> {
        let gains = GainSet::from_array(sample.gains);
        match self.controller.set_gains(gains, sample.bumpless != 0) {
            Ok(()) => {
                self.gain_set_id = sample.id;
                // The fuzzy scheduler sends a set every cycle: only handovers are announced.
                if sample.state_seq == GainSample::NOT_FROM_STATE {
                    self.ports.events.send(EventSample::with_args(
                        Event::GainSetApplied {
                            id: sample.id,
                            gains,
                        },
                        t_s,
                        format_args!("gain set {} applied", sample.id),
                    ))?;
                }
            }
            Err(refusal) => {
                // The text is cut to its buffer; the receiver words the refusal in full.
                let refused = RefusedGainSet {
                    id: sample.id,
                    refusal,
                };
                self.ports.events.send(EventSample::with_args(
                    Event::GainSetRefused {
                        id: sample.id,
                        refusal,
                    },
                    t_s,
                    format_args!("{refused}"),
                ))?;
            }
        }
        Ok(())
    }

    fn answer(&mut self, state: &StateSample, receive_ns: u64) -> anyhow::Result<()> {
        let out = self.controller.compute(
            state.step,
            &RobotState {
                q: state.q,
                v: state.sensed_v,
            },
        );
        let compute_ns = monotonic_ns() - receive_ns;
        if !out.is_finite() {
            // NaN never reaches the actuator: no answer, the plant holds and then brakes.
            if !self.reported_non_finite {
                self.reported_non_finite = true;
                self.ports.events.send(EventSample::with_args(
                    Event::Diverged {
                        role: Role::Controller,
                        psi: 0.0,
                    },
                    state.t_s,
                    format_args!(
                        "law {} produced a non-finite torque at step {}",
                        self.controller.law(),
                        state.step
                    ),
                ))?;
            }
            return Ok(());
        }
        self.ports.torque.send(TorqueSample {
            state_seq: state.seq,
            tau: out.tau,
            sigma: out.sigma,
            e: out.e,
            gains: out.gains.to_array(),
            gain_set_id: self.gain_set_id,
            state_publish_ns: state.publish_ns,
            receive_ns,
            compute_ns,
            ..Default::default()
        })?;
        Ok(())
    }
}
