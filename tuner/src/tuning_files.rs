//! What a tuning run leaves on disk: the gain file (which `--gains-file` reads back), and for
//! `tuner gwo` the convergence curve and a JSON summary beside it.

use crate::gwo::GwoConfig;
use crate::tuning::{TuningProblem, TuningResult};
use anyhow::Context;
use contract::{Criterion, GainFile, GainSet};
use std::path::{Path, PathBuf};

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

    /// The first of the four files that exists already.
    pub fn existing(&self) -> Option<&Path> {
        [
            &self.gains,
            &self.convergence_csv,
            &self.convergence_png,
            &self.summary,
        ]
        .into_iter()
        .map(PathBuf::as_path)
        .find(|p| p.exists())
    }
}

/// `source` of a tuned gain file.
pub fn gwo_source(criterion: Criterion) -> String {
    format!("gwo-{}", criterion.name())
}

/// A gain file with its `source` and, for a robust set, the record of its draws.
pub fn write_gain_file(
    path: &Path,
    gains: GainSet,
    source: String,
    robust: Option<toml::Table>,
) -> anyhow::Result<()> {
    let text = gain_file(gains, source, robust).to_toml();
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

fn gain_file(gains: GainSet, source: String, robust: Option<toml::Table>) -> GainFile {
    GainFile {
        k1: gains.k1,
        k2: gains.k2,
        t1: gains.t1,
        t2: gains.t2,
        source: Some(source),
        robust,
    }
}

/// [`write_gain_file`] to a path that must not exist yet: a file another run wrote there while
/// this one tuned is kept.
fn write_new_gain_file(
    path: &Path,
    gains: GainSet,
    source: String,
    robust: Option<toml::Table>,
) -> anyhow::Result<()> {
    use std::io::Write;
    let text = gain_file(gains, source, robust).to_toml();
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .with_context(|| format!("cannot write {} (not overwritten)", path.display()))
}

/// Writes the gain file, the convergence CSV and PNG, and a JSON summary; the gain file only
/// where none is, unless `overwrite`.
pub fn write_tuning(
    files: &TuningFiles,
    overwrite: bool,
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
    let source = match &problem.robust {
        None => gwo_source(problem.criterion),
        Some(r) => format!(
            "{}-robust{}-{}",
            gwo_source(problem.criterion),
            r.draws.len(),
            r.risk.name()
        ),
    };
    if overwrite {
        write_gain_file(&files.gains, result.gains, source, robust)?;
    } else {
        write_new_gain_file(&files.gains, result.gains, source, robust)?;
    }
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
    output::plots::write_convergence_plot(
        &files.convergence_png,
        &title,
        &result.convergence,
        &y_label,
    )
    .with_context(|| format!("cannot write {}", files.convergence_png.display()))?;
    let draw_fitness: Vec<f64> = result.draws.iter().map(|d| d.fitness).collect();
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
            "draw": r.risk.attained_by(&draw_fitness),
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

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn the_first_existing_file_is_named_and_a_new_gain_file_never_replaces_one() {
        let dir = tempfile::tempdir().unwrap();
        let files = TuningFiles::beside(&dir.path().join("g.toml"));
        assert_eq!(files.existing(), None);
        std::fs::write(&files.summary, "{}").unwrap();
        assert_eq!(files.existing(), Some(files.summary.as_path()));
        std::fs::write(&files.gains, "kept").unwrap();
        assert_eq!(files.existing(), Some(files.gains.as_path()));
        let err = write_new_gain_file(&files.gains, GainSet::PAPER_DEFAULT, "x".into(), None)
            .unwrap_err();
        assert!(
            err.to_string().ends_with("g.toml (not overwritten)"),
            "{err}"
        );
        assert_eq!(std::fs::read_to_string(&files.gains).unwrap(), "kept");
    }
}
