//! `tuner gwo`.

use super::tuning::{OptimiserArgs, RobustArgs};
use super::values::{parse_criterion, parse_pair};
use clap::Args;
use contract::inputs::{resolve_scenario, COMMAND_LINE};
use contract::{ConfigError, Criterion, LawKind};
use std::path::PathBuf;
use tuner_core::gwo_command::GwoRequest;

#[derive(Debug, Args)]
pub struct GwoArgs {
    /// The criterion to minimise, summed over both channels: ise, itse, iae or itae (eq. 31-34).
    #[arg(long, value_parser = parse_criterion)]
    pub criterion: Criterion,
    /// Scenario (name or TOML file). The default, slalom, lasts 10 s clear of the steering
    /// singularity and tracks a time-varying ψ̇_d, without disturbance: the nominal tuning.
    #[arg(long, default_value = "slalom")]
    pub scenario: String,
    /// sc or sc-discrete.
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    #[command(flatten)]
    pub optimiser: OptimiserArgs,
    /// Override the scenario's horizon (s).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Torque limits |τ1|,|τ2| in N·m set on the scenario's plant (0 turns a channel's off).
    #[arg(long, allow_hyphen_values = true)]
    pub torque_limit: Option<String>,
    /// The gain file to write (default runs/gwo-<criterion>-<seed>/gains.toml); the convergence
    /// curve (CSV and PNG) and a JSON summary go beside it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the gain file and the files beside it if they exist (without it, an existing
    /// one is kept and the run refused, exit 2).
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub robust: RobustArgs,
}

impl GwoArgs {
    pub fn resolve(&self) -> Result<GwoRequest, ConfigError> {
        let mut scenario = resolve_scenario(&self.scenario, self.duration)?;
        if let Some(limits) = &self.torque_limit {
            scenario.plant.torque_limit = parse_pair("--torque-limit", limits)?;
            scenario
                .validate()
                .map_err(|e| ConfigError::new(COMMAND_LINE, "--torque-limit", e.to_string()))?;
        }
        let config = self.optimiser.config()?;
        let robust = self.robust.resolve(&scenario, config.seed)?;
        let problem = self.optimiser.problem(scenario, self.law, self.criterion)?;
        Ok(GwoRequest {
            problem,
            config,
            robust,
            out: self.out.clone(),
            overwrite: self.force,
        })
    }
}
