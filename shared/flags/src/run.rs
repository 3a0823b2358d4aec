//! The flags that choose a run, shared by `tuner sim` and `supervisor run` (each flattens them
//! into its own command), and their resolution into [`ResolvedRun`] and [`SchedulerChoice`].

use clap::Args;
use contract::config::ConfigError;
use contract::faults::FaultPlan;
use contract::gains::{validate_gains, GainFile, GainSet};
use contract::inputs::{
    resolve_scenario, ResolvedRun, SchedulerChoice, SchedulerKind, COMMAND_LINE,
    DEFAULT_GAIN_SOURCE,
};
use contract::law::LawKind;
use std::path::{Path, PathBuf};

/// What to run: scenario, law and gains.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// A built-in scenario (paper, paper-disturbed, slalom, slalom-disturbed) or a TOML file.
    #[arg(long, default_value = "slalom-disturbed")]
    pub scenario: String,
    /// Control law: sc, sc-discrete, pi or smc.
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    /// Gains as k1,k2,t1,t2 (default 455,497,0.004,0.003).
    #[arg(long, conflicts_with = "gains_file", allow_hyphen_values = true)]
    pub gains: Option<String>,
    /// A gain file (TOML with k1, k2, t1, t2 and an optional source), e.g. from `tuner gwo`.
    #[arg(long)]
    pub gains_file: Option<PathBuf>,
    /// Override the scenario's horizon (s).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// A fault plan (TOML `[[fault]]` entries), added to the scenario's own faults. Offline
    /// runs take its physics faults (disturbance, sensor-noise, sensor-bias, torque-saturation,
    /// torque-deadband, drop-torque, delay-torque); the supervisor also its process faults
    /// (kill-controller, hang-controller, kill-plant).
    #[arg(long)]
    pub faults: Option<PathBuf>,
}

impl RunArgs {
    /// Loads and validates everything before anything starts; errors name the file and field.
    pub fn resolve(&self) -> Result<ResolvedRun, ConfigError> {
        let mut scenario = resolve_scenario(&self.scenario, self.duration)?;
        if let Some(path) = &self.faults {
            let plan = FaultPlan::load(path, scenario.duration_s)?;
            scenario.add_faults(&plan.fault);
        }
        let (gains, gain_source, file) =
            gains_from_flags(self.gains.as_deref(), self.gains_file.as_deref())?.unwrap_or((
                GainSet::PAPER_DEFAULT,
                DEFAULT_GAIN_SOURCE.to_string(),
                COMMAND_LINE.to_string(),
            ));
        validate_gains(self.law, &gains, scenario.dt_s)
            .map_err(|e| contract::FieldError::from(e).in_file(file))?;
        Ok(ResolvedRun {
            scenario,
            law: self.law,
            gains,
            gain_source,
            gains_given: self.gains.is_some() || self.gains_file.is_some(),
        })
    }
}

/// The gain-scheduler flags. `--scheduler fixed|fuzzy` is the canonical form; `--fuzzy` and
/// `--fixed` are its shorthands, so a command reads naturally whichever scheduler is the
/// binary's default. `--fuzzy-config` implies fuzzy.
#[derive(Debug, Clone, Default, Args)]
pub struct SchedulerArgs {
    /// Gain scheduler: fixed (the initial gain set throughout) or fuzzy (IT2 fuzzy scheduling
    /// from each cycle's errors, applied the next cycle).
    #[arg(long, value_name = "fixed|fuzzy", conflicts_with_all = ["fuzzy", "fixed"])]
    pub scheduler: Option<SchedulerKind>,
    /// Shorthand for --scheduler fuzzy.
    #[arg(long, conflicts_with = "fixed")]
    pub fuzzy: bool,
    /// Shorthand for --scheduler fixed.
    #[arg(long, conflicts_with = "fuzzy_config")]
    pub fixed: bool,
    /// The fuzzy scheduler's sets and type reduction (TOML; every key optional, defaults of
    /// docs/DESIGN.md §4). Implies --scheduler fuzzy.
    #[arg(long, value_name = "FILE")]
    pub fuzzy_config: Option<PathBuf>,
}

impl SchedulerArgs {
    /// The scheduler asked for, `default` when none was.
    pub fn kind(&self, default: SchedulerKind) -> SchedulerKind {
        if self.fuzzy {
            SchedulerKind::Fuzzy
        } else if self.fixed {
            SchedulerKind::Fixed
        } else if let Some(kind) = self.scheduler {
            kind
        } else if self.fuzzy_config.is_some() {
            SchedulerKind::Fuzzy
        } else {
            default
        }
    }

