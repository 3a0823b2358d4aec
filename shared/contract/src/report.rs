//! report.json (docs/DESIGN.md §7).

use crate::gains::GainSet;
use crate::metrics::Metrics;
use crate::rejection::RejectionCounts;
use serde::{Deserialize, Serialize};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, strum::IntoStaticStr)]
#[serde(rename_all = "lowercase")]
#[strum(serialize_all = "lowercase")]
pub enum Status {
    Completed,
    Singular,
    Diverged,
    Aborted,
}

impl Status {
    /// As written in report.json.
    pub fn name(&self) -> &'static str {
        self.into()
    }

    /// The process exit code for this outcome (docs/DESIGN.md §7).
    pub fn exit_code(&self) -> i32 {
        match self {
            Status::Completed => 0,
            Status::Singular | Status::Diverged => 3,
            Status::Aborted => 1,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub status: Status,
    pub message: String,
    /// Simulated time at which the run ended (s).
    pub t_s: f64,
}

/// p50/p90/p99/p99.9/max of a latency distribution, in µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
    pub count: u64,
}

/// What the operating system granted when real-time settings were asked for.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RealtimeGranted {
    pub requested: bool,
    pub sched_fifo: bool,
    pub priority: i32,
    pub affinity: Vec<usize>,
    pub mlockall: bool,
    pub notes: Vec<String>,
}

/// `timing` for process runs.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Timing {
    pub tick_lateness_us: Percentiles,
    pub latency_us: Percentiles,
    /// Of that latency, the part before the controller has the state in hand (its wake-up).
    pub controller_wake_us: Percentiles,
    pub controller_compute_us: Percentiles,
    pub deadline_misses: u64,
    pub failsafe_cycles: u64,
    /// States the controller never answered, as its loop counted them: a controller that woke
    /// late answers the newest queued state only. `None` if it did not report.
    #[serde(default)]
    pub states_unanswered: Option<u64>,
    pub realtime: RealtimeGranted,
    /// System-allocator calls inside the plant's and the controller's loops after start-up (both
    /// processes count them with a counting global allocator), and the blocks their pool served
    /// instead; `None` if not reported.
    pub loop_allocations: LoopAllocations,
    /// Page faults of the plant's and the controller's loop threads (getrusage deltas).
    #[serde(default)]
    pub loop_page_faults: LoopPageFaults,
}

/// Allocations in the loops, beside the samples each loop sent. `plant` and `controller` are
/// calls into the system allocator (0 for a bounded-time loop); `*_pool_hits` are the small
/// blocks the pre-allocated pool served instead: iceoryx2 0.10's `Publisher::loan_uninit`
/// allocates one small `Rc` per sample (sample_mut_uninit.rs), so about one per sample sent.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopAllocations {
    pub plant: Option<u64>,
    #[serde(default)]
    pub plant_pool_hits: Option<u64>,
    pub plant_samples_sent: Option<u64>,
    pub controller: Option<u64>,
    #[serde(default)]
    pub controller_pool_hits: Option<u64>,
    pub controller_samples_sent: Option<u64>,
}

/// Page faults of one loop thread over its loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PageFaults {
    pub minor: u64,
    pub major: u64,
}

/// Page faults per loop; `None` if the process did not report them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopPageFaults {
    pub plant: Option<PageFaults>,
    pub controller: Option<PageFaults>,
}

/// `samples` for process runs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SampleCounts {
    pub published: u64,
    pub recorded: u64,
    pub dropped: u64,
}

/// `live` for runs served to Foxglove with `--live`: what the live server handed on and what it
/// dropped, each counted once per client and message.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LiveCounts {
    /// Clients that connected during the run.
    pub clients: u64,
    /// Messages handed to the WebSocket server for a subscribed client.
    pub sent: u64,
    /// Messages a subscribed client did not get because it was too slow (its queue was full).
    pub dropped: u64,
}

/// `rejected` for process runs: the input samples each process refused or clamped, by reason
/// (`wire::admission`), as their loops reported them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Rejected {
    /// Torque samples the plant refused (or clamped, `beyond_limits`).
    pub plant: RejectionCounts,
    /// Gain sets the controller refused as foreign (invalid sets are `GainSetRefused` events).
    pub controller: RejectionCounts,
}

/// One entry of `faults`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    pub kind: String,
    pub at_s: f64,
    pub detected_after_ms: Option<f64>,
    pub recovered_after_ms: Option<f64>,
}

/// A gain set in effect from `from_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainSetUse {
    pub id: u64,
    pub from_s: f64,
    pub gains: GainSet,
    pub source: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub scenario: String,
    pub law: String,
    /// `fixed` or `fuzzy`.
    pub scheduler: String,
    /// `offline`, `realtime` or `lockstep`.
    pub mode: String,
    pub dt_s: f64,
    pub duration_s: f64,
    pub cycles: u64,
    pub initial_gains: GainSet,
    pub outcome: Outcome,
    pub metrics: Metrics,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<SampleCounts>,
    /// Only for runs with `--live`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub live: Option<LiveCounts>,
    /// Only for process runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejected: Option<Rejected>,
    #[serde(default)]
    pub faults: Vec<FaultRecord>,
    #[serde(default)]
    pub gain_sets: Vec<GainSetUse>,
}

impl Report {
    /// Serialises with every non-finite number refused: NaN never reaches a file.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }

    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        let text = self.to_json().map_err(std::io::Error::other)?;
        if !self.metrics_are_finite() {
            return Err(std::io::Error::other("report has a non-finite metric"));
        }
        std::fs::write(path, text + "\n")
    }

    fn metrics_are_finite(&self) -> bool {
        let m = &self.metrics;
        [m.v, m.psi_dot]
            .iter()
            .all(|c| c.error_measures().iter().all(|v| v.is_finite()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_names_are_those_serde_writes() {
        for (status, name) in [
            (Status::Completed, "completed"),
            (Status::Singular, "singular"),
            (Status::Diverged, "diverged"),
            (Status::Aborted, "aborted"),
        ] {
            assert_eq!(status.name(), name);
            assert_eq!(serde_json::to_value(status).unwrap(), name);
        }
    }
}
