//! What a sweep measures per run, and the statistics over its draws.
//!
//! A run that did not complete (singular, diverged) has no value that compares with a completed
//! run's: it ranks above every completed run, as +∞. So the quantiles and the worst case are
//! taken over all draws with failures at +∞, and come out `null` once they land on one; the mean
//! is over the completed runs, and the failure fractions say how many did not. Quantiles are
//! nearest-rank (the ⌈p·n⌉-th smallest), so a merged sweep gives the same numbers as one run.

use crate::risk::{nearest_rank, Risk};
use crate::simulation::SimulationRun;
use contract::{Criterion, Status};
use serde::{Deserialize, Serialize};

/// One measure of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    Ise,
    Itse,
    Iae,
    Itae,
    /// max over the wheels of max |τ_i| (N·m).
    PeakTorque,
    /// Σ over the wheels of the torque's total variation per second (N·m/s).
    TorqueVariation,
}

impl Measure {
    pub const ALL: [Measure; 6] = [
        Measure::Ise,
        Measure::Itse,
        Measure::Iae,
        Measure::Itae,
        Measure::PeakTorque,
        Measure::TorqueVariation,
    ];

    pub fn name(&self) -> &'static str {
        match self {
            Measure::Ise => "ise",
            Measure::Itse => "itse",
            Measure::Iae => "iae",
            Measure::Itae => "itae",
            Measure::PeakTorque => "peak_torque",
            Measure::TorqueVariation => "torque_variation",
        }
    }

    pub fn title(&self) -> &'static str {
        match self {
            Measure::Ise => "ISE",
            Measure::Itse => "ITSE",
            Measure::Iae => "IAE",
            Measure::Itae => "ITAE",
            Measure::PeakTorque => "peak |τ| (N·m)",
            Measure::TorqueVariation => "torque TV (N·m/s)",
        }
    }

    pub fn parse(text: &str) -> Result<Measure, String> {
        Measure::ALL
            .into_iter()
            .find(|m| m.name() == text)
            .ok_or_else(|| {
                let names: Vec<_> = Measure::ALL.iter().map(|m| m.name()).collect();
                format!("`{text}` is not one of {}", names.join(", "))
            })
    }
}

impl From<Criterion> for Measure {
    fn from(c: Criterion) -> Self {
        match c {
            Criterion::Ise => Measure::Ise,
            Criterion::Itse => Measure::Itse,
            Criterion::Iae => Measure::Iae,
            Criterion::Itae => Measure::Itae,
        }
    }
}

/// One run of a sweep: a gain source on a draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub draw: u64,
    /// Index into the sweep's sources.
    pub source: usize,
    pub status: Status,
    /// When the run ended (s).
    pub t_s: f64,
    pub ise: f64,
    pub itse: f64,
    pub iae: f64,
    pub itae: f64,
    pub peak_torque: f64,
    pub torque_variation: f64,
}

impl RunRecord {
    pub fn of_run(draw: u64, source: usize, run: &SimulationRun) -> Self {
        let m = &run.metrics;
        let t = &m.torque;
        Self {
            draw,
            source,
            status: run.outcome.status,
            t_s: run.outcome.t_s,
            ise: m.total.get(Criterion::Ise),
            itse: m.total.get(Criterion::Itse),
            iae: m.total.get(Criterion::Iae),
            itae: m.total.get(Criterion::Itae),
            peak_torque: t.peak[0].max(t.peak[1]),
            torque_variation: t.total_variation_per_s[0] + t.total_variation_per_s[1],
        }
    }

    pub fn get(&self, m: Measure) -> f64 {
        match m {
            Measure::Ise => self.ise,
            Measure::Itse => self.itse,
            Measure::Iae => self.iae,
            Measure::Itae => self.itae,
            Measure::PeakTorque => self.peak_torque,
            Measure::TorqueVariation => self.torque_variation,
        }
    }

    pub fn completed(&self) -> bool {
        self.status == Status::Completed
    }

    /// The value by which runs rank: +∞ for a run that did not complete, and for one whose
    /// value is not a number.
    pub fn rank_value(&self, m: Measure) -> f64 {
        let v = self.get(m);
        if self.completed() && !v.is_nan() {
            v
        } else {
            f64::INFINITY
        }
    }
}

/// A measure's statistics over one source's draws; `None` is +∞ (a failed run) or no data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Over the completed runs.
    pub mean: Option<f64>,
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub p99: Option<f64>,
    pub worst: Option<f64>,
}

impl Stats {
    pub fn of(records: &[&RunRecord], m: Measure) -> Self {
        let mut all: Vec<f64> = records.iter().map(|r| r.rank_value(m)).collect();
        all.sort_by(f64::total_cmp);
        let completed: Vec<f64> = all.iter().copied().filter(|v| v.is_finite()).collect();
        let mean =
            (!completed.is_empty()).then(|| completed.iter().sum::<f64>() / completed.len() as f64);
        Self {
            mean,
            p50: nearest_rank(&all, 0.5),
            p90: nearest_rank(&all, 0.9),
            p99: nearest_rank(&all, 0.99),
            worst: nearest_rank(&all, 1.0),
        }
    }

    /// The statistic a risk measure takes.
    pub fn risk(&self, risk: Risk) -> Option<f64> {
        match risk {
            Risk::Mean => self.mean,
            Risk::P90 => self.p90,
            Risk::Worst => self.worst,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(draw: u64, status: Status, iae: f64) -> RunRecord {
        RunRecord {
            draw,
            source: 0,
            status,
            t_s: 10.0,
            ise: 0.0,
            itse: 0.0,
            iae,
            itae: 0.0,
            peak_torque: 0.0,
            torque_variation: 0.0,
        }
    }

    #[test]
    fn failures_rank_worst_in_the_quantiles() {
        let mut records: Vec<RunRecord> = (0..10)
            .map(|i| record(i, Status::Completed, (i + 1) as f64))
            .collect();
        records[3] = record(3, Status::Diverged, 0.001);
        let refs: Vec<&RunRecord> = records.iter().collect();
        let s = Stats::of(&refs, Measure::Iae);
        // The diverged run's small partial IAE does not count as good: it ranks last.
        assert_eq!(s.worst, None);
        assert_eq!(s.p90, Some(10.0));
        assert_eq!(s.p50, Some(6.0));
        let completed = [1.0, 2.0, 3.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        assert_eq!(s.mean, Some(completed.iter().sum::<f64>() / 9.0));
    }
}
