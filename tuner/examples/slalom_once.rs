//! The 10 s closed-loop `slalom` run of `benches/closed_loop.rs`, once, for counting instructions
//! under `valgrind --tool=callgrind` (BENCHMARKS.md) where criterion's repetitions would only
//! get in the way; or N times, for timing by the CPU time the process got (`getrusage` of the
//! child), which a busy machine's waiting does not inflate as it does wall-clock figures.
//!
//! `slalom_once [LAW] [--fuzzy] [--trace] [--repeat N] [--batch N [--disturbed]]`: LAW as the CLI spells it (default
//! `sc`); `--fuzzy` lets the IT2 scheduler choose the gains every period. Prints the metrics (of
//! the last run), or with `--trace` every trace row, in `{:?}` form, which round-trips every
//! f64: two builds that print the same text computed the same bits. `--batch N` runs N
//! different setups (those of `benches/closed_loop.rs`'s `slalom_10s_sc_batch`) in one
//! `simulate_batch` instead, and prints each run's metrics; `--disturbed` adds the paper's
//! disturbance to them.

use anyhow::Context;
use contract::{GainSet, Scenario};
use controller::fuzzy::{FuzzyConfig, It2FuzzyScheduler};
use controller::LawKind;
use tuner_core::{simulate, simulate_batch, GainSchedule, SimulationSetup};

#[path = "../benches/common/setups.rs"]
mod setups;
use setups::batch_setups;

fn main() -> anyhow::Result<()> {
    let mut law = LawKind::Sc;
    let (mut fuzzy, mut trace, mut repeat, mut batch) = (false, false, 1, 0);
    let mut disturbed = false;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--fuzzy" => fuzzy = true,
            "--disturbed" => disturbed = true,
            "--trace" => trace = true,
            "--repeat" => repeat = args.next().context("--repeat needs N")?.parse::<u32>()?,
            "--batch" => batch = args.next().context("--batch needs N")?.parse::<usize>()?,
            _ => law = arg.parse().map_err(anyhow::Error::msg)?,
        }
    }
    let mut setup = SimulationSetup::fixed(
        Scenario::resolve("slalom")?,
        law,
        GainSet::PAPER_DEFAULT,
        trace,
    );
    if fuzzy {
        setup.schedule =
            GainSchedule::Fuzzy(Box::new(It2FuzzyScheduler::new(FuzzyConfig::default())?));
    }
    if batch > 0 {
        let setups = batch_setups(batch, disturbed);
        for _ in 1..repeat {
            std::hint::black_box(simulate_batch(std::hint::black_box(&setups)));
        }
        for run in simulate_batch(&setups) {
            let run = run?;
            println!("{:?} after {} cycles", run.metrics, run.cycles);
        }
        return Ok(());
    }
    for _ in 1..repeat {
        std::hint::black_box(simulate(std::hint::black_box(&setup))?);
    }
    let run = simulate(&setup)?;
    if trace {
        for row in &run.trace {
            println!("{row:?}");
        }
    } else {
        println!("{:?} after {} cycles", run.metrics, run.cycles);
    }
    Ok(())
}
