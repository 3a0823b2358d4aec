//! `tuner gwo`: one tuning run on one criterion, its files, and its summary on stdout.

use crate::gwo::GwoConfig;
use crate::progress::iteration_bar;
use crate::risk::Risk;
use crate::robust::RobustTuning;
use crate::tuning::{tune, Evaluation, TuningProblem, PENALTY};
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
    println!("{}", fitness_line(&problem, e, &result.draws));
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

/// What the fitness is made of: on the exact model the criterion and the effort term of its
/// one run; over draws, the risk of the draws' fitness, as the means of both terms (mean) or as
/// the terms of the one draw the risk takes (p90, worst).
fn fitness_line(problem: &TuningProblem, evaluation: &Evaluation, draws: &[Evaluation]) -> String {
    let fitness = format!("fitness {:.6e}", evaluation.fitness);
    let Some(robust) = &problem.robust else {
        return format!("{fitness} = {}", terms(problem, evaluation, ""));
    };
    let n = draws.len();
    let per_draw = format!("{} of {n} draws' fitness", robust.risk.name());
    let failed = draws
        .iter()
        .filter(|d| d.status != Status::Completed)
        .count();
    match robust.risk {
        Risk::Mean if failed == 0 => format!(
            "{fitness} = {per_draw} = {}",
            terms(problem, evaluation, "mean ")
        ),
        Risk::Mean => format!(
            "{fitness} = {per_draw}, {failed} of them the penalty of a failed run (mean of all: {})",
            terms(problem, evaluation, "mean ")
        ),
        Risk::P90 | Risk::Worst => {
            let fitness_of_draws: Vec<f64> = draws.iter().map(|d| d.fitness).collect();
            match robust.risk.attained_by(&fitness_of_draws) {
                Some(i) => format!(
                    "{fitness} = {per_draw} = draw {i}: {}",
                    terms(problem, &draws[i], "")
                ),
                None => format!("{fitness} = {per_draw}"),
            }
        }
    }
}

/// One run's fitness as its parts: `Σ criterion + W × effort`, or the penalty that replaces them.
fn terms(problem: &TuningProblem, e: &Evaluation, mean: &str) -> String {
    match e.status {
        Status::Completed => format!(
            "{mean}Σ {} {:.6e} + {} × {mean}effort {:.6e} N·m/s",
            problem.criterion.name().to_uppercase(),
            e.criterion,
            problem.effort_weight,
            e.effort
        ),
        Status::Singular | Status::Diverged => format!(
            "the penalty of a run that ended {} at {:.0} % of the horizon",
            e.status.name(),
            100.0 * e.reached
        ),
        Status::Aborted => "the penalty of a gain set the law refuses".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tuning::RobustCriterion;
    use contract::{Criterion, LawKind, Scenario};

    fn problem(risk: Option<Risk>) -> TuningProblem {
        let scenario = Scenario::resolve("slalom").unwrap();
        let mut p = TuningProblem::new(scenario.clone(), LawKind::Sc, Criterion::Iae);
        p.effort_weight = 0.5;
        p.robust = risk.map(|risk| RobustCriterion {
            draws: vec![scenario; 3],
            risk,
        });
        p
    }

    fn completed(criterion: f64, effort: f64) -> Evaluation {
        Evaluation {
            fitness: criterion + 0.5 * effort,
            criterion,
            effort,
            status: Status::Completed,
            reached: 1.0,
        }
    }

    fn singular(fitness: f64) -> Evaluation {
        Evaluation {
            fitness,
            criterion: 0.25,
            effort: 1.0,
            status: Status::Singular,
            reached: 0.6,
        }
    }

    #[test]
    fn the_exact_model_s_fitness_is_its_run_s_criterion_and_effort() {
        let e = completed(0.25, 0.125);
        assert_eq!(
            fitness_line(&problem(None), &e, &[]),
            "fitness 3.125000e-1 = Σ IAE 2.500000e-1 + 0.5 × effort 1.250000e-1 N·m/s"
        );
    }

    #[test]
    fn a_robust_fitness_is_the_risk_of_the_draws_and_says_which_parts_it_is_made_of() {
        let draws = [
            completed(1.0, 2.0),
            completed(4.0, 0.0),
            completed(0.5, 1.0),
        ];
        let mean = Evaluation {
            fitness: 7.0 / 3.0,
            criterion: 5.5 / 3.0,
            effort: 1.0,
            ..draws[0]
        };
        assert_eq!(
            fitness_line(&problem(Some(Risk::Mean)), &mean, &draws),
            "fitness 2.333333e0 = mean of 3 draws' fitness = mean Σ IAE 1.833333e0 + 0.5 × \
             mean effort 1.000000e0 N·m/s"
        );
        for (risk, name) in [(Risk::P90, "p90"), (Risk::Worst, "worst")] {
            let e = Evaluation {
                fitness: 4.0,
                ..mean
            };
            assert_eq!(
                fitness_line(&problem(Some(risk)), &e, &draws),
                format!(
                    "fitness 4.000000e0 = {name} of 3 draws' fitness = draw 1: Σ IAE \
                     4.000000e0 + 0.5 × effort 0.000000e0 N·m/s"
                )
            );
        }
    }

    #[test]
    fn a_failed_draw_is_named_by_its_penalty() {
        let draws = [completed(1.0, 2.0), singular(1.4e9), completed(0.5, 1.0)];
        let worst = Evaluation {
            fitness: 1.4e9,
            ..draws[0]
        };
        assert_eq!(
            fitness_line(&problem(Some(Risk::Worst)), &worst, &draws),
            "fitness 1.400000e9 = worst of 3 draws' fitness = draw 1: the penalty of a run \
             that ended singular at 60 % of the horizon"
        );
        let mean = Evaluation {
            fitness: (2.0 + 1.4e9 + 1.0) / 3.0,
            criterion: 1.75 / 3.0,
            effort: 4.0 / 3.0,
            ..draws[0]
        };
        assert_eq!(
            fitness_line(&problem(Some(Risk::Mean)), &mean, &draws),
            "fitness 4.666667e8 = mean of 3 draws' fitness, 1 of them the penalty of a failed \
             run (mean of all: mean Σ IAE 5.833333e-1 + 0.5 × mean effort 1.333333e0 N·m/s)"
        );
    }
}
