//! `tuner table`.

use clap::Args;
use contract::{ConfigError, Scenario};
use tuner_core::table::TableRequest;

#[derive(Debug, Args)]
pub struct TableArgs {
    /// Scenario to run the gain sets on (the paper's own, by default).
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl TableArgs {
    pub fn resolve(&self) -> Result<TableRequest, ConfigError> {
        Ok(TableRequest {
            scenario: Scenario::resolve(&self.scenario)?,
            json: self.json,
        })
    }
}
