//! Fault tracking: when each fault struck, was detected and recovered. Process faults are
//! timed here in wall time (the supervisor injects them, or sees a controller exit); physics
//! faults in simulated time by the [`FaultMonitor`] that `tuner sim` runs too. Every transition
//! goes on /events.

use crate::recorder::FaultNote;
use contract::faults::{Fault, FaultMonitor, FaultTransition};
use contract::report::FaultRecord;
use std::time::Instant;
use wire::{Event, EventSample, StateSample};

/// A fault that acts on a process, as the supervisor injects or sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProcessFault {
    /// SIGKILL to the controller (plan `kill-controller`).
    KillController,
    /// SIGSTOP to the controller for a while (plan `hang-controller`).
    HangController,
    /// SIGKILL to the plant (plan `kill-plant`).
    KillPlant,
    /// The controller exited without being told to (seen, not injected).
    ControllerExit,
}

impl ProcessFault {
    /// The process fault of a plan entry; `None` for physics faults, which the plant injects.
    pub fn of_plan(fault: &Fault) -> Option<Self> {
        match fault {
            Fault::KillController { .. } => Some(ProcessFault::KillController),
            Fault::HangController { .. } => Some(ProcessFault::HangController),
            Fault::KillPlant { .. } => Some(ProcessFault::KillPlant),
            _ => None,
        }
    }

    /// report.json's `kind`.
    pub fn name(self) -> &'static str {
        match self {
            ProcessFault::KillController => "kill-controller",
            ProcessFault::HangController => "hang-controller",
            ProcessFault::KillPlant => "kill-plant",
            ProcessFault::ControllerExit => "controller-exit",
        }
    }

    /// Whether `seen` is what this injected fault looks like from outside.
    fn shows_as(self, seen: ProcessFault) -> bool {
        self == seen
            || (self == ProcessFault::KillController && seen == ProcessFault::ControllerExit)
    }
}

/// The faults of one run and the events announcing them.
#[derive(Debug)]
pub struct FaultTracker {
    /// The process faults (injected by signals, or seen: a controller that exited).
    faults: Vec<FaultRecord>,
    /// The physics faults, watched in simulated time exactly as `tuner sim` does.
    monitor: FaultMonitor,
    /// Events to publish on /events after the current drain.
    outbox: Vec<EventSample>,
    /// The same transitions for /faults, to record after the current drain.
    notes: Vec<FaultNote>,
    /// seq of the next note.
    next_note: u64,
    /// The fault awaiting recovery: its index and the last sign of life before it.
    open: Option<(usize, Instant)>,
    /// The injected fault awaiting detection: index, when, which.
    injected: Option<(usize, Instant, ProcessFault)>,
}

impl FaultTracker {
    pub fn new(monitor: FaultMonitor) -> Self {
        Self {
            faults: Vec::new(),
            monitor,
            outbox: Vec::new(),
            notes: Vec::new(),
            next_note: 0,
            open: None,
            injected: None,
        }
    }

    /// Physics faults: the true error of a state, in simulated time.
    pub fn observe_state(&mut self, s: &StateSample, e_true: [f64; 2]) {
        if self.monitor.is_empty() {
            return;
        }
        let (outbox, notes, next_note) = (&mut self.outbox, &mut self.notes, &mut self.next_note);
        self.monitor
            .observe(s.t_s, e_true, s.failsafe != 0, |transition, record| {
                outbox.push(fault_event(transition, record, s.t_s));
                notes.push(FaultNote::new(*next_note, transition, record, s.t_s));
                *next_note += 1;
            });
    }

    /// Whether any physics fault is watched (then the true error is needed per state).
    pub fn watches_physics(&self) -> bool {
        !self.monitor.is_empty()
    }

