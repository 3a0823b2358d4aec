//! A whole `tuner gwo` run: 30 wolves × 25 iterations on the 10 s `slalom`, law `sc`, ISE, with
//! 1 and 2 threads, with the leaders' cutoff (what `tuner gwo` does) and with every evaluation
//! run in full. Wall-clock times, best of `GWO_BENCH_REPEATS` (default 3) runs; a run takes
//! seconds, so criterion's statistics would cost minutes for no extra insight.
//!
//! `cargo bench -p tuner-core --bench gwo_tuning [-- CRITERION]`, CRITERION one of ise, itse, iae,
//! itae (default ise).

use contract::{Criterion, GainSet, Scenario};
use controller::LawKind;
use std::time::Instant;
use tuner_core::gwo::{FullEvaluation, GreyWolfOptimiser, GwoConfig};
use tuner_core::tuning::{tune, TuningProblem};

fn config(threads: usize) -> GwoConfig {
    GwoConfig {
        wolves: 30,
        iterations: 25,
        seed: 1,
        threads,
    }
}

/// (best seconds, median seconds, best position) over `repeats` runs.
fn time(repeats: usize, mut run: impl FnMut() -> Vec<f64>) -> (f64, f64, Vec<f64>) {
    let mut times = Vec::with_capacity(repeats);
    let mut position = Vec::new();
    for _ in 0..repeats {
        let start = Instant::now();
        position = run();
        times.push(start.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[0], times[times.len() / 2], position)
}

fn main() {
    let criterion = std::env::args()
        .skip(1)
        .find_map(|a| Criterion::ALL.into_iter().find(|c| c.name() == a))
        .unwrap_or(Criterion::Ise);
    let repeats: usize = std::env::var("GWO_BENCH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let problem = TuningProblem::new(Scenario::resolve("slalom").unwrap(), LawKind::Sc, criterion);

    let (one_sim, _, _) = time(20, || {
        let e = problem.evaluate(GainSet::PAPER_DEFAULT);
        vec![e.fitness]
    });
    println!(
        "gwo_tuning/{}: one 10 s slalom simulation (sc, no trace): {:.2} ms",
        criterion.name(),
        one_sim * 1e3
    );

    let mut results = Vec::new();
    for threads in [1, 2] {
        let (best, median, pruned) = time(repeats, || {
            tune(&problem, config(threads), |_, _| {})
                .unwrap()
                .gains
                .to_array()
                .to_vec()
        });
        println!(
            "gwo_tuning/{}/cutoff/{threads}_thread{}: best {best:.3} s, median {median:.3} s",
            criterion.name(),
            if threads == 1 { "" } else { "s" }
        );
        results.push(("cutoff", threads, best, pruned));
        let objective = |x: &[f64]| {
            problem
                .evaluate(GainSet::new(x[0], x[1], x[2], x[3]))
                .fitness
        };
        let optimiser = GreyWolfOptimiser::new(config(threads), problem.bounds().unwrap()).unwrap();
        let (best, median, full) = time(repeats, || {
            optimiser
                .optimise(&FullEvaluation(&objective))
                .unwrap()
                .best_position
        });
        println!(
            "gwo_tuning/{}/full/{threads}_thread{}: best {best:.3} s, median {median:.3} s",
            criterion.name(),
            if threads == 1 { "" } else { "s" }
        );
        results.push(("full", threads, best, full));
    }
    for w in results.windows(2) {
        assert_eq!(w[0].3, w[1].3, "every variant must find the same gains");
    }
    for mode in ["cutoff", "full"] {
        let t = |threads| {
            results
                .iter()
                .find(|r| r.0 == mode && r.1 == threads)
                .map(|r| r.2)
                .unwrap()
        };
        println!(
            "gwo_tuning/{}/{mode}: 1 thread / 2 threads = {:.2}",
            criterion.name(),
            t(1) / t(2)
        );
    }
    let full1 = results
        .iter()
        .find(|r| r.0 == "full" && r.1 == 1)
        .unwrap()
        .2;
    println!(
        "gwo_tuning/{}: 750 full simulations at {:.2} ms would take {:.3} s on one thread (measured {full1:.3} s)",
        criterion.name(),
        one_sim * 1e3,
        750.0 * one_sim
    );
}
