//! The pure contracts: what the processes, the tuner and the files agree on. Plain data and its
//! validation, with no iceoryx2 port, no OS call and no command-line parser, so the offline
//! simulation, the processes and foreign readers of the files share them (docs/DESIGN.md).
//!
//! - inputs: [`scenario`], [`gains`], [`faults`], [`law`], [`inputs`] (a run's resolved inputs),
//!   and [`config`] (TOML loading and the file/field errors they all return);
//! - results: [`metrics`] (eq. 31-34), [`report`] (report.json), [`trace`] (trace.csv),
//!   [`control`] (one period's controller output) and [`rejection`] (why a sample was refused).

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

pub use config::{ConfigError, FieldError};
pub use control::ControlOutput;
pub use gains::{validate_gains, GainFile, GainSet};
pub use inputs::{ResolvedRun, SchedulerChoice, SchedulerKind, COMMAND_LINE};
pub use law::LawKind;
pub use metrics::{Criterion, Metrics, MetricsAccumulator};
pub use report::{Outcome, Report, Status};
pub use scenario::{DisturbanceSpec, ModelParameters, PlantOptions, Reference, Scenario, Signal};
pub use trace::{TraceRow, TRACE_HEADER};

/// A `u32` on the wire that does not name a variant of the expected enum (a newer peer, or
/// corruption). Kept as an error rather than a panic because a reader must survive it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{value} is not a valid {type_name}")]
pub struct UnknownDiscriminant {
    /// The enum that was expected.
    pub type_name: &'static str,
    /// The raw value found.
    pub value: u32,
}

/// Every code enum decodes with `num_enum`'s derived `TryFrom<u32>`; its error becomes this one
/// error with the enum's name, so `?` gives readers one error type whichever enum failed.
impl<E: num_enum::TryFromPrimitive<Primitive = u32>> From<num_enum::TryFromPrimitiveError<E>>
    for UnknownDiscriminant
{
    fn from(e: num_enum::TryFromPrimitiveError<E>) -> Self {
        Self {
            type_name: E::NAME,
            value: e.number,
        }
    }
}

/// Every variant of a fieldless enum, by value and in declaration order: strum's derived
/// `VariantArray::VARIANTS` as an array of the derived `EnumCount::COUNT`, so an enum's `ALL`
/// is one line and callers can iterate it by value or size arrays by it.
pub const fn variant_array<E: Copy, const N: usize>(variants: &'static [E]) -> [E; N] {
    assert!(variants.len() == N, "N is the enum's COUNT");
    match variants.first_chunk::<N>() {
        Some(all) => *all,
        None => unreachable!(),
    }
}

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
