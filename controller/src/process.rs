//! The controller process: wakes on each state sample, applies the newest valid gain set at the
//! start of the cycle, computes the law and answers with a torque sample (DESIGN.md §6).
//!
//! It blocks on the state service's listener itself rather than on a WaitSet: in iceoryx2 0.10
//! `WaitSet::wait_and_process_once_with_timeout` allocates a `Vec` on every wake-up
//! (iceoryx2 src/waitset.rs), and this loop must allocate nothing after start-up. It is the same
//! wake-up (one event service, one file descriptor), without the multiplexing it does not need.

use crate::{Controller, LawKind};
use anyhow::Context;
use clap::Parser;
use plant::RobotState;
use shared::ipc::{self, ControllerPorts, Role, RunId, StackNode};
use shared::realtime::{monotonic_ns, request_realtime};
use shared::wire::{EventKind, EventSample, GainSample, StateSample, TorqueSample};
use shared::{ConfigError, GainSet, Scenario};
use std::time::Duration;

#[derive(Debug, Clone, Parser)]
#[command(
    name = "controller",
    version,
    about = "CLMR controller process (normally started by the supervisor)"
)]
pub struct ControllerArgs {
    #[arg(long)]
    pub run_id: String,
    /// A built-in scenario name or a TOML file (the reference and the model parameters).
    #[arg(long)]
    pub scenario: String,
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    /// Initial gains k1,k2,t1,t2 (gain-set id 0).
    #[arg(long, default_value = "455,497,0.004,0.003")]
    pub gains: String,
    /// Lockstep: before answering state k+1, wait for the gain set computed from state k (the
    /// online fuzzy scheduler), so the run is deterministic.
    #[arg(long)]
    pub await_scheduled_gains: bool,
    #[arg(long)]
    pub rt: bool,
    #[arg(long, default_value_t = 70)]
    pub rt_priority: i32,
    #[arg(long)]
    pub cpu: Option<usize>,
}

/// How long to wait for a scheduled gain set before answering with the current gains.
const SCHEDULED_GAINS_TIMEOUT: Duration = Duration::from_secs(2);

