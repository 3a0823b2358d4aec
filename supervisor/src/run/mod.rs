//! `supervisor run`: the main job. Launches plant and controller for one scenario, watches them,
//! records every sample to MCAP, measures timing, and writes the run folder.
//!
//! Four steps, one module each: [`stack`] (run folder, recorder, children, handshake),
//! [`watch`] (drain the services, inject the fault plan, restart a dead controller),
//! [`shutdown`] (stop the children and drain what they still send), [`report`] (report.json,
//! trace.csv, plots, the printed summary). What the supervisor keeps while it watches is a
//! [`collector::Collector`] made of one part per concern: recording, gain scheduling, fault
//! tracking, timing and progress.
//!
//! The supervisor is never on the loop's critical path: plant and controller talk directly, the
//! supervisor only listens (and, with the fuzzy scheduler, sends gain sets), and its recording
//! goes through a lock-free queue to a writer thread.

pub mod collector;
pub mod fault_tracking;
pub mod loop_timing;
pub mod progress;
pub mod recording;
pub mod report;
pub mod scheduling;
pub mod shutdown;
pub mod stack;
pub mod watch;

use anyhow::Context;
use clap::Args;
use contract::SchedulerKind;
use controller::GainSchedule;
use flags::{ControllerCommandArgs, RunArgs, SchedulerArgs};
use plant_process::Mode;
use std::path::{Path, PathBuf};

/// `--max-restarts` unless given.
pub const DEFAULT_MAX_RESTARTS: u32 = 3;

#[derive(Debug, Clone, Args)]
pub struct SupervisorRunArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// The gain scheduler; the IT2 fuzzy scheduler unless `--fixed` (or `--scheduler fixed`).
    #[command(flatten)]
    pub scheduler: SchedulerArgs,
    /// realtime: simulated time follows the wall clock; lockstep: deterministic, equal to `tuner sim`.
    #[arg(long, default_value = "realtime", value_name = "realtime|lockstep")]
    pub mode: Mode,
    /// Output folder (default: runs/run-<scenario>-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Ask for SCHED_FIFO, CPU affinity and mlockall for every process, and report what was granted.
    #[arg(long)]
    pub rt: bool,
    /// The plant busy-waits the last microseconds before each deadline.
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// The plant brakes on its own after this many on-time cycles without fresh torque.
    #[arg(long, default_value_t = plant::DEFAULT_FAILSAFE_AFTER)]
    pub failsafe_after: u32,
    #[arg(long)]
    pub no_plots: bool,
    #[arg(long)]
    pub no_trace: bool,
    /// Do not record run.mcap (to measure what recording costs). The live view is fed by the
    /// recorder, so not with `--live`.
    #[arg(long, conflicts_with = "live")]
    pub no_mcap: bool,
    /// How often a controller that dies mid-run is restarted.
    #[arg(long, default_value_t = DEFAULT_MAX_RESTARTS)]
    pub max_restarts: u32,
    /// Wait before the first restart (ms); doubled for each further one.
    #[arg(long, default_value_t = 20)]
    pub restart_backoff_ms: u64,
    #[command(flatten)]
    pub live: crate::live::LiveArgs,
    #[command(flatten)]
    pub controller: ControllerCommandArgs,
}

/// What `run.json` in the run folder says, so `supervisor gains --run DIR` finds the stack.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RunInfo {
    pub run_id: String,
    pub supervisor_pid: u32,
    pub plant_pid: u32,
    pub controller_pid: u32,
    pub scenario: String,
    pub mode: String,
    pub law: String,
    /// `--controller-cmd`, when a user's controller runs in ours' place.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_cmd: Option<String>,
}

impl RunInfo {
    /// Written whole or not at all (a sibling file renamed over it): tools and tests wait for
    /// run.json to appear and read it at once, and a restart rewrites it mid-run.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        let partial = path.with_extension("json.partial");
        std::fs::write(&partial, serde_json::to_string_pretty(self)? + "\n")?;
        std::fs::rename(&partial, path).with_context(|| format!("cannot write {}", path.display()))
    }
}

pub fn read_run_info(dir: &Path) -> anyhow::Result<RunInfo> {
    let path = dir.join("run.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a run.json", path.display()))
}

/// Resolve the inputs, then launch, watch, shut down and report.
pub fn run(args: &SupervisorRunArgs) -> anyhow::Result<i32> {
    let mut resolved = args.run.resolve()?;
    let choice = args.scheduler.choice(SchedulerKind::Fuzzy)?;
    let schedule = GainSchedule::resolve(&choice, &mut resolved)?;

    let stack = stack::launch(args, &resolved, &schedule)?;
    let run_id = stack.run_id.clone();
    let exit_code = watch_and_report(args, &resolved, schedule, stack);
    // The stack (our node, and the children) is gone: nothing of the run may stay behind.
    let left = ipc::remove_run_leftovers(&run_id);
    if !left.is_empty() {
        tracing::warn!("run {run_id} left {} files behind: {left:?}", left.len());
    }
    exit_code
}

fn watch_and_report(
    args: &SupervisorRunArgs,
    resolved: &contract::ResolvedRun,
    schedule: GainSchedule,
    mut stack: stack::Stack,
) -> anyhow::Result<i32> {
    let mut collector = collector::Collector::new(resolved, stack.recorder.take(), schedule);
    let policy = watch::WatchPolicy::new(args, resolved, collector.scheduling.schedule());
    let end = watch::watch(&mut stack, &mut collector, &policy)?;
    let counts = shutdown::shutdown(&mut stack, &mut collector, &end)?;
    let report = report::write_report(args, &stack, collector, &end, counts)?;
    Ok(report.outcome.status.exit_code())
}
