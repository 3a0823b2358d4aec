//! One 10 s closed-loop `slalom` simulation: 10,000 periods of plant (RK4, 4 substeps), law
//! `sc` or `sc-discrete` and online metrics, no trace; and the same with the IT2 fuzzy scheduler
//! choosing the gains every period; and 64 different such runs (plants, disturbances, gains) in
//! one `simulate_batch`. BENCHMARKS.md records the figures.

use contract::{GainSet, Scenario};
use controller::fuzzy::{FuzzyConfig, It2FuzzyScheduler};
use controller::LawKind;
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use tuner_core::{simulate, simulate_batch, GainSchedule, SimulationSetup};

#[path = "common/setups.rs"]
mod setups;
use setups::batch_setups;

fn closed_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("closed_loop");
    let fuzzy = GainSchedule::Fuzzy(Box::new(
        It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap(),
    ));
    for (law, schedule, name) in [
        (LawKind::Sc, GainSchedule::Fixed, "slalom_10s_sc"),
        (
            LawKind::ScDiscrete,
            GainSchedule::Fixed,
            "slalom_10s_sc_discrete",
        ),
        (LawKind::Sc, fuzzy, "slalom_10s_sc_fuzzy"),
    ] {
        let mut setup = SimulationSetup::fixed(
            Scenario::resolve("slalom").unwrap(),
            law,
            GainSet::PAPER_DEFAULT,
            false,
        );
        setup.schedule = schedule;
        group.throughput(Throughput::Elements(setup.scenario.cycles()));
        group.bench_function(name, |b| b.iter(|| simulate(black_box(&setup)).unwrap()));
    }
    // 64 different runs in one batch: each its own plant parameters within ±20 %, initial
    // state and gains (the sc law's slalom, no trace); then the same under the paper's
    // disturbance, each at its own gain.
    for (disturbed, name) in [
        (false, "slalom_10s_sc_batch"),
        (true, "slalom_disturbed_10s_sc_batch"),
    ] {
        let setups = batch_setups(64, disturbed);
        group.throughput(Throughput::Elements(
            setups.iter().map(|s| s.scenario.cycles()).sum(),
        ));
        group.bench_function(name, |b| b.iter(|| simulate_batch(black_box(&setups))));
    }
    group.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
