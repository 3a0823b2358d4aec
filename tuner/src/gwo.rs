//! Grey wolf optimiser (Mirjalili, Mirjalili & Lewis, "Grey Wolf Optimizer", Adv. Eng. Softw. 69,
//! 2014), following the authors' reference MATLAB code `GWO.m` step for step.
//!
//! The population is evaluated in parallel, but every random number is drawn on the calling thread
//! in the order `GWO.m` draws them and the leaders are updated in wolf order after each
//! evaluation round, so a run depends on the seed only, never on the thread count.
//!
//! Only the leaders' fitness ever matters: a wolf whose fitness is not below the delta wolf's
//! cannot enter the archive (the three strict comparisons keep α ≤ β ≤ δ). Each evaluation is
//! therefore told the delta fitness from before its round as a cutoff, and an objective that can
//! bound its value from below may stop there ([`Objective::evaluate_below`]); the run is the same
//! to the bit as with full evaluations.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::num::NonZeroUsize;
use std::panic::AssertUnwindSafe;
use thiserror::Error;

/// A function to be minimised. `Sync` because the population is evaluated on several threads.
pub trait Objective: Sync {
    /// The fitness of position `x` (lower is better). NaN is treated as `+inf`.
    fn evaluate(&self, x: &[f64]) -> f64;

    /// The fitness of `x` if it is below `cutoff`; otherwise any value ≥ `cutoff` will do, so an
    /// objective that knows a lower bound of its value may stop as soon as the bound reaches the
    /// cutoff. The default evaluates in full.
    fn evaluate_below(&self, x: &[f64], cutoff: f64) -> f64 {
        let _ = cutoff;
        self.evaluate(x)
    }

    /// [`Objective::evaluate_below`] of each position, in order: the optimiser hands an
    /// objective a share of the round at once, so that one that evaluates many positions
    /// together (a batched simulation) can. The values must be those of `evaluate_below`, one
    /// by one, for the run not to depend on how the round is shared. The default maps
    /// `evaluate_below`.
    fn evaluate_batch_below(&self, xs: &[&[f64]], cutoff: f64) -> Vec<f64> {
        xs.iter().map(|x| self.evaluate_below(x, cutoff)).collect()
    }
}

/// An objective with its cutoffs ignored: every evaluation runs in full. For measuring what
/// [`Objective::evaluate_below`] saves; the optimiser's result is the same either way.
#[derive(Debug, Clone, Copy)]
pub struct FullEvaluation<'o, O: ?Sized>(pub &'o O);

impl<O: Objective + ?Sized> Objective for FullEvaluation<'_, O> {
    fn evaluate(&self, x: &[f64]) -> f64 {
        self.0.evaluate(x)
    }

    /// Without a cutoff, but batched as the objective batches.
    fn evaluate_batch_below(&self, xs: &[&[f64]], _cutoff: f64) -> Vec<f64> {
        self.0.evaluate_batch_below(xs, f64::INFINITY)
    }
}

impl<F> Objective for F
where
    F: Fn(&[f64]) -> f64 + Sync,
{
    fn evaluate(&self, x: &[f64]) -> f64 {
        self(x)
    }
}

/// Why an optimisation could not be set up or produced no result.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GwoError {
    #[error("bounds: lower has {lower} entries but upper has {upper}")]
    BoundsLengthMismatch { lower: usize, upper: usize },
    #[error("bounds: at least one dimension is needed")]
    NoDimensions,
    #[error("bounds[{index}]: lower ({lower}) and upper ({upper}) must be finite")]
    NonFiniteBound {
        index: usize,
        lower: f64,
        upper: f64,
    },
    #[error("bounds[{index}]: lower ({lower}) must be < upper ({upper})")]
    EmptyInterval {
        index: usize,
        lower: f64,
        upper: f64,
    },
    #[error("config.wolves: must be >= 1")]
    NoWolves,
    #[error("config.iterations: must be >= 1")]
    NoIterations,
    #[error("all {evaluations} evaluations returned NaN or +inf, so no alpha wolf was found")]
    NoFiniteFitness { evaluations: usize },
}

