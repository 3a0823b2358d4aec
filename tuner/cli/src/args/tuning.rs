//! The optimiser's flags that `tuner gwo` and `tuner compare` share, and their robust-tuning
//! flags.

use super::uncertainty::resolve_uncertainty;
use super::values::{parse_pair, require_positive, risk_parser};
use clap::Args;
use contract::inputs::COMMAND_LINE;
use contract::{ConfigError, Criterion, FieldError, LawKind, Scenario};
use flags::whole;
use tuner_core::gwo::GwoConfig;
use tuner_core::risk::Risk;
use tuner_core::robust::RobustTuning;
use tuner_core::tuning::TuningProblem;

/// The optimiser's size flags, shared by `gwo` and `compare`.
#[derive(Debug, Clone, Args)]
pub struct OptimiserArgs {
    /// Population size.
    #[arg(long, default_value_t = 30, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub wolves: usize,
    /// Iterations; a run makes wolves × iterations simulations.
    #[arg(long, default_value_t = 25, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub iterations: usize,
    /// Seed of every random number of the run.
    #[arg(long, default_value_t = 1, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub seed: u64,
    /// Threads evaluating the population (0: all cores); the result does not depend on it.
    #[arg(long, default_value_t = 0, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub threads: usize,
    /// Bounds of k1 and k2, as lo,hi.
    #[arg(long, default_value = "1,500", allow_hyphen_values = true)]
    pub k_bounds: String,
    /// Bounds of T1 and T2 in seconds, as lo,hi.
    #[arg(long, default_value = "0.002,0.2", allow_hyphen_values = true)]
    pub t_bounds: String,
    /// W of the fitness J = criterion + W · E, E the torque total variation per second summed
    /// over both wheels (N·m/s); 0 tunes on the criterion alone.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub effort_weight: f64,
}

impl OptimiserArgs {
    /// The optimiser's configuration; zero wolves or iterations name their flag.
    pub fn config(&self) -> Result<GwoConfig, ConfigError> {
        require_positive(&[("--wolves", self.wolves), ("--iterations", self.iterations)])?;
        Ok(GwoConfig {
            wolves: self.wolves,
            iterations: self.iterations,
            seed: self.seed,
            threads: self.threads,
        })
    }

    /// A validated problem for `criterion`; errors name the flag.
    pub fn problem(
        &self,
        scenario: Scenario,
        law: LawKind,
        criterion: Criterion,
    ) -> Result<TuningProblem, ConfigError> {
        let problem = TuningProblem {
            scenario,
            law,
            criterion,
            effort_weight: self.effort_weight,
            k_bounds: parse_pair("--k-bounds", &self.k_bounds)?,
            t_bounds: parse_pair("--t-bounds", &self.t_bounds)?,
            robust: None,
        };
        problem.validate().map_err(tuning_flag)?;
        Ok(problem)
    }
}

/// The flag a [`TuningProblem`] field is set by.
fn tuning_flag(err: FieldError) -> ConfigError {
    let flag = format!("--{}", err.field.replace('_', "-"));
    ConfigError::new(COMMAND_LINE, flag, err.reason)
}

/// Tuning over N sampled models instead of the exact one.
#[derive(Debug, Clone, Args)]
pub struct RobustArgs {
    /// Tune on the risk of the criterion over N draws of the model (fixed for the whole run).
    #[arg(long, value_name = "N", value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub robust: Option<u64>,
    /// What the draws vary: a TOML spec (docs/SWEEPS.md) or PCT for every plant parameter
    /// within ±PCT %; with --robust.
    #[arg(
        long,
        value_name = "SPEC",
        requires = "robust",
        allow_negative_numbers = true
    )]
    pub uncertainty: Option<String>,
    /// A fixed torque delay (ms) in every draw; with --robust.
    #[arg(
        long,
        value_name = "MS",
        requires = "robust",
        allow_negative_numbers = true
    )]
    pub delay_ms: Option<f64>,
    /// The risk over the draws that is minimised.
    #[arg(long, value_parser = risk_parser(), default_value = "mean", requires = "robust")]
    pub risk: Risk,
    /// Seed of the draws (default: the optimiser's --seed).
    #[arg(long, requires = "robust", value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub draw_seed: Option<u64>,
}

impl RobustArgs {
    /// The robust tuning the flags ask for, its spec checked against `nominal`; `None` without
    /// --robust.
    pub fn resolve(
        &self,
        nominal: &Scenario,
        optimiser_seed: u64,
    ) -> Result<Option<RobustTuning>, ConfigError> {
        let Some(draws) = self.robust else {
            return Ok(None);
        };
        if draws == 0 {
            return Err(ConfigError::new(COMMAND_LINE, "--robust", "must be >= 1"));
        }
        Ok(Some(RobustTuning {
            draws,
            uncertainty: resolve_uncertainty(self.uncertainty.as_deref(), self.delay_ms, nominal)?,
            seed: self.draw_seed.unwrap_or(optimiser_seed),
            risk: self.risk,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tuning_field_names_its_flag() {
        let err = tuning_flag(FieldError::new("effort_weight", "bad"));
        assert_eq!(err.field, "--effort-weight");
    }
}
