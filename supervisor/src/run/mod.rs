//! `supervisor run`: the main job. Launches plant and controller for one scenario, watches them,
//! records every sample to MCAP, measures timing, and writes the run folder.
//!
//! What it is asked is a [`RunPlan`], resolved before anything starts. Four steps, one module
//! each: [`stack`] (run folder, recorder, children, handshake), [`watch`] (drain the services,
//! inject the fault plan, restart a dead controller), [`shutdown`] (stop the children and drain
//! what they still send), [`report`] (report.json, trace.csv, plots, the printed summary). What
//! the supervisor keeps while it watches is a [`collector::Collector`] made of one part per
//! concern: recording, gain scheduling, fault tracking, timing and progress.
//!
//! The supervisor is never on the loop's critical path: plant and controller talk directly, the
//! supervisor only listens (and, with the fuzzy scheduler, sends gain sets), and its recording
//! goes through a lock-free queue to a writer thread.

pub mod collector;
pub mod fault_tracking;
pub mod loop_timing;
pub mod plan;
pub mod progress;
pub mod recording;
pub mod report;
pub mod run_info;
pub mod scheduling;
pub mod shutdown;
pub mod stack;
pub mod watch;

pub use plan::{ControllerProgram, RestartPolicy, RunPlan, StackPlan, DEFAULT_MAX_RESTARTS};
pub use run_info::{read_run_info, RunInfo};

/// Launch, watch, shut down and report.
pub fn run(plan: RunPlan) -> anyhow::Result<i32> {
    let stack = stack::launch(&plan.stack, &plan.resolved, &plan.schedule)?;
    let run_id = stack.run_id.clone();
    let exit_code = watch_and_report(plan, stack);
    // The stack (our node, and the children) is gone: nothing of the run may stay behind.
    let left = ipc::remove_run_leftovers(&run_id);
    if !left.is_empty() {
        tracing::warn!("run {run_id} left {} files behind: {left:?}", left.len());
    }
    exit_code
}

fn watch_and_report(plan: RunPlan, mut stack: stack::Stack) -> anyhow::Result<i32> {
    let RunPlan {
        resolved,
        schedule,
        stack: stack_plan,
        restart,
        outputs,
    } = plan;
    let mut collector = collector::Collector::new(&resolved, stack.recorder.take(), schedule);
    let policy = watch::WatchPolicy::new(restart, &resolved, collector.scheduling.schedule());
    let end = watch::watch(&mut stack, &mut collector, &policy)?;
    let counts = shutdown::shutdown(&mut stack, &mut collector, &end)?;
    let report = report::write_report(stack_plan.mode, outputs, &stack, collector, &end, counts)?;
    Ok(report.outcome.status.exit_code())
}
