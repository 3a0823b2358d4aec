//! A run's folder: [`write`] makes it (report.json, trace.csv, the plots) and [`read`] reads
//! it back (with run.mcap and scenario.toml, which the supervisor writes), so the writer and
//! every reader (`supervisor soak`, `tuner replay`, the end-to-end tests) agree on its files.

pub mod read;
pub mod write;

pub use read::*;

/// report.json: the outcome, metrics, timing, samples and faults of the run.
pub const REPORT_FILE: &str = "report.json";
/// run.mcap: every sample, gain set, event and timing record, one JSON message each.
pub const MCAP_FILE: &str = "run.mcap";
/// trace.csv: one row per control period, columns as in [`contract::TRACE_HEADER`].
pub const TRACE_FILE: &str = "trace.csv";
/// scenario.toml: the scenario the run was given, resolved.
pub const SCENARIO_FILE: &str = "scenario.toml";
