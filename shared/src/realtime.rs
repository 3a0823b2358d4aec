//! The clock and real-time settings every loop of the stack (and its baselines) uses, so that a
//! benchmark compares like with like.

use crate::report::RealtimeGranted;
pub use crate::wire::monotonic_ns;

/// Asks the kernel not to coalesce our timer wake-ups (default slack is 50 µs).
pub fn set_timer_slack_1ns() -> bool {
    // SAFETY: PR_SET_TIMERSLACK takes a plain integer argument.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) == 0 }
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns`; the last `spin_ns` are
/// busy-waited, which trades a core for a tighter wake-up.
#[inline]
pub fn sleep_until(deadline_ns: u64, spin_ns: u64) {
    let sleep_to = deadline_ns.saturating_sub(spin_ns);
    let ts = libc::timespec {
        tv_sec: (sleep_to / 1_000_000_000) as libc::time_t,
        tv_nsec: (sleep_to % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // EINTR (a signal, e.g. SIGTERM being turned into a termination request): sleep on,
        // the caller checks for termination once per cycle.
        if rc != libc::EINTR {
            break;
        }
    }
    if spin_ns > 0 {
        while monotonic_ns() < deadline_ns {
            std::hint::spin_loop();
        }
    }
}

/// Asks for SCHED_FIFO at `priority`, pinning to `cpu` and mlockall; reports what was granted
/// and runs on without what was refused.
pub fn request_realtime(priority: i32, cpu: Option<usize>) -> RealtimeGranted {
    let mut granted = RealtimeGranted {
        requested: true,
        ..Default::default()
    };
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: a valid sched_param for the calling thread (pid 0).
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        granted.sched_fifo = true;
        granted.priority = priority;
    } else {
        granted.notes.push(format!(
            "SCHED_FIFO {priority} refused: {}",
            std::io::Error::last_os_error()
        ));
    }
    if let Some(cpu) = cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET writes inside it.
        let ok = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
        };
        if ok {
            granted.affinity = vec![cpu];
        } else {
            granted.notes.push(format!(
                "affinity to CPU {cpu} refused: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        granted.mlockall = true;
    } else {
        granted.notes.push(format!(
            "mlockall refused: {}",
            std::io::Error::last_os_error()
        ));
    }
    granted
}

/// Makes the calling process receive `signal` when its parent dies, so children of a killed
/// supervisor stop by themselves. Call in the child (before exec, or first thing in main).
pub fn die_with_parent(signal: i32) -> bool {
    // SAFETY: PR_SET_PDEATHSIG takes a signal number.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, signal as libc::c_ulong, 0, 0, 0) == 0 }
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
}
