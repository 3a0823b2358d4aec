//! Step 2: watch the running stack. Drain every service into the collector, inject the fault
//! plan's process faults, restart a controller that died, and tell when the run is over.

use super::collector::Collector;
use super::fault_tracking::ProcessFault;
use super::plan::RestartPolicy;
use super::stack::{Children, Stack};
use crate::child_process::ChildProcess;
use crate::recorder::Record;
use contract::faults::Fault;
use contract::ResolvedRun;
use controller::GainSchedule;
use ipc::{self, CallbackProgression, PublisherRule, SupervisorPorts, Turn};
use nix::sys::signal::Signal;
use std::time::{Duration, Instant};
use wire::{Event, EventSample};

/// How long the plant may stay silent before the supervisor calls it hung: well above the
/// host's stalls (80-175 ms).
pub const PLANT_SILENCE_LIMIT: Duration = Duration::from_secs(2);

/// How long the controller may stay silent while states flow before the supervisor calls it
/// hung: above the host's stalls, far below what a user would wait.
const CONTROLLER_SILENCE_LIMIT: Duration = Duration::from_millis(500);

/// How often the supervisor drains the sample queues when it does not wake per state.
const BATCH_PERIOD: Duration = Duration::from_millis(5);

/// What the watch loop does besides collecting: wake per state (the fuzzy scheduler), restart a
/// dead controller, inject the fault plan.
#[derive(Debug, Clone)]
pub struct WatchPolicy {
    pub wake_per_state: bool,
    pub restart: RestartPolicy,
    /// The plan's process faults, in time order.
    pub faults: Vec<Fault>,
}

impl WatchPolicy {
    pub fn new(restart: RestartPolicy, resolved: &ResolvedRun, schedule: &GainSchedule) -> Self {
        // The plant takes the physics faults from the scenario it is given; these are the ones
        // the supervisor injects with signals.
        let faults = resolved
            .scenario
            .fault
            .iter()
            .filter(|f| ProcessFault::of_plan(f).is_some())
            .copied()
            .collect();
        Self {
            wake_per_state: matches!(schedule, GainSchedule::Fuzzy(_)),
            restart,
            faults,
        }
    }
}

/// Why the watch loop ended.
#[derive(Debug)]
pub enum WatchEnd {
    /// The plant sent its final state.
    Final,
    /// SIGINT or SIGTERM.
    Terminated,
    PlantDied(String),
    PlantHung,
}

/// The controller's life in the watch loop: restarts used, one pending, or none left.
#[derive(Debug, Default)]
struct ControllerWatch {
    restarts: u32,
    /// When to start the next one (after the backoff).
    pending_restart: Option<Instant>,
    gone: bool,
    hang_reported: bool,
    /// A SIGSTOPped controller to resume at this time.
    resume_at: Option<Instant>,
}

