//! Recording: every sample goes to run.mcap (through the recorder's lock-free queue), and the
//! states and torques are kept to pair them into trace rows after the run, exactly as the
//! offline loop does.

use crate::recorder::{Record, Recorder};
use contract::{GainSet, Metrics, MetricsAccumulator, Scenario, TraceRow};
use controller::{lyapunov, ControlOutput};
use std::collections::{BTreeMap, HashMap};
use wire::{StateSample, TorqueSample};

pub struct Recording {
    recorder: Option<Recorder>,
    states: Vec<StateSample>,
    torques: Vec<TorqueSample>,
    /// The plant's last state (flagged final): the run is over.
    pub final_state: Option<StateSample>,
}

impl Recording {
    pub fn new(recorder: Option<Recorder>, cycles: u64) -> Self {
        // Reserved up front: the supervisor keeps every sample of the run without reallocating.
        let capacity = cycles as usize + 16;
        Self {
            recorder,
            states: Vec::with_capacity(capacity),
            torques: Vec::with_capacity(capacity),
            final_state: None,
        }
    }

    /// Into run.mcap; never waits (a full queue drops and counts).
    pub fn record(&self, record: Record) {
        if let Some(r) = &self.recorder {
            r.push(record);
        }
    }

    pub fn keep_state(&mut self, s: StateSample) {
        self.states.push(s);
    }

    pub fn keep_torque(&mut self, t: TorqueSample) {
        self.torques.push(t);
    }

    /// Simulated time of the latest state.
    pub fn sim_time(&self) -> f64 {
        self.states.last().map(|s| s.t_s).unwrap_or(0.0)
    }

    /// The final state, or else the latest one.
    pub fn last_state(&self) -> Option<StateSample> {
        self.final_state.or(self.states.last().copied())
    }

    /// The recorder, to finish run.mcap once the children are done.
    pub fn take_recorder(&mut self) -> Option<Recorder> {
        self.recorder.take()
    }

    /// Pairs each state with the controller's answer to it, exactly as the offline loop pairs
    /// them: the first one sent after the state was (a controller that misbehaves may answer a
    /// state before it exists, or again later; the plant never takes those).
    pub fn trace_and_metrics(&self, scenario: &Scenario) -> (Vec<TraceRow>, Metrics) {
        let published: HashMap<u64, u64> =
            self.states.iter().map(|s| (s.seq, s.publish_ns)).collect();
        let mut answer: BTreeMap<u64, &TorqueSample> = BTreeMap::new();
        for t in &self.torques {
            if published
                .get(&t.state_seq)
                .is_some_and(|&state_ns| t.publish_ns >= state_ns)
            {
                answer.entry(t.state_seq).or_insert(t);
            }
        }
        let mut metrics = MetricsAccumulator::for_scenario(scenario);
        let mut rows = Vec::with_capacity(self.states.len());
        for s in &self.states {
            let Some(t) = answer.get(&s.seq) else {
                continue;
            };
            let out = ControlOutput {
                tau: t.tau,
                sigma: t.sigma,
                e: t.e,
                v_d: scenario.reference.value(s.step as f64 * scenario.dt_s),
                lyapunov: lyapunov(t.sigma),
                gains: GainSet::from_array(t.gains),
            };
            let row = TraceRow::of_cycle(s.t_s, &s.q, s.v, s.d, &out);
            if !row.is_finite() {
                continue;
            }
            metrics.record(row.t, row.e, row.v, row.tau, out.lyapunov);
            rows.push(row);
        }
        (rows, metrics.finish())
    }
}
