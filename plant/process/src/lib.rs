//! The plant process: the loop's clock (docs/DESIGN.md §6).
//!
//! Each period it takes the torque that answers its last state (or holds the previous one),
//! integrates one period, and publishes the new state. In `realtime` mode it sleeps to absolute
//! deadlines and a late wake integrates every elapsed period with the held torque; in `lockstep`
//! mode it waits for the answer to its last state, which makes the run equal to `tuner sim`.
//! When torque stops arriving while the plant runs on time, it brakes on its own (fail-safe)
//! within `failsafe_after` cycles, and resumes normal control as soon as fresh torque arrives.
//!
//! After start-up the loop calls the system allocator not once: events are formatted into fixed
//! buffers, no log line is written per cycle, and what iceoryx2 0.10 allocates per sample comes
//! from the block pool the loop arms (the LoopMemory event before Stopped carries the counts and
//! the loop's page faults to prove it).

use anyhow::Context;
use contract::Scenario;
use ipc::os::clock::monotonic_ns;
use ipc::os::loop_memory::{log_pool_use, LoopMeasurement};
use ipc::os::realtime::{request_realtime, set_timer_slack_1ns, sleep_until};
use ipc::{self, PlantPorts, ProcessOptions, PublisherRule, Role, RunId};
use plant::{FailSafe, FailSafeChange, Plant, PlantStop};
use std::time::Duration;
use wire::admission::{Announcements, Rejection, TorqueAdmission};
use wire::{Event, EventSample, LoopReport, StateSample, TorqueSample};

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, strum::EnumString, strum::IntoStaticStr)]
#[strum(serialize_all = "lowercase")]
pub enum Mode {
    /// Simulated time follows the wall clock at one period per h.
    Realtime,
    /// The plant advances only when the torque for its last state has arrived.
    Lockstep,
}

impl Mode {
    /// Its name in report.json and on a command line.
    pub fn name(&self) -> &'static str {
        self.into()
    }
}

/// Everything the plant process is told: its run, its scenario and how to keep time.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlantConfig {
    /// The run this process belongs to (scopes every iceoryx2 service).
    pub run_id: String,
    /// A built-in scenario name or a TOML file.
    pub scenario: String,
    pub mode: Mode,
    /// Busy-wait the last microseconds before each deadline (tighter wakes, one core busy).
    pub spin_us: u64,
    /// Fail-safe after this many on-time cycles without fresh torque.
    pub failsafe_after: u32,
    /// How long to wait for the controller and supervisor at start-up (ms).
    pub handshake_timeout_ms: u64,
    /// Lockstep: give up when the torque for a state takes longer than this (ms).
    pub torque_timeout_ms: u64,
    /// Real-time request; torque is taken only from a controller its supervisor started.
    pub process: ProcessOptions,
}

impl PlantConfig {
    pub const DEFAULT_HANDSHAKE_TIMEOUT_MS: u64 = 10_000;
    pub const DEFAULT_TORQUE_TIMEOUT_MS: u64 = 5_000;
    /// Above the controller's, so the clock preempts the law it waits for.
    pub const DEFAULT_RT_PRIORITY: i32 = 80;

    /// A plant in run `run_id` on `scenario`, everything else at its default.
    pub fn for_run(run_id: &str, scenario: &str) -> Self {
        Self {
            run_id: run_id.to_string(),
            scenario: scenario.to_string(),
            mode: Mode::Realtime,
            spin_us: 0,
            failsafe_after: plant::DEFAULT_FAILSAFE_AFTER,
            handshake_timeout_ms: Self::DEFAULT_HANDSHAKE_TIMEOUT_MS,
            torque_timeout_ms: Self::DEFAULT_TORQUE_TIMEOUT_MS,
            process: ProcessOptions::at_priority(Self::DEFAULT_RT_PRIORITY),
        }
    }

    /// The command line of the `plant` process that parses back into this configuration:
    /// how the supervisor starts the plant.
    pub fn to_args(&self) -> Vec<String> {
        // Destructured, so a new field cannot be forgotten here.
        let PlantConfig {
            run_id,
            scenario,
            mode,
            spin_us,
            failsafe_after,
            handshake_timeout_ms,
            torque_timeout_ms,
            process,
        } = self;
        let mut args = vec![
            "--run-id".to_string(),
            run_id.clone(),
            "--scenario".to_string(),
            scenario.clone(),
            "--mode".to_string(),
            mode.name().to_string(),
            "--spin-us".to_string(),
            spin_us.to_string(),
            "--failsafe-after".to_string(),
            failsafe_after.to_string(),
            "--handshake-timeout-ms".to_string(),
            handshake_timeout_ms.to_string(),
            "--torque-timeout-ms".to_string(),
            torque_timeout_ms.to_string(),
        ];
        process.push_args(&mut args);
        args
    }
}