pub fn watch(
    stack: &mut Stack,
    collector: &mut Collector,
    policy: &WatchPolicy,
) -> anyhow::Result<WatchEnd> {
    let ws = ipc::waitset()?;
    let ports = &stack.ports;
    let children = &mut stack.children;
    // The supervisor is off the critical path: unless it must answer every state (the fuzzy
    // scheduler), it wakes every few ms and drains what queued (the buffers hold ~1 s) instead
    // of competing with plant and controller for the two cores at every sample.
    let _state_guard = if policy.wake_per_state {
        Some(
            ws.attach_notification(&ports.state)
                .map_err(ipc::iox("attach state"))?,
        )
    } else {
        None
    };
    let _events_guard = ws
        .attach_notification(&ports.events_in)
        .map_err(ipc::iox("attach events"))?;
    let _gains_guard = ws
        .attach_notification(&ports.gains_in)
        .map_err(ipc::iox("attach gains"))?;
    let mut watch = ControllerWatch::default();
    let mut next_fault = 0usize;
    loop {
        let mut failure = None;
        let turn = ipc::wait_turn(&ws, &stack.node, BATCH_PERIOD, |_| {
            // Drain every inlet whatever fired: the WaitSet spins on undrained listeners.
            if let Err(e) = drain(ports, collector) {
                failure = Some(e);
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        })?;
        if let Some(e) = failure {
            return Err(e);
        }
        drain(ports, collector)?;
        ports.refresh()?;
        if turn == Turn::Terminate {
            return Ok(WatchEnd::Terminated);
        }
        if collector.recording.final_state.is_some() {
            return Ok(WatchEnd::Final);
        }
        while let Some(fault) = policy
            .faults
            .get(next_fault)
            .filter(|f| collector.sim_time() >= f.at_s())
        {
            next_fault += 1;
            inject(fault, children, collector, &mut watch);
            send_announcements(ports, collector)?;
        }
        if watch.resume_at.is_some_and(|at| Instant::now() >= at) {
            watch.resume_at = None;
            children.controller.signal(Signal::SIGCONT);
        }
        if let Some(status) = children.plant.poll() {
            drain(ports, collector)?;
            if collector.recording.final_state.is_some() {
                return Ok(WatchEnd::Final);
            }
            collector.faults.on_plant_exit(collector.sim_time());
            send_announcements(ports, collector)?;
            return Ok(WatchEnd::PlantDied(format!(
                "the plant exited without a final sample ({status})"
            )));
        }
        watch_controller(children, collector, policy.restart, &mut watch)?;
        if collector.liveness.last_state_at.elapsed() > PLANT_SILENCE_LIMIT {
            return Ok(WatchEnd::PlantHung);
        }
    }
}

/// A process fault of the plan, now: the signal, and its record.
fn inject(
    fault: &Fault,
    children: &mut Children,
    collector: &mut Collector,
    watch: &mut ControllerWatch,
) {
    let Some(process_fault) = ProcessFault::of_plan(fault) else {
        // The plant injects physics faults itself; the policy holds none.
        return;
    };
    collector.faults.inject(process_fault, collector.sim_time());
    match *fault {
        Fault::KillController { .. } => children.controller.signal(Signal::SIGKILL),
        Fault::HangController { duration_s, .. } => {
            children.controller.signal(Signal::SIGSTOP);
            watch.resume_at = Some(Instant::now() + Duration::from_secs_f64(duration_s));
        }
        Fault::KillPlant { .. } => children.plant.signal(Signal::SIGKILL),
        _ => {}
    }
}

/// A controller that exited is restarted (with backoff, up to the limit); one that hangs is
/// reported while the plant's fail-safe brakes.
fn watch_controller(
    children: &mut Children,
    collector: &mut Collector,
    restart: RestartPolicy,
    watch: &mut ControllerWatch,
) -> anyhow::Result<()> {
    if watch.pending_restart.is_none() && !watch.gone {
        if let Some(status) = children.controller.poll() {
            let detected = Instant::now();
            let last_torque_at = collector.liveness.last_torque_at;
            let silent_ms = detected.duration_since(last_torque_at).as_secs_f64() * 1e3;
            let sim_time = collector.sim_time();
            collector.faults.seen(
                ProcessFault::ControllerExit,
                silent_ms,
                detected,
                last_torque_at,
                sim_time,
            );
            if watch.restarts < restart.max_restarts {
                let backoff = restart.backoff * 2u32.pow(watch.restarts);
                collector.progress.note(format_args!(
                    "the controller exited ({status}); the plant's fail-safe brakes; restarting it in {backoff:?} ({} of {})",
                    watch.restarts + 1,
                    restart.max_restarts
                ));
                watch.pending_restart = Some(detected + backoff);
            } else {
                collector.progress.note(format_args!("the controller exited ({status}); no restarts left, the plant's fail-safe brakes to the end"));
                watch.gone = true;
            }
        }
    }
    if let Some(at) = watch.pending_restart {
        if Instant::now() >= at {
            watch.pending_restart = None;
            watch.restarts += 1;
            children.controller = ChildProcess::spawn("controller", &children.controller_command)?;
            // Logged when it comes back on /events, like every fault event.
            let text = format!("controller restarted (pid {})", children.controller.pid());
            let now = collector.sim_time();
            collector
                .faults
                .push_event(EventSample::new(Event::Fault { at_s: now }, now, &text));
            children.info.controller_pid = children.controller.pid();
            children.info.write(&children.info_path)?;
        }
    }
    // States arrive but no torque: the controller hangs (the plant brakes meanwhile).
    let silent = collector.liveness.last_torque_at.elapsed() > CONTROLLER_SILENCE_LIMIT
        && collector.liveness.last_state_at.elapsed() < Duration::from_millis(50);
    if silent && !watch.hang_reported {
        watch.hang_reported = true;
        collector.progress.note(format_args!(
            "the controller sent no torque for {CONTROLLER_SILENCE_LIMIT:?} while the plant runs: hung (the plant's fail-safe brakes)"
        ));
    } else if !silent {
        watch.hang_reported = false;
    }
    Ok(())
}

/// Everything queued on every service, into the collector; with the fuzzy scheduler, each
/// state's gain set goes to the controller at once.
pub fn drain(ports: &SupervisorPorts, c: &mut Collector) -> anyhow::Result<()> {
    let mut failure = None;
    ports.state.drain(|s| {
        if let Some(g) = c.on_state(s) {
            // Connect a controller that subscribed since the last send (its first state, or
            // after a restart) before handing it the set: a publisher only delivers to the
            // subscribers it knows.
            if let Err(e) = ports
                .gains
                .refresh()
                .and_then(|()| ports.gains.send(g).map(drop))
            {
                failure.get_or_insert(e);
            }
        }
    })?;
    if let Some(e) = failure {
        return Err(e.into());
    }
    // Only what the run's controller sent is the run's torque, and only what the supervisor
    // and `supervisor gains` sent its gain sets: a stranger's samples (the plant and the
    // controller refuse and count them) are no part of the record.
    let own = Some(std::process::id() as i32);
    ports
        .torque
        .drain_judged(PublisherRule::controller(own), |t, origin| {
            if origin.trusted {
                c.on_torque(t, origin.publisher)
            }
        })?;
    ports.events_in.drain(|e| c.on_event(e))?;
    ports
        .gains_in
        .drain_judged(PublisherRule::supervisor(own), |g, origin| {
            if origin.trusted {
                c.on_gains(g)
            }
        })?;
    send_announcements(ports, c)
}

fn send_announcements(ports: &SupervisorPorts, c: &mut Collector) -> anyhow::Result<()> {
    for note in c.faults.notes() {
        c.recording.record(Record::Fault(note));
    }
    for event in c.faults.outbox() {
        ports.events.send(event)?;
    }
    Ok(())
}
