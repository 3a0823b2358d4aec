//! Gain scheduling in the process graph: the fuzzy scheduler's set for the next cycle from each
//! state (handed to the controller at once), and the record of every set the run used.

use contract::report::GainSetUse;
use contract::{GainSet, ResolvedRun, Scenario};
use controller::GainSchedule;
use wire::{GainSample, GainSource, StateSample};

#[derive(Debug)]
pub struct GainScheduling {
    schedule: GainSchedule,
    /// report.json's `gain_sets`: the initial set, the schedule's, each handover.
    gain_sets: Vec<GainSetUse>,
}

impl GainScheduling {
    pub fn new(resolved: &ResolvedRun, schedule: GainSchedule) -> Self {
        let mut gain_sets = vec![GainSetUse {
            id: 0,
            from_s: 0.0,
            gains: resolved.gains,
            source: resolved.gain_source.clone(),
        }];
        gain_sets.extend(schedule.scheduled_use(&resolved.scenario));
        Self {
            schedule,
            gain_sets,
        }
    }

    pub fn schedule(&self) -> &GainSchedule {
        &self.schedule
    }

    /// The set for the cycle after state `s`, from the errors the controller sees
    /// (computed as the controller does, so lockstep equals offline).
    pub fn next(&self, s: &StateSample, scenario: &Scenario) -> Option<GainSample> {
        self.schedule
            .next_gains_after_state(scenario, s.step, s.sensed_v)
            .map(|g| GainSample {
                gains: g.to_array(),
                bumpless: 0,
                source: GainSource::Fuzzy as u32,
                state_seq: s.seq,
                ..Default::default()
            })
    }

    /// The controller applied a handed-over set (`supervisor gains`); the fuzzy scheduler's
    /// sets are not announced one by one (the trace has them).
    pub fn on_applied(&mut self, id: u64, from_s: f64, gains: GainSet) {
        self.gain_sets.push(GainSetUse {
            id,
            from_s,
            gains,
            source: "handover (supervisor gains)".to_string(),
        });
    }

    pub fn gain_sets(&self) -> &[GainSetUse] {
        &self.gain_sets
    }
}