/// Lockstep: how long the plant waits for an answer before it sends its state again.
const LOCKSTEP_RESEND: Duration = Duration::from_millis(500);

/// What the loop ended with.
enum End {
    Completed,
    Stopped(PlantStop),
    Terminated,
    TorqueTimeout(u64),
}

/// Runs the plant process; returns its exit code.
pub fn run(args: &PlantConfig) -> anyhow::Result<i32> {
    let scenario = Scenario::resolve(&args.scenario)?;
    let run = RunId::new(&args.run_id)?;
    let node = ipc::create_node(&run, Role::Plant)?;
    let ports = PlantPorts::open(&node, &run)?;
    ports.announce_ready()?;
    ports
        .await_peers(
            &node,
            &[Role::Controller, Role::Supervisor],
            Duration::from_millis(args.handshake_timeout_ms),
        )
        .context("plant start-up handshake")?;
    set_timer_slack_1ns();
    let granted = args
        .process
        .rt
        .then(|| request_realtime(args.process.rt_priority, args.process.cpu));
    if let Some(g) = &granted {
        let text = format!(
            "plant rt: fifo={} prio={} cpu={:?} mlockall={}",
            g.sched_fifo, g.priority, g.affinity, g.mlockall
        );
        ports.events.send(EventSample::new(
            Event::Started { role: Role::Plant },
            0.0,
            &text,
        ))?;
    }

    let mut lp = PlantLoop::new(&scenario, args, ports);
    let end = lp.run(&node)?;
    let (memory, loop_sent) = lp.measurement.finish(lp.samples_sent());
    let loop_allocations = memory.system_allocations;

    let report = LoopReport::Plant {
        allocations: loop_allocations,
        samples_sent: loop_sent,
        missed_cycles: lp.missed,
        failsafe_cycles: lp.failsafe_cycles,
    };
    let ending = end_of_run(&end, &lp.plant, args.torque_timeout_ms, report);
    if let Some(event) = ending.reason {
        lp.ports.events.send(event)?;
    }
    let lateness = lp.lateness_ns;
    lp.publish(StateSample::FLAG_FINAL | ending.flags, lateness)?;
    lp.announce_tally()?;
    lp.ports.events.send(EventSample::with_args(
        Event::LoopMemory {
            role: Role::Plant,
            memory,
        },
        lp.plant.time(),
        format_args!("{memory}"),
    ))?;
    lp.ports.events.send(ending.stopped)?;
    tracing::info!("plant: {}; loop: {memory}", ending.message);
    log_pool_use("plant");
    Ok(ending.exit_code)
}

/// What the plant sends and returns once its loop has ended.
struct EndOfRun {
    /// Flags of the final state sample.
    flags: u32,
    /// Why the run ended early, sent before the final state; none for a normal end.
    reason: Option<EventSample>,
    /// The last event: the plant's loop report.
    stopped: EventSample,
    exit_code: i32,
    /// What ended the run, in full (the events' texts are cut to fit).
    message: String,
}

/// The events and exit code of the plant at `end`, `plant` as the loop left it.
fn end_of_run(end: &End, plant: &Plant, torque_timeout_ms: u64, report: LoopReport) -> EndOfRun {
    let t_s = plant.time();
    let psi = plant.state().q[3];
    let message = match end {
        End::Completed => format!("completed {} periods", plant.step_index()),
        End::Stopped(stop) => stop.to_string(),
        End::Terminated => "terminated by signal".to_string(),
        End::TorqueTimeout(seq) => {
            format!("lockstep: no torque for state {seq} within {torque_timeout_ms} ms")
        }
    };
    let (flags, exit_code, reason) = match end {
        End::Completed | End::Terminated => (0, 0, None),
        End::Stopped(PlantStop::Singular { .. }) => {
            (StateSample::FLAG_SINGULAR, 3, Some(Event::Singular { psi }))
        }
        End::Stopped(PlantStop::Diverged { .. }) => (
            StateSample::FLAG_DIVERGED,
            3,
            Some(Event::Diverged {
                role: Role::Plant,
                psi,
            }),
        ),
        &End::TorqueTimeout(state_seq) => (
            0,
            1,
            Some(Event::TorqueTimeout {
                state_seq,
                timeout_ms: torque_timeout_ms,
            }),
        ),
    };
    EndOfRun {
        flags,
        reason: reason.map(|event| EventSample::new(event, t_s, &message)),
        stopped: EventSample::new(Event::Stopped { report }, t_s, &message),
        exit_code,
        message,
    }
}

