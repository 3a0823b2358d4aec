//! `tuner fuzzy-eval`.

use clap::Args;
use contract::inputs::COMMAND_LINE;
use contract::ConfigError;
use controller::fuzzy::It2FuzzyScheduler;
use controller::schedule::{fuzzy_config_error, load_fuzzy_config};
use std::path::PathBuf;
use tuner_core::fuzzy_eval::FuzzyEvalRequest;

#[derive(Debug, Args)]
pub struct FuzzyEvalArgs {
    /// Linear velocity error e_v (m/s).
    #[arg(long, allow_negative_numbers = true)]
    pub e_v: f64,
    /// Steering velocity error e_ψ̇ (rad/s).
    #[arg(long, allow_negative_numbers = true)]
    pub e_psi_dot: f64,
    /// Fuzzy configuration (TOML); the defaults of docs/DESIGN.md §4 without it.
    #[arg(long, visible_alias = "fuzzy-config", value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl FuzzyEvalArgs {
    pub fn resolve(&self) -> Result<FuzzyEvalRequest, ConfigError> {
        for (flag, value) in [("--e-v", self.e_v), ("--e-psi-dot", self.e_psi_dot)] {
            contract::config::require_finite(flag, value).map_err(|e| e.in_file(COMMAND_LINE))?;
        }
        let config = load_fuzzy_config(self.config.as_deref())?;
        let scheduler = It2FuzzyScheduler::new(config).map_err(|e| {
            let file = self.config.as_ref().map_or_else(
                || "<default fuzzy configuration>".into(),
                |p| p.display().to_string(),
            );
            fuzzy_config_error(&file, e)
        })?;
        Ok(FuzzyEvalRequest {
            e_v: self.e_v,
            e_psi_dot: self.e_psi_dot,
            scheduler,
        })
    }
}