    /// A fault of the plan, injected now at simulated time `at_s`; detection and recovery fill
    /// in its record.
    pub fn inject(&mut self, fault: ProcessFault, at_s: f64) {
        self.faults.push(FaultRecord {
            kind: fault.name().to_string(),
            at_s,
            detected_after_ms: None,
            recovered_after_ms: None,
        });
        let i = self.faults.len() - 1;
        self.injected = Some((i, Instant::now(), fault));
        self.announce(FaultTransition::Injected, i, at_s);
    }

    /// The injected fault awaiting detection, if it is `fault`.
    fn take_injected(&mut self, fault: ProcessFault) -> Option<(usize, Instant)> {
        match self.injected {
            Some((i, at, injected)) if injected.shows_as(fault) => {
                self.injected = None;
                Some((i, at))
            }
            _ => None,
        }
    }

    /// The plant braked: an injected hang of the controller is detected.
    pub fn on_failsafe_entered(&mut self, sim_time: f64) {
        if let Some((i, injected)) = self.take_injected(ProcessFault::HangController) {
            self.faults[i].detected_after_ms = Some(injected.elapsed().as_secs_f64() * 1e3);
            self.open = Some((i, injected));
            self.announce(FaultTransition::Detected, i, sim_time);
        }
    }

    /// The plant is gone: an injected kill of the plant is detected (it never recovers).
    pub fn on_plant_exit(&mut self, sim_time: f64) {
        if let Some((i, injected)) = self.take_injected(ProcessFault::KillPlant) {
            self.faults[i].detected_after_ms = Some(injected.elapsed().as_secs_f64() * 1e3);
            self.announce(FaultTransition::Detected, i, sim_time);
        }
    }

    /// A fault seen by the supervisor at `detected`, `detected_after_ms` after the controller's
    /// last sign of life `last_torque_at`. An injected fault that shows this way is the same
    /// fault, seen now: its record is completed instead of a new one opened.
    pub fn seen(
        &mut self,
        fault: ProcessFault,
        detected_after_ms: f64,
        detected: Instant,
        last_torque_at: Instant,
        sim_time: f64,
    ) {
        if let Some((i, injected)) = self.take_injected(fault) {
            self.faults[i].detected_after_ms =
                Some(detected.duration_since(injected).as_secs_f64() * 1e3);
            self.open = Some((i, injected));
            self.announce(FaultTransition::Detected, i, sim_time);
            return;
        }
        self.faults.push(FaultRecord {
            kind: fault.name().to_string(),
            at_s: sim_time,
            detected_after_ms: Some(detected_after_ms),
            recovered_after_ms: None,
        });
        let i = self.faults.len() - 1;
        self.open = Some((i, last_torque_at));
        self.announce(FaultTransition::Detected, i, sim_time);
    }

    /// A torque arrived at `now`: the first after a fault means control is back.
    pub fn on_torque(&mut self, now: Instant, sim_time: f64) {
        if let Some((i, since)) = self.open.take() {
            self.faults[i].recovered_after_ms = Some(now.duration_since(since).as_secs_f64() * 1e3);
            self.announce(FaultTransition::Recovered, i, sim_time);
        }
    }

    /// An event for /events that is not a transition (a restart, say).
    pub fn push_event(&mut self, event: EventSample) {
        self.outbox.push(event);
    }

    /// The events to publish now.
    pub fn outbox(&mut self) -> std::vec::Drain<'_, EventSample> {
        self.outbox.drain(..)
    }

    /// The transitions to record on /faults now.
    pub fn notes(&mut self) -> std::vec::Drain<'_, FaultNote> {
        self.notes.drain(..)
    }

    fn announce(&mut self, transition: FaultTransition, i: usize, sim_time: f64) {
        let event = fault_event(transition, &self.faults[i], sim_time);
        self.outbox.push(event);
        let note = FaultNote::new(self.next_note, transition, &self.faults[i], sim_time);
        self.notes.push(note);
        self.next_note += 1;
    }

    /// report.json's `faults`: process and physics faults, in time order.
    pub fn records(&self) -> Vec<FaultRecord> {
        let mut all = self.faults.clone();
        all.extend_from_slice(self.monitor.records());
        all.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        all
    }
}

