//! Timing measured from the samples themselves (docs/DESIGN.md §6): wake lateness, state→torque
//! latency, controller compute time; recorded in HDR histograms at 1 ns resolution.

use contract::report::Percentiles;
use hdrhistogram::Histogram;
use wire::{StateSample, TorqueSample};

/// The plant wake lateness (ns) a state contributes to the lateness histogram, if any: every
/// state but the first (which has no deadline before it) and the final one (sent on stop, not
/// at a deadline). One rule for the report's histogram and the recording's.
pub fn wake_lateness_ns(s: &StateSample) -> Option<i64> {
    (s.step > 0 && !s.is_final()).then_some(s.wake_lateness_ns)
}

/// The state→torque latency (ns) of a torque: its publish stamp less its state's.
pub fn latency_ns(t: &TorqueSample) -> i64 {
    t.publish_ns as i64 - t.state_publish_ns as i64
}

/// One distribution in ns (1 ns to 60 s, 3 significant digits).
#[derive(Debug, Clone)]
pub struct LatencyHistogram(Histogram<u64>);

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self(Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds"))
    }
}

impl LatencyHistogram {
    /// Records `ns` (saturating into the histogram's range; negative lateness counts as 0).
    pub fn record(&mut self, ns: i64) {
        let v = ns.clamp(1, 60_000_000_000) as u64;
        self.0.saturating_record(v);
    }

    pub fn count(&self) -> u64 {
        self.0.len()
    }

    /// p50/p90/p99/p99.9/max in µs.
    pub fn percentiles_us(&self) -> Percentiles {
        if self.0.is_empty() {
            return Percentiles::default();
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        Percentiles {
            p50: us(self.0.value_at_quantile(0.5)),
            p90: us(self.0.value_at_quantile(0.9)),
            p99: us(self.0.value_at_quantile(0.99)),
            p999: us(self.0.value_at_quantile(0.999)),
            max: us(self.0.max()),
            count: self.0.len(),
        }
    }

    /// Log-spaced buckets (upper edge in µs, count) for the histogram plot.
    pub fn buckets_us(&self) -> Vec<(f64, u64)> {
        if self.0.is_empty() {
            return Vec::new();
        }
        self.0
            .iter_log(1000, 1.25)
            .map(|v| {
                (
                    v.value_iterated_to() as f64 / 1000.0,
                    v.count_since_last_iteration(),
                )
            })
            .collect()
    }
}

/// The median of a sample (the mean of the middle two for an even count); `None` when empty.
pub fn median(mut xs: Vec<f64>) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    Some(if n % 2 == 1 {
        xs[n / 2]
    } else {
        (xs[n / 2 - 1] + xs[n / 2]) / 2.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_empty_samples() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0]), Some(2.5));
        assert_eq!(median(vec![]), None);
    }

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = LatencyHistogram::default();
        for i in 1..=1000 {
            h.record(i * 1000);
        }
        let p = h.percentiles_us();
        assert!((p.p50 - 500.0).abs() < 1.0, "{p:?}");
        assert!((p.p99 - 990.0).abs() < 1.5, "{p:?}");
        assert!((p.max - 1000.0).abs() < 1.0, "{p:?}");
        assert_eq!(p.count, 1000);
        assert_eq!(h.buckets_us().iter().map(|b| b.1).sum::<u64>(), 1000);
        h.record(-5);
        assert_eq!(h.count(), 1001);
    }
}
