//! The pure contracts: what the processes, the tuner and the files agree on. Plain data and its
//! validation, with no iceoryx2 port, no OS call and no command-line parser, so the offline
//! simulation, the processes and foreign readers of the files share them (docs/DESIGN.md).
//!
//! - [`codes`]: what every enum with a code or a name shares (the unknown-code error, the list
//!   of its variants);
//! - inputs: [`scenario`], [`gains`], [`faults`], [`law`], [`inputs`] (a run's resolved inputs),
//!   and [`config`] (TOML loading and the file/field errors they all return);
//! - results: [`metrics`] (eq. 31-34), [`report`] (report.json), [`trace`] (trace.csv),
//!   [`control`] (one period's controller output) and [`rejection`] (why a sample was refused).

pub mod codes;
pub mod config;
pub mod control;
pub mod faults;
pub mod gains;
pub mod inputs;
pub mod law;
pub mod metrics;
pub mod rejection;
pub mod report;
pub mod scenario;
pub mod trace;

pub use codes::UnknownDiscriminant;
pub use config::{ConfigError, FieldError};
pub use control::ControlOutput;
pub use gains::{validate_gains, GainFile, GainSet};
pub use inputs::{ResolvedRun, SchedulerChoice, SchedulerKind, COMMAND_LINE};
pub use law::LawKind;
pub use metrics::{Criterion, Metrics, MetricsAccumulator};
pub use report::{Outcome, Report, Status};
pub use scenario::{DisturbanceSpec, ModelParameters, PlantOptions, Reference, Scenario, Signal};
pub use trace::{TraceRow, TRACE_HEADER};

/// Exit codes of docs/DESIGN.md §7 for an error that reached a binary's edge: 2 for bad input (a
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
