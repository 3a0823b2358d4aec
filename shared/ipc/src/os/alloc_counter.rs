//! A counting global allocator with a bounded block pool in front of the system allocator: the
//! processes install it so they can prove their loops call the system allocator not once after
//! start-up (the counts are published in their `LoopMemory` and `Stopped` events).
//!
//! Why a pool: iceoryx2 0.10's `Publisher::loan_uninit` allocates a small `Rc` for every sample
//! (sample_mut_uninit.rs -> chunk_mut_shared_state.rs) and frees it when the sample is sent, and
//! its receive path allocates a little now and then. The Python bindings pin iceoryx2 to 0.10,
//! so 0.9.3's allocation-free publish path is not an option. The loop thread arms the pool once
//! its start-up is done ([`arm_pool`]); from then on every small block that thread asks for comes
//! from a free list carved out of a static arena (no lock, no syscall, no page fault once the
//! arena has been touched), and goes back to it on free, recognised by its address. A request
//! the pool cannot serve (too big, over-aligned, its class exhausted) still goes to the system
//! allocator and is counted as such, so the counts never hide one.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::ptr::null_mut;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, Ordering};

/// Calls into the system allocator (alloc, alloc_zeroed, realloc), process-wide.
static SYSTEM_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
/// Blocks the pool served, process-wide.
static POOL_HITS: AtomicU64 = AtomicU64::new(0);
/// Requests of an armed thread the pool could not serve, and the largest of them (bytes, align).
static POOL_MISSES: AtomicU64 = AtomicU64::new(0);
static LARGEST_MISS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // Const-initialised: reading or bumping them never allocates, so the allocator may use them.
    static THREAD_ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    /// Whether this thread's small blocks come from the pool.
    static ARMED: Cell<bool> = const { Cell::new(false) };
    /// Whether this thread owns the pool's free lists (the one thread that armed it).
    static OWNER: Cell<bool> = const { Cell::new(false) };
}

