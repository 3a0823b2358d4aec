//! `Recorder::push` runs in the supervisor's receive loop on every sample, so it must never
//! allocate, whether the queue has room or is full. A separate test binary because it installs
//! its own global allocator.

use ipc::os::alloc_counter::{thread_allocations, CountingAllocator};
use supervisor_core::recorder::{Record, Recorder, RecorderOptions, TimingRecord, HISTOGRAM_TOPIC};
use wire::{Event, EventSample, Role, StateSample, TorqueSample};

// Counted per thread, so the writer thread's own (allowed) allocations are not counted.
#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn push_never_allocates() {
    let path =
        std::env::temp_dir().join(format!("clmr-recorder-alloc-{}.mcap", std::process::id()));
    let options = RecorderOptions {
        capacity: 64, // small, so many pushes also take the queue-full path
        ..Default::default()
    };
    let recorder = Recorder::start(&path, options).unwrap();
    let event = EventSample::new(Event::Started { role: Role::Plant }, 0.0, "started");

    let probe = thread_allocations();
    drop(std::hint::black_box(Vec::<u8>::with_capacity(16)));
    assert!(thread_allocations() > probe, "the counter does not count");

    let before = thread_allocations();
    let mut accepted = 0u64;
    for seq in 0..20_000u64 {
        let record = match seq % 4 {
            0 => Record::State(StateSample {
                seq,
                ..Default::default()
            }),
            1 => Record::Torque(TorqueSample {
                seq,
                ..Default::default()
            }),
            2 => Record::Event(event),
            _ => Record::Timing(TimingRecord {
                seq,
                ..Default::default()
            }),
        };
        accepted += u64::from(recorder.push(record));
    }
    let allocations = thread_allocations() - before;

    let dropped = recorder.dropped();
    let stats = recorder.finish().unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(allocations, 0, "push allocated {allocations} times");
    assert!(dropped > 0, "the full-queue path was not exercised");
    // The writer thread adds its own /timing/histogram snapshots to what was pushed.
    let pushed = stats.recorded_total() - stats.recorded[HISTOGRAM_TOPIC];
    assert_eq!(pushed, accepted);
    assert_eq!(pushed + stats.dropped, 20_000);
}
