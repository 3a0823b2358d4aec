//! The gain sources that `tuner compare` sets side by side and `tuner sweep` runs on every draw:
//! fixed gain sets (Tab. 3's manual ones, GWO-tuned ones, the user's) and the fuzzy scheduler.

use crate::paper_table::PAPER_TABLE_3;
use crate::risk::Risk;
use crate::tuning::TuningResult;
use contract::{Criterion, GainSet};
use controller::fuzzy::It2FuzzyScheduler;
use controller::schedule::GainSchedule;

/// How a column's gains are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum ContenderKind {
    /// A column of the paper's Tab. 3.
    Manual,
    /// Tuned here by GWO on the nominal scenario, or with `robust` on the risk over that many
    /// sampled models.
    Gwo {
        criterion: Criterion,
        fitness: f64,
        evaluations: usize,
        convergence: Vec<f64>,
        robust: Option<(usize, Risk)>,
    },
    /// The IT2 fuzzy scheduler.
    Fuzzy,
}

impl ContenderKind {
    /// The kind of a column tuned by GWO: exact-model, or with `robust` over sampled models.
    pub fn gwo(criterion: Criterion, result: TuningResult, robust: Option<(usize, Risk)>) -> Self {
        ContenderKind::Gwo {
            criterion,
            fitness: result.evaluation.fitness,
            evaluations: result.evaluations,
            convergence: result.convergence,
            robust,
        }
    }
}

/// One column of the comparison.
#[derive(Debug, Clone)]
pub struct Contender {
    pub label: String,
    pub kind: ContenderKind,
    /// Fixed gains, or for the fuzzy column `None` (its initial set depends on the scenario).
    pub gains: Option<GainSet>,
    pub schedule: GainSchedule,
}

/// The manual columns of Tab. 3 and one GWO column per criterion (tuned by `tune_one`), then
/// the fuzzy column.
pub fn contenders(
    scheduler: It2FuzzyScheduler,
    mut tune_one: impl FnMut(Criterion) -> anyhow::Result<(GainSet, ContenderKind)>,
) -> anyhow::Result<Vec<Contender>> {
    let mut out: Vec<Contender> = PAPER_TABLE_3
        .iter()
        .filter(|c| c.label.starts_with("manual"))
        .map(|c| Contender {
            label: c.label.to_string(),
            kind: ContenderKind::Manual,
            gains: Some(c.gains),
            schedule: GainSchedule::Fixed,
        })
        .collect();
    for criterion in Criterion::ALL {
        let (gains, kind) = tune_one(criterion)?;
        out.push(Contender {
            label: format!("GWO {}", criterion.name().to_uppercase()),
            kind,
            gains: Some(gains),
            schedule: GainSchedule::Fixed,
        });
    }
    out.push(Contender {
        label: "fuzzy".to_string(),
        kind: ContenderKind::Fuzzy,
        gains: None,
        schedule: GainSchedule::Fuzzy(Box::new(scheduler)),
    });
    Ok(out)
}
