//! `tuner gwo`: one tuning run on one criterion, its files, and its summary on stdout.

use crate::gwo::GwoConfig;
use crate::progress::iteration_bar;
use crate::robust::RobustTuning;
use crate::tuning::{tune, TuningProblem, PENALTY};
use crate::tuning_files::{write_tuning, TuningFiles};
use contract::{ConfigError, GainFile, Status};
use std::path::{Path, PathBuf};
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
    /// Replace the gain file and the files beside it if they exist; without it they are kept
    /// and the run is refused before it starts.
    pub overwrite: bool,
}

impl GwoRequest {
    /// `out`, or runs/gwo-<criterion>-<seed>/gains.toml.
    pub fn gains_path(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| {
            PathBuf::from("runs")
                .join(format!(
                    "gwo-{}-{}",
                    self.problem.criterion.name(),
                    self.config.seed
                ))
                .join("gains.toml")
        })
    }
}

/// Refuses to replace what an earlier run wrote, unless asked to: a robust set is not lost to a
/// plain run of the same criterion and seed.
fn refuse_to_overwrite(files: &TuningFiles, overwrite: bool) -> Result<(), ConfigError> {
    let Some(path) = files.existing().filter(|_| !overwrite) else {
        return Ok(());
    };
    Err(ConfigError::new(
        path.display().to_string(),
        "",
        format!(
            "exists already{}; tuner gwo does not overwrite it: give --out FILE to write \
             elsewhere, or --force to replace it and the files beside it",
            earlier_source(path)
        ),
    ))
}

/// ` (source = "…")` of an existing gain file, to say which set would be lost.
fn earlier_source(path: &Path) -> String {
    GainFile::load(path)
        .ok()
        .and_then(|f| f.source)
        .map(|source| format!(" (source = {source:?})"))
        .unwrap_or_default()
}

/// Runs `tuner gwo`: 0 when the best gain set completes the scenario, 3 when even it does not.
pub fn run(request: &GwoRequest) -> anyhow::Result<i32> {
    let config = request.config;
    let mut problem = request.problem.clone();
    let criterion = problem.criterion;
    let files = TuningFiles::beside(&request.gains_path());
    refuse_to_overwrite(&files, request.overwrite)?;
    let record = match &request.robust {
        Some(robust) => {
            problem.robust = Some(robust.criterion(&problem.scenario)?);
            Some(robust.record(&problem.scenario)?)
        }
        None => None,
    };

    let bar = iteration_bar(config.iterations, format!("gwo-{}", criterion.name()));
    let started = Instant::now();
    let result = tune(&problem, config, |_, best| {
        bar.set_message(format!("{best:.6e}"));
        bar.inc(1);
    })?;
    let elapsed_s = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    write_tuning(
        &files,
        request.overwrite,
        &problem,
        &config,
        &result,
        elapsed_s,
        record,
    )?;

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
