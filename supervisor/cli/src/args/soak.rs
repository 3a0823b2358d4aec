//! `supervisor soak`: its flags, resolved and checked into a [`SoakPlan`] before the first run.

use super::live::LiveArgs;
use clap::Args;
use contract::inputs::resolve_scenario;
use contract::{ConfigError, COMMAND_LINE};
use flags::whole;
use std::path::PathBuf;
use supervisor_core::soak::{
    fault_kind, kind_name, DrawFault, SoakPlan, FAULT_KINDS, FAULT_SPACING_S, MIN_RUN_DURATION_S,
};

#[derive(Debug, Clone, Args)]
pub struct SoakArgs {
    /// Wall time to soak for (minutes, e.g. 0.5); the run in progress is finished, and there is
    /// always at least one run.
    #[arg(long, allow_negative_numbers = true)]
    pub minutes: f64,
    /// The soak folder (default: runs/soak-<time>-<pid>); each run goes to <out>/run-NNN.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A built-in scenario or a TOML file, for every run.
    #[arg(long, default_value = "slalom")]
    pub scenario: String,
    /// Simulated length of each run (s); faults fall in [1 s, duration − 1 s].
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pub run_duration: f64,
    /// Seed of the fault plans (default: from the clock; soak.json records it).
    #[arg(long, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Draw only these fault kinds (comma-separated; default: every kind the soak knows).
    #[arg(long, value_delimiter = ',')]
    pub kinds: Vec<String>,
    /// Serve every run live (`--live [ADDR]`, `--live-rate HZ`): one server per run, at the
    /// address given, so a Foxglove connection picks up each run in turn.
    #[command(flatten)]
    pub live: LiveArgs,
}

impl SoakArgs {
    /// Every flag checked, in the order given here, before anything is created.
    pub fn plan(&self) -> Result<SoakPlan, ConfigError> {
        if !(self.minutes.is_finite() && self.minutes > 0.0) {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--minutes",
                format!("is {}; it must be a finite number > 0", self.minutes),
            ));
        }
        if !(self.run_duration.is_finite() && self.run_duration >= MIN_RUN_DURATION_S) {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--run-duration",
                format!(
                    "is {}; it must be ≥ {MIN_RUN_DURATION_S} s, to leave room for a fault {FAULT_SPACING_S} s from either end",
                    self.run_duration
                ),
            ));
        }
        // Bad scenarios fail here, once, not in every run.
        resolve_scenario(&self.scenario, Some(self.run_duration))?;
        let kinds = select_kinds(&self.kinds)?;
        let live = self.live.resolve()?;
        let seed = self.seed.unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos() as u64)
                .unwrap_or(0)
        });
        Ok(SoakPlan {
            minutes: self.minutes,
            out: self.out.clone(),
            scenario: self.scenario.clone(),
            run_duration_s: self.run_duration,
            seed,
            kinds,
            live,
        })
    }
}

/// The kinds named in `--kinds`, or every kind.
fn select_kinds(names: &[String]) -> Result<Vec<DrawFault>, ConfigError> {
    if names.is_empty() {
        return Ok(FAULT_KINDS.to_vec());
    }
    names
        .iter()
        .map(|name| {
            fault_kind(name.trim()).ok_or_else(|| {
                let known: Vec<&str> = FAULT_KINDS.iter().map(|&d| kind_name(d)).collect();
                ConfigError::new(
                    COMMAND_LINE,
                    "--kinds",
                    format!(
                        "`{name}` is not a fault kind the soak draws (it draws {})",
                        known.join(", ")
                    ),
                )
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_are_selected_by_name() {
        let kinds = select_kinds(&["hang-controller".into(), " drop-torque".into()]).unwrap();
        let names: Vec<&str> = kinds.iter().map(|&d| kind_name(d)).collect();
        assert_eq!(names, ["hang-controller", "drop-torque"]);
        let err = select_kinds(&["kill-plant".into()]).unwrap_err();
        assert_eq!(err.field, "--kinds");
        assert!(err.reason.contains("kill-controller"), "{err}");
        assert_eq!(select_kinds(&[]).unwrap().len(), FAULT_KINDS.len());
    }

    #[test]
    fn the_plan_carries_every_flag() {
        use clap::Parser;
        #[derive(Debug, Parser)]
        struct Soak {
            #[command(flatten)]
            args: SoakArgs,
        }
        let argv = [
            "soak",
            "--minutes",
            "0.5",
            "--run-duration",
            "3",
            "--seed",
            "42",
            "--kinds",
            "drop-torque",
            "--scenario",
            "paper",
            "--out",
            "/tmp/soaks",
            "--live",
            "--live-rate",
            "20",
        ];
        let plan = Soak::try_parse_from(argv).unwrap().args.plan().unwrap();
        assert_eq!(
            (plan.minutes, plan.run_duration_s, plan.seed),
            (0.5, 3.0, 42)
        );
        assert_eq!(plan.scenario, "paper");
        assert_eq!(
            plan.out.as_deref(),
            Some(std::path::Path::new("/tmp/soaks"))
        );
        let kinds: Vec<&str> = plan.kinds.iter().map(|&d| kind_name(d)).collect();
        assert_eq!(kinds, ["drop-torque"]);
        let live = plan.live.unwrap();
        assert_eq!(live.addr.to_string(), super::super::live::DEFAULT_ADDR);
        assert_eq!(live.rate_hz, Some(20.0));
    }
}