struct PlantLoop {
    plant: Plant,
    ports: PlantPorts,
    mode: Mode,
    cycles: u64,
    period_ns: u64,
    spin_ns: u64,
    torque_timeout: Duration,
    /// The torque in effect (zero-order hold), or the safe torque.
    failsafe: FailSafe,
    /// seq of the last published state, which the next torque must answer.
    last_seq: u64,
    /// Whose torque samples are the run's controller's.
    controller: PublisherRule,
    /// The judge of every torque sample (wire::admission).
    admission: TorqueAdmission,
    announcements: Announcements,
    failsafe_cycles: u64,
    missed: u64,
    lateness_ns: i64,
    /// What the loop asks of the memory system, from the end of its first cycle.
    measurement: LoopMeasurement,
}

impl PlantLoop {
    fn new(scenario: &Scenario, args: &PlantConfig, ports: PlantPorts) -> Self {
        Self {
            plant: Plant::new(scenario),
            ports,
            mode: args.mode,
            cycles: scenario.cycles(),
            period_ns: (scenario.dt_s * 1e9).round() as u64,
            spin_ns: args.spin_us * 1000,
            torque_timeout: Duration::from_millis(args.torque_timeout_ms),
            failsafe: FailSafe::new(args.failsafe_after),
            last_seq: 0,
            controller: PublisherRule::controller(args.process.supervisor_pid),
            admission: TorqueAdmission::new(scenario.plant.torque_limit),
            announcements: Announcements::default(),
            failsafe_cycles: 0,
            missed: 0,
            lateness_ns: 0,
            measurement: LoopMeasurement::default(),
        }
    }

    fn samples_sent(&self) -> u64 {
        self.ports.state.next_seq() + self.ports.events.next_seq()
    }

    fn publish(&mut self, flags: u32, lateness_ns: i64) -> anyhow::Result<()> {
        let sample = self.plant.sample();
        let sent = self.ports.state.send(StateSample {
            step: sample.step,
            t_s: sample.t_s,
            q: sample.state.q,
            v: sample.state.v,
            sensed_v: sample.sensed_v,
            d: sample.d,
            wake_lateness_ns: lateness_ns,
            missed_cycles: self.missed.min(u32::MAX as u64) as u32,
            failsafe: self.failsafe.is_active() as u32,
            flags,
            ..Default::default()
        })?;
        self.last_seq = sent.seq;
        Ok(())
    }

    fn event(&self, event: Event, args: std::fmt::Arguments<'_>) -> anyhow::Result<()> {
        self.ports
            .events
            .send(EventSample::with_args(event, self.plant.time(), args))?;
        Ok(())
    }

    /// Takes every queued torque; returns the newest valid one the run's controller sent in
    /// answer to the last state (one beyond the torque limit is counted, and the actuators clamp
    /// it). Every other sample is counted by reason and announced (the first, then at most one a
    /// second per reason).
    fn fresh_torque(&mut self) -> anyhow::Result<Option<TorqueSample>> {
        let awaited = self.last_seq;
        let t_s = self.plant.time();
        let mut fresh = None;
        let mut failure = None;
        let (ports, admission, announcements) =
            (&self.ports, &mut self.admission, &mut self.announcements);
        ports.torque.drain_judged(self.controller, |t, origin| {
            let announce = |reason: Rejection, count: u64| {
                if !announcements.due(reason, monotonic_ns()) {
                    return;
                }
                let sent = ports.events.send(EventSample::with_args(
                    Event::SamplesRejected {
                        role: Role::Plant,
                        reason,
                        count,
                    },
                    t_s,
                    format_args!(
                        "torque sample {}: {} ({count} so far)",
                        reason.describe(),
                        reason.verdict()
                    ),
                ));
                if let Err(e) = sent {
                    failure.get_or_insert(e);
                }
            };
            if let Some(taken) = admission.admit(t, origin, awaited, announce) {
                fresh = Some(taken);
            }
        })?;
        match failure {
            Some(e) => Err(e.into()),
            None => Ok(fresh),
        }
    }

