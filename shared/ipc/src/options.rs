//! What every process of the stack is told about its host and its launcher, whichever role it
//! has: the real-time request and the supervisor that started it.

/// A process's set-up: the real-time request (SCHED_FIFO, affinity, mlockall) and its launcher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcessOptions {
    /// Ask for SCHED_FIFO at `rt_priority`, CPU affinity to `cpu` and mlockall.
    pub rt: bool,
    pub rt_priority: i32,
    pub cpu: Option<usize>,
    /// The supervisor that started this process: samples of the peer inputs are taken only
    /// from processes it started. Without it, from any publisher whose port has the peer's
    /// role as its name.
    pub supervisor_pid: Option<i32>,
}

impl ProcessOptions {
    /// No real-time request at `rt_priority`, no launcher.
    pub const fn at_priority(rt_priority: i32) -> Self {
        Self {
            rt: false,
            rt_priority,
            cpu: None,
            supervisor_pid: None,
        }
    }

    /// The flags that give these options on a process's command line (`--rt`,
    /// `--rt-priority`, `--cpu`, `--supervisor-pid`), appended to `args`.
    pub fn push_args(&self, args: &mut Vec<String>) {
        let ProcessOptions {
            rt,
            rt_priority,
            cpu,
            supervisor_pid,
        } = self;
        args.extend(["--rt-priority".to_string(), rt_priority.to_string()]);
        if *rt {
            args.push("--rt".to_string());
        }
        if let Some(cpu) = cpu {
            args.extend(["--cpu".to_string(), cpu.to_string()]);
        }
        if let Some(pid) = supervisor_pid {
            args.extend(["--supervisor-pid".to_string(), pid.to_string()]);
        }
    }
}
