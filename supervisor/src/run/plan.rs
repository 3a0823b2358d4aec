//! What `supervisor run` is asked to do, resolved and checked before anything starts: each
//! field is read by the step that acts on it.

use crate::live::LiveOptions;
use contract::ResolvedRun;
use controller::GainSchedule;
use output::OutputOptions;
use plant_process::Mode;
use std::path::PathBuf;
use std::time::Duration;

/// One run of the stack.
#[derive(Debug)]
pub struct RunPlan {
    /// Scenario (its fault plan and horizon included), law and initial gains.
    pub resolved: ResolvedRun,
    /// The gain scheduler, its configuration loaded and checked against the law.
    pub schedule: GainSchedule,
    /// How the stack is started (step 1, `stack::launch`).
    pub stack: StackPlan,
    /// How a controller that dies mid-run is restarted (step 2, the watch).
    pub restart: RestartPolicy,
    /// trace.csv and the plots (step 4, the report); report.json is always written.
    pub outputs: OutputOptions,
}

/// How the stack is started: the run folder, what records and serves it, and the children.
#[derive(Debug, Clone)]
pub struct StackPlan {
    /// realtime: simulated time follows the wall clock; lockstep: deterministic, equal to
    /// `tuner sim`.
    pub mode: Mode,
    /// The run folder; `None`: `runs/run-<scenario>-<time>-<pid>`.
    pub out: Option<PathBuf>,
    /// SCHED_FIFO, CPU affinity and mlockall for every process.
    pub rt: bool,
    /// The plant busy-waits the last microseconds before each deadline.
    pub spin_us: u64,
    /// The plant brakes on its own after this many on-time cycles without fresh torque.
    pub failsafe_after: u32,
    /// Record run.mcap.
    pub mcap: bool,
    /// Serve the run live (fed by the recorder, so only with `mcap`).
    pub live: Option<LiveOptions>,
    /// The controller process: ours or a user's.
    pub controller: ControllerProgram,
}

/// `--max-restarts` unless given.
pub const DEFAULT_MAX_RESTARTS: u32 = 3;

/// How the supervisor restarts a controller that died mid-run.
#[derive(Debug, Clone, Copy)]
pub struct RestartPolicy {
    pub max_restarts: u32,
    /// Wait before the first restart; doubled for each further one.
    pub backoff: Duration,
}

/// The program that runs as the controller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ControllerProgram {
    /// Ours: the supervisor itself, as its hidden `controller` subcommand.
    Ours,
    /// A user's (`--controller-cmd`): `command` as given, `argv` as split from it (the program
    /// known to exist).
    Foreign { command: String, argv: Vec<String> },
}

impl ControllerProgram {
    /// The user's command as given; `None` for ours.
    pub fn command(&self) -> Option<&str> {
        match self {
            ControllerProgram::Ours => None,
            ControllerProgram::Foreign { command, .. } => Some(command),
        }
    }
}
