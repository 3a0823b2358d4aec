//! What the plant, controller, supervisor and tuner share, in layers:
//! - [`contract`]: the pure contracts (scenario, gains, faults, metrics, report, trace, wire);
//! - [`ipc`]: the iceoryx2 layer (services, QoS, ports, the start-up handshake);
//! - [`os`]: the OS layer (real-time set-up, the counting allocator, logging);
//! - [`output`] (feature `output`, for the two binaries that write run folders): run folders,
//!   summaries, plots and the run arguments `tuner sim` and `supervisor run` share.

pub mod contract;
pub mod ipc;
pub mod os;
#[cfg(feature = "output")]
pub mod output;

pub use contract::config::{ConfigError, FieldError};
pub use contract::control::ControlOutput;
pub use contract::gains::{validate_gains, GainFile, GainSet};
pub use contract::inputs::{ResolvedRun, SchedulerChoice, SchedulerKind, COMMAND_LINE};
pub use contract::law::LawKind;
pub use contract::metrics::lanes::{MetricsLanes, MetricsSoFar};
pub use contract::metrics::{Criterion, Metrics, MetricsAccumulator};
pub use contract::report::{Outcome, Report, Status};
pub use contract::scenario::{
    DisturbanceSpec, ModelParameters, PlantOptions, Reference, Scenario, Signal,
};
pub use contract::trace::{TraceRow, TRACE_HEADER};

/// Exit codes of DESIGN.md §7 for an error that reached a binary's edge: 2 for bad input (a
/// [`ConfigError`] or [`FieldError`] anywhere in the chain), 1 for anything else.
pub fn exit_code_for(err: &anyhow::Error) -> i32 {
    if err
        .chain()
        .any(|e| e.is::<ConfigError>() || e.is::<FieldError>())
    {
        2
    } else {
        1
    }
}