/// The /events message for a fault's transition.
fn fault_event(transition: FaultTransition, record: &FaultRecord, t_s: f64) -> EventSample {
    let at_s = record.at_s;
    let detected_after_ms = record.detected_after_ms.unwrap_or(0.0);
    let event = match transition {
        FaultTransition::Injected => Event::Fault { at_s },
        FaultTransition::Detected => Event::FaultDetected {
            at_s,
            detected_after_ms,
        },
        FaultTransition::Recovered => Event::FaultRecovered {
            at_s,
            detected_after_ms,
            recovered_after_ms: record.recovered_after_ms.unwrap_or(0.0),
        },
    };
    EventSample::with_args(
        event,
        t_s,
        format_args!(
            "fault {}: {} (at {:.3} s)",
            transition.name(),
            record.kind,
            record.at_s
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::EventKind;

    fn tracker() -> FaultTracker {
        FaultTracker::new(FaultMonitor::new(&[], [1.0, 1.0]))
    }

    #[test]
    fn a_killed_controller_is_the_exit_the_supervisor_sees() {
        let mut t = tracker();
        t.inject(ProcessFault::KillController, 1.0);
        let now = Instant::now();
        t.seen(ProcessFault::ControllerExit, 3.0, now, now, 1.01);
        t.on_torque(Instant::now(), 1.05);
        let records = t.records();
        assert_eq!(records.len(), 1, "{records:?}");
        assert_eq!(records[0].kind, "kill-controller");
        assert!(records[0].detected_after_ms.is_some());
        assert!(records[0].recovered_after_ms.is_some());
        let kinds: Vec<_> = t.outbox().map(|e| e.kind()).collect();
        assert_eq!(
            kinds,
            [
                Ok(EventKind::Fault),
                Ok(EventKind::FaultDetected),
                Ok(EventKind::FaultRecovered)
            ]
        );
        // The same three transitions for /faults, numbered, each with what was known then.
        let notes: Vec<FaultNote> = t.notes().collect();
        let seen: Vec<_> = notes
            .iter()
            .map(|n| (n.seq, n.transition, n.kind(), n.at_s))
            .collect();
        assert_eq!(
            seen,
            [
                (0, FaultTransition::Injected, "kill-controller", 1.0),
                (1, FaultTransition::Detected, "kill-controller", 1.0),
                (2, FaultTransition::Recovered, "kill-controller", 1.0),
            ]
        );
        assert_eq!(notes[0].detected_after_ms, None);
        assert!(notes[1].detected_after_ms.is_some() && notes[1].recovered_after_ms.is_none());
        assert!(notes[2].recovered_after_ms.is_some());
        assert_eq!(notes[2].t_s, 1.05);
        assert_eq!(t.notes().count(), 0, "taken once");
    }

    #[test]
    fn an_exit_nobody_injected_is_a_fault_of_its_own() {
        let mut t = tracker();
        t.inject(ProcessFault::HangController, 1.0);
        let now = Instant::now();
        t.seen(ProcessFault::ControllerExit, 3.0, now, now, 2.0);
        let kinds: Vec<_> = t.records().into_iter().map(|r| r.kind).collect();
        assert_eq!(kinds, ["hang-controller", "controller-exit"]);
        // The hang still awaits its detection by the plant's fail-safe.
        t.on_failsafe_entered(2.1);
        assert!(t.records()[0].detected_after_ms.is_some());
    }

    #[test]
    fn plan_faults_map_to_process_faults_by_name() {
        for fault in [
            Fault::KillController { at_s: 1.0 },
            Fault::HangController {
                at_s: 1.0,
                duration_s: 0.05,
            },
            Fault::KillPlant { at_s: 1.0 },
        ] {
            let p = ProcessFault::of_plan(&fault).unwrap();
            assert_eq!(p.name(), fault.name());
        }
    }
}