/// Box constraints, one `[lower, upper]` interval per dimension.
///
/// The fields are public for convenience; [`Bounds::new`] and [`GreyWolfOptimiser::new`] both
/// validate them (equal lengths, at least one dimension, finite, `lower < upper`).
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Bounds {
    /// Validated bounds from per-dimension vectors.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, GwoError> {
        let bounds = Self { lower, upper };
        bounds.validate()?;
        Ok(bounds)
    }

    /// The same interval `[lower, upper]` in each of `dimension` dimensions.
    pub fn uniform(dimension: usize, lower: f64, upper: f64) -> Result<Self, GwoError> {
        Self::new(vec![lower; dimension], vec![upper; dimension])
    }

    /// Checks the invariants that [`Bounds::new`] guarantees.
    pub fn validate(&self) -> Result<(), GwoError> {
        if self.lower.len() != self.upper.len() {
            return Err(GwoError::BoundsLengthMismatch {
                lower: self.lower.len(),
                upper: self.upper.len(),
            });
        }
        if self.lower.is_empty() {
            return Err(GwoError::NoDimensions);
        }
        for (index, (&lower, &upper)) in self.lower.iter().zip(&self.upper).enumerate() {
            if !lower.is_finite() || !upper.is_finite() {
                return Err(GwoError::NonFiniteBound {
                    index,
                    lower,
                    upper,
                });
            }
            if lower >= upper {
                return Err(GwoError::EmptyInterval {
                    index,
                    lower,
                    upper,
                });
            }
        }
        Ok(())
    }

    pub fn dimension(&self) -> usize {
        self.lower.len()
    }

    /// Whether every coordinate of `x` lies in its closed interval.
    pub fn contains(&self, x: &[f64]) -> bool {
        x.len() == self.dimension()
            && x.iter()
                .zip(self.lower.iter().zip(&self.upper))
                .all(|(&v, (&lo, &hi))| lo <= v && v <= hi)
    }

    /// Moves every coordinate of `x` that lies outside its interval onto the violated bound,
    /// as `GWO.m` does with its `Flag4ub`/`Flag4lb` masks.
    pub fn clamp(&self, x: &mut [f64]) {
        for (v, (&lo, &hi)) in x.iter_mut().zip(self.lower.iter().zip(&self.upper)) {
            if *v > hi {
                *v = hi;
            } else if *v < lo {
                *v = lo;
            }
        }
    }
}

/// Size, length and seeding of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GwoConfig {
    /// Population size N.
    pub wolves: usize,
    /// Number of iterations L; a run makes N·L evaluations.
    pub iterations: usize,
    /// Seed of the `ChaCha8Rng` that draws every random number of the run.
    pub seed: u64,
    /// Threads evaluating the population; 0 means `std::thread::available_parallelism()`.
    /// Does not change the result.
    pub threads: usize,
}

impl Default for GwoConfig {
    /// The tuning defaults of docs/DESIGN.md §5: 30 wolves, 25 iterations.
    fn default() -> Self {
        Self {
            wolves: 30,
            iterations: 25,
            seed: 0,
            threads: 0,
        }
    }
}

/// Outcome of [`GreyWolfOptimiser::optimise`].
#[derive(Debug, Clone, PartialEq)]
pub struct GwoResult {
    /// Position of the alpha wolf at the end of the run (inside the bounds).
    pub best_position: Vec<f64>,
    /// Fitness of the alpha wolf.
    pub best_fitness: f64,
    /// Alpha fitness after each iteration (length L), as `Convergence_curve` in `GWO.m`.
    pub convergence: Vec<f64>,
    /// Objective evaluations made (N·L).
    pub evaluations: usize,
}

/// A leader wolf (alpha, beta or delta) of the archive, which persists across iterations.
#[derive(Debug, Clone)]
struct Leader {
    position: Vec<f64>,
    fitness: f64,
}

impl Leader {
    /// `GWO.m` starts each leader at the origin with score `inf`.
    fn unset(dimension: usize) -> Self {
        Self {
            position: vec![0.0; dimension],
            fitness: f64::INFINITY,
        }
    }
}

