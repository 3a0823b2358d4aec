//! A run's inputs once resolved and validated: the scenario (with `--duration` and a fault
//! plan applied), the law, the initial gains and which scheduler changes them. `tuner sim` and
//! `supervisor run` resolve the same flags into these, so both refuse the same bad input with
//! the same message.

use crate::config::ConfigError;
use crate::gains::GainSet;
use crate::law::LawKind;
use crate::scenario::Scenario;
use std::path::PathBuf;

/// The `file` of errors in command-line flags.
pub const COMMAND_LINE: &str = "command line";

/// `source` of the gains when the user gave none.
pub const DEFAULT_GAIN_SOURCE: &str = "default (paper Tab. 3, GWO/TISE)";

/// `source` of a fuzzy run's first gain set when the user gave none.
pub const INITIAL_FUZZY_SOURCE: &str = "fuzzy scheduler at the initial error e(0)";

/// The inputs of a run, resolved and validated.
#[derive(Debug, Clone)]
pub struct ResolvedRun {
    pub scenario: Scenario,
    pub law: LawKind,
    pub gains: GainSet,
    /// Where the gains came from (`default`, `command line`, a file's `source`).
    pub gain_source: String,
    /// Whether the user chose the initial gains (`--gains` or `--gains-file`); if not, a fuzzy
    /// run starts from the scheduler's own set.
    pub gains_given: bool,
}

/// Which gain scheduler runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, strum::EnumString, strum::IntoStaticStr)]
#[strum(serialize_all = "lowercase")]
pub enum SchedulerKind {
    /// One gain set for the whole run.
    Fixed,
    /// The IT2 fuzzy scheduler (paper sec. 5), a new set every cycle.
    Fuzzy,
}

impl SchedulerKind {
    /// `report.json`'s `scheduler`, and the value of `--scheduler`.
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// The scheduler a run asked for, before its configuration is loaded (the controller crate
/// builds the schedule from it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchedulerChoice {
    pub kind: SchedulerKind,
    /// The fuzzy scheduler's sets and type reduction (TOML); the defaults of docs/DESIGN.md §4
    /// without one.
    pub fuzzy_config: Option<PathBuf>,
}

/// A scenario by name or path, with its horizon replaced by `--duration` if given.
pub fn resolve_scenario(
    name_or_path: &str,
    duration: Option<f64>,
) -> Result<Scenario, ConfigError> {
    let mut scenario = Scenario::resolve(name_or_path)?;
    if let Some(duration) = duration {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--duration",
                format!("is {duration}; it must be a finite number of seconds > 0"),
            ));
        }
        if duration < scenario.dt_s {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--duration",
                format!("is shorter than one period ({} s)", scenario.dt_s),
            ));
        }
        scenario.duration_s = duration;
        // Its disturbances and faults must still fall inside the shortened horizon.
        scenario.validate().map_err(|e| {
            ConfigError::new(
                name_or_path,
                e.field,
                format!("{} (with --duration {duration})", e.reason),
            )
        })?;
    }
    Ok(scenario)
}
