//! Offline tuning of the synergetic gains by the grey wolf optimiser (paper sec. 4, docs/DESIGN.md §5).
//!
//! A wolf's position is a gain set (k1, k2, T1, T2); its fitness is one offline simulation:
//!
//!   J = criterion summed over both channels (eq. 31-34) + W · E,
//!   E = Σ_i TV(τ_i) / t_f,
//!
//! the torque's total variation per second of horizon (N·m/s), summed over both wheels. On the
//! exact model a smaller T always tracks better, so without an effort term the optimum sits on
//! the bounds (docs/DESIGN.md §5); the initial torque jump of the law is about e_0·M/(N·T), so E
//! grows like 1/T while the criteria shrink like T, and W > 0 moves the optimum inside.
//!
//! A run that ends `singular` or `diverged` scores [`PENALTY`]·(2 − reached), `reached` the
//! fraction of the horizon it lasted, plus a tie-break below one period's worth by its criterion
//! so far: finite, worse than any completed run, and still pointing the wolves towards gains that
//! last longer. A gain set the law refuses scores 3·[`PENALTY`].

use crate::batch::metrics_lanes::MetricsSoFar;
use crate::batch::simulate_batch_while;
use crate::batch::BatchMetrics;
use crate::gwo::{Bounds, GreyWolfOptimiser, GwoConfig, GwoError, Objective};
use crate::risk::Risk;
use crate::simulation::{simulate_while, Continue, SimulationRun, SimulationSetup};
use contract::gains::GainField;
use contract::{Criterion, FieldError, GainSet, Metrics, Scenario, Status};
use controller::LawKind;
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The fitness scale of a failed run; completed runs stay far below it unless W·E is huge.
pub const PENALTY: f64 = 1e9;

/// The search-space bounds of docs/DESIGN.md §5: k ∈ [1, 500], T ∈ [0.002, 0.2] s.
pub const DEFAULT_K_BOUNDS: [f64; 2] = [1.0, 500.0];
pub const DEFAULT_T_BOUNDS: [f64; 2] = [0.002, 0.2];

/// What to tune and how to score it.
#[derive(Debug, Clone)]
pub struct TuningProblem {
    pub scenario: Scenario,
    pub law: LawKind,
    pub criterion: Criterion,
    /// W of the effort term (criterion units per N·m/s); 0 tunes on the criterion alone.
    pub effort_weight: f64,
    /// `[lower, upper]` of k1 and k2.
    pub k_bounds: [f64; 2],
    /// `[lower, upper]` of T1 and T2 (s).
    pub t_bounds: [f64; 2],
    /// Tune on a risk over sampled models instead of on `scenario` alone.
    pub robust: Option<RobustCriterion>,
}

/// A criterion taken over N sampled models: each gain set runs on every draw, and the risk
/// (mean, p90 or worst) of its per-draw fitness is what the optimiser minimises. The draws are
/// drawn once per tuning run, so every wolf of every iteration sees the same models.
#[derive(Debug, Clone)]
pub struct RobustCriterion {
    pub draws: Vec<Scenario>,
    pub risk: Risk,
}

/// One gain set's score, decomposed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// What the optimiser minimises.
    pub fitness: f64,
    /// The criterion summed over both channels (so far, for a run that did not complete).
    pub criterion: f64,
    /// E, the torque total variation per second of horizon, summed over both channels.
    pub effort: f64,
    pub status: Status,
    /// Fraction of the horizon simulated.
    pub reached: f64,
}

/// Cycles between looks at a run's cost so far. Any spacing is exact (a run stopped later has
/// a cost further above the cutoff); a look every cycle cost 5 % of an ITAE GWO run, and with
/// an effort term it takes the metrics' summary, dearer still. A run goes on for at most 15
/// cycles past its stop.
const CHECK_EVERY: u64 = 16;

impl TuningProblem {
    /// Tuning with the design's defaults: bounds of docs/DESIGN.md §5, no effort term.
    pub fn new(scenario: Scenario, law: LawKind, criterion: Criterion) -> Self {
        Self {
            scenario,
            law,
            criterion,
            effort_weight: 0.0,
            k_bounds: DEFAULT_K_BOUNDS,
            t_bounds: DEFAULT_T_BOUNDS,
            robust: None,
        }
    }

