//! The operating-system layer of a process: real-time set-up (SCHED_FIFO, affinity, mlockall,
//! absolute-deadline sleeps), the counting allocator and its block pool that keep a loop off the
//! system allocator, the loop-memory probe that proves it (and counts page faults), the clocks,
//! what `/proc` says of a process, and SIGINT/SIGTERM counted for a process without an iceoryx2
//! node. Each OS call is wrapped once, here.

pub mod alloc_counter;
pub mod clock;
pub mod loop_memory;
pub mod procfs;
pub mod realtime;
pub mod signals;
