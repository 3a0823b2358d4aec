//! What the supervisor keeps of a run while it watches: one part per concern, fed by the three
//! handlers the watch loop's drain calls for each sample.

use super::fault_tracking::FaultTracker;
use super::loop_timing::LoopTiming;
use super::progress::Progress;
use super::recording::Recording;
use super::scheduling::GainScheduling;
use crate::recorder::{Record, Recorder};
use contract::faults::FaultMonitor;
use contract::gains::RefusedGainSet;
use contract::report::{
    LoopAllocations, LoopPageFaults, PageFaults, RealtimeGranted, Rejected, Timing,
};
use contract::ResolvedRun;
use controller::{velocity_error, GainSchedule};
use std::time::Instant;
use wire::admission::Rejection;
use wire::{
    Event, EventSample, GainSample, LoopMemory, LoopReport, Role, StateSample, TorqueSample,
};

/// When each side last showed a sign of life: the watch loop's hang detection.
#[derive(Debug, Clone, Copy)]
pub struct Liveness {
    pub last_state_at: Instant,
    pub last_torque_at: Instant,
}

/// What the children report of themselves on /events.
#[derive(Debug, Default)]
pub struct ChildReports {
    /// Their real-time grants (their Started events).
    pub realtime: Vec<String>,
    pub plant_stopped: Option<LoopReport>,
    pub controller_stopped: Option<LoopReport>,
    /// Their LoopMemory events.
    pub plant_memory: Option<LoopMemory>,
    pub controller_memory: Option<LoopMemory>,
    /// The plant's Singular or Diverged event.
    pub end_event: Option<EventSample>,
    /// The samples each refused, by reason (their SamplesRejected events carry running counts).
    pub rejected: Rejected,
}

impl ChildReports {
    /// Filed by the role the report names, whatever else the process says.
    pub fn file_stop(&mut self, report: LoopReport) {
        match report {
            LoopReport::Plant { .. } => self.plant_stopped = Some(report),
            LoopReport::Controller { .. } => self.controller_stopped = Some(report),
        }
    }

    /// Files a running count of refused samples; the highest count of a reason is its tally.
    pub fn file_rejection(&mut self, role: Role, reason: Rejection, count: u64) {
        let counts = match role {
            Role::Plant => &mut self.rejected.plant,
            Role::Controller => &mut self.rejected.controller,
            Role::Supervisor => return,
        };
        counts.set(reason, counts.get(reason).max(count));
    }

    /// Filed by the role the event names.
    pub fn file_memory(&mut self, role: Role, memory: LoopMemory) {
        match role {
            Role::Plant => self.plant_memory = Some(memory),
            Role::Controller => self.controller_memory = Some(memory),
            Role::Supervisor => {}
        }
    }

    pub fn both_stopped(&self) -> bool {
        self.plant_stopped.is_some() && self.controller_stopped.is_some()
    }

    /// Their loops' allocation counts, from their Stopped events.
    pub fn loop_allocations(&self) -> LoopAllocations {
        let allocations = |r: &Option<LoopReport>| r.map(|r| r.allocations());
        let sent = |r: &Option<LoopReport>| r.map(|r| r.samples_sent());
        let pool_hits = |m: &Option<LoopMemory>| m.map(|m| m.pool_hits);
        LoopAllocations {
            plant: allocations(&self.plant_stopped),
            plant_pool_hits: pool_hits(&self.plant_memory),
            plant_samples_sent: sent(&self.plant_stopped),
            controller: allocations(&self.controller_stopped),
            controller_pool_hits: pool_hits(&self.controller_memory),
            controller_samples_sent: sent(&self.controller_stopped),
        }
    }

    /// The states the controller's loop left unanswered, from its Stopped event.
    pub fn states_unanswered(&self) -> Option<u64> {
        match self.controller_stopped {
            Some(LoopReport::Controller {
                states_unanswered, ..
            }) => Some(states_unanswered),
            _ => None,
        }
    }

    /// Their loops' page faults, from their LoopMemory events.
    pub fn loop_page_faults(&self) -> LoopPageFaults {
        let faults = |m: &Option<LoopMemory>| {
            m.map(|m| PageFaults {
                minor: m.minor_faults,
                major: m.major_faults,
            })
        };
        LoopPageFaults {
            plant: faults(&self.plant_memory),
            controller: faults(&self.controller_memory),
        }
    }
}

pub struct Collector {
    pub resolved: ResolvedRun,
    pub recording: Recording,
    pub scheduling: GainScheduling,
    pub faults: FaultTracker,
    pub timing: LoopTiming,
    pub progress: Progress,
    pub liveness: Liveness,
    pub children: ChildReports,
    /// The publisher and seq of the last torque taken ([`Collector::on_torque`]).
    last_torque: Option<(u128, u64)>,
}

impl Collector {
    pub fn new(resolved: &ResolvedRun, recorder: Option<Recorder>, schedule: GainSchedule) -> Self {
        let scenario = &resolved.scenario;
        let now = Instant::now();
        Self {
            resolved: resolved.clone(),
            recording: Recording::new(recorder, scenario.cycles()),
            scheduling: GainScheduling::new(resolved, schedule),
            faults: FaultTracker::new(FaultMonitor::for_scenario(scenario)),
            timing: LoopTiming::new(scenario.dt_s),
            progress: Progress::new(
                scenario.cycles(),
                &format!("{} / {}", scenario.name, resolved.law),
            ),
            liveness: Liveness {
                last_state_at: now,
                last_torque_at: now,
            },
            children: ChildReports::default(),
            last_torque: None,
        }
    }

