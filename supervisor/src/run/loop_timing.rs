//! Timing of the loop, measured from the samples' own stamps: plant wake lateness, state→torque
//! latency (and its wake-up share), controller compute time, fail-safe cycles and the samples
//! lost in transit (sequence gaps). A `/timing` record goes to run.mcap once per simulated
//! second.

use crate::recorder::TimingRecord;
use crate::timing::{latency_ns, wake_lateness_ns, LatencyHistogram};
use contract::report::{LoopAllocations, LoopPageFaults, RealtimeGranted, Timing};
use wire::{StateSample, TorqueSample};

/// Samples missing from one publisher's stream, from the gaps in its `seq`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqGaps {
    next: Option<u64>,
    lost: u64,
}

impl SeqGaps {
    pub fn see(&mut self, seq: u64) {
        if let Some(next) = self.next {
            // A smaller seq is a new publisher (a restarted controller starts at 0 again).
            self.lost += seq.saturating_sub(next);
        }
        self.next = Some(seq + 1);
    }

    pub fn lost(&self) -> u64 {
        self.lost
    }
}

#[derive(Debug)]
pub struct LoopTiming {
    pub lateness: LatencyHistogram,
    pub latency: LatencyHistogram,
    pub wake: LatencyHistogram,
    pub compute: LatencyHistogram,
    failsafe_cycles: u64,
    state_gaps: SeqGaps,
    torque_gaps: SeqGaps,
    /// Cycles per `/timing` record (one simulated second).
    record_every: u64,
    last_record_step: u64,
    record_seq: u64,
}

impl LoopTiming {
    pub fn new(dt_s: f64) -> Self {
        Self {
            lateness: LatencyHistogram::default(),
            latency: LatencyHistogram::default(),
            wake: LatencyHistogram::default(),
            compute: LatencyHistogram::default(),
            failsafe_cycles: 0,
            state_gaps: SeqGaps::default(),
            torque_gaps: SeqGaps::default(),
            record_every: (1.0 / dt_s).round() as u64,
            last_record_step: 0,
            record_seq: 0,
        }
    }

    /// Takes a (non-final) state; returns the `/timing` record due at it, if one is.
    pub fn on_state(&mut self, s: &StateSample) -> Option<TimingRecord> {
        self.state_gaps.see(s.seq);
        if let Some(ns) = wake_lateness_ns(s) {
            self.lateness.record(ns);
        }
        if s.failsafe != 0 {
            self.failsafe_cycles += 1;
        }
        if s.step < self.last_record_step + self.record_every {
            return None;
        }
        self.last_record_step = s.step;
        self.record_seq += 1;
        let (l, lat, c) = (
            self.lateness.percentiles_us(),
            self.latency.percentiles_us(),
            self.compute.percentiles_us(),
        );
        Some(TimingRecord {
            seq: self.record_seq,
            t_s: s.t_s,
            tick_lateness_p50_us: l.p50,
            tick_lateness_p99_us: l.p99,
            latency_p50_us: lat.p50,
            latency_p99_us: lat.p99,
            compute_p50_us: c.p50,
            deadline_misses: s.missed_cycles as u64,
            failsafe_cycles: self.failsafe_cycles,
            samples_lost: self.samples_lost(),
        })
    }

    /// The final state ends its stream too: a gap before it is a loss.
    pub fn on_final_state(&mut self, s: &StateSample) {
        self.state_gaps.see(s.seq);
    }

    pub fn on_torque(&mut self, t: &TorqueSample) {
        self.torque_gaps.see(t.seq);
        self.latency.record(latency_ns(t));
        self.wake
            .record(t.receive_ns as i64 - t.state_publish_ns as i64);
        self.compute.record(t.compute_ns as i64);
    }

    pub fn failsafe_cycles(&self) -> u64 {
        self.failsafe_cycles
    }

    /// State and torque samples lost so far, as the gaps in their sequence numbers show.
    pub fn samples_lost(&self) -> u64 {
        self.state_gaps.lost() + self.torque_gaps.lost()
    }

    /// report.json's `timing`.
    pub fn report(
        &self,
        deadline_misses: u64,
        states_unanswered: Option<u64>,
        realtime: RealtimeGranted,
        loop_allocations: LoopAllocations,
        loop_page_faults: LoopPageFaults,
    ) -> Timing {
        Timing {
            tick_lateness_us: self.lateness.percentiles_us(),
            latency_us: self.latency.percentiles_us(),
            controller_wake_us: self.wake.percentiles_us(),
            controller_compute_us: self.compute.percentiles_us(),
            deadline_misses,
            failsafe_cycles: self.failsafe_cycles,
            states_unanswered,
            realtime,
            loop_allocations,
            loop_page_faults,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_count_the_missing_samples_and_a_restart_is_not_a_loss() {
        let mut g = SeqGaps::default();
        for seq in [0, 1, 2, 5, 6, 8] {
            g.see(seq);
        }
        assert_eq!(g.lost(), 3);
        // A restarted publisher counts from 0 again.
        for seq in [0, 1, 2] {
            g.see(seq);
        }
        assert_eq!(g.lost(), 3);
    }

    #[test]
    fn timing_records_carry_the_samples_lost_so_far() {
        let mut timing = LoopTiming::new(0.5);
        let state = |seq: u64, step: u64| StateSample {
            seq,
            step,
            t_s: step as f64 * 0.5,
            ..Default::default()
        };
        assert!(timing.on_state(&state(0, 0)).is_none());
        assert!(timing.on_state(&state(1, 1)).is_none());
        // Two states lost on the way, then a record is due.
        let record = timing
            .on_state(&state(4, 4))
            .expect("a record every 2 cycles");
        assert_eq!(record.samples_lost, 2);
        assert_eq!(record.seq, 1);
    }
}
