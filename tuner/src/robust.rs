//! Tuning over N sampled models instead of the exact one: which draws, the risk taken over them,
//! the record a robust gain file keeps of them, and the draws after them that no robust set was
//! tuned on.

use crate::risk::Risk;
use crate::tuning::RobustCriterion;
use crate::uncertainty::{Draw, UncertaintySpec};
use contract::inputs::COMMAND_LINE;
use contract::{ConfigError, Scenario};

/// Robust tuning as asked for: draws 0..`draws` of `uncertainty` from `seed`, summarised by
/// `risk`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustTuning {
    /// N ≥ 1.
    pub draws: u64,
    /// Validated against the nominal scenario the draws are taken of.
    pub uncertainty: UncertaintySpec,
    pub seed: u64,
    pub risk: Risk,
}

impl RobustTuning {
    /// The criterion over draws 0..N of `nominal`, fixed for the whole tuning run.
    pub fn criterion(&self, nominal: &Scenario) -> Result<RobustCriterion, ConfigError> {
        let draws = self
            .uncertainty
            .draws(nominal, self.seed, 0..self.draws)
            .map_err(|e| e.in_file(COMMAND_LINE))?
            .into_iter()
            .map(|d| d.scenario)
            .collect();
        Ok(RobustCriterion {
            draws,
            risk: self.risk,
        })
    }

    /// What a robust gain file records of how it was tuned (its `[robust]` table).
    pub fn record(&self, nominal: &Scenario) -> Result<toml::Table, ConfigError> {
        let mut record = toml::Table::new();
        record.insert("draws".into(), toml::Value::Integer(self.draws as i64));
        record.insert("draw_seed".into(), toml::Value::Integer(self.seed as i64));
        record.insert("risk".into(), toml::Value::String(self.risk.name().into()));
        record.insert("scenario".into(), toml::Value::String(nominal.name.clone()));
        let spec_table = toml::Value::try_from(&self.uncertainty)
            .map_err(|e| ConfigError::new(COMMAND_LINE, "--uncertainty", e.to_string()))?;
        record.insert("uncertainty".into(), spec_table);
        Ok(record)
    }

    /// `count` draws after the N tuned on (N..N + count of the same seed), so that none of them
    /// was seen in tuning.
    pub fn held_out(&self, nominal: &Scenario, count: u64) -> Result<Vec<Draw>, ConfigError> {
        self.uncertainty
            .draws(nominal, self.seed, self.draws..self.draws + count)
            .map_err(|e| e.in_file(COMMAND_LINE))
    }
}
