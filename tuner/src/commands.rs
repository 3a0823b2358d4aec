//! `tuner gwo`, `tuner gwo-benchmark` and `tuner fuzzy-eval`: flags, validation, files, output.

use crate::benchmark_functions::BenchmarkFunction;
use crate::gwo::{GreyWolfOptimiser, GwoConfig};
use crate::sweep::stats::Risk;
use crate::tuning::{tune, RobustCriterion, TuningProblem, TuningResult, PENALTY};
use anyhow::Context;
use clap::Args;
use contract::inputs::{resolve_scenario, COMMAND_LINE};
use contract::{ConfigError, Criterion, FieldError, GainFile, Status};
use controller::fuzzy::It2FuzzyScheduler;
use controller::schedule::load_fuzzy_config;
use controller::LawKind;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `--criterion` values.
pub fn parse_criterion(text: &str) -> Result<Criterion, String> {
    Criterion::ALL
        .into_iter()
        .find(|c| c.name().eq_ignore_ascii_case(text))
        .ok_or_else(|| format!("unknown criterion `{text}`; expected ise, itse, iae or itae"))
}

fn parse_function(text: &str) -> Result<BenchmarkFunction, String> {
    BenchmarkFunction::from_name(text)
        .ok_or_else(|| format!("unknown function `{text}`; expected f1 … f7 or f6-step"))
}

/// `lo,hi` of a bounds flag; the range checks are [`TuningProblem::validate`]'s.
pub fn parse_pair(flag: &str, text: &str) -> Result<[f64; 2], ConfigError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [lo, hi] = parts.as_slice() else {
        return Err(ConfigError::new(
            COMMAND_LINE,
            flag,
            format!("`{text}`: expected two comma-separated numbers lo,hi"),
        ));
    };
    let number = |part: &str| {
        part.parse::<f64>()
            .map_err(|_| ConfigError::new(COMMAND_LINE, flag, format!("`{part}` is not a number")))
    };
    Ok([number(lo)?, number(hi)?])
}

/// The flag a [`TuningProblem`] field is set by.
fn tuning_flag(err: FieldError) -> ConfigError {
    let flag = format!("--{}", err.field.replace('_', "-"));
    ConfigError::new(COMMAND_LINE, flag, err.reason)
}

/// The optimiser's size flags, shared by `gwo` and `compare`.
#[derive(Debug, Clone, Args)]
pub struct OptimiserArgs {
    /// Population size.
    #[arg(long, default_value_t = 30)]
    pub wolves: usize,
    /// Iterations; a run makes wolves × iterations simulations.
    #[arg(long, default_value_t = 25)]
    pub iterations: usize,
    /// Seed of every random number of the run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Threads evaluating the population (0: all cores); the result does not depend on it.
    #[arg(long, default_value_t = 0)]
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
    /// The flags' defaults with this seed and thread count, for tuning that another command
    /// starts (`tuner sweep --compare`).
    pub fn default_with(seed: u64, threads: usize) -> Self {
        Self {
            wolves: 30,
            iterations: 25,
            seed,
            threads,
            k_bounds: "1,500".into(),
            t_bounds: "0.002,0.2".into(),
            effort_weight: 0.0,
        }
    }