#[inline]
fn count_system_call() {
    SYSTEM_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    // During thread teardown the slot may be gone; the global count still has it.
    let _ = THREAD_ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

/// The pool's block sizes (each a power of two, so a block is aligned to its size).
pub const POOL_BLOCK_SIZES: [usize; 7] = [16, 32, 64, 128, 256, 512, 1024];
/// Blocks of each size. Measured (plant and controller, lockstep and realtime, fuzzy scheduler,
/// `CLMR_LOG=info` prints it): at most 6 blocks live at once in any class, the largest request
/// 960 B (once per controller loop); 64 leaves room for a restart's reconnection.
pub const POOL_BLOCKS_PER_SIZE: usize = 64;
const CLASSES: usize = POOL_BLOCK_SIZES.len();
const ARENA_BYTES: usize = {
    let mut total = 0;
    let mut i = 0;
    while i < CLASSES {
        total += POOL_BLOCK_SIZES[i] * POOL_BLOCKS_PER_SIZE;
        i += 1;
    }
    total
};

/// The arena, aligned to its largest block size: class `c` starts at the sum of the smaller
/// classes' regions, a multiple of its own block size, so every block is aligned to its size.
#[repr(C, align(4096))]
struct Arena(UnsafeCell<[u8; ARENA_BYTES]>);

struct Pool {
    arena: Arena,
    /// Free blocks of each class, an intrusive list (a free block holds the next one's address):
    /// touched only by the owner thread.
    free: [UnsafeCell<*mut u8>; CLASSES],
    /// Blocks freed by other threads, pushed lock-free; the owner takes the whole list at once.
    remote: [AtomicPtr<u8>; CLASSES],
    /// Set once by the thread that arms the pool first.
    owned: AtomicBool,
    /// Per class: blocks served, and the most live at once (the measurement that sized the pool).
    hits: [AtomicU64; CLASSES],
    live: [AtomicU64; CLASSES],
    peak_live: [AtomicU64; CLASSES],
}

// SAFETY: `free` is touched only by the one thread that set `owned` (guarded by its `OWNER`
// flag); everything else is atomic.
unsafe impl Sync for Pool {}

#[allow(clippy::declare_interior_mutable_const)]
const NULL_CELL: UnsafeCell<*mut u8> = UnsafeCell::new(null_mut());
#[allow(clippy::declare_interior_mutable_const)]
const NULL_ATOMIC: AtomicPtr<u8> = AtomicPtr::new(null_mut());
#[allow(clippy::declare_interior_mutable_const)]
const ZERO: AtomicU64 = AtomicU64::new(0);

static POOL: Pool = Pool {
    arena: Arena(UnsafeCell::new([0; ARENA_BYTES])),
    free: [NULL_CELL; CLASSES],
    remote: [NULL_ATOMIC; CLASSES],
    owned: AtomicBool::new(false),
    hits: [ZERO; CLASSES],
    live: [ZERO; CLASSES],
    peak_live: [ZERO; CLASSES],
};

impl Pool {
    fn base(&self) -> *mut u8 {
        self.arena.0.get().cast()
    }

    /// The class of a block of the arena, by address; `None` for any other pointer.
    fn class_of_block(&self, ptr: *mut u8) -> Option<usize> {
        let offset = (ptr as usize).checked_sub(self.base() as usize)?;
        let mut start = 0;
        for (class, size) in POOL_BLOCK_SIZES.iter().enumerate() {
            start += size * POOL_BLOCKS_PER_SIZE;
            if offset < start {
                return Some(class);
            }
        }
        None
    }

    /// The smallest class that holds `layout`.
    fn class_for(layout: Layout) -> Option<usize> {
        POOL_BLOCK_SIZES
            .iter()
            .position(|&size| layout.size() <= size && layout.align() <= size)
    }

    /// Threads every block onto its class's free list, writing (so faulting in) every page.
    ///
    /// # Safety
    /// Only the owner thread, once.
    unsafe fn carve(&self) {
        let mut start = 0;
        for (class, &size) in POOL_BLOCK_SIZES.iter().enumerate() {
            let mut head = null_mut();
            for block in (0..POOL_BLOCKS_PER_SIZE).rev() {
                // SAFETY: inside the arena; blocks are at least pointer-sized and aligned.
                let ptr = unsafe { self.base().add(start + block * size) };
                unsafe { ptr.cast::<*mut u8>().write(head) };
                head = ptr;
            }
            // SAFETY: the owner's list.
            unsafe { *self.free[class].get() = head };
            start += size * POOL_BLOCKS_PER_SIZE;
        }
    }

    /// A free block of `class`, or null when the class is exhausted.
    ///
    /// # Safety
    /// Only the owner thread.
    unsafe fn pop(&self, class: usize) -> *mut u8 {
        // SAFETY: the owner's list.
        let head = unsafe { &mut *self.free[class].get() };
        if head.is_null() {
            *head = self.remote[class].swap(null_mut(), Ordering::Acquire);
        }
        let block = *head;
        if !block.is_null() {
            // SAFETY: a free block holds the next one's address.
            *head = unsafe { block.cast::<*mut u8>().read() };
            self.hits[class].fetch_add(1, Ordering::Relaxed);
            let live = self.live[class].fetch_add(1, Ordering::Relaxed) + 1;
            self.peak_live[class].fetch_max(live, Ordering::Relaxed);
            POOL_HITS.fetch_add(1, Ordering::Relaxed);
        }
        block
    }

    /// Gives a block back: to the owner's list, or from another thread to the remote list.
    ///
    /// # Safety
    /// `block` is a block of `class` of this arena, not free.
    unsafe fn push(&self, class: usize, block: *mut u8) {
        self.live[class].fetch_sub(1, Ordering::Relaxed);
        if OWNER.try_with(Cell::get).unwrap_or(false) {
            // SAFETY: the owner's list; the block is ours to write.
            unsafe {
                let head = &mut *self.free[class].get();
                block.cast::<*mut u8>().write(*head);
                *head = block;
            }
            return;
        }
        let remote = &self.remote[class];
        let mut head = remote.load(Ordering::Relaxed);
        loop {
            // SAFETY: the block is ours to write until it is published.
            unsafe { block.cast::<*mut u8>().write(head) };
            match remote.compare_exchange_weak(head, block, Ordering::Release, Ordering::Relaxed) {
                Ok(_) => return,
                Err(now) => head = now,
            }
        }
    }

    /// A block for `layout` if this thread draws from the pool and one is free.
    fn serve(&self, layout: Layout) -> Option<(*mut u8, usize)> {
        if !ARMED.try_with(Cell::get).unwrap_or(false) {
            return None;
        }
        let served = Self::class_for(layout).and_then(|class| {
            // SAFETY: ARMED is only ever set on the owner thread.
            let block = unsafe { self.pop(class) };
            (!block.is_null()).then_some((block, class))
        });
        if served.is_none() {
            POOL_MISSES.fetch_add(1, Ordering::Relaxed);
            LARGEST_MISS.fetch_max(
                ((layout.size() as u64) << 16) | layout.align() as u64,
                Ordering::Relaxed,
            );
        }
        served
    }
}

/// Why the pool could not be armed on this thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the allocation pool belongs to another thread (one loop thread per process)")]
pub struct PoolTaken;

/// From now on, this thread's small blocks come from the pool. The first call carves the
/// arena (touching all of it, so an mlockall'd process takes no page fault on it later); one
/// thread per process may arm it, again and again.
pub fn arm_pool() -> Result<(), PoolTaken> {
    if !OWNER.with(Cell::get) {
        if POOL
            .owned
            .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            return Err(PoolTaken);
        }
        OWNER.with(|o| o.set(true));
        // SAFETY: we are the owner, and this is the first arming.
        unsafe { POOL.carve() };
    }
    ARMED.with(|a| a.set(true));
    Ok(())
}

