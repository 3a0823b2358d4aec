//! `tuner sim`: one closed-loop run offline, its run folder, and its summary on stdout.

use crate::simulation::{offline_report, simulate, SimulationSetup};
use anyhow::Context;
use contract::{ResolvedRun, Status};
use controller::GainSchedule;
use output::{print_faults, print_summary, run_directory, write_run, OutputOptions};
use std::path::PathBuf;

/// `tuner sim`, resolved.
#[derive(Debug, Clone)]
pub struct SimRequest {
    /// The run, with the initial gains the schedule starts from.
    pub run: ResolvedRun,
    pub schedule: GainSchedule,
    /// The run folder (default: runs/sim-<scenario>-<time>-<pid>).
    pub out: Option<PathBuf>,
    /// Whether trace.csv and the plots are written.
    pub output: OutputOptions,
}

/// Runs `tuner sim`: the exit code of the run's outcome.
pub fn run(request: &SimRequest) -> anyhow::Result<i32> {
    let resolved = &request.run;
    let schedule = request.schedule.clone();
    let keep_rows = request.output.trace || request.output.plots;
    let scheduler = schedule.name();
    let setup = SimulationSetup {
        scenario: resolved.scenario.clone(),
        law: resolved.law,
        gains: resolved.gains,
        schedule,
        record_trace: keep_rows,
    };
    let label = match setup.schedule {
        GainSchedule::Fixed => format!("sim-{}", resolved.scenario.name),
        GainSchedule::Fuzzy(_) => format!("sim-{}-fuzzy", resolved.scenario.name),
    };
    let process_faults: Vec<&str> = resolved
        .scenario
        .fault
        .iter()
        .filter(|f| !f.is_physics())
        .map(|f| f.name())
        .collect();
    if !process_faults.is_empty() {
        tracing::warn!(
            "offline runs have no processes to fault: {} left out (run them with `supervisor run`)",
            process_faults.join(", ")
        );
    }
    let dir = run_directory(request.out.as_deref(), &label)?;
    let run = simulate(&setup)?;
    let mut report = offline_report(resolved, run.outcome.clone(), run.metrics, run.cycles);
    report.scheduler = scheduler.to_string();
    report.faults = run.faults.clone();
    report
        .gain_sets
        .extend(setup.schedule.scheduled_use(&resolved.scenario));
    let files =
        write_run(&dir, &report, &run.trace, request.output).context("writing the run's files")?;
    print_summary(&report);
    print_faults(&report.faults);
    if let GainSchedule::Fuzzy(_) = setup.schedule {
        println!(
            "fuzzy scheduler: {} gain sets applied, {} refused (the trace's k1,k2,t1,t2 hold each cycle's gains)",
            run.gain_updates.applied, run.gain_updates.refused
        );
    }
    println!("run folder: {}", files.dir.display());
    if report.outcome.status != Status::Completed {
        eprintln!("error: {}", report.outcome.message);
    }
    Ok(report.outcome.status.exit_code())
}