    /// Refuses what the optimiser or the law cannot use; fields are `law`, `k_bounds`,
    /// `t_bounds` and `effort_weight`.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !matches!(self.law, LawKind::Sc | LawKind::ScDiscrete) {
            return Err(FieldError::new(
                "law",
                format!(
                    "is `{}`; GWO tunes the synergetic laws `sc` and `sc-discrete`",
                    self.law
                ),
            ));
        }
        for (field, [lo, hi]) in [("k_bounds", self.k_bounds), ("t_bounds", self.t_bounds)] {
            if !(lo.is_finite() && hi.is_finite()) {
                return Err(FieldError::new(
                    field,
                    format!("[{lo}, {hi}] must be finite"),
                ));
            }
            if lo <= 0.0 {
                return Err(FieldError::new(
                    field,
                    format!("the lower bound {lo} must be > 0 (gains are positive)"),
                ));
            }
            if lo >= hi {
                return Err(FieldError::new(
                    field,
                    format!("the lower bound {lo} must be below the upper bound {hi}"),
                ));
            }
        }
        // Every gain of the box must be usable by the law: the corner of lower bounds is the
        // only one that can fail (the law's limits are lower limits).
        let corner = GainSet::new(
            self.k_bounds[0],
            self.k_bounds[0],
            self.t_bounds[0],
            self.t_bounds[0],
        );
        controller::validate_gains(self.law, &corner, self.scenario.dt_s).map_err(|e| {
            let field = match e.field {
                GainField::K1 | GainField::K2 => "k_bounds",
                GainField::T1 | GainField::T2 => "t_bounds",
            };
            FieldError::new(field, format!("its lower bound is refused: {e}"))
        })?;
        if !(self.effort_weight.is_finite() && self.effort_weight >= 0.0) {
            return Err(FieldError::new(
                "effort_weight",
                format!("is {}; it must be finite and >= 0", self.effort_weight),
            ));
        }
        Ok(())
    }

    /// The search box over (k1, k2, T1, T2).
    pub fn bounds(&self) -> Result<Bounds, GwoError> {
        let [k_lo, k_hi] = self.k_bounds;
        let [t_lo, t_hi] = self.t_bounds;
        Bounds::new(vec![k_lo, k_lo, t_lo, t_lo], vec![k_hi, k_hi, t_hi, t_hi])
    }

    /// The full score of one gain set.
    pub fn evaluate(&self, gains: GainSet) -> Evaluation {
        self.evaluate_below(gains, f64::INFINITY).0
    }

    /// The score of `gains`, or, once the cost so far reaches `cutoff`, a lower bound ≥ `cutoff`
    /// (the runs stopped there); the flag says whether it stopped early.
    pub fn evaluate_below(&self, gains: GainSet, cutoff: f64) -> (Evaluation, bool) {
        match &self.robust {
            None => self.evaluate_on(&self.scenario, gains, cutoff),
            Some(robust) => self.evaluate_robust(robust, gains, cutoff),
        }
    }

    /// The risk over the draws, simulated together, stopping as soon as it provably reaches
    /// `cutoff`. Every per-draw fitness is ≥ its cost so far capped at [`PENALTY`] (below which a
    /// failed run never scores), so for the mean the runs stop together once the sum of those
    /// reaches N·cutoff (the stop rule looks at all runs, not one: a run's record is then not
    /// `simulate_while`'s, only its bound); for the p90 and the worst, each run stops at the
    /// cutoff on its own, and stopped runs hold bounds ≥ cutoff that keep their ranks against
    /// the exact values below it. Below the cutoff the value is exact; at or above it, a bound
    /// ≥ cutoff.
    fn evaluate_robust(
        &self,
        robust: &RobustCriterion,
        gains: GainSet,
        cutoff: f64,
    ) -> (Evaluation, bool) {
        let (evaluations, stopped_any) = self.robust_runs(robust, gains, cutoff);
        Self::aggregate(robust, &evaluations, stopped_any, cutoff)
    }

    /// The full score of one gain set and, for a robust problem, the score on each draw that
    /// it is the risk of (in draw order; empty on the exact model).
    pub fn evaluate_with_draws(&self, gains: GainSet) -> (Evaluation, Vec<Evaluation>) {
        match &self.robust {
            None => (self.evaluate(gains), Vec::new()),
            Some(robust) => {
                let (draws, stopped_any) = self.robust_runs(robust, gains, f64::INFINITY);
                let (evaluation, _) = Self::aggregate(robust, &draws, stopped_any, f64::INFINITY);
                (evaluation, draws)
            }
        }
    }

    /// Each draw's score for [`TuningProblem::evaluate_robust`], and whether any stopped early.
    fn robust_runs(
        &self,
        robust: &RobustCriterion,
        gains: GainSet,
        cutoff: f64,
    ) -> (Vec<Evaluation>, bool) {
        let n = robust.draws.len();
        let setups: Vec<SimulationSetup> = robust
            .draws
            .iter()
            .map(|s| SimulationSetup::fixed(s.clone(), self.law, gains, false))
            .collect();
        let bound = n as f64 * cutoff;
        let mut so_far = vec![0.0; n];
        let mut total = 0.0;
        let runs = simulate_batch_while(&setups, |i, m| match robust.risk {
            Risk::Mean => {
                if !m.samples().is_multiple_of(CHECK_EVERY) {
                    return Continue::Yes;
                }
                let cost = self.cost_so_far(m).min(PENALTY);
                total += cost - so_far[i];
                so_far[i] = cost;
                if total >= bound {
                    Continue::Stop
                } else {
                    Continue::Yes
                }
            }
            Risk::P90 | Risk::Worst => self.stop_at(m, cutoff),
        });
        let scored: Vec<(Evaluation, bool)> = runs.into_iter().map(|r| self.score(r)).collect();
        let stopped_any = scored.iter().any(|(_, stopped)| *stopped);
        (scored.into_iter().map(|(e, _)| e).collect(), stopped_any)
    }

    /// The risk of the per-draw evaluations as the optimiser's value: exact below `cutoff`, a
    /// bound ≥ it once any draw stopped there.
    fn aggregate(
        robust: &RobustCriterion,
        evaluations: &[Evaluation],
        stopped_any: bool,
        cutoff: f64,
    ) -> (Evaluation, bool) {
        let fitness: Vec<f64> = evaluations.iter().map(|e| e.fitness).collect();
        let value = robust.risk.of(&fitness);
        // A draw stopped: the mean is ≥ cutoff, whatever the rounding of the sum.
        let value = if stopped_any && robust.risk == Risk::Mean {
            value.max(cutoff)
        } else {
            value
        };
        let failed = evaluations
            .iter()
            .find(|e| matches!(e.status, Status::Singular | Status::Diverged));
        let mean = |f: fn(&Evaluation) -> f64| {
            evaluations.iter().map(f).sum::<f64>() / evaluations.len().max(1) as f64
        };
        let evaluation = Evaluation {
            fitness: value,
            criterion: mean(|e| e.criterion),
            effort: mean(|e| e.effort),
            status: match failed {
                Some(e) => e.status,
                None if stopped_any => Status::Aborted,
                None => Status::Completed,
            },
            reached: evaluations.iter().map(|e| e.reached).fold(1.0, f64::min),
        };
        (evaluation, stopped_any)
    }

    /// The score of `gains` on one scenario; see [`TuningProblem::evaluate_below`].
    fn evaluate_on(&self, scenario: &Scenario, gains: GainSet, cutoff: f64) -> (Evaluation, bool) {
        let setup = SimulationSetup::fixed(scenario.clone(), self.law, gains, false);
        let run = simulate_while(&setup, |m| self.stop_at(MetricsSoFar::Run(m), cutoff));
        self.score(run)
    }

    /// [`TuningProblem::evaluate_below`] of each gain set, simulated together
    /// ([`simulate_batch_while`]): the same values, bit for bit, at a fraction of the cost.
    pub fn evaluate_batch_below(&self, gains: &[GainSet], cutoff: f64) -> Vec<(Evaluation, bool)> {
        if let Some(robust) = &self.robust {
            return gains
                .iter()
                .map(|&g| self.evaluate_robust(robust, g, cutoff))
                .collect();
        }
        let setups: Vec<SimulationSetup> = gains
            .iter()
            .map(|&g| SimulationSetup::fixed(self.scenario.clone(), self.law, g, false))
            .collect();
        simulate_batch_while(&setups, |_, m| self.stop_at(m, cutoff))
            .into_iter()
            .map(|run| self.score(run))
            .collect()
    }

    /// Whether a run whose metrics so far are `m` can stop at `cutoff`.
    fn stop_at(&self, m: BatchMetrics, cutoff: f64) -> Continue {
        // Only the cost of a completed run is bounded below by its cost so far; a run that
        // will fail scores ≥ PENALTY, so stopping is safe only for cutoffs below that.
        let stop_allowed = cutoff < PENALTY;
        if stop_allowed && m.samples().is_multiple_of(CHECK_EVERY) && self.cost_so_far(m) >= cutoff
        {
            Continue::Stop
        } else {
            Continue::Yes
        }
    }

    /// A run's score; the flag says whether it stopped early.
    fn score(&self, run: Result<SimulationRun, FieldError>) -> (Evaluation, bool) {
        let Ok(run) = run else {
            return (
                Evaluation {
                    fitness: 3.0 * PENALTY,
                    criterion: 0.0,
                    effort: 0.0,
                    status: Status::Aborted,
                    reached: 0.0,
                },
                false,
            );
        };
        let cycles = self.scenario.cycles().max(1);
        let reached = run.cycles as f64 / cycles as f64;
        let criterion = run.metrics.total.get(self.criterion);
        let effort = self.effort(&run.metrics);
        let cost = criterion + self.effort_weight * effort;
        let status = run.outcome.status;
        let fitness = match status {
            Status::Completed | Status::Aborted => cost,
            Status::Singular | Status::Diverged => {
                // Below half a period's share of the progress term, so progress always ranks
                // first.
                let tie = 0.5 * PENALTY / cycles as f64 * cost / (1.0 + cost);
                PENALTY * (2.0 - reached) + tie
            }
        };
        let evaluation = Evaluation {
            fitness,
            criterion,
            effort,
            status,
            reached,
        };
        (evaluation, status == Status::Aborted)
    }

    /// E so far: the torque's total variation divided by the whole horizon, which never
    /// decreases as the run goes on and equals E at its end.
    fn effort(&self, m: &Metrics) -> f64 {
        let span = m.samples as f64 * self.scenario.dt_s;
        let horizon = self.scenario.cycles().max(1) as f64 * self.scenario.dt_s;
        let tv = m.torque.total_variation_per_s;
        (tv[0] + tv[1]) * span / horizon
    }

    /// A lower bound of a completed run's cost: every integrand of the criteria and of E is
    /// ≥ 0, so the cost only grows.
    fn cost_so_far(&self, m: BatchMetrics) -> f64 {
        let criterion = m.total().get(self.criterion);
        if self.effort_weight > 0.0 {
            criterion + self.effort_weight * self.effort(&m.finish())
        } else {
            criterion
        }
    }
}

