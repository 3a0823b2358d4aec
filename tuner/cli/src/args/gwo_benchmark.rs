//! `tuner gwo-benchmark`.

use super::values::{parse_function, require_positive};
use clap::Args;
use contract::ConfigError;
use flags::whole;
use tuner_core::benchmark_functions::BenchmarkFunction;
use tuner_core::gwo::GwoConfig;
use tuner_core::gwo_benchmark::GwoBenchmarkRequest;

#[derive(Debug, Args)]
pub struct GwoBenchmarkArgs {
    /// f1 … f7 (Mirjalili et al. 2014, Table 1; f6 as the authors' code computes it, the shifted
    /// sphere Σ (x + 0.5)²), or f6-step for the floored step function Table 1 prints.
    #[arg(long, value_parser = parse_function)]
    pub function: BenchmarkFunction,
    #[arg(long, default_value_t = tuner_core::benchmark_functions::DIMENSION, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub dim: usize,
    #[arg(long, default_value_t = 30, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub wolves: usize,
    #[arg(long, default_value_t = 500, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub iterations: usize,
    /// Seed of the optimiser (and of F7's noise).
    #[arg(long, default_value_t = 1, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub seed: u64,
    /// Threads (0: all cores); the result does not depend on it.
    #[arg(long, default_value_t = 0, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub threads: usize,
}

impl GwoBenchmarkArgs {
    pub fn resolve(&self) -> Result<GwoBenchmarkRequest, ConfigError> {
        require_positive(&[
            ("--dim", self.dim),
            ("--wolves", self.wolves),
            ("--iterations", self.iterations),
        ])?;
        Ok(GwoBenchmarkRequest {
            function: self.function,
            dim: self.dim,
            config: GwoConfig {
                wolves: self.wolves,
                iterations: self.iterations,
                seed: self.seed,
                threads: self.threads,
            },
        })
    }
}
