//! `tuner sweep` and `tuner sweep merge`.

use super::uncertainty::resolve_uncertainty;
use clap::{Args, Subcommand};
use contract::gains::GainFile;
use contract::inputs::{resolve_scenario, COMMAND_LINE};
use contract::{ConfigError, GainSet, LawKind};
use controller::schedule::fuzzy_scheduler_for_law;
use flags::whole;
use std::path::PathBuf;
use tuner_core::gwo::GwoConfig;
use tuner_core::sweep::stats::Measure;
use tuner_core::sweep::{MergeRequest, Shard, SweepRequest, SweepSources};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepCommand {
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    #[command(flatten)]
    pub args: SweepArgs,
}

#[derive(Debug, Subcommand)]
pub enum SweepAction {
    /// Join the sweep.json of `--shard K/N` runs into the sweep.json of one unsharded run.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shards' output folders (or their sweep.json files), all N of them.
    #[arg(required = true, num_args = 1..)]
    pub shards: Vec<PathBuf>,
    /// Output folder (default: runs/sweep-<scenario>-<time>-<pid>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write the box plots.
    #[arg(long)]
    pub no_plots: bool,
}

impl MergeArgs {
    pub fn resolve(&self) -> MergeRequest {
        MergeRequest {
            shards: self.shards.clone(),
            out: self.out.clone(),
            plots: !self.no_plots,
        }
    }
}

#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// Draws of the model; every gain source runs on each.
    #[arg(long, default_value_t = 100, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub runs: u64,
    /// Seed of the draws.
    #[arg(long, default_value_t = 1, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub seed: u64,
    /// What varies: a TOML spec (docs/SWEEPS.md), or a number PCT for every plant parameter
    /// uniform within ±PCT %. Without it every draw is the scenario itself.
    #[arg(long, value_name = "SPEC", allow_negative_numbers = true)]
    pub uncertainty: Option<String>,
    /// A fixed torque delay (ms) added to every draw (overrides the spec's actuator.delay_ms).
    #[arg(long, value_name = "MS", allow_negative_numbers = true)]
    pub delay_ms: Option<f64>,
    /// The nominal scenario (name or TOML file).
    #[arg(long, default_value = "slalom")]
    pub scenario: String,
    /// Override the scenario's horizon (s).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Control law: sc, sc-discrete, pi or smc.
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    /// A gain source k1,k2,t1,t2 (repeatable).
    #[arg(long, value_name = "K1,K2,T1,T2", allow_hyphen_values = true)]
    pub gains: Vec<String>,
    /// A gain file as a source, e.g. from `tuner gwo` (repeatable).
    #[arg(long, value_name = "FILE")]
    pub gains_file: Vec<PathBuf>,
    /// The IT2 fuzzy scheduler as a source.
    #[arg(long)]
    pub fuzzy: bool,
    /// Fuzzy configuration (TOML); implies --fuzzy.
    #[arg(long, value_name = "FILE")]
    pub fuzzy_config: Option<PathBuf>,
    /// The columns of `tuner compare` on the same draws: Tab. 3's three manual sets, the four GWO
    /// sets (tuned here on the nominal scenario) and the fuzzy scheduler.
    #[arg(long)]
    pub compare: bool,
    /// Seed of the GWO runs of --compare.
    #[arg(long, default_value_t = 1, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub gwo_seed: u64,
    /// The measure that picks each source's worst draw and heads the table: ise, itse, iae,
    /// itae, peak_torque or torque_variation.
    #[arg(long, default_value = "iae", value_parser = Measure::parse)]
    pub criterion: Measure,
    /// Threads (0: all cores); the result does not depend on it.
    #[arg(long, default_value_t = 0, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub threads: usize,
    /// Run one slice K of N (1 ≤ K ≤ N) of the draws; `tuner sweep merge` joins the slices.
    #[arg(long, value_name = "K/N", allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Output folder (default: runs/sweep-<scenario>-<time>-<pid>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write the box plots.
    #[arg(long)]
    pub no_plots: bool,
}

impl SweepArgs {
    pub fn resolve(&self) -> Result<SweepRequest, ConfigError> {
        let nominal = resolve_scenario(&self.scenario, self.duration)?;
        if self.runs == 0 {
            return Err(ConfigError::new(COMMAND_LINE, "--runs", "must be >= 1"));
        }
        let uncertainty =
            resolve_uncertainty(self.uncertainty.as_deref(), self.delay_ms, &nominal)?;
        let shard = self.shard.as_deref().map(parse_shard).transpose()?;
        let scheduler =
            || fuzzy_scheduler_for_law(self.fuzzy_config.as_deref(), self.law, nominal.dt_s);
        let compare = if self.compare {
            // The optimiser's defaults, as `tuner compare` tunes without flags.
            let config = GwoConfig {
                seed: self.gwo_seed,
                threads: self.threads,
                ..GwoConfig::default()
            };
            Some((config, scheduler()?))
        } else {
            None
        };
        let mut fixed = Vec::new();
        for text in &self.gains {
            let gains = GainSet::parse_list(text).map_err(|e| {
                ConfigError::new(COMMAND_LINE, format!("--gains {}", e.field), e.reason)
            })?;
            fixed.push((format!("gains {text}"), gains));
        }
        for path in &self.gains_file {
            let file = GainFile::load(path)?;
            let label = file
                .source
                .clone()
                .unwrap_or_else(|| path.display().to_string());
            fixed.push((label, file.gains()));
        }
        // With --compare the fuzzy scheduler is already one of compare's columns.
        let fuzzy_wanted = self.fuzzy || self.fuzzy_config.is_some();
        let fuzzy = if fuzzy_wanted && !self.compare {
            Some(scheduler()?)
        } else {
            None
        };
        Ok(SweepRequest {
            nominal,
            runs: self.runs,
            seed: self.seed,
            uncertainty,
            law: self.law,
            sources: SweepSources {
                compare,
                fixed,
                fuzzy,
            },
            criterion: self.criterion,
            threads: self.threads,
            shard,
            out: self.out.clone(),
            plots: !self.no_plots,
        })
    }
}

/// `--shard K/N`.
fn parse_shard(text: &str) -> Result<Shard, ConfigError> {
    let bad = |reason: String| ConfigError::new(COMMAND_LINE, "--shard", reason);
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| bad(format!("is `{text}`; expected K/N, e.g. 1/4")))?;
    let parse = |s: &str| {
        s.trim()
            .parse::<u64>()
            .map_err(|_| bad(format!("is `{text}`; K and N must be whole numbers")))
    };
    let (k, n) = (parse(k)?, parse(n)?);
    if n == 0 || k == 0 || k > n {
        return Err(bad(format!("is `{text}`; it needs 1 ≤ K ≤ N")));
    }
    Ok(Shard { k, n })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_as_k_of_n() {
        for bad in ["0/4", "5/4", "2", "a/b", "1/0"] {
            assert_eq!(parse_shard(bad).unwrap_err().field, "--shard", "{bad}");
        }
        assert_eq!(parse_shard("2/4").unwrap(), Shard { k: 2, n: 4 });
        assert_eq!(parse_shard(" 1 / 4 ").unwrap(), Shard { k: 1, n: 4 });
    }
}