/// [`TuningProblem`] as the optimiser's objective, counting the runs it stopped early.
///
/// Wolves clamped to the bounds meet at the same corners, and a leader's position comes back:
/// the exact values of the gain sets evaluated so far answer a repeat without a run. That is
/// within [`Objective::evaluate_below`]'s contract: below the cutoff the value is exact, and
/// at or above it any value ≥ the cutoff will do.
struct TuningObjective<'p> {
    problem: &'p TuningProblem,
    stopped_early: AtomicUsize,
    /// Exact fitness by the gain set's bits (runs that were not stopped early).
    exact: Mutex<HashMap<[u64; 4], f64>>,
    repeated: AtomicUsize,
}

impl TuningObjective<'_> {
    fn new(problem: &TuningProblem) -> TuningObjective<'_> {
        TuningObjective {
            problem,
            stopped_early: AtomicUsize::new(0),
            exact: Mutex::new(HashMap::new()),
            repeated: AtomicUsize::new(0),
        }
    }

    /// The gain set at an optimiser's position (k1, k2, T1, T2).
    fn gains(x: &[f64]) -> GainSet {
        GainSet::from_array(x.try_into().expect("a position holds the four gains"))
    }

    /// The memo's key: the gain set's bits.
    fn key(x: &[f64]) -> [u64; 4] {
        Self::gains(x).to_array().map(f64::to_bits)
    }

    fn known(&self) -> std::sync::MutexGuard<'_, HashMap<[u64; 4], f64>> {
        // A worker that panicked holding the lock left the map whole (inserts only).
        self.exact
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

