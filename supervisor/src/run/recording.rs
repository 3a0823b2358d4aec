//! Recording: every sample goes to run.mcap (through the recorder's lock-free queue), and the
//! states and torques are kept to pair them into trace rows after the run, exactly as the
//! offline loop does.

use crate::recorder::{Record, Recorder};
use controller::{lyapunov, ControlOutput};
use shared::contract::wire::{StateSample, TorqueSample};
use shared::{GainSet, Metrics, MetricsAccumulator, Scenario, TraceRow};
use std::collections::{BTreeMap, HashMap};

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

    /// Pairs each state with the torque the plant took for it, exactly as the offline loop
    /// pairs them: the newest answer to the state that was published after it and before the
    /// next state. The plant looks for torque just before it publishes its next state, so an
    /// answer sent later (late, or to an old state) is one it never took, and one sent before
    /// the state existed answers nothing.
    pub fn trace_and_metrics(&self, scenario: &Scenario) -> (Vec<TraceRow>, Metrics) {
        let next_publish = self
            .states
            .iter()
            .skip(1)
            .map(|s| s.publish_ns)
            // Without a final state (the plant was killed) the last state's answer stands.
            .chain(std::iter::once(
                self.final_state.map_or(u64::MAX, |s| s.publish_ns),
            ));
        let window: HashMap<u64, (u64, u64)> = self
            .states
            .iter()
            .zip(next_publish)
            .map(|(s, next)| (s.seq, (s.publish_ns, next)))
            .collect();
        let mut answer: BTreeMap<u64, &TorqueSample> = BTreeMap::new();
        for t in &self.torques {
            let Some(&(from, to)) = window.get(&t.state_seq) else {
                continue;
            };
            if (from..to).contains(&t.publish_ns) {
                answer.insert(t.state_seq, t);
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
