//! `tuner gwo`: one tuning run on one criterion, its files, and its summary on stdout.

use crate::gwo::GwoConfig;
use crate::progress::iteration_bar;
use crate::robust::RobustTuning;
use crate::tuning::{tune, TuningProblem, PENALTY};
use crate::tuning_files::{write_tuning, TuningFiles};
use contract::Status;
use std::path::PathBuf;
use std::time::Instant;

/// `tuner gwo`, resolved.
#[derive(Debug, Clone)]
pub struct GwoRequest {
    /// Validated, on the exact model (`robust` is `None`); [`GwoRequest::robust`] adds the draws.
    pub problem: TuningProblem,
    pub config: GwoConfig,
    /// Tune on the risk over sampled models of the problem's scenario.
    pub robust: Option<RobustTuning>,
    /// The gain file to write (default runs/gwo-<criterion>-<seed>/gains.toml).
    pub out: Option<PathBuf>,
}

/// Runs `tuner gwo`: 0 when the best gain set completes the scenario, 3 when even it does not.
pub fn run(request: &GwoRequest) -> anyhow::Result<i32> {
    let config = request.config;
    let mut problem = request.problem.clone();
    let criterion = problem.criterion;
    let record = match &request.robust {
        Some(robust) => {
            problem.robust = Some(robust.criterion(&problem.scenario)?);
            Some(robust.record(&problem.scenario)?)
        }
        None => None,
    };
    let gains_path = request.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs")
            .join(format!("gwo-{}-{}", criterion.name(), config.seed))
            .join("gains.toml")
    });
    let files = TuningFiles::beside(&gains_path);

    let bar = iteration_bar(config.iterations, format!("gwo-{}", criterion.name()));
    let started = Instant::now();
    let result = tune(&problem, config, |_, best| {
        bar.set_message(format!("{best:.6e}"));
        bar.inc(1);
    })?;
    let elapsed_s = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    write_tuning(&files, &problem, &config, &result, elapsed_s, record)?;

    let e = &result.evaluation;
    println!(
        "gwo-{} on {} ({} s), law {}, {} wolves × {} iterations, seed {}",
        criterion.name(),
        problem.scenario.name,
        problem.scenario.duration_s,
        problem.law,
        config.wolves,
        config.iterations,
        config.seed
    );
    println!("best gains: {}", result.gains);
    println!(
        "fitness {:.6e} = Σ {} {:.6e} + {} × effort {:.6e} N·m/s",
        e.fitness,
        criterion.name().to_uppercase(),
        e.criterion,
        problem.effort_weight,
        e.effort
    );
    println!(
        "{} evaluations ({} stopped early at the leaders' cutoff, {} repeats of a gain set answered from its earlier run) in {elapsed_s:.2} s",
        result.evaluations, result.stopped_early, result.repeated
    );
    println!("gain file: {}", files.gains.display());
    println!(
        "convergence: {}, {}",
        files.convergence_csv.display(),
        files.convergence_png.display()
    );
    if e.status != Status::Completed || e.fitness >= PENALTY {
        eprintln!(
            "error: even the best gain set did not complete the scenario ({:?} at {:.0} % of the horizon)",
            e.status,
            100.0 * e.reached
        );
        return Ok(3);
    }
    Ok(0)
}
