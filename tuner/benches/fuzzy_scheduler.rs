//! One IT2 fuzzy scheduler evaluation (errors → k1, k2, T1, T2) per type reduction. The
//! controller's period is 1 ms, so the budget it takes is the time here divided by 1 ms.

use controller::fuzzy::{FuzzyConfig, It2FuzzyScheduler, TypeReduction};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

/// Error pairs spread over the sets (large start-up errors, the small tracking errors of a
/// settled run, both signs), so no single branch of KM's iteration is measured alone.
fn inputs() -> Vec<(f64, f64)> {
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.4 - 1.2
    };
    (0..256).map(|_| (next(), next())).collect()
}

fn fuzzy_scheduler(c: &mut Criterion) {
    let inputs = inputs();
    let mut group = c.benchmark_group("fuzzy_scheduler");
    for (method, name) in [
        (TypeReduction::KarnikMendel, "schedule_km"),
        (TypeReduction::Eiasc, "schedule_eiasc"),
        (TypeReduction::NieTan, "schedule_nie_tan"),
    ] {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig {
            type_reduction: method,
            ..FuzzyConfig::default()
        })
        .unwrap();
        let mut i = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                let (e_v, e_psi) = inputs[i % inputs.len()];
                i += 1;
                tuner_core::scheduled_gains(black_box(&scheduler), black_box([e_v, e_psi]))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, fuzzy_scheduler);
criterion_main!(benches);