    /// The optimiser's configuration; zero wolves or iterations name their flag.
    pub fn config(&self) -> Result<GwoConfig, ConfigError> {
        for (flag, value) in [("--wolves", self.wolves), ("--iterations", self.iterations)] {
            if value == 0 {
                return Err(ConfigError::new(COMMAND_LINE, flag, "must be >= 1"));
            }
        }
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
        scenario: contract::Scenario,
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

#[derive(Debug, Args)]
pub struct GwoArgs {
    /// The criterion to minimise, summed over both channels: ise, itse, iae or itae (eq. 31-34).
    #[arg(long, value_parser = parse_criterion)]
    pub criterion: Criterion,
    /// Scenario (name or TOML file). The default, slalom, lasts 10 s clear of the steering
    /// singularity and tracks a time-varying ψ̇_d, without disturbance: the nominal tuning.
    #[arg(long, default_value = "slalom")]
    pub scenario: String,
    /// sc or sc-discrete.
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    #[command(flatten)]
    pub optimiser: OptimiserArgs,
    /// Override the scenario's horizon (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Torque limits |τ1|,|τ2| in N·m set on the scenario's plant (0 turns a channel's off).
    #[arg(long, allow_hyphen_values = true)]
    pub torque_limit: Option<String>,
    /// The gain file to write (default runs/gwo-<criterion>-<seed>/gains.toml); the convergence
    /// curve (CSV and PNG) and a JSON summary go beside it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub robust: RobustArgs,
}

/// Tuning over N sampled models instead of the exact one.
#[derive(Debug, Clone, Args)]
pub struct RobustArgs {
    /// Tune on the risk of the criterion over N draws of the model (fixed for the whole run).
    #[arg(long, value_name = "N")]
    pub robust: Option<u64>,
    /// What the draws vary: a TOML spec (docs/SWEEPS.md) or PCT for every plant parameter
    /// within ±PCT %; with --robust.
    #[arg(long, value_name = "SPEC", requires = "robust")]
    pub uncertainty: Option<String>,
    /// A fixed torque delay (ms) in every draw; with --robust.
    #[arg(long, value_name = "MS", requires = "robust")]
    pub delay_ms: Option<f64>,
    /// The risk over the draws that is minimised.
    #[arg(long, value_enum, default_value = "mean", requires = "robust")]
    pub risk: Risk,
    /// Seed of the draws (default: the optimiser's --seed).
    #[arg(long, requires = "robust")]
    pub draw_seed: Option<u64>,
}

impl RobustArgs {
    /// The robust criterion the flags ask for, with the gain file's record of it; `None`
    /// without --robust.
    pub fn criterion(
        &self,
        nominal: &contract::Scenario,
        optimiser_seed: u64,
    ) -> Result<Option<(RobustCriterion, toml::Table)>, ConfigError> {
        let Some(n) = self.robust else {
            return Ok(None);
        };
        if n == 0 {
            return Err(ConfigError::new(COMMAND_LINE, "--robust", "must be >= 1"));
        }
        let spec =
            crate::sweep::resolve_uncertainty(self.uncertainty.as_deref(), self.delay_ms, nominal)?;
        let seed = self.draw_seed.unwrap_or(optimiser_seed);
        let draws = spec
            .draws(nominal, seed, 0..n)
            .map_err(|e| e.in_file(COMMAND_LINE))?
            .into_iter()
            .map(|d| d.scenario)
            .collect();
        let mut record = toml::Table::new();
        record.insert("draws".into(), toml::Value::Integer(n as i64));
        record.insert("draw_seed".into(), toml::Value::Integer(seed as i64));
        record.insert("risk".into(), toml::Value::String(self.risk.name().into()));
        record.insert("scenario".into(), toml::Value::String(nominal.name.clone()));
        let spec_table = toml::Value::try_from(&spec)
            .map_err(|e| ConfigError::new(COMMAND_LINE, "--uncertainty", e.to_string()))?;
        record.insert("uncertainty".into(), spec_table);
        Ok(Some((
            RobustCriterion {
                draws,
                risk: self.risk,
            },
            record,
        )))
    }
}

/// Files written by `tuner gwo` beside the gain file `gains`.
#[derive(Debug, Clone)]
pub struct TuningFiles {
    pub gains: PathBuf,
    pub convergence_csv: PathBuf,
    pub convergence_png: PathBuf,
    pub summary: PathBuf,
}

impl TuningFiles {
    pub fn beside(gains: &Path) -> Self {
        let stem = gains
            .file_stem()
            .map_or_else(|| "gains".into(), |s| s.to_string_lossy().into_owned());
        let sibling = |suffix: &str| gains.with_file_name(format!("{stem}-{suffix}"));
        Self {
            gains: gains.to_path_buf(),
            convergence_csv: sibling("convergence.csv"),
            convergence_png: sibling("convergence.png"),
            summary: sibling("gwo.json"),
        }
    }
}

/// `source` of a tuned gain file.
pub fn gwo_source(criterion: Criterion) -> String {
    format!("gwo-{}", criterion.name())
}

/// Writes the gain file, the convergence CSV and PNG, and a JSON summary.
pub fn write_tuning(
    files: &TuningFiles,
    problem: &TuningProblem,
    config: &GwoConfig,
    result: &TuningResult,
    elapsed_s: f64,
    robust: Option<toml::Table>,
) -> anyhow::Result<()> {
    if let Some(dir) = files.gains.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    }
    let g = result.gains;
    let file = GainFile {
        k1: g.k1,
        k2: g.k2,
        t1: g.t1,
        t2: g.t2,
        source: Some(match &problem.robust {
            None => gwo_source(problem.criterion),
            Some(r) => format!(
                "{}-robust{}-{}",
                gwo_source(problem.criterion),
                r.draws.len(),
                r.risk.name()
            ),
        }),
        robust,
    };
    std::fs::write(&files.gains, file.to_toml())
        .with_context(|| format!("cannot write {}", files.gains.display()))?;
    let mut csv = String::from("iteration,best_fitness\n");
    for (i, f) in result.convergence.iter().enumerate() {
        csv.push_str(&format!("{},{f}\n", i + 1));
    }
    std::fs::write(&files.convergence_csv, csv)
        .with_context(|| format!("cannot write {}", files.convergence_csv.display()))?;
    let title = format!(
        "GWO on {} ({}, law {})",
        problem.scenario.name,
        problem.criterion.name().to_uppercase(),
        problem.law
    );
    let y_label = if problem.effort_weight > 0.0 {
        format!(
            "Σ {} + {} · E",
            problem.criterion.name().to_uppercase(),
            problem.effort_weight
        )
    } else {
        format!("Σ {}", problem.criterion.name().to_uppercase())
    };
    crate::plots::write_convergence_plot(
        &files.convergence_png,
        &title,
        &result.convergence,
        &y_label,
    )
    .with_context(|| format!("cannot write {}", files.convergence_png.display()))?;
    let summary = serde_json::json!({
        "criterion": problem.criterion,
        "scenario": problem.scenario.name,
        "law": problem.law.name(),
        "effort_weight": problem.effort_weight,
        "k_bounds": problem.k_bounds,
        "t_bounds": problem.t_bounds,
        "wolves": config.wolves,
        "iterations": config.iterations,
        "seed": config.seed,
        "gains": result.gains,
        "robust": problem.robust.as_ref().map(|r| serde_json::json!({
            "draws": r.draws.len(),
            "risk": r.risk.name(),
        })),
        "fitness": result.evaluation.fitness,
        "criterion_value": result.evaluation.criterion,
        "effort": result.evaluation.effort,
        "status": result.evaluation.status,
        "evaluations": result.evaluations,
        "stopped_early": result.stopped_early,
        "repeated": result.repeated,
        "elapsed_s": elapsed_s,
        "convergence": result.convergence,
    });
    std::fs::write(
        &files.summary,
        serde_json::to_string_pretty(&summary)? + "\n",
    )
    .with_context(|| format!("cannot write {}", files.summary.display()))?;
    Ok(())
}

/// A progress bar on stderr with one tick per iteration and the best fitness so far; hidden
/// when stderr is not a terminal.
pub fn iteration_bar(iterations: usize, prefix: String) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(iterations as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} iterations, best {msg} ({elapsed})",
        )
        .expect("the template is valid")
        .progress_chars("=> "),
    );
    bar.set_prefix(prefix);
    bar
}