impl Objective for TuningObjective<'_> {
    fn evaluate(&self, x: &[f64]) -> f64 {
        self.evaluate_below(x, f64::INFINITY)
    }

    fn evaluate_below(&self, x: &[f64], cutoff: f64) -> f64 {
        self.evaluate_batch_below(&[x], cutoff)[0]
    }

    fn evaluate_batch_below(&self, xs: &[&[f64]], cutoff: f64) -> Vec<f64> {
        let mut values: Vec<Option<f64>> = {
            let known = self.known();
            xs.iter()
                .map(|x| known.get(&Self::key(x)).copied())
                .collect()
        };
        let unknown: Vec<usize> = (0..xs.len()).filter(|&i| values[i].is_none()).collect();
        self.repeated
            .fetch_add(xs.len() - unknown.len(), Ordering::Relaxed);
        let gains: Vec<GainSet> = unknown.iter().map(|&i| Self::gains(xs[i])).collect();
        let scores = self.problem.evaluate_batch_below(&gains, cutoff);
        let mut known = self.known();
        let mut stopped = 0;
        for (&i, (evaluation, stopped_early)) in unknown.iter().zip(scores) {
            if stopped_early {
                stopped += 1;
            } else {
                known.insert(Self::key(xs[i]), evaluation.fitness);
            }
            values[i] = Some(evaluation.fitness);
        }
        self.stopped_early.fetch_add(stopped, Ordering::Relaxed);
        values
            .into_iter()
            .map(|v| v.expect("every value is known or evaluated"))
            .collect()
    }
}