pub fn run(args: &ControllerArgs) -> anyhow::Result<i32> {
    let scenario = Scenario::resolve(&args.scenario)?;
    let gains = GainSet::parse_list(&args.gains)
        .map_err(|e| ConfigError::new("command line", format!("--gains {}", e.field), e.reason))?;
    let controller = Controller::new(args.law, gains, &scenario)
        .map_err(|e| ConfigError::new("command line", format!("--gains {}", e.field), e.reason))?;
    let run = RunId::new(&args.run_id)?;
    let node = ipc::create_node(&run, Role::Controller)?;
    let ports = ControllerPorts::open(&node, &run)?;
    ports.announce_ready()?;
    if args.rt {
        let g = request_realtime(args.rt_priority, args.cpu);
        let text = format!(
            "controller rt: fifo={} prio={} cpu={:?} mlockall={}",
            g.sched_fifo, g.priority, g.affinity, g.mlockall
        );
        ports.events.send(EventSample::new(
            EventKind::Started,
            Role::Controller as i32,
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
    };
    let sent = |lp: &ControllerLoop| lp.ports.torque.next_seq() + lp.ports.events.next_seq();
    let before = shared::alloc_counter::allocations();
    let sent_before = sent(&lp);
    let answered = lp.run(&node).context("controller loop")?;
    let allocations = shared::alloc_counter::allocations() - before;
    let loop_sent = sent(&lp) - sent_before;
    let mut stopped = EventSample::new(
        EventKind::Stopped,
        Role::Controller as i32,
        0.0,
        "controller stopped",
    );
    stopped.values = [allocations as f64, loop_sent as f64, answered as f64, 0.0];
    lp.ports.events.send(stopped)?;
    tracing::info!("controller: answered {answered} states, {allocations} allocations in the loop");
    Ok(0)
}

struct ControllerLoop {
    controller: Controller,
    ports: ControllerPorts,
    gain_set_id: u64,
    await_scheduled: bool,
    reported_non_finite: bool,
}

impl ControllerLoop {
    fn run(&mut self, node: &StackNode) -> anyhow::Result<u64> {
        let mut answered = 0u64;
        let mut last_state_seq = None;
        loop {
            if ipc::termination_requested(node) {
                return Ok(answered);
            }
            let Some((state, _skipped)) = self.ports.state.take_latest()? else {
                // An interrupted wait (a signal) is fine: the loop re-checks termination.
                let _ = self
                    .ports
                    .state
                    .listener()
                    .timed_wait(|_| {}, Duration::from_millis(100));
                continue;
            };
            let receive_ns = monotonic_ns();
            if state.is_final() {
                return Ok(answered);
            }
            if self.await_scheduled {
                if let Some(prev) = last_state_seq {
                    self.await_gains_for(prev, node)?;
                }
            }
            self.apply_newest_gains(state.t_s)?;
            last_state_seq = Some(state.seq);
            self.answer(&state, receive_ns)?;
            answered += 1;
        }
    }

    /// Start of the cycle: the newest gain set wins; an invalid one is refused, gains kept.
    fn apply_newest_gains(&mut self, t_s: f64) -> anyhow::Result<()> {
        let Some((sample, _)) = self.ports.gains.take_latest()? else {
            return Ok(());
        };
        self.apply(&sample, t_s)
    }

    fn apply(&mut self, sample: &GainSample, t_s: f64) -> anyhow::Result<()> {
        let gains = GainSet::from_array(sample.gains);
        match self.controller.set_gains(gains, sample.bumpless != 0) {
            Ok(()) => {
                self.gain_set_id = sample.id;
                // The fuzzy scheduler sends a set every cycle: only handovers are announced.
                if sample.state_seq == GainSample::NOT_FROM_STATE {
                    let mut e = EventSample::with_args(
                        EventKind::GainSetApplied,
                        sample.id as i32,
                        t_s,
                        format_args!("gain set {} applied", sample.id),
                    );
                    e.values = sample.gains;
                    self.ports.events.send(e)?;
                }
            }
            Err(err) => {
                let mut e = EventSample::with_args(
                    EventKind::GainSetRefused,
                    sample.id as i32,
                    t_s,
                    format_args!(
                        "gain set {} refused: {}: {}",
                        sample.id, err.field, err.reason
                    ),
                );
                e.values = sample.gains.map(|g| if g.is_finite() { g } else { 0.0 });
                self.ports.events.send(e)?;
            }
        }
        Ok(())
    }

    /// Lockstep with the online scheduler: the set computed from state `seq` must be in effect
    /// before the next state is answered, exactly as in the offline simulation.
    fn await_gains_for(&mut self, seq: u64, node: &StackNode) -> anyhow::Result<()> {
        let deadline = monotonic_ns() + SCHEDULED_GAINS_TIMEOUT.as_nanos() as u64;
        loop {
            let mut found = None;
            self.ports.gains.drain(|g| {
                if g.state_seq == seq || g.state_seq == GainSample::NOT_FROM_STATE {
                    found = Some(g);
                }
            })?;
            if let Some(g) = found {
                return self.apply(&g, 0.0);
            }
            if monotonic_ns() >= deadline || ipc::termination_requested(node) {
                return Ok(());
            }
            let _ = self
                .ports
                .gains
                .listener()
                .timed_wait(|_| {}, Duration::from_millis(20));
        }
    }

    fn answer(&mut self, state: &StateSample, receive_ns: u64) -> anyhow::Result<()> {
        let out = self.controller.compute(
            state.step,
            &RobotState {
                q: state.q,
                v: state.v,
            },
        );
        let compute_ns = monotonic_ns() - receive_ns;
        if !out.is_finite() {
            // NaN never reaches the actuator: no answer, the plant holds and then brakes.
            if !self.reported_non_finite {
                self.reported_non_finite = true;
                self.ports.events.send(EventSample::with_args(
                    EventKind::Diverged,
                    Role::Controller as i32,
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
