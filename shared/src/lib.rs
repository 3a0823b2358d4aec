//! Contracts shared by the plant, controller, supervisor and tuner: input schemas and their
//! validation, metrics, the report and trace formats, and (for the process graph) the wire
//! types and services.

pub mod config;
pub mod gains;
pub mod metrics;
pub mod report;
pub mod scenario;
pub mod trace;

pub use config::{ConfigError, FieldError};
pub use gains::{GainFile, GainSet};
pub use metrics::{Criterion, Metrics, MetricsAccumulator};
pub use report::{Outcome, Report, Status};
pub use scenario::{DisturbanceSpec, PlantOptions, Reference, Scenario, Signal};
pub use trace::{TraceRow, TRACE_HEADER};