/// Why tuning could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TuningError {
    #[error(transparent)]
    Problem(#[from] FieldError),
    #[error(transparent)]
    Optimiser(#[from] GwoError),
}

/// A tuned gain set with its score and the optimiser's record.
#[derive(Debug, Clone, PartialEq)]
pub struct TuningResult {
    pub gains: GainSet,
    /// The alpha wolf's score, decomposed (its fitness is the optimiser's best fitness); for a
    /// robust problem its criterion and effort are the means over the draws.
    pub evaluation: Evaluation,
    /// For a robust problem, the alpha wolf's score on each draw (in draw order), of which
    /// the fitness is the risk; empty on the exact model.
    pub draws: Vec<Evaluation>,
    /// Best fitness after each iteration.
    pub convergence: Vec<f64>,
    pub evaluations: usize,
    /// Evaluations stopped at the cutoff because they could no longer reach the leaders.
    pub stopped_early: usize,
    /// Evaluations of a gain set evaluated exactly before, answered without a run.
    pub repeated: usize,
}

/// Runs GWO on `problem`; `progress(iteration, best_fitness)` after each iteration. The result
/// depends on the seed only, not on `config.threads`.
pub fn tune(
    problem: &TuningProblem,
    config: GwoConfig,
    progress: impl FnMut(usize, f64),
) -> Result<TuningResult, TuningError> {
    problem.validate()?;
    let optimiser = GreyWolfOptimiser::new(config, problem.bounds()?)?;
    let objective = TuningObjective::new(problem);
    let result = optimiser.optimise_with_progress(&objective, progress)?;
    let gains = TuningObjective::gains(&result.best_position);
    let (evaluation, draws) = problem.evaluate_with_draws(gains);
    Ok(TuningResult {
        gains,
        evaluation,
        draws,
        convergence: result.convergence,
        evaluations: result.evaluations,
        stopped_early: objective.stopped_early.into_inner(),
        repeated: objective.repeated.into_inner(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gwo::FullEvaluation;

    fn slalom(criterion: Criterion) -> TuningProblem {
        let mut scenario = Scenario::resolve("slalom").unwrap();
        scenario.duration_s = 2.0;
        TuningProblem::new(scenario, LawKind::Sc, criterion)
    }

    fn config(wolves: usize, iterations: usize, threads: usize) -> GwoConfig {
        GwoConfig {
            wolves,
            iterations,
            seed: 7,
            threads,
        }
    }

    #[test]
    fn tuning_improves_on_the_best_initial_wolf_and_reports_its_own_fitness() {
        let problem = slalom(Criterion::Ise);
        // One iteration evaluates exactly the initial population.
        let initial = tune(&problem, config(8, 1, 1), |_, _| {}).unwrap();
        let tuned = tune(&problem, config(8, 6, 2), |_, _| {}).unwrap();
        assert_eq!(tuned.convergence[0], initial.evaluation.fitness);
        assert!(tuned.evaluation.fitness <= initial.evaluation.fitness);
        assert_eq!(tuned.evaluation.fitness, *tuned.convergence.last().unwrap());
        assert_eq!(tuned.evaluation.status, Status::Completed);
        assert_eq!(tuned.evaluations, 48);
        // ISE = Σ e0² T/2 roughly: small T wins.
        assert!(
            tuned.gains.t1 < 0.05 && tuned.gains.t2 < 0.05,
            "{}",
            tuned.gains
        );
    }

    #[test]
    fn stopping_early_gives_the_same_gains_as_full_evaluations() {
        let problem = slalom(Criterion::Itae);
        let pruned = tune(&problem, config(10, 5, 2), |_, _| {}).unwrap();
        let bounds = problem.bounds().unwrap();
        let full_objective = |x: &[f64]| {
            problem
                .evaluate(GainSet::new(x[0], x[1], x[2], x[3]))
                .fitness
        };
        let full = GreyWolfOptimiser::new(config(10, 5, 2), bounds)
            .unwrap()
            .optimise(&FullEvaluation(&full_objective))
            .unwrap();
        assert_eq!(pruned.gains.to_array().to_vec(), full.best_position);
        assert_eq!(pruned.convergence, full.convergence);
        assert!(pruned.stopped_early > 0);
    }

    /// The problem as an objective that knows one wolf at a time: the optimiser's path before
    /// batches.
    struct OneByOne<'p>(&'p TuningProblem);

    impl Objective for OneByOne<'_> {
        fn evaluate(&self, x: &[f64]) -> f64 {
            self.evaluate_below(x, f64::INFINITY)
        }

        fn evaluate_below(&self, x: &[f64], cutoff: f64) -> f64 {
            let gains = GainSet::new(x[0], x[1], x[2], x[3]);
            self.0.evaluate_below(gains, cutoff).0.fitness
        }
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn batched_evaluations_equal_single_ones() {
        let mut problem = slalom(Criterion::Itae);
        problem.scenario.fault = toml::from_str::<contract::faults::FaultPlan>(
            "[[fault]]\nat_s = 0.0\nkind = \"delay-torque\"\ndelay_s = 0.003\nduration_s = 2.0\n",
        )
        .unwrap()
        .fault;
        // An unlimited actuator, so that the delayed T = 0.002 s run diverges (the shipped limit
        // keeps it chattering at ±2000 N·m to the end) and the batch mixes every ending.
        problem.scenario.plant.torque_limit = [0.0; 2];
        let mut gains: Vec<GainSet> = (0..11)
            .map(|i| {
                let x = i as f64;
                // T1 = 0.2 ms is refused by the law.
                let t = [0.002, 0.004, 0.02, 0.0002][i % 4];
                GainSet::new(5.0 + 40.0 * x, 450.0 - 30.0 * x, t, 0.003 + 0.01 * x)
            })
            .collect();
        gains[0] = GainSet::new(455.0, 497.0, 0.002, 0.002);
        for cutoff in [f64::INFINITY, 0.01, 1e-4] {
            let batch = problem.evaluate_batch_below(&gains, cutoff);
            for (g, got) in gains.iter().zip(&batch) {
                let single = problem.evaluate_below(*g, cutoff);
                assert_eq!(
                    format!("{got:?}"),
                    format!("{single:?}"),
                    "{g} below {cutoff}"
                );
            }
            let statuses: Vec<Status> = batch.iter().map(|(e, _)| e.status).collect();
            if cutoff == f64::INFINITY {
                assert_eq!(statuses[0], Status::Diverged);
            }
            assert_eq!(statuses[3], Status::Aborted, "refused");
        }
    }

    /// A repeat of an exactly evaluated gain set is answered without a run and with the same
    /// bits; a set whose run was stopped at the cutoff is run again.
    #[test]
    fn a_repeated_gain_set_is_answered_from_its_exact_value() {
        let problem = slalom(Criterion::Iae);
        let objective = TuningObjective::new(&problem);
        let good = GainSet::PAPER_DEFAULT.to_array();
        let poor = GainSet::new(50.0, 80.0, 0.05, 0.03).to_array();
        let exact = objective.evaluate_batch_below(&[&good, &poor], f64::INFINITY);
        assert_eq!(objective.repeated.load(Ordering::Relaxed), 0);
        // The poor set is stopped at a cutoff between the two, the good one repeats.
        let cutoff = 0.5 * (exact[0] + exact[1]);
        assert!(exact[0] < cutoff && cutoff < exact[1], "{exact:?}");
        let stopped = objective.evaluate_batch_below(&[&poor, &good, &good], cutoff);
        assert_eq!(
            objective.repeated.load(Ordering::Relaxed),
            3,
            "poor, good, good"
        );
        assert_eq!(stopped[1].to_bits(), exact[0].to_bits());
        assert_eq!(stopped[2].to_bits(), exact[0].to_bits());
        assert_eq!(stopped[0].to_bits(), exact[1].to_bits());
        // Stopped runs are not kept: a fresh objective stops the poor set and runs it again.
        let fresh = TuningObjective::new(&problem);
        let bound = fresh.evaluate_batch_below(&[&poor], cutoff)[0];
        assert!(
            bound >= cutoff && bound < exact[1],
            "{bound} ≥ {cutoff}, < {}",
            exact[1]
        );
        assert_eq!(fresh.stopped_early.load(Ordering::Relaxed), 1);
        fresh.evaluate_batch_below(&[&poor], cutoff);
        assert_eq!(fresh.stopped_early.load(Ordering::Relaxed), 2);
        assert_eq!(fresh.repeated.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn gwo_finds_the_same_bits_with_and_without_batches() {
        for criterion in [Criterion::Ise, Criterion::Itae] {
            let problem = slalom(criterion);
            let bounds = problem.bounds().unwrap();
            for threads in [1, 2, 3] {
                let batched = tune(&problem, config(10, 5, threads), |_, _| {}).unwrap();
                let single = GreyWolfOptimiser::new(config(10, 5, threads), bounds.clone())
                    .unwrap()
                    .optimise(&OneByOne(&problem))
                    .unwrap();
                assert_eq!(bits(&batched.gains.to_array()), bits(&single.best_position));
                assert_eq!(bits(&batched.convergence), bits(&single.convergence));
                assert_eq!(
                    batched.evaluation.fitness.to_bits(),
                    single.best_fitness.to_bits()
                );
            }
        }
    }

    fn robust(risk: Risk) -> TuningProblem {
        let mut p = slalom(Criterion::Iae);
        let spec = crate::uncertainty::UncertaintySpec::plant_percent(20.0);
        let mut draws: Vec<Scenario> = spec
            .draws(&p.scenario, 3, 0..6)
            .unwrap()
            .into_iter()
            .map(|d| d.scenario)
            .collect();
        // One draw with a torque delay under which small T fails.
        draws[2].add_faults(&[contract::faults::Fault::DelayTorque {
            at_s: 0.0,
            delay_s: 0.003,
            duration_s: 2.0,
        }]);
        p.robust = Some(RobustCriterion { draws, risk });
        p
    }

    #[test]
    fn robust_evaluations_alone_or_batched_agree_below_the_cutoff_and_bound_it_above() {
        let sets = [
            GainSet::PAPER_DEFAULT,
            GainSet::new(455.0, 497.0, 0.002, 0.002),
            GainSet::new(300.0, 300.0, 0.01, 0.01),
            GainSet::new(50.0, 80.0, 0.05, 0.03),
        ];
        for risk in [Risk::Mean, Risk::P90, Risk::Worst] {
            let p = robust(risk);
            let full: Vec<f64> = sets.iter().map(|g| p.evaluate(*g).fitness).collect();
            let batched = p.evaluate_batch_below(&sets, f64::INFINITY);
            for (f, (b, _)) in full.iter().zip(&batched) {
                assert_eq!(f.to_bits(), b.fitness.to_bits(), "{risk:?}");
            }
            let mut sorted = full.clone();
            sorted.sort_by(f64::total_cmp);
            let cutoff = sorted[1];
            let below = p.evaluate_batch_below(&sets, cutoff);
            assert!(
                below.iter().any(|(_, stopped)| *stopped),
                "{risk:?}: nothing stopped"
            );
            for (i, g) in sets.iter().enumerate() {
                let (seq, _) = p.evaluate_below(*g, cutoff);
                for value in [below[i].0.fitness, seq.fitness] {
                    if full[i] < cutoff {
                        assert_eq!(value.to_bits(), full[i].to_bits(), "{risk:?} {g}");
                    } else {
                        assert!(value >= cutoff, "{risk:?} {g}: {value} < {cutoff}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_robust_score_is_the_risk_of_its_draws_scores() {
        for risk in [Risk::Mean, Risk::P90, Risk::Worst] {
            let p = robust(risk);
            let gains = GainSet::new(300.0, 300.0, 0.01, 0.01);
            let (evaluation, draws) = p.evaluate_with_draws(gains);
            assert_eq!(evaluation, p.evaluate(gains), "{risk:?}");
            let fitness: Vec<f64> = draws.iter().map(|d| d.fitness).collect();
            assert_eq!(fitness.len(), 6);
            assert_eq!(risk.of(&fitness).to_bits(), evaluation.fitness.to_bits());
        }
        let (_, none) = slalom(Criterion::Iae).evaluate_with_draws(GainSet::PAPER_DEFAULT);
        assert!(none.is_empty());
    }

    #[test]
    fn robust_tuning_stops_early_and_finds_what_full_evaluation_finds() {
        let problem = robust(Risk::Mean);
        let pruned = tune(&problem, config(8, 6, 2), |_, _| {}).unwrap();
        let full_objective = |x: &[f64]| {
            problem
                .evaluate(GainSet::new(x[0], x[1], x[2], x[3]))
                .fitness
        };
        let full = GreyWolfOptimiser::new(config(8, 6, 2), problem.bounds().unwrap())
            .unwrap()
            .optimise(&FullEvaluation(&full_objective))
            .unwrap();
        assert_eq!(pruned.gains.to_array().to_vec(), full.best_position);
        assert_eq!(pruned.convergence, full.convergence);
        assert!(pruned.stopped_early > 0);
    }

    #[test]
    fn effort_weight_moves_the_optimum_off_the_lower_t_bound() {
        let mut problem = slalom(Criterion::Ise);
        let free = tune(&problem, config(10, 8, 2), |_, _| {}).unwrap();
        problem.effort_weight = 1e-3;
        let weighted = tune(&problem, config(10, 8, 2), |_, _| {}).unwrap();
        assert!(
            weighted.gains.t1 > 2.0 * free.gains.t1,
            "free {} vs weighted {}",
            free.gains,
            weighted.gains
        );
        assert!(weighted.evaluation.effort < free.evaluation.effort);
    }

    #[test]
    fn failed_runs_rank_by_how_far_they_got() {
        let mut scenario = Scenario::resolve("paper").unwrap();
        scenario.duration_s = 2.0;
        let problem = TuningProblem::new(scenario, LawKind::Sc, Criterion::Iae);
        // Every gain set reaches the singularity near 1.55 s; slow gains lag and get further.
        let fast = problem.evaluate(GainSet::PAPER_DEFAULT);
        let slow = problem.evaluate(GainSet::new(10.0, 10.0, 0.2, 0.2));
        for e in [fast, slow] {
            assert_eq!(e.status, Status::Singular);
            assert!(e.fitness.is_finite() && e.fitness > PENALTY, "{e:?}");
        }
        assert!(slow.reached > fast.reached, "{slow:?} vs {fast:?}");
        assert!(slow.fitness < fast.fitness, "{slow:?} vs {fast:?}");
        let completed = slalom(Criterion::Iae).evaluate(GainSet::PAPER_DEFAULT);
        assert!(completed.fitness < PENALTY);
    }

    #[test]
    fn bad_problems_name_the_field() {
        type Breakage = fn(&mut TuningProblem);
        let cases: [(Breakage, &str); 6] = [
            (|p| p.k_bounds = [5.0, 5.0], "k_bounds"),
            (|p| p.k_bounds = [f64::NAN, 5.0], "k_bounds"),
            (|p| p.t_bounds = [0.0, 0.1], "t_bounds"),
            (|p| p.t_bounds = [0.0002, 0.1], "t_bounds"),
            (|p| p.effort_weight = -1.0, "effort_weight"),
            (|p| p.law = LawKind::Smc, "law"),
        ];
        for (break_it, field) in cases {
            let mut p = slalom(Criterion::Ise);
            break_it(&mut p);
            assert_eq!(p.validate().unwrap_err().field, field);
        }
        let mut p = slalom(Criterion::Ise);
        p.law = LawKind::ScDiscrete;
        p.t_bounds = [0.0002, 0.1];
        assert!(p.validate().is_ok(), "sc-discrete is stable below h/2");
    }
}
