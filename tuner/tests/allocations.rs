//! The offline loop allocates nothing per period, fuzzy scheduling included: a run ten times
//! longer makes exactly as many allocations (the setup's and the result's).

use contract::{GainSet, Scenario, Status};
use controller::fuzzy::{FuzzyConfig, It2FuzzyScheduler};
use controller::LawKind;
use ipc::os::alloc_counter::{thread_allocations as allocations, CountingAllocator};
use tuner_core::{simulate, GainSchedule, SimulationSetup};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn allocations_of_a_run(duration_s: f64, schedule: &GainSchedule) -> u64 {
    let mut scenario = Scenario::resolve("slalom-disturbed").unwrap();
    scenario.duration_s = duration_s;
    let mut setup = SimulationSetup::fixed(scenario, LawKind::Sc, GainSet::PAPER_DEFAULT, false);
    setup.schedule = schedule.clone();
    let before = allocations();
    let run = simulate(&setup).unwrap();
    let count = allocations() - before;
    assert_eq!(run.outcome.status, Status::Completed);
    count
}

#[test]
fn a_longer_run_makes_no_more_allocations() {
    let fuzzy = GainSchedule::Fuzzy(Box::new(
        It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap(),
    ));
    for schedule in [GainSchedule::Fixed, fuzzy] {
        let short = allocations_of_a_run(1.0, &schedule);
        let long = allocations_of_a_run(10.0, &schedule);
        assert!(short > 0, "the counter is installed");
        assert_eq!(short, long, "{}", schedule.name());
    }
}
