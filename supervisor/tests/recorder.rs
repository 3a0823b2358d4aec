//! `Recorder::push` runs in the supervisor's receive loop on every sample, so it must never
//! allocate, whether the queue has room or is full. A separate test binary because it installs
//! its own global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use shared::wire::{EventKind, EventSample, StateSample, TorqueSample};
use supervisor::recorder::{Record, Recorder, RecorderOptions, TimingRecord};

thread_local! {
    /// Per thread, so the writer thread's own (allowed) allocations are not counted.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // try_with: never panic inside the allocator, even during thread teardown.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

struct PerThreadCountingAllocator;

// SAFETY: forwards every call to `System` unchanged; the counter touches no allocated memory.
unsafe impl GlobalAlloc for PerThreadCountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: PerThreadCountingAllocator = PerThreadCountingAllocator;

#[test]
fn push_never_allocates() {
    let path =
        std::env::temp_dir().join(format!("clmr-recorder-alloc-{}.mcap", std::process::id()));
    let options = RecorderOptions {
        capacity: 64, // small, so many pushes also take the queue-full path
        ..Default::default()
    };
    let recorder = Recorder::start(&path, options).unwrap();
    let event = EventSample::new(EventKind::Started, 0, 0.0, "started");

    let probe = ALLOCATIONS.with(Cell::get);
    drop(std::hint::black_box(Vec::<u8>::with_capacity(16)));
    assert!(
        ALLOCATIONS.with(Cell::get) > probe,
        "the counter does not count"
    );

    let before = ALLOCATIONS.with(Cell::get);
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
    let allocations = ALLOCATIONS.with(Cell::get) - before;

    let dropped = recorder.dropped();
    let stats = recorder.finish().unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(allocations, 0, "push allocated {allocations} times");
    assert!(dropped > 0, "the full-queue path was not exercised");
    assert_eq!(stats.recorded_total(), accepted);
    assert_eq!(stats.recorded_total() + stats.dropped, 20_000);
}