    /// The loop's final count of every reason it refused torque for, as the last word on it.
    fn announce_tally(&self) -> anyhow::Result<()> {
        let counts = self.admission.counts();
        for reason in Rejection::ALL {
            let count = counts.get(reason);
            if count > 0 {
                self.event(
                    Event::SamplesRejected {
                        role: Role::Plant,
                        reason,
                        count,
                    },
                    format_args!(
                        "{count} torque samples {}: {} in the run",
                        reason.describe(),
                        reason.verdict()
                    ),
                )?;
            }
        }
        Ok(())
    }

    fn run(&mut self, node: &ipc::StackNode) -> anyhow::Result<End> {
        self.publish(0, 0)?;
        let t0 = monotonic_ns();
        while self.plant.step_index() < self.cycles {
            if ipc::termination_requested(node) {
                return Ok(End::Terminated);
            }
            let periods = match self.mode {
                Mode::Realtime => {
                    let step = self.plant.step_index();
                    let deadline = t0 + (step + 1) * self.period_ns;
                    sleep_until(deadline, self.spin_ns);
                    let now = monotonic_ns();
                    self.lateness_ns = now as i64 - deadline as i64;
                    // Simulated time follows the wall clock: a late wake covers every elapsed period.
                    let due = (now - t0) / self.period_ns;
                    let periods = due.saturating_sub(step).clamp(1, self.cycles - step);
                    self.missed += periods - 1;
                    let on_time = periods == 1;
                    // A torque a `drop-torque` fault loses is no torque: only on-time cycles
                    // without one count towards the fail-safe.
                    match self.fresh_torque()? {
                        Some(t) if !self.plant.torque_lost() => self.accept(t)?,
                        _ if on_time => self.stale()?,
                        _ => {}
                    }
                    periods
                }
                Mode::Lockstep => match self.await_torque(node)? {
                    Some(t) => {
                        if self.plant.torque_lost() {
                            self.stale()?;
                        } else {
                            self.accept(t)?;
                        }
                        1
                    }
                    None if ipc::termination_requested(node) => return Ok(End::Terminated),
                    None => return Ok(End::TorqueTimeout(self.last_seq)),
                },
            };
            for _ in 0..periods {
                if self.failsafe.is_active() {
                    self.failsafe_cycles += 1;
                }
                let tau = self.failsafe.torque(&self.plant);
                if let Err(stop) = self.plant.step(tau) {
                    return Ok(End::Stopped(stop));
                }
            }
            if self.plant.step_index() >= self.cycles {
                // The end state goes out once, as the final sample (see `run`).
                return Ok(End::Completed);
            }
            self.publish(0, self.lateness_ns)?;
            let sent = self.samples_sent();
            self.measurement.cycle_done(sent)?;
        }
        Ok(End::Completed)
    }

    fn accept(&mut self, t: TorqueSample) -> anyhow::Result<()> {
        // A non-finite torque is never actuated: FailSafe counts it as missing.
        if self.failsafe.fresh(t.tau) == FailSafeChange::Exited {
            self.event(
                Event::FailSafeExited,
                format_args!(
                    "fresh torque for state {}: normal control resumed",
                    t.state_seq
                ),
            )?;
        }
        Ok(())
    }

    fn stale(&mut self) -> anyhow::Result<()> {
        if let FailSafeChange::Entered(cycles) = self.failsafe.missing() {
            self.event(
                Event::FailSafeEntered,
                format_args!("no torque for {cycles} cycles: braking (safe torque)"),
            )?;
        }
        Ok(())
    }

