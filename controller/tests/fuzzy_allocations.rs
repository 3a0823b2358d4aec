//! The IT2 fuzzy scheduler allocates nothing per call (docs/DESIGN.md §4), whatever the type
//! reduction and however far out the input: counted by the shared allocator, on this thread only.

use controller::fuzzy::{FuzzyConfig, It2FuzzyScheduler, TypeReduction};
use ipc::os::alloc_counter::{thread_allocations as allocations, CountingAllocator};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn schedule_does_not_allocate() {
    for method in [
        TypeReduction::KarnikMendel,
        TypeReduction::Eiasc,
        TypeReduction::NieTan,
    ] {
        let config = FuzzyConfig {
            type_reduction: method,
            ..FuzzyConfig::default()
        };
        let scheduler = It2FuzzyScheduler::new(config).unwrap();
        let inputs: Vec<(f64, f64)> = (0..200)
            .map(|i| (i as f64 * 0.05 - 5.0, 3.0 - i as f64 * 0.03))
            .chain([(f64::NAN, 0.0), (1e6, -1e6)])
            .collect();
        let before = allocations();
        assert!(before > 0, "the counter is installed");
        let mut sum = 0.0;
        for &(e_v, e_psi) in &inputs {
            sum += scheduler.schedule(e_v, e_psi).k1;
        }
        assert_eq!(allocations(), before, "{method:?} allocated");
        assert!(sum > 0.0);
    }
}