/// The grey wolf optimiser of the GWO paper (eq. 3.1–3.7; eq. 35–41 of the robot paper).
#[derive(Debug, Clone)]
pub struct GreyWolfOptimiser {
    config: GwoConfig,
    bounds: Bounds,
}

impl GreyWolfOptimiser {
    pub fn new(config: GwoConfig, bounds: Bounds) -> Result<Self, GwoError> {
        bounds.validate()?;
        if config.wolves == 0 {
            return Err(GwoError::NoWolves);
        }
        if config.iterations == 0 {
            return Err(GwoError::NoIterations);
        }
        Ok(Self { config, bounds })
    }

    pub fn config(&self) -> &GwoConfig {
        &self.config
    }

    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// Minimises `objective` over the bounds.
    pub fn optimise<O: Objective + ?Sized>(&self, objective: &O) -> Result<GwoResult, GwoError> {
        self.optimise_with_progress(objective, |_, _| {})
    }

    /// As [`optimise`](Self::optimise), calling `progress(completed_iterations, alpha_fitness)`
    /// on the calling thread after each iteration, with `completed_iterations` in `1..=L`.
    pub fn optimise_with_progress<O, P>(
        &self,
        objective: &O,
        progress: P,
    ) -> Result<GwoResult, GwoError>
    where
        O: Objective + ?Sized,
        P: FnMut(usize, f64),
    {
        let threads = self.effective_threads();
        let dim = self.bounds.dimension();
        if threads == 1 {
            return self.hunt(
                |positions, fitness, cutoff| {
                    evaluate_block(objective, dim, positions, fitness, cutoff)
                },
                progress,
            );
        }
        let scoped = crossbeam::scope(|scope| {
            let share = self.config.wolves.div_ceil(threads);
            let pool = EvaluationPool::start(scope, objective, dim, threads, share);
            self.hunt(
                |positions, fitness, cutoff| pool.evaluate(positions, fitness, cutoff),
                progress,
            )
        });
        // Workers catch the objective's panics and hand them to the calling thread, which
        // re-raises them, so no worker ends in a panic and this arm is not expected to run.
        scoped.unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    }

    /// The main loop of GWO.m, with the population evaluated by `evaluate(positions, fitness,
    /// cutoff)`.
    fn hunt<E, P>(&self, mut evaluate: E, mut progress: P) -> Result<GwoResult, GwoError>
    where
        E: FnMut(&[f64], &mut [f64], f64),
        P: FnMut(usize, f64),
    {
        let n = self.config.wolves;
        let iterations = self.config.iterations;
        let dim = self.bounds.dimension();
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);

        // Wolf-major, so each wolf's position is one contiguous slice and a share of wolves is
        // one contiguous block for a worker thread.
        let mut positions = vec![0.0; n * dim];
        for wolf in positions.chunks_exact_mut(dim) {
            for (x, (&lo, &hi)) in wolf
                .iter_mut()
                .zip(self.bounds.lower.iter().zip(&self.bounds.upper))
            {
                *x = rng.gen::<f64>() * (hi - lo) + lo;
            }
        }

        let mut fitness = vec![f64::INFINITY; n];
        let mut alpha = Leader::unset(dim);
        let mut beta = Leader::unset(dim);
        let mut delta = Leader::unset(dim);
        let mut convergence = Vec::with_capacity(iterations);
        let mut evaluations = 0;

