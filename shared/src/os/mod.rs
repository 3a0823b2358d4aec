//! The operating-system layer of a process: real-time set-up (SCHED_FIFO, affinity, mlockall,
//! absolute-deadline sleeps), the counting allocator and its block pool that keep a loop off the
//! system allocator, the loop-memory probe that proves it (and counts page faults), and log
//! set-up.

pub mod alloc_counter;
pub mod logging;
pub mod loop_memory;
pub mod procfs;
pub mod realtime;
