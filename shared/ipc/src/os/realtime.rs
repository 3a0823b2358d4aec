//! The clock and real-time settings every loop of the stack (and its baselines) uses, so that a
//! benchmark compares like with like.

use std::time::Duration;

use nix::errno::Errno;
use nix::sched::{sched_setaffinity, CpuSet};
use nix::sys::mman::{mlockall, MlockAllFlags};
use nix::sys::prctl;
use nix::sys::signal::Signal;
use nix::sys::time::TimeSpec;
use nix::time::{clock_nanosleep, ClockId, ClockNanosleepFlags};
use nix::unistd::Pid;
use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, NormalThreadSchedulePolicy,
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityOsValue, ThreadPriorityValue,
    ThreadSchedulePolicy,
};

use super::clock::monotonic_ns;
use contract::report::RealtimeGranted;

/// Why a scheduling request for the calling thread was refused.
#[derive(Debug, thiserror::Error)]
pub enum SchedulingError {
    /// The kernel refused: EPERM without CAP_SYS_NICE or a high enough RLIMIT_RTPRIO, ...
    #[error(transparent)]
    Os(#[from] std::io::Error),
    /// Not a thread priority at all (SCHED_FIFO takes 1..=99).
    #[error("priority {0} is not a thread priority (0..=99)")]
    Priority(i32),
    /// thread-priority's own checks refused it (the policy's priority range, ...).
    #[error(transparent)]
    Policy(thread_priority::Error),
}

impl From<thread_priority::Error> for SchedulingError {
    fn from(e: thread_priority::Error) -> Self {
        match e {
            thread_priority::Error::OS(errno) => Self::Os(std::io::Error::from_raw_os_error(errno)),
            other => Self::Policy(other),
        }
    }
}

/// Asks the kernel not to coalesce our timer wake-ups (default slack is 50 µs).
pub fn set_timer_slack_1ns() -> bool {
    prctl::set_timerslack(1).is_ok()
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns`; the last `spin_ns` are
/// busy-waited, which trades a core for a tighter wake-up.
#[inline]
pub fn sleep_until(deadline_ns: u64, spin_ns: u64) {
    let sleep_to = TimeSpec::from(Duration::from_nanos(deadline_ns.saturating_sub(spin_ns)));
    // EINTR (a signal, e.g. SIGTERM being turned into a termination request): sleep on, the
    // caller checks for termination once per cycle.
    while let Err(Errno::EINTR) = clock_nanosleep(
        ClockId::CLOCK_MONOTONIC,
        ClockNanosleepFlags::TIMER_ABSTIME,
        &sleep_to,
    ) {}
    if spin_ns > 0 {
        while monotonic_ns() < deadline_ns {
            std::hint::spin_loop();
        }
    }
}

/// Puts the calling thread under SCHED_FIFO at `priority` (1..=99, higher preempts lower).
pub fn set_fifo(priority: i32) -> Result<(), SchedulingError> {
    let value = u8::try_from(priority)
        .ok()
        .and_then(|p| ThreadPriorityValue::try_from(p).ok())
        .ok_or(SchedulingError::Priority(priority))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )?;
    Ok(())
}

/// Puts the calling thread back under SCHED_OTHER at nice 0, e.g. a thread that inherited
/// SCHED_FIFO from the real-time thread that spawned it.
pub fn set_normal_scheduling() -> Result<(), SchedulingError> {
    set_thread_priority_and_policy(
        thread_native_id(),
        // The OS value of SCHED_OTHER is the nice value.
        ThreadPriority::Os(ThreadPriorityOsValue::default()),
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other),
    )?;
    Ok(())
}

/// Pins the calling thread to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> Result<(), std::io::Error> {
    let mut set = CpuSet::new();
    set.set(cpu)?;
    sched_setaffinity(Pid::from_raw(0), &set)?;
    Ok(())
}

/// Asks for SCHED_FIFO at `priority`, pinning to `cpu` and mlockall; reports what was granted
/// and runs on without what was refused.
pub fn request_realtime(priority: i32, cpu: Option<usize>) -> RealtimeGranted {
    let mut granted = RealtimeGranted {
        requested: true,
        ..Default::default()
    };
    match set_fifo(priority) {
        Ok(()) => {
            granted.sched_fifo = true;
            granted.priority = priority;
        }
        Err(e) => granted
            .notes
            .push(format!("SCHED_FIFO {priority} refused: {e}")),
    }
    if let Some(cpu) = cpu {
        match pin_to_cpu(cpu) {
            Ok(()) => granted.affinity = vec![cpu],
            Err(e) => granted
                .notes
                .push(format!("affinity to CPU {cpu} refused: {e}")),
        }
    }
    match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
        Ok(()) => granted.mlockall = true,
        Err(e) => granted
            .notes
            .push(format!("mlockall refused: {}", std::io::Error::from(e))),
    }
    granted
}

/// Makes the calling process receive `signal` when its parent dies, so children of a killed
/// supervisor stop by themselves. Call in the child (before exec, or first thing in main).
/// Async-signal-safe (one prctl), so it may run between fork and exec.
pub fn die_with_parent(signal: Signal) -> bool {
    prctl::set_pdeathsig(signal).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleep_until_does_not_wake_early() {
        set_timer_slack_1ns();
        for spin in [0, 20_000] {
            let deadline = monotonic_ns() + 2_000_000;
            sleep_until(deadline, spin);
            assert!(monotonic_ns() >= deadline);
        }
    }

    #[test]
    fn out_of_range_requests_are_errors() {
        assert!(matches!(set_fifo(-1), Err(SchedulingError::Priority(-1))));
        assert!(matches!(set_fifo(100), Err(SchedulingError::Priority(100))));
        // 0 is a thread priority but not a SCHED_FIFO one.
        assert!(matches!(set_fifo(0), Err(SchedulingError::Policy(_))));
        let e = pin_to_cpu(CpuSet::count()).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(Errno::EINVAL as i32));
    }

    /// A refused request is reported in the notes, the rest still applied, nothing panics.
    #[test]
    fn refusals_become_notes() {
        let cpu = CpuSet::count();
        let granted = request_realtime(0, Some(cpu));
        // mlockall is the one request this can grant: undo it for the other tests' sake.
        let _ = nix::sys::mman::munlockall();
        assert!(granted.requested);
        assert!(!granted.sched_fifo);
        assert_eq!(granted.priority, 0);
        assert!(granted.affinity.is_empty());
        assert!(granted.notes[0].starts_with("SCHED_FIFO 0 refused: "));
        assert_eq!(
            granted.notes[1],
            format!("affinity to CPU {cpu} refused: Invalid argument (os error 22)")
        );
        assert_eq!(granted.mlockall, granted.notes.len() == 2);
    }
}
