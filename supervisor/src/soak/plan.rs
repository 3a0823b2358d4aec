//! What `supervisor soak` is asked to do, resolved and checked before the first run.

use super::fault_draw::DrawFault;
use crate::live::LiveOptions;
use std::path::PathBuf;

/// A soak: how long, where, and what every run is.
#[derive(Debug, Clone)]
pub struct SoakPlan {
    /// Wall time to soak for (minutes); the run in progress is finished, and there is always at
    /// least one run.
    pub minutes: f64,
    /// The soak folder (`None`: `runs/soak-<time>-<pid>`); each run goes to `<out>/run-NNN`.
    pub out: Option<PathBuf>,
    /// A built-in scenario or a TOML file, for every run (known to load).
    pub scenario: String,
    /// Simulated length of each run (s), at least [`MIN_RUN_DURATION_S`](super::MIN_RUN_DURATION_S).
    pub run_duration_s: f64,
    /// Seed of the fault plans (soak.json records it).
    pub seed: u64,
    /// The fault kinds drawn, from [`FAULT_KINDS`](super::FAULT_KINDS).
    pub kinds: Vec<DrawFault>,
    /// Serve every run live: one server per run, at this address, so a Foxglove connection
    /// picks up each run in turn.
    pub live: Option<LiveOptions>,
}
