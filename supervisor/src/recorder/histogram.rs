//! `/timing/histogram`: the writer thread's bucketed view of the plant wake-lateness and
//! state→torque latency distributions, taken from the recorded samples' own stamps by the rules
//! the report's histograms use ([`crate::timing::wake_lateness_ns`], [`crate::timing::latency_ns`]),
//! and written as a snapshot every [`SNAPSHOT_INTERVAL`] while samples arrive.
//!
//! Built here rather than in the watch loop so that the loop pays nothing for it. Samples the
//! recorder's queue dropped (counted in `samples.dropped`) are missing from it too.
//!
//! The buckets are log-spaced, 2^(1/8) apart (9 % wide) from 1 µs, so one shape serves a 2 µs
//! real-time wake-up and a 50 ms stall alike; a snapshot's arrays stop at the highest bucket
//! either histogram has filled, so that Foxglove's Plot panel fits its x axis to the data.

use std::time::Duration;

use super::fields::NullCount;
use super::topics::{HistogramMessage, Record};
use crate::timing::{latency_ns, wake_lateness_ns};

/// How often a snapshot is written while samples arrive (the issue asks for 100–250 ms).
pub const SNAPSHOT_INTERVAL: Duration = Duration::from_millis(200);

/// Buckets per doubling.
const PER_OCTAVE: f64 = 8.0;

/// 26 octaves from 1 µs reach 67 s, past the 60 s the report's histograms hold; the last
/// bucket also takes anything longer.
const BUCKETS: usize = 26 * PER_OCTAVE as usize + 1;

/// Bucket counts of both distributions and what a snapshot needs besides.
#[derive(Debug, Clone)]
pub struct TimingHistograms {
    upper_us: Vec<f64>,
    lateness: Vec<u64>,
    latency: Vec<u64>,
    lateness_total: u64,
    latency_total: u64,
    /// Simulated time of the latest state.
    t_s: f64,
    seq: u64,
    /// Samples arrived since the last snapshot.
    changed: bool,
}

impl Default for TimingHistograms {
    fn default() -> Self {
        Self {
            upper_us: (0..BUCKETS)
                .map(|i| (i as f64 / PER_OCTAVE).exp2())
                .collect(),
            lateness: vec![0; BUCKETS],
            latency: vec![0; BUCKETS],
            lateness_total: 0,
            latency_total: 0,
            t_s: 0.0,
            seq: 0,
            changed: false,
        }
    }
}

/// The bucket of a duration: the first whose upper edge is at least `ns`; ≤ 1 µs (an early
/// wake included) is the first.
fn bucket(ns: i64) -> usize {
    let us = ns as f64 / 1e3;
    if us.is_nan() || us <= 1.0 {
        return 0;
    }
    ((us.log2() * PER_OCTAVE).ceil() as usize).min(BUCKETS - 1)
}

impl TimingHistograms {
    /// Counts what `record` contributes (states: wake lateness; torques: latency).
    pub fn observe(&mut self, record: &Record) {
        match record {
            Record::State(s) => {
                self.t_s = s.t_s;
                if let Some(ns) = wake_lateness_ns(s) {
                    self.lateness[bucket(ns)] += 1;
                    self.lateness_total += 1;
                    self.changed = true;
                }
            }
            Record::Torque(t) => {
                self.latency[bucket(latency_ns(t))] += 1;
                self.latency_total += 1;
                self.changed = true;
            }
            _ => {}
        }
    }

    /// Whether samples arrived since the last snapshot.
    pub fn changed(&self) -> bool {
        self.changed
    }

