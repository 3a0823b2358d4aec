//! The clocks: the one place the stack calls `clock_gettime`.

use nix::time::{clock_gettime, ClockId};

fn read_ns(clock: ClockId) -> u64 {
    // Both clocks always exist on Linux; 0 is a reader's "no stamp" rather than a panic.
    clock_gettime(clock).map_or(0, |ts| {
        (ts.tv_sec() as u64) * 1_000_000_000 + ts.tv_nsec() as u64
    })
}

/// Nanoseconds of `CLOCK_MONOTONIC`.
///
/// All stamps on the wire use this clock because it is shared by every process on the machine,
/// never jumps with NTP or settimeofday, and is the clock the plant's absolute-deadline sleep uses.
pub fn monotonic_ns() -> u64 {
    read_ns(ClockId::CLOCK_MONOTONIC)
}

/// Nanoseconds since the Unix epoch (`CLOCK_REALTIME`): a recording's log times, which a viewer
/// shows as wall-clock time.
pub fn realtime_ns() -> u64 {
    read_ns(ClockId::CLOCK_REALTIME)
}