        for l in 0..iterations {
            for wolf in positions.chunks_exact_mut(dim) {
                self.bounds.clamp(wolf);
            }
            // δ only falls during the round's updates, so its value from before the round is a
            // safe cutoff for every wolf of the round.
            evaluate(&positions, &mut fitness, delta.fitness);
            evaluations += n;

            // Strict comparisons in wolf order, exactly the three `if`s of GWO.m: a new alpha
            // does not demote the old one, and a tie with a leader changes nothing.
            for (wolf, &f) in positions.chunks_exact(dim).zip(&fitness) {
                if f < alpha.fitness {
                    alpha.fitness = f;
                    alpha.position.copy_from_slice(wolf);
                }
                if f > alpha.fitness && f < beta.fitness {
                    beta.fitness = f;
                    beta.position.copy_from_slice(wolf);
                }
                if f > alpha.fitness && f > beta.fitness && f < delta.fitness {
                    delta.fitness = f;
                    delta.position.copy_from_slice(wolf);
                }
            }

            // The a of eq. 3.3, decreasing linearly from 2 towards 0, computed as GWO.m does.
            let a = 2.0 - l as f64 * (2.0 / iterations as f64);
            for wolf in positions.chunks_exact_mut(dim) {
                for (j, x) in wolf.iter_mut().enumerate() {
                    let x1 = encircle(&mut rng, a, alpha.position[j], *x);
                    let x2 = encircle(&mut rng, a, beta.position[j], *x);
                    let x3 = encircle(&mut rng, a, delta.position[j], *x);
                    // eq. 3.7 (robot paper eq. 41)
                    *x = (x1 + x2 + x3) / 3.0;
                }
            }

            convergence.push(alpha.fitness);
            progress(l + 1, alpha.fitness);
        }

        if alpha.fitness == f64::INFINITY {
            return Err(GwoError::NoFiniteFitness { evaluations });
        }
        Ok(GwoResult {
            best_position: alpha.position,
            best_fitness: alpha.fitness,
            convergence,
            evaluations,
        })
    }

    fn effective_threads(&self) -> usize {
        let requested = if self.config.threads == 0 {
            std::thread::available_parallelism().map_or(1, NonZeroUsize::get)
        } else {
            self.config.threads
        };
        requested.clamp(1, self.config.wolves)
    }
}

/// One leader's pull on one coordinate (eq. 3.3–3.6; robot paper eq. 37–40): A = 2a·r1 − a,
/// C = 2·r2, D = |C·X_leader − X|, X' = X_leader − A·D. r1 is drawn before r2, as in GWO.m.
fn encircle(rng: &mut ChaCha8Rng, a: f64, leader: f64, x: f64) -> f64 {
    let r1: f64 = rng.gen();
    let r2: f64 = rng.gen();
    let big_a = 2.0 * a * r1 - a;
    let c = 2.0 * r2;
    let d = (c * leader - x).abs();
    leader - big_a * d
}

/// Fitness of each wolf in a block of positions; NaN becomes `+inf` so that it can never win a
/// strict comparison.
fn evaluate_block<O: Objective + ?Sized>(
    objective: &O,
    dim: usize,
    positions: &[f64],
    fitness: &mut [f64],
    cutoff: f64,
) {
    let xs: Vec<&[f64]> = positions.chunks_exact(dim).collect();
    let values = objective.evaluate_batch_below(&xs, cutoff);
    assert_eq!(values.len(), xs.len(), "one fitness per position");
    for (f, value) in fitness.iter_mut().zip(values) {
        *f = if value.is_nan() { f64::INFINITY } else { value };
    }
}

/// A share of the population sent to a worker: the positions of wolves `first_wolf..`.
struct EvaluationJob {
    first_wolf: usize,
    positions: Vec<f64>,
    cutoff: f64,
}

/// What a worker sends back for a job: its fitness values, or the objective's panic.
type EvaluationOutcome = (usize, std::thread::Result<Vec<f64>>);

/// Worker threads that live for the whole run, so an iteration costs two channel messages per
/// worker rather than a thread spawn.
struct EvaluationPool<'o, O: ?Sized> {
    objective: &'o O,
    dim: usize,
    /// Wolves per job.
    share: usize,
    jobs: crossbeam::channel::Sender<EvaluationJob>,
    /// The calling thread takes jobs from the same queue as the workers.
    job_queue: crossbeam::channel::Receiver<EvaluationJob>,
    outcomes: crossbeam::channel::Receiver<EvaluationOutcome>,
}