/// This thread's blocks come from the system allocator again (blocks it had from the pool
/// still go back to it when freed).
pub fn disarm_pool() {
    ARMED.with(|a| a.set(false));
}

/// What the pool did for each block size, for the log line that keeps its sizing honest.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolClassUse {
    pub block_size: usize,
    pub hits: u64,
    pub peak_live: u64,
}

pub fn pool_use() -> [PoolClassUse; CLASSES] {
    std::array::from_fn(|c| PoolClassUse {
        block_size: POOL_BLOCK_SIZES[c],
        hits: POOL.hits[c].load(Ordering::Relaxed),
        peak_live: POOL.peak_live[c].load(Ordering::Relaxed),
    })
}

/// Requests of the armed thread that went to the system allocator: how many, and the largest
/// one's (size, align) in bytes.
pub fn pool_misses() -> (u64, (u64, u64)) {
    let largest = LARGEST_MISS.load(Ordering::Relaxed);
    (
        POOL_MISSES.load(Ordering::Relaxed),
        (largest >> 16, largest & 0xffff),
    )
}

/// The system allocator plus relaxed counters of its calls and of the pool's hits.
pub struct CountingAllocator;

// SAFETY: a block is served either by `System` (with the caller's layout) or by the pool (a
// free block at least as large and as aligned as the layout); `dealloc`/`realloc` tell them apart
// by address, so each block goes back where it came from.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if let Some((block, _)) = POOL.serve(layout) {
            return block;
        }
        count_system_call();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if let Some((block, _)) = POOL.serve(layout) {
            // SAFETY: the block holds at least `layout.size()` bytes.
            unsafe { block.write_bytes(0, layout.size()) };
            return block;
        }
        count_system_call();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match POOL.class_of_block(ptr) {
            // SAFETY: one of the arena's blocks, given back once.
            Some(class) => unsafe { POOL.push(class, ptr) },
            // SAFETY: same contract as the caller's.
            None => unsafe { System.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let Some(class) = POOL.class_of_block(ptr) else {
            count_system_call();
            // SAFETY: same contract as the caller's.
            return unsafe { System.realloc(ptr, layout, new_size) };
        };
        if new_size <= POOL_BLOCK_SIZES[class] {
            return ptr;
        }
        // SAFETY: `layout.align()` is a power of two and the caller keeps the size in range.
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        // SAFETY: a non-zero size, as `realloc` requires.
        let moved = unsafe { self.alloc(new_layout) };
        if !moved.is_null() {
            // SAFETY: both blocks hold at least `layout.size()` bytes and do not overlap.
            unsafe {
                moved.copy_from_nonoverlapping(ptr, layout.size());
                POOL.push(class, ptr);
            }
        }
        moved
    }
}

/// Calls into the system allocator so far in this process (0 unless [`CountingAllocator`] is
/// installed); pool hits are not among them.
pub fn allocations() -> u64 {
    SYSTEM_ALLOCATIONS.load(Ordering::Relaxed)
}

/// Blocks the pool served so far in this process.
pub fn pool_hits() -> u64 {
    POOL_HITS.load(Ordering::Relaxed)
}

/// System-allocator calls so far on the calling thread: what a test measures without counting
/// the test harness's own threads.
pub fn thread_allocations() -> u64 {
    THREAD_ALLOCATIONS.try_with(|c| c.get()).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_block_is_aligned_to_its_size_and_found_by_its_address() {
        let mut start = 0;
        for (class, &size) in POOL_BLOCK_SIZES.iter().enumerate() {
            for block in [0, POOL_BLOCKS_PER_SIZE - 1] {
                // SAFETY: inside the arena (only the address is used).
                let ptr = unsafe { POOL.base().add(start + block * size) };
                assert_eq!(ptr as usize % size, 0, "class {size}");
                assert_eq!(POOL.class_of_block(ptr), Some(class));
            }
            start += size * POOL_BLOCKS_PER_SIZE;
        }
        // SAFETY: one past the arena (only the address is used).
        let end = unsafe { POOL.base().add(ARENA_BYTES) };
        assert_eq!(POOL.class_of_block(end), None);
        assert_eq!(POOL.class_of_block(std::ptr::null_mut()), None);
        let layout = |size, align| Layout::from_size_align(size, align).unwrap();
        assert_eq!(Pool::class_for(layout(24, 8)), Some(1));
        assert_eq!(Pool::class_for(layout(8, 64)), Some(2));
        assert_eq!(Pool::class_for(layout(960, 8)), Some(6));
        assert_eq!(Pool::class_for(layout(1025, 8)), None);
        assert_eq!(Pool::class_for(layout(8, 2048)), None);
    }
}