pub fn gwo(args: &GwoArgs) -> anyhow::Result<i32> {
    let mut scenario = resolve_scenario(&args.scenario, args.duration)?;
    if let Some(limits) = &args.torque_limit {
        scenario.plant.torque_limit = parse_pair("--torque-limit", limits)?;
        scenario
            .validate()
            .map_err(|e| ConfigError::new(COMMAND_LINE, "--torque-limit", e.to_string()))?;
    }
    let config = args.optimiser.config()?;
    let robust = args.robust.criterion(&scenario, config.seed)?;
    let mut problem = args.optimiser.problem(scenario, args.law, args.criterion)?;
    let record = robust.map(|(criterion, record)| {
        problem.robust = Some(criterion);
        record
    });
    let gains_path = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs")
            .join(format!("gwo-{}-{}", args.criterion.name(), config.seed))
            .join("gains.toml")
    });
    let files = TuningFiles::beside(&gains_path);

    let bar = iteration_bar(config.iterations, format!("gwo-{}", args.criterion.name()));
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
        args.criterion.name(),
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
        args.criterion.name().to_uppercase(),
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

#[derive(Debug, Args)]
pub struct GwoBenchmarkArgs {
    /// f1 … f7 (Mirjalili et al. 2014, Table 1; f6 as the authors' code computes it, the shifted
    /// sphere Σ (x + 0.5)²), or f6-step for the floored step function Table 1 prints.
    #[arg(long, value_parser = parse_function)]
    pub function: BenchmarkFunction,
    #[arg(long, default_value_t = crate::benchmark_functions::DIMENSION)]
    pub dim: usize,
    #[arg(long, default_value_t = 30)]
    pub wolves: usize,
    #[arg(long, default_value_t = 500)]
    pub iterations: usize,
    /// Seed of the optimiser (and of F7's noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Threads (0: all cores); the result does not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

pub fn gwo_benchmark(args: &GwoBenchmarkArgs) -> anyhow::Result<i32> {
    for (flag, value) in [
        ("--dim", args.dim),
        ("--wolves", args.wolves),
        ("--iterations", args.iterations),
    ] {
        if value == 0 {
            return Err(ConfigError::new(COMMAND_LINE, flag, "must be >= 1").into());
        }
    }
    let config = GwoConfig {
        wolves: args.wolves,
        iterations: args.iterations,
        seed: args.seed,
        threads: args.threads,
    };
    let result = GreyWolfOptimiser::new(config, args.function.bounds(args.dim))?
        .optimise(&args.function.objective(args.seed))?;
    let doc = serde_json::json!({
        "function": args.function.name(),
        "best_fitness": result.best_fitness,
        "best_position": result.best_position,
        "evaluations": result.evaluations,
    });
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(0)
}

#[derive(Debug, Args)]
pub struct FuzzyEvalArgs {
    /// Linear velocity error e_v (m/s).
    #[arg(long, allow_negative_numbers = true)]
    pub e_v: f64,
    /// Steering velocity error e_ψ̇ (rad/s).
    #[arg(long, allow_negative_numbers = true)]
    pub e_psi_dot: f64,
    /// Fuzzy configuration (TOML); the defaults of DESIGN.md §4 without it.
    #[arg(long, visible_alias = "fuzzy-config", value_name = "FILE")]
    pub config: Option<PathBuf>,
}

pub fn fuzzy_eval(args: &FuzzyEvalArgs) -> anyhow::Result<i32> {
    for (flag, value) in [("--e-v", args.e_v), ("--e-psi-dot", args.e_psi_dot)] {
        contract::config::require_finite(flag, value).map_err(|e| e.in_file(COMMAND_LINE))?;
    }
    let config = load_fuzzy_config(args.config.as_deref())?;
    let scheduler = It2FuzzyScheduler::new(config).map_err(|e| {
        let file = args.config.as_ref().map_or_else(
            || "<default fuzzy configuration>".into(),
            |p| p.display().to_string(),
        );
        controller::schedule::fuzzy_config_error(&file, e)
    })?;
    let eval = scheduler.evaluate_detailed(args.e_v, args.e_psi_dot);
    let doc = serde_json::json!({
        "firing": eval.firing,
        "consequents": eval.consequents,
        "k1": eval.outputs.k1,
        "k2": eval.outputs.k2,
        "t1": eval.outputs.t1,
        "t2": eval.outputs.t2,
    });
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_and_criteria_parse_or_name_the_flag() {
        assert_eq!(parse_pair("--k-bounds", "1, 500").unwrap(), [1.0, 500.0]);
        let err = parse_pair("--k-bounds", "1").unwrap_err();
        assert_eq!(err.field, "--k-bounds");
        let err = parse_pair("--t-bounds", "0.1,x").unwrap_err();
        assert_eq!(err.field, "--t-bounds");
        assert_eq!(parse_criterion("ITAE").unwrap(), Criterion::Itae);
        assert!(parse_criterion("mse").is_err());
        let err = tuning_flag(FieldError::new("effort_weight", "bad"));
        assert_eq!(err.field, "--effort-weight");
    }

    #[test]
    fn tuning_files_sit_beside_the_gain_file() {
        let files = TuningFiles::beside(Path::new("runs/x/tuned.toml"));
        assert_eq!(
            files.convergence_csv,
            Path::new("runs/x/tuned-convergence.csv")
        );
        assert_eq!(
            files.convergence_png,
            Path::new("runs/x/tuned-convergence.png")
        );
        assert_eq!(files.summary, Path::new("runs/x/tuned-gwo.json"));
    }
}
