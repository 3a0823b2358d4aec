//! `tuner gwo-benchmark`: the optimiser on a reference function of the GWO paper, as JSON.

use crate::benchmark_functions::BenchmarkFunction;
use crate::gwo::{GreyWolfOptimiser, GwoConfig};

/// `tuner gwo-benchmark`, resolved.
#[derive(Debug, Clone)]
pub struct GwoBenchmarkRequest {
    pub function: BenchmarkFunction,
    /// Dimension ≥ 1.
    pub dim: usize,
    /// Its seed also seeds F7's noise.
    pub config: GwoConfig,
}

pub fn run(request: &GwoBenchmarkRequest) -> anyhow::Result<i32> {
    let function = &request.function;
    let result = GreyWolfOptimiser::new(request.config, function.bounds(request.dim))?
        .optimise(&function.objective(request.config.seed))?;
    let doc = serde_json::json!({
        "function": function.name(),
        "best_fitness": result.best_fitness,
        "best_position": result.best_position,
        "evaluations": result.evaluations,
    });
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(0)
}