    /// Writes the next snapshot into `buf` (cleared first) as its JSON message; returns its seq.
    pub fn snapshot(&mut self, nulls: &mut NullCount, buf: &mut Vec<u8>) -> u64 {
        self.changed = false;
        self.seq += 1;
        let filled = |counts: &[u64]| counts.iter().rposition(|&c| c > 0).map_or(0, |i| i + 1);
        let len = filled(&self.lateness).max(filled(&self.latency)).max(1);
        let message = HistogramMessage {
            seq: self.seq,
            t_s: nulls.finite_or_null(self.t_s),
            upper_us: &self.upper_us[..len],
            lateness_count: &self.lateness[..len],
            lateness_total: self.lateness_total,
            latency_count: &self.latency[..len],
            latency_total: self.latency_total,
        };
        buf.clear();
        // A Vec has no I/O error and the message no failing Serialize impl.
        serde_json::to_writer(&mut *buf, &message).expect("a histogram message serialises");
        self.seq
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::{StateSample, TorqueSample};

    fn state(step: u64, lateness_ns: i64) -> Record {
        Record::State(StateSample {
            seq: step,
            step,
            t_s: step as f64 * 1e-3,
            wake_lateness_ns: lateness_ns,
            ..Default::default()
        })
    }

    fn torque(latency_ns: u64) -> Record {
        Record::Torque(TorqueSample {
            state_publish_ns: 1_000_000,
            publish_ns: 1_000_000 + latency_ns,
            ..Default::default()
        })
    }

    #[test]
    fn buckets_are_the_first_edge_at_or_above_the_value() {
        let h = TimingHistograms::default();
        assert_eq!(h.upper_us.len(), BUCKETS);
        assert_eq!(
            (h.upper_us[0], h.upper_us[8], h.upper_us[16]),
            (1.0, 2.0, 4.0)
        );
        for (ns, expected_edge_us) in [(-5, 1.0), (0, 1.0), (1_000, 1.0), (2_000, 2.0)] {
            assert_eq!(h.upper_us[bucket(ns)], expected_edge_us, "{ns} ns");
        }
        for ns in [1_001, 50_000, 73_123, 999_999, 20_000_000] {
            let i = bucket(ns);
            let us = ns as f64 / 1e3;
            assert!(
                h.upper_us[i] >= us && h.upper_us[i - 1] < us,
                "{ns} ns in bucket {i}"
            );
        }
        assert_eq!(
            bucket(i64::MAX),
            BUCKETS - 1,
            "anything longer goes to the last"
        );
    }

    #[test]
    fn snapshots_count_by_the_report_rules_and_stop_at_the_highest_filled_bucket() {
        let mut h = TimingHistograms::default();
        assert!(!h.changed());
        // The first state has no deadline before it: not counted.
        h.observe(&state(0, 900_000));
        assert!(!h.changed());
        for step in 1..=10 {
            h.observe(&state(step, 40_000));
            h.observe(&torque(20_000));
        }
        h.observe(&torque(100_000));
        let mut last = state(11, 5_000_000);
        if let Record::State(s) = &mut last {
            s.flags = StateSample::FLAG_FINAL;
        }
        h.observe(&last);
        assert!(h.changed());
        let (mut nulls, mut buf) = (NullCount::default(), Vec::new());
        assert_eq!(h.snapshot(&mut nulls, &mut buf), 1);
        assert!(!h.changed());
        let m: serde_json::Value = serde_json::from_slice(&buf).unwrap();
        let counts = |k: &str| -> Vec<u64> {
            m[k].as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_u64().unwrap())
                .collect()
        };
        let (lateness, latency) = (counts("lateness_count"), counts("latency_count"));
        let upper = m["upper_us"].as_array().unwrap();
        assert_eq!(upper.len(), bucket(100_000) + 1, "up to the 100 µs torque");
        assert_eq!((lateness.len(), latency.len()), (upper.len(), upper.len()));
        assert_eq!(lateness[bucket(40_000)], 10);
        assert_eq!(
            lateness.iter().sum::<u64>(),
            10,
            "neither the first nor the final state"
        );
        assert_eq!((latency[bucket(20_000)], latency[bucket(100_000)]), (10, 1));
        assert_eq!(
            (m["lateness_total"].as_u64(), m["latency_total"].as_u64()),
            (Some(10), Some(11))
        );
        assert_eq!(m["t_s"], 0.011);
        assert_eq!(nulls.get(), 0);
        let topic = &super::super::topics::TOPIC_TABLE[super::super::topics::HISTOGRAM_TOPIC];
        assert_eq!(topic.name, "/timing/histogram");
        let schema = serde_json::to_value(topic.json_schema()).unwrap();
        assert_eq!(
            super::super::testing::violations(&schema, &m),
            Vec::<String>::new()
        );
    }
}
