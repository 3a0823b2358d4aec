//! What a real-time loop asks of the memory system, measured around it: system-allocator calls
//! and pool hits (from [`alloc_counter`](super::alloc_counter)), and the loop thread's page
//! faults (getrusage RUSAGE_THREAD deltas). [`LoopMemoryProbe::start`] also gets the loop ready
//! to take none: it arms the block pool and touches the stack the loop will use.
//! [`LoopMeasurement`] starts it once the loop's first cycle is done.

use super::alloc_counter;
use wire::LoopMemory;

/// Stack the loop may use, touched before it starts: with mlockall(MCL_FUTURE) a page reached
/// for the first time inside the loop would still fault. The loops' deepest frames (RK4 inside
/// `Plant::step`, the fuzzy scheduler, iceoryx2's send path) stay far below this.
pub const PREFAULTED_STACK_BYTES: usize = 256 * 1024;

/// Environment variable that keeps the block pool disarmed (`CLMR_ALLOC_POOL=off`): the loops
/// then call the system allocator for what iceoryx2 allocates per sample, as before the pool. For
/// measuring what the pool costs or saves (BENCHMARKS.md), never for a run that matters.
pub const ALLOC_POOL_ENV: &str = "CLMR_ALLOC_POOL";

fn pool_wanted() -> bool {
    std::env::var(ALLOC_POOL_ENV).map_or(true, |v| v != "off")
}

/// The calling thread's (minor, major) page faults so far.
pub fn thread_page_faults() -> (u64, u64) {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes a whole rusage into the buffer we own.
    let ok = unsafe { libc::getrusage(libc::RUSAGE_THREAD, usage.as_mut_ptr()) } == 0;
    if !ok {
        return (0, 0);
    }
    // SAFETY: zero-initialised and filled in by the kernel.
    let usage = unsafe { usage.assume_init() };
    (usage.ru_minflt as u64, usage.ru_majflt as u64)
}

/// Writes `PREFAULTED_STACK_BYTES` of the calling thread's stack below the caller's frame.
#[inline(never)]
pub fn prefault_stack() {
    let mut stack = [0u8; PREFAULTED_STACK_BYTES];
    // One write per page is enough; black_box keeps the compiler from dropping the array.
    for page in stack.chunks_mut(4096) {
        page[0] = 1;
    }
    std::hint::black_box(&mut stack);
}

/// The counters at the start of a loop.
#[derive(Debug, Clone, Copy)]
pub struct LoopMemoryProbe {
    system_allocations: u64,
    pool_hits: u64,
    faults: (u64, u64),
}

impl LoopMemoryProbe {
    /// Arms the block pool on this thread, touches the loop's stack, then reads the counters:
    /// call it on the loop's thread once start-up (and mlockall, if any) is done.
    pub fn start() -> Result<Self, alloc_counter::PoolTaken> {
        if pool_wanted() {
            alloc_counter::arm_pool()?;
        }
        prefault_stack();
        Ok(Self::now())
    }

    fn now() -> Self {
        Self {
            system_allocations: alloc_counter::allocations(),
            pool_hits: alloc_counter::pool_hits(),
            faults: thread_page_faults(),
        }
    }

    /// What the loop took since [`start`](Self::start); disarms the pool.
    pub fn finish(&self) -> LoopMemory {
        let end = Self::now();
        alloc_counter::disarm_pool();
        LoopMemory {
            system_allocations: end.system_allocations - self.system_allocations,
            pool_hits: end.pool_hits - self.pool_hits,
            minor_faults: end.faults.0.saturating_sub(self.faults.0),
            major_faults: end.faults.1.saturating_sub(self.faults.1),
        }
    }
}

/// A loop's measurement from the end of its first cycle, its warm-up: the first receive of
/// each iceoryx2 subscriber connects it to the publishers (mapping their segments) and the first
/// send of each publisher connects it to the subscribers, once.
#[derive(Debug, Default)]
pub struct LoopMeasurement {
    /// The probe, and the samples the loop had sent when it started.
    started: Option<(LoopMemoryProbe, u64)>,
}

impl LoopMeasurement {
    /// End of a cycle, `samples_sent` so far: the first call starts the measurement.
    #[inline]
    pub fn cycle_done(&mut self, samples_sent: u64) -> Result<(), alloc_counter::PoolTaken> {
        if self.started.is_none() {
            self.started = Some((LoopMemoryProbe::start()?, samples_sent));
        }
        Ok(())
    }

    /// What the loop took since its warm-up, and the samples it sent meanwhile (all zero if it
    /// ended within its first cycle).
    pub fn finish(&self, samples_sent: u64) -> (LoopMemory, u64) {
        match &self.started {
            Some((probe, before)) => (probe.finish(), samples_sent - before),
            None => (LoopMemory::default(), 0),
        }
    }
}

/// A log line on how full the pool got, per block size: what keeps its sizing honest.
pub fn log_pool_use(who: &str) {
    for class in alloc_counter::pool_use() {
        if class.hits > 0 {
            tracing::info!(
                "{who}: pool blocks of {} B: {} served, at most {} live at once (of {})",
                class.block_size,
                class.hits,
                class.peak_live,
                alloc_counter::POOL_BLOCKS_PER_SIZE
            );
        }
    }
    let (misses, (size, align)) = alloc_counter::pool_misses();
    if misses > 0 {
        tracing::info!(
            "{who}: {misses} requests the pool could not serve, the largest {size} B aligned to {align}"
        );
    }
}