    /// Simulated time of the latest state.
    pub fn sim_time(&self) -> f64 {
        self.recording.sim_time()
    }

    /// Takes a state; returns the gain set to hand over for the next cycle, if scheduling.
    pub fn on_state(&mut self, s: StateSample) -> Option<GainSample> {
        self.recording.record(Record::State(s));
        self.liveness.last_state_at = Instant::now();
        if s.is_final() {
            self.timing.on_final_state(&s);
            self.recording.final_state = Some(s);
            return None;
        }
        let scenario = &self.resolved.scenario;
        let v_d = scenario.reference.value(s.step as f64 * scenario.dt_s);
        if self.faults.watches_physics() {
            self.faults.observe_state(&s, velocity_error(v_d, s.v));
        }
        let scheduled = self.scheduling.next(&s, scenario);
        if let Some(record) = self.timing.on_state(&s) {
            self.recording.record(Record::Timing(record));
        }
        self.progress.at_cycle(s.step);
        self.recording.keep_state(s);
        scheduled
    }

    /// Takes a torque of the run's controller (`publisher`, its iceoryx2 id). What the plant
    /// refuses whatever the state, a non-finite torque or a repeated seq, is not recorded: NaN
    /// never reaches a file.
    pub fn on_torque(&mut self, t: TorqueSample, publisher: u128) {
        let repeated = self
            .last_torque
            .is_some_and(|(p, seq)| p == publisher && t.seq <= seq);
        if repeated || !t.tau.iter().all(|tau| tau.is_finite()) {
            return;
        }
        self.last_torque = Some((publisher, t.seq));
        self.recording.record(Record::Torque(t));
        let now = Instant::now();
        self.faults.on_torque(now, self.sim_time());
        self.liveness.last_torque_at = now;
        self.timing.on_torque(&t);
        self.recording.keep_torque(t);
    }

    pub fn on_gains(&mut self, g: GainSample) {
        self.recording.record(Record::Gains(g));
    }

    pub fn on_event(&mut self, e: EventSample) {
        self.recording.record(Record::Event(e));
        let note = |c: &Self| {
            c.progress
                .note(format_args!("t = {:.3} s: {}", e.t_s, e.text()))
        };
        match e.event() {
            Ok(Event::Started { .. }) => self.children.realtime.push(e.text().to_string()),
            Ok(Event::Stopped { report }) => self.children.file_stop(report),
            Ok(Event::LoopMemory { role, memory }) => self.children.file_memory(role, memory),
            Ok(Event::Singular { .. } | Event::Diverged { .. }) => {
                self.children.end_event = Some(e);
                self.progress.note(format_args!("{}", e.text()));
            }
            Ok(Event::GainSetApplied { id, gains }) => {
                self.scheduling.on_applied(id, e.t_s, gains);
                note(self);
            }
            Ok(Event::GainSetRefused { id, refusal }) => {
                // The text is cut to its buffer: the refusal in full.
                let refused = RefusedGainSet { id, refusal };
                self.progress
                    .note(format_args!("t = {:.3} s: {refused}", e.t_s));
            }
            Ok(Event::FailSafeEntered) => {
                // The plant noticed a hung controller: the hang fault is detected.
                self.faults.on_failsafe_entered(self.sim_time());
                note(self);
            }
            Ok(Event::SamplesRejected {
                role,
                reason,
                count,
            }) => {
                self.children.file_rejection(role, reason, count);
                note(self);
            }
            Ok(Event::FailSafeExited | Event::Fault { .. } | Event::TorqueTimeout { .. }) => {
                note(self)
            }
            _ => {}
        }
    }

    /// report.json's `timing`.
    pub fn timing_report(&self, mut realtime: RealtimeGranted) -> Timing {
        realtime
            .notes
            .extend(self.children.realtime.iter().cloned());
        let deadline_misses = self
            .recording
            .last_state()
            .map(|s| s.missed_cycles as u64)
            .unwrap_or(0);
        self.timing.report(
            deadline_misses,
            self.children.states_unanswered(),
            realtime,
            self.children.loop_allocations(),
            self.children.loop_page_faults(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plant `Stopped` is the plant's, in report.json too: before the typed events a `Stopped`
    /// whose code happened to be 1 was filed as the controller's.
    #[test]
    fn a_plant_stopped_is_filed_as_the_plants_and_a_controller_stopped_as_the_controllers() {
        let plant = LoopReport::Plant {
            allocations: 2017,
            samples_sent: 2003,
            missed_cycles: 1,
            failsafe_cycles: 12,
        };
        let controller = LoopReport::Controller {
            allocations: 1999,
            samples_sent: 1998,
            states_answered: 1998,
            states_unanswered: 3,
        };
        let mut children = ChildReports::default();
        for report in [plant, controller] {
            let sent = EventSample::new(Event::Stopped { report }, 2.0, "stopped");
            let Ok(Event::Stopped { report }) = sent.event() else {
                panic!("a Stopped reads back as one: {sent:?}");
            };
            children.file_stop(report);
            if report == plant {
                assert_eq!(children.controller_stopped, None);
            }
        }
        assert!(children.both_stopped());
        assert_eq!(children.states_unanswered(), Some(3));
        let allocations = children.loop_allocations();
        assert_eq!(
            (allocations.plant, allocations.plant_samples_sent),
            (Some(2017), Some(2003))
        );
        assert_eq!(
            (allocations.controller, allocations.controller_samples_sent),
            (Some(1999), Some(1998))
        );
    }
}