impl<'o, O: Objective + ?Sized> EvaluationPool<'o, O> {
    /// Spawns `threads − 1` workers in `scope`; the calling thread is the last worker. They stop
    /// when the pool is dropped (its job channel closes).
    fn start<'scope>(
        scope: &crossbeam::thread::Scope<'scope>,
        objective: &'o O,
        dim: usize,
        threads: usize,
        share: usize,
    ) -> Self
    where
        'o: 'scope,
    {
        let (jobs, job_queue) = crossbeam::channel::unbounded::<EvaluationJob>();
        let (outcome_sender, outcomes) = crossbeam::channel::unbounded();
        for _ in 1..threads {
            let job_queue = job_queue.clone();
            let outcome_sender = outcome_sender.clone();
            scope.spawn(move |_| {
                for job in job_queue.iter() {
                    let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
                        let mut fitness = vec![0.0; job.positions.len() / dim];
                        evaluate_block(objective, dim, &job.positions, &mut fitness, job.cutoff);
                        fitness
                    }));
                    if outcome_sender.send((job.first_wolf, outcome)).is_err() {
                        break;
                    }
                }
            });
        }
        Self {
            objective,
            dim,
            share: share.max(1),
            jobs,
            job_queue,
            outcomes,
        }
    }

    /// Queues the round in jobs of `share` wolves, one per thread, and works the queue on the
    /// calling thread too. Each job is one [`Objective::evaluate_batch_below`]: a batched
    /// objective refills the lanes of runs stopped at the cutoff from its job's other wolves,
    /// so a job as large as the thread's share keeps them full. Each value lands at its wolf's
    /// index, so the result does not depend on which thread evaluated which wolf.
    fn evaluate(&self, positions: &[f64], fitness: &mut [f64], cutoff: f64) {
        let share = self.share * self.dim;
        for (job, x) in positions.chunks(share).enumerate() {
            let job = EvaluationJob {
                first_wolf: job * self.share,
                positions: x.to_vec(),
                cutoff,
            };
            // The pool holds a receiver for as long as it exists.
            self.jobs.send(job).expect("evaluation queue closed");
        }
        // Jobs whose outcome the workers still owe.
        let mut outstanding = positions.len().div_ceil(share);
        while let Ok(job) = self.job_queue.try_recv() {
            let wolves = job.first_wolf..job.first_wolf + job.positions.len() / self.dim;
            evaluate_block(
                self.objective,
                self.dim,
                &job.positions,
                &mut fitness[wolves],
                job.cutoff,
            );
            outstanding -= 1;
        }
        for _ in 0..outstanding {
            let (first_wolf, outcome) = self.outcomes.recv().expect("evaluation workers stopped");
            match outcome {
                Ok(values) => {
                    fitness[first_wolf..first_wolf + values.len()].copy_from_slice(&values)
                }
                // A panicking objective is a bug in the objective: surface it as it was.
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        x.windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (w[0] - 1.0).powi(2))
            .sum()
    }

    fn run(
        bounds: &Bounds,
        wolves: usize,
        iterations: usize,
        seed: u64,
        threads: usize,
        f: &dyn Objective,
    ) -> GwoResult {
        let config = GwoConfig {
            wolves,
            iterations,
            seed,
            threads,
        };
        GreyWolfOptimiser::new(config, bounds.clone())
            .unwrap()
            .optimise(f)
            .unwrap()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn sphere_30d_reaches_gwo_paper_precision_for_five_seeds() {
        let bounds = Bounds::uniform(30, -100.0, 100.0).unwrap();
        for seed in 1..=5 {
            let result = run(&bounds, 30, 500, seed, 1, &sphere);
            assert!(
                result.best_fitness < 1e-20,
                "seed {seed}: F1 = {:e}",
                result.best_fitness
            );
        }
    }

    #[test]
    fn rosenbrock_30d_mean_over_five_seeds_is_below_29() {
        let bounds = Bounds::uniform(30, -30.0, 30.0).unwrap();
        let mean = (1..=5)
            .map(|seed| run(&bounds, 30, 500, seed, 0, &rosenbrock).best_fitness)
            .sum::<f64>()
            / 5.0;
        assert!(mean < 29.0, "F5 mean = {mean}");
    }

    #[test]
    fn result_is_bit_identical_for_any_thread_count() {
        let bounds = Bounds::uniform(10, -30.0, 30.0).unwrap();
        let reference = run(&bounds, 13, 40, 42, 1, &rosenbrock);
        for threads in [2, 3, 5, 13, 64] {
            let other = run(&bounds, 13, 40, 42, threads, &rosenbrock);
            assert_eq!(bits(&reference.best_position), bits(&other.best_position));
            assert_eq!(
                reference.best_fitness.to_bits(),
                other.best_fitness.to_bits()
            );
            assert_eq!(bits(&reference.convergence), bits(&other.convergence));
            assert_eq!(reference.evaluations, other.evaluations);
        }
        let again = run(&bounds, 13, 40, 42, 2, &rosenbrock);
        assert_eq!(bits(&reference.best_position), bits(&again.best_position));
        let other_seed = run(&bounds, 13, 40, 43, 2, &rosenbrock);
        assert_ne!(
            bits(&reference.best_position),
            bits(&other_seed.best_position)
        );
    }

    /// Rosenbrock summed term by term, stopping once the partial sum reaches the cutoff; counts
    /// the terms it computed.
    struct TruncatedRosenbrock {
        terms: AtomicUsize,
    }

    impl Objective for TruncatedRosenbrock {
        fn evaluate(&self, x: &[f64]) -> f64 {
            self.evaluate_below(x, f64::INFINITY)
        }

        fn evaluate_below(&self, x: &[f64], cutoff: f64) -> f64 {
            let mut sum = 0.0;
            for w in x.windows(2) {
                self.terms.fetch_add(1, Ordering::Relaxed);
                sum += 100.0 * (w[1] - w[0] * w[0]).powi(2) + (w[0] - 1.0).powi(2);
                if sum >= cutoff {
                    break;
                }
            }
            sum
        }
    }

    #[test]
    fn stopping_at_the_cutoff_changes_nothing_but_the_work_done() {
        let bounds = Bounds::uniform(10, -30.0, 30.0).unwrap();
        for threads in [1, 2] {
            let full = TruncatedRosenbrock {
                terms: AtomicUsize::new(0),
            };
            let reference = run(&bounds, 13, 40, 42, threads, &FullEvaluation(&full));
            let truncated = TruncatedRosenbrock {
                terms: AtomicUsize::new(0),
            };
            let result = run(&bounds, 13, 40, 42, threads, &truncated);
            assert_eq!(bits(&result.best_position), bits(&reference.best_position));
            assert_eq!(bits(&result.convergence), bits(&reference.convergence));
            assert_eq!(result.evaluations, reference.evaluations);
            let (saved, all) = (
                truncated.terms.load(Ordering::Relaxed),
                full.terms.load(Ordering::Relaxed),
            );
            assert_eq!(all, 13 * 40 * 9);
            assert!(saved < all, "{saved} of {all} terms");
        }
    }

    #[test]
    fn makes_exactly_wolves_times_iterations_evaluations() {
        let calls = AtomicUsize::new(0);
        let counted = |x: &[f64]| {
            calls.fetch_add(1, Ordering::Relaxed);
            sphere(x)
        };
        let bounds = Bounds::uniform(4, -1.0, 1.0).unwrap();
        let result = run(&bounds, 7, 11, 3, 2, &counted);
        assert_eq!(result.evaluations, 77);
        assert_eq!(calls.load(Ordering::Relaxed), 77);
        assert_eq!(result.convergence.len(), 11);
    }

    #[test]
    fn every_evaluated_point_and_the_result_respect_the_bounds() {
        // The unconstrained optimum (the origin) lies outside, so wolves keep pushing past the
        // lower bounds and the clamp is exercised; the constrained optimum is x = lower.
        let lower = vec![1.0, 2.0, -5.0, 0.5];
        let upper = vec![3.0, 4.0, -1.0, 10.0];
        let bounds = Bounds::new(lower.clone(), upper).unwrap();
        let inside = AtomicBool::new(true);
        let checked = |x: &[f64]| {
            if !bounds.contains(x) {
                inside.store(false, Ordering::Relaxed);
            }
            sphere(x)
        };
        let result = run(&bounds, 20, 100, 9, 2, &checked);
        assert!(inside.load(Ordering::Relaxed));
        assert!(bounds.contains(&result.best_position));
        let optimum = sphere(&[1.0, 2.0, -1.0, 0.5]);
        assert!((result.best_fitness - optimum).abs() < 1e-9);
    }

    #[test]
    fn nan_fitness_never_leads() {
        // NaN on half of the box, where the unconstrained minimum lies.
        let nan_left = |x: &[f64]| {
            if x[0] < 0.0 {
                f64::NAN
            } else {
                sphere(x)
            }
        };
        let bounds = Bounds::uniform(3, -10.0, 10.0).unwrap();
        let result = run(&bounds, 15, 60, 5, 2, &nan_left);
        assert!(result.best_fitness.is_finite());
        assert!(result.best_position[0] >= 0.0);
        assert!(result.convergence.iter().all(|f| !f.is_nan()));

        let always_nan = |_: &[f64]| f64::NAN;
        let err = GreyWolfOptimiser::new(
            GwoConfig {
                wolves: 4,
                iterations: 3,
                seed: 0,
                threads: 1,
            },
            bounds,
        )
        .unwrap()
        .optimise(&always_nan)
        .unwrap_err();
        assert_eq!(err, GwoError::NoFiniteFitness { evaluations: 12 });
    }

    #[test]
    fn convergence_curve_never_rises_and_progress_reports_it() {
        let bounds = Bounds::uniform(5, -30.0, 30.0).unwrap();
        let optimiser = GreyWolfOptimiser::new(
            GwoConfig {
                wolves: 10,
                iterations: 30,
                seed: 1,
                threads: 2,
            },
            bounds,
        )
        .unwrap();
        let mut reported = Vec::new();
        let result = optimiser
            .optimise_with_progress(&rosenbrock, |i, f| reported.push((i, f)))
            .unwrap();
        assert!(result.convergence.windows(2).all(|w| w[1] <= w[0]));
        let expected: Vec<_> = result
            .convergence
            .iter()
            .enumerate()
            .map(|(i, &f)| (i + 1, f))
            .collect();
        assert_eq!(reported, expected);
        assert_eq!(*result.convergence.last().unwrap(), result.best_fitness);
    }

    #[test]
    fn a_tie_with_the_alpha_changes_nothing() {
        // Constant fitness: the first wolf of the first round becomes alpha; every later wolf
        // ties with it, which GWO.m's strict comparisons ignore.
        let bounds = Bounds::uniform(3, -2.0, 2.0).unwrap();
        let result = run(&bounds, 6, 5, 77, 2, &|_: &[f64]| 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let first_wolf: Vec<f64> = (0..3).map(|_| rng.gen::<f64>() * 4.0 - 2.0).collect();
        assert_eq!(bits(&result.best_position), bits(&first_wolf));
        assert_eq!(result.best_fitness, 1.0);
    }

    /// A line-by-line transcription of GWO.m (scalar loops, no parallelism), drawing from the
    /// same generator in the same order; the optimiser must agree with it bit for bit.
    fn gwo_m(n: usize, max_iter: usize, lb: &[f64], ub: &[f64], seed: u64) -> (f64, Vec<f64>) {
        let dim = lb.len();
        let f = rosenbrock;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut alpha_pos, mut beta_pos, mut delta_pos) =
            (vec![0.0; dim], vec![0.0; dim], vec![0.0; dim]);
        let (mut alpha_score, mut beta_score, mut delta_score) =
            (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut pos: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                (0..dim)
                    .map(|j| rng.gen::<f64>() * (ub[j] - lb[j]) + lb[j])
                    .collect()
            })
            .collect();
        for l in 0..max_iter {
            for p in pos.iter_mut() {
                for j in 0..dim {
                    if p[j] > ub[j] {
                        p[j] = ub[j];
                    } else if p[j] < lb[j] {
                        p[j] = lb[j];
                    }
                }
                let fitness = f(p);
                if fitness < alpha_score {
                    alpha_score = fitness;
                    alpha_pos = p.clone();
                }
                if fitness > alpha_score && fitness < beta_score {
                    beta_score = fitness;
                    beta_pos = p.clone();
                }
                if fitness > alpha_score && fitness > beta_score && fitness < delta_score {
                    delta_score = fitness;
                    delta_pos = p.clone();
                }
            }
            let a = 2.0 - l as f64 * (2.0 / max_iter as f64);
            for p in pos.iter_mut() {
                for j in 0..dim {
                    let mut pull = |leader: f64| {
                        let (r1, r2): (f64, f64) = (rng.gen(), rng.gen());
                        let a_coef = 2.0 * a * r1 - a;
                        let c_coef = 2.0 * r2;
                        leader - a_coef * (c_coef * leader - p[j]).abs()
                    };
                    let x1 = pull(alpha_pos[j]);
                    let x2 = pull(beta_pos[j]);
                    let x3 = pull(delta_pos[j]);
                    p[j] = (x1 + x2 + x3) / 3.0;
                }
            }
        }
        (alpha_score, alpha_pos)
    }

    #[test]
    fn agrees_bit_for_bit_with_a_transcription_of_gwo_m() {
        let lb = [-5.0, -1.0, 0.0, -30.0];
        let ub = [5.0, 3.0, 2.0, 30.0];
        let bounds = Bounds::new(lb.to_vec(), ub.to_vec()).unwrap();
        for (n, iters, seed) in [(1, 4, 0), (2, 6, 1), (5, 20, 2), (12, 30, 3)] {
            let (score, pos) = gwo_m(n, iters, &lb, &ub, seed);
            let result = run(&bounds, n, iters, seed, 3, &rosenbrock);
            assert_eq!(result.best_fitness.to_bits(), score.to_bits());
            assert_eq!(bits(&result.best_position), bits(&pos));
        }
    }

    #[test]
    #[should_panic(expected = "objective bug")]
    fn a_panicking_objective_panics_the_caller_instead_of_hanging() {
        let bounds = Bounds::uniform(2, -1.0, 1.0).unwrap();
        // Wolf 5 is in the second share, so the panic happens on a worker thread.
        let calls = AtomicUsize::new(0);
        let faulty = |x: &[f64]| {
            if calls.fetch_add(1, Ordering::Relaxed) == 5 {
                panic!("objective bug");
            }
            sphere(x)
        };
        run(&bounds, 6, 3, 0, 2, &faulty);
    }

    #[test]
    fn invalid_bounds_and_config_are_refused() {
        assert_eq!(
            Bounds::new(vec![0.0], vec![1.0, 2.0]),
            Err(GwoError::BoundsLengthMismatch { lower: 1, upper: 2 })
        );
        assert_eq!(Bounds::new(vec![], vec![]), Err(GwoError::NoDimensions));
        assert!(matches!(
            Bounds::new(vec![0.0, f64::NAN], vec![1.0, 1.0]),
            Err(GwoError::NonFiniteBound { index: 1, .. })
        ));
        assert!(matches!(
            Bounds::uniform(2, 0.0, f64::INFINITY),
            Err(GwoError::NonFiniteBound { index: 0, .. })
        ));
        let err = Bounds::new(vec![0.0, 2.0], vec![1.0, 2.0]).unwrap_err();
        assert!(matches!(err, GwoError::EmptyInterval { index: 1, .. }));
        assert_eq!(err.to_string(), "bounds[1]: lower (2) must be < upper (2)");

        let unvalidated = Bounds {
            lower: vec![1.0],
            upper: vec![0.0],
        };
        assert!(GreyWolfOptimiser::new(GwoConfig::default(), unvalidated).is_err());
        let bounds = Bounds::uniform(1, 0.0, 1.0).unwrap();
        let no_wolves = GwoConfig {
            wolves: 0,
            ..GwoConfig::default()
        };
        assert_eq!(
            GreyWolfOptimiser::new(no_wolves, bounds.clone()).unwrap_err(),
            GwoError::NoWolves
        );
        let no_iterations = GwoConfig {
            iterations: 0,
            ..GwoConfig::default()
        };
        assert_eq!(
            GreyWolfOptimiser::new(no_iterations, bounds).unwrap_err(),
            GwoError::NoIterations
        );
    }
}
