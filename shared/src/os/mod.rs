//! The operating-system layer of a process: real-time set-up (SCHED_FIFO, affinity, mlockall,
//! absolute-deadline sleeps), the counting allocator that proves a loop allocation-free, and
//! log set-up.

pub mod alloc_counter;
pub mod logging;
pub mod procfs;
pub mod realtime;