    /// The choice, refusing a fuzzy configuration for a fixed schedule.
    pub fn choice(&self, default: SchedulerKind) -> Result<SchedulerChoice, ConfigError> {
        let kind = self.kind(default);
        if let (SchedulerKind::Fixed, Some(path)) = (kind, &self.fuzzy_config) {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--fuzzy-config",
                format!(
                    "{} is given but the scheduler is fixed; drop one of them",
                    path.display()
                ),
            ));
        }
        Ok(SchedulerChoice {
            kind,
            fuzzy_config: self.fuzzy_config.clone(),
        })
    }
}

/// The gain set of `--gains k1,k2,t1,t2` or `--gains-file F`, with its source (for the report)
/// and the file its errors name; `None` when neither is given. Checked for the limits every law
/// shares, not yet for the law's own.
pub fn gains_from_flags(
    gains: Option<&str>,
    gains_file: Option<&Path>,
) -> Result<Option<(GainSet, String, String)>, ConfigError> {
    Ok(match (gains, gains_file) {
        (Some(list), _) => Some((
            GainSet::parse_list(list).map_err(|e| {
                ConfigError::new(COMMAND_LINE, format!("--gains {}", e.field), e.reason)
            })?,
            COMMAND_LINE.to_string(),
            COMMAND_LINE.to_string(),
        )),
        (None, Some(path)) => {
            let file = GainFile::load(path)?;
            let source = file
                .source
                .clone()
                .unwrap_or_else(|| path.display().to_string());
            Some((file.gains(), source, path.display().to_string()))
        }
        (None, None) => None,
    })
}

/// `--controller-cmd`: a program of the user's in our controller's place (docs/WIRE.md).
#[derive(Debug, Clone, Default, Args)]
pub struct ControllerCommandArgs {
    /// Run this program as the controller instead of ours: "PROGRAM ARGS...", split as a
    /// shell would (quotes, backslashes) but run directly, without a shell. It gets the run in
    /// its environment (CLMR_RUN_ID, CLMR_IOX2_PREFIX, CLMR_SERVICE_*, ...; docs/WIRE.md) and
    /// is watched, restarted and faulted as ours is. A wrapper script must `exec` the real
    /// controller, not fork it: the plant takes torque only from the process started here.
    #[arg(long, value_name = "PROGRAM ARGS...")]
    pub controller_cmd: Option<String>,
}

impl ControllerCommandArgs {
    /// The program and its arguments, `None` for our own controller. An empty or unparsable
    /// value, or a program that does not exist, is bad input naming the flag.
    pub fn argv(&self) -> Result<Option<Vec<String>>, ConfigError> {
        let Some(text) = self.controller_cmd.as_deref() else {
            return Ok(None);
        };
        let refuse = |reason: String| ConfigError::new(COMMAND_LINE, "--controller-cmd", reason);
        let argv = shlex::split(text).ok_or_else(|| {
            refuse(format!(
                "{text:?} cannot be split as a shell would (an unclosed quote or a trailing backslash)"
            ))
        })?;
        let Some(program) = argv.first() else {
            return Err(refuse(
                "is empty: give the program to run and its arguments, e.g. \"python3 my_controller.py\""
                    .to_string(),
            ));
        };
        if find_program(program).is_none() {
            return Err(refuse(format!(
                "{program:?} is not an executable file{}",
                if program.contains('/') {
                    ""
                } else {
                    " on PATH"
                }
            )));
        }
        Ok(Some(argv))
    }
}

/// Where `program` is, as execvp finds it: a path if it has a `/`, else the first executable
/// of that name on PATH.
pub fn find_program(program: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let executable = |p: &Path| {
        p.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    if program.contains('/') {
        let path = PathBuf::from(program);
        return executable(&path).then_some(path);
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(program))
            .find(|p| executable(p))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn argv(text: &str) -> Result<Option<Vec<String>>, ConfigError> {
        ControllerCommandArgs {
            controller_cmd: Some(text.to_string()),
        }
        .argv()
    }

    #[test]
    fn a_controller_command_is_split_as_a_shell_would() {
        assert_eq!(ControllerCommandArgs::default().argv(), Ok(None));
        assert_eq!(
            argv("sh -c 'exec true' \"a b\" c\\ d").unwrap().unwrap(),
            ["sh", "-c", "exec true", "a b", "c d"]
        );
    }

    #[test]
    fn an_empty_unparsable_or_missing_controller_command_names_the_flag() {
        for bad in [
            "",
            "   ",
            "sh 'unclosed",
            "sh trailing\\",
            "/no/such/program x",
            "no-such-program-clmr",
        ] {
            let err = argv(bad).unwrap_err();
            assert_eq!(err.field, "--controller-cmd", "{bad:?}: {err}");
        }
    }
}