    /// Lockstep: waits for the answer to the last state; `None` on timeout or termination.
    /// A controller restarted meanwhile never saw that state: it goes out again (same step, next
    /// seq) every [`LOCKSTEP_RESEND`], long after any VM stall would have delivered an answer.
    fn await_torque(&mut self, node: &ipc::StackNode) -> anyhow::Result<Option<TorqueSample>> {
        let start = monotonic_ns();
        let deadline = start + self.torque_timeout.as_nanos() as u64;
        let resend = LOCKSTEP_RESEND.as_nanos() as u64;
        let mut resend_at = start + resend;
        loop {
            if let Some(t) = self.fresh_torque()? {
                return Ok(Some(t));
            }
            let now = monotonic_ns();
            if now >= deadline || ipc::termination_requested(node) {
                return Ok(None);
            }
            if now >= resend_at {
                resend_at = now + resend;
                self.publish(0, self.lateness_ns)?;
            }
            let wait = Duration::from_nanos((deadline.min(resend_at) - now).clamp(1, 50_000_000));
            // An interrupted wait (a signal) is fine: the loop re-checks termination.
            let _ = self.ports.torque.listener().timed_wait(|_| {}, wait);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> LoopReport {
        LoopReport::Plant {
            allocations: 2017,
            samples_sent: 2003,
            missed_cycles: 0,
            failsafe_cycles: 12,
        }
    }

    /// The events of `ending` decoded, and the loop reports filed as the supervisor files them
    /// (`ChildReports::file_stop` in supervisor/src/run/collector.rs): by the role each `Stopped` names.
    fn decode_and_file(ending: &EndOfRun) -> (Vec<Event>, [Option<LoopReport>; 2]) {
        let events: Vec<Event> = ending
            .reason
            .iter()
            .chain([&ending.stopped])
            .map(|e| e.event().expect("the plant sends only known events"))
            .collect();
        let (mut plant, mut controller) = (None, None);
        for event in &events {
            if let Event::Stopped { report } = *event {
                match report {
                    LoopReport::Plant { .. } => plant = Some(report),
                    LoopReport::Controller { .. } => controller = Some(report),
                }
            }
        }
        (events, [plant, controller])
    }

    /// The bug the typed events fix: the plant ended a lockstep torque timeout with a `Stopped`
    /// whose code was 1, meant as its exit code, but `code` of a `Stopped` is the role and 1 is
    /// `Role::Controller`. The supervisor filed it as the controller's stop, and report.json's
    /// `timing.loop_allocations` showed the plant's numbers (ψ as its allocation count) as the
    /// controller's. Now the timeout is an event of its own and the only `Stopped` is the
    /// plant's.
    #[test]
    fn a_lockstep_torque_timeout_is_filed_as_the_plants_stop_and_never_the_controllers() {
        let plant = Plant::new(&Scenario::resolve("slalom").unwrap());
        let ending = end_of_run(&End::TorqueTimeout(42), &plant, 5000, report());
        let (events, [plant_stopped, controller_stopped]) = decode_and_file(&ending);
        assert_eq!(controller_stopped, None, "{events:?}");
        assert_eq!(plant_stopped, Some(report()), "{events:?}");
        assert_eq!(
            events[0],
            Event::TorqueTimeout {
                state_seq: 42,
                timeout_ms: 5000
            }
        );
        assert_eq!(
            ending.reason.map(|e| e.text().to_string()).as_deref(),
            Some("lockstep: no torque for state 42 within 5000 ms")
        );
        assert_eq!((ending.exit_code, ending.flags), (1, 0));
    }

    #[test]
    fn every_end_sends_one_stop_the_plants_and_its_exit_code() {
        let plant = Plant::new(&Scenario::resolve("slalom").unwrap());
        let singular = PlantStop::Singular {
            t_s: 0.0,
            psi: 1.5,
            margin: 0.1,
        };
        let diverged = PlantStop::Diverged {
            t_s: 0.0,
            reason: "x".into(),
        };
        let psi = plant.state().q[3];
        for (end, exit_code, reason) in [
            (End::Completed, 0, None),
            (End::Terminated, 0, None),
            (End::Stopped(singular), 3, Some(Event::Singular { psi })),
            (
                End::Stopped(diverged),
                3,
                Some(Event::Diverged {
                    role: Role::Plant,
                    psi,
                }),
            ),
        ] {
            let ending = end_of_run(&end, &plant, 5000, report());
            let (events, stops) = decode_and_file(&ending);
            assert_eq!(stops, [Some(report()), None], "{events:?}");
            assert_eq!(ending.exit_code, exit_code);
            assert_eq!(events.len(), 1 + reason.is_some() as usize);
            assert_eq!(events.first().filter(|_| reason.is_some()), reason.as_ref());
        }
    }
}
