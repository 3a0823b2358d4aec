//! One 10 s closed-loop `slalom` simulation: 10,000 periods of plant (RK4, 4 substeps), law
//! `sc` and online metrics, no trace. BENCHMARKS.md records the figures.

use controller::LawKind;
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use shared::{GainSet, Scenario};
use tuner::{simulate, SimulationSetup};

fn closed_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("closed_loop");
    for (law, name) in [
        (LawKind::Sc, "slalom_10s_sc"),
        (LawKind::ScDiscrete, "slalom_10s_sc_discrete"),
    ] {
        let setup = SimulationSetup {
            scenario: Scenario::resolve("slalom").unwrap(),
            law,
            gains: GainSet::PAPER_DEFAULT,
            record_trace: false,
        };
        group.throughput(Throughput::Elements(setup.scenario.cycles()));
        group.bench_function(name, |b| b.iter(|| simulate(black_box(&setup)).unwrap()));
    }
    group.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
