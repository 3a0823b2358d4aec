//! `tuner compare`.

use super::tuning::{OptimiserArgs, RobustArgs};
use clap::Args;
use contract::inputs::{resolve_scenario, COMMAND_LINE};
use contract::{ConfigError, Criterion, LawKind};
use controller::schedule::fuzzy_scheduler_for_law;
use flags::whole;
use std::path::PathBuf;
use tuner_core::compare::{AsGiven, CompareRequest};

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The nominal scenario (name or TOML file); the disturbed variant adds the paper's
    /// d = [sin πt, cos πt] (eq. 43) to it.
    #[arg(long, default_value = "slalom")]
    pub scenario: String,
    /// sc or sc-discrete.
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    #[command(flatten)]
    pub optimiser: OptimiserArgs,
    /// Fuzzy configuration (TOML) of the fuzzy column; the defaults of docs/DESIGN.md §4 without it.
    #[arg(long, value_name = "FILE")]
    pub fuzzy_config: Option<PathBuf>,
    /// Output folder (default: runs/compare-<scenario>-<time>-<pid>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write the overlay plots.
    #[arg(long)]
    pub no_plots: bool,
    /// With --robust N: also tune a robust GWO set per criterion on N draws, and rank every
    /// column on a held-out sweep of other draws.
    #[command(flatten)]
    pub robust: RobustArgs,
    /// Draws of the held-out sweep (draws N to N + this − 1 of the same seed, so none of
    /// them was seen in tuning).
    #[arg(long, default_value_t = 200, requires = "robust", value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub held_out: u64,
}

impl CompareArgs {
    /// Everything checked before the first simulation.
    pub fn resolve(&self) -> Result<CompareRequest, ConfigError> {
        let nominal = resolve_scenario(&self.scenario, None)?;
        if !matches!(self.law, LawKind::Sc | LawKind::ScDiscrete) {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--law",
                format!(
                    "is `{}`; compare runs the synergetic laws sc and sc-discrete",
                    self.law
                ),
            ));
        }
        let config = self.optimiser.config()?;
        // The problem's checks do not depend on its criterion: one stands for all four.
        let problem = self
            .optimiser
            .problem(nominal.clone(), self.law, Criterion::ALL[0])?;
        let scheduler =
            fuzzy_scheduler_for_law(self.fuzzy_config.as_deref(), self.law, nominal.dt_s)?;
        let robust = self.robust.resolve(&nominal, config.seed)?;
        Ok(CompareRequest {
            nominal,
            law: self.law,
            config,
            problem,
            scheduler,
            robust,
            held_out: self.held_out,
            out: self.out.clone(),
            plots: !self.no_plots,
            as_given: AsGiven {
                scenario: self.scenario.clone(),
                k_bounds: self.optimiser.k_bounds.clone(),
                t_bounds: self.optimiser.t_bounds.clone(),
                fuzzy_config: self.fuzzy_config.clone(),
            },
        })
    }
}
