//! The `tuner` command line. The run flags it shares with `supervisor run` are
//! [`shared::output::RunArgs`] and [`shared::output::SchedulerArgs`].

use crate::simulation::{simulate, SimulationSetup};
use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use controller::GainSchedule;
use shared::output::{
    print_faults, print_summary, run_directory, write_run, OutputOptions, RunArgs, SchedulerArgs,
};
use shared::{Metrics, Report, ResolvedRun, SchedulerKind, Status};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "tuner",
    version,
    about = "Offline simulation and tuning of the CLMR synergetic controller"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate one closed-loop run offline and write report.json, trace.csv and plots.
    Sim(SimArgs),
    /// Rerun the seven gain sets of the paper's Tab. 3 and show our numbers beside the paper's.
    Table(TableArgs),
    /// Tune k1, k2, T1, T2 with the grey wolf optimiser on one criterion and write a gain file.
    Gwo(crate::commands::GwoArgs),
    /// Run the optimiser on a reference function F1-F7 of the GWO paper and print JSON.
    GwoBenchmark(crate::commands::GwoBenchmarkArgs),
    /// Print the IT2 fuzzy scheduler's inference for one pair of errors as JSON.
    FuzzyEval(crate::commands::FuzzyEvalArgs),
    /// Tab. 3 as a product feature: manual, GWO-tuned and fuzzy-scheduled gains on the nominal
    /// and the disturbed scenario, as markdown, JSON and overlay plots.
    Compare(crate::compare::CompareArgs),
    /// Feed a recorded run's states to the controller code and compare its torques with the
    /// recorded ones (bit for bit by default); exit 1 if they differ.
    Replay(crate::replay::ReplayArgs),
    /// Monte Carlo over model uncertainty: every gain source on the same N draws of the plant,
    /// disturbance, sensors, torque delay and initial state; statistics, worst draws, box plots.
    Sweep(crate::sweep::SweepCommand),
}

#[derive(Debug, Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub scheduler: SchedulerArgs,
    /// Output folder (default: runs/sim-<scenario>-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Do not write trace.csv.
    #[arg(long)]
    pub no_trace: bool,
}

#[derive(Debug, Args)]
pub struct TableArgs {
    /// Scenario to run the gain sets on (the paper's own, by default).
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs a parsed command line and returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Sim(args) => sim(args),
        Command::Table(args) => crate::table::run(&args),
        Command::Gwo(args) => crate::commands::gwo(&args),
        Command::GwoBenchmark(args) => crate::commands::gwo_benchmark(&args),
        Command::FuzzyEval(args) => crate::commands::fuzzy_eval(&args),
        Command::Compare(args) => crate::compare::run(&args),
        Command::Sweep(args) => crate::sweep::run(&args),
        Command::Replay(args) => crate::replay::run(&args),
    }
}

/// Builds the report of an offline run.
pub fn offline_report(
    resolved: &ResolvedRun,
    outcome: shared::Outcome,
    metrics: Metrics,
    cycles: u64,
) -> Report {
    Report {
        scenario: resolved.scenario.name.clone(),
        law: resolved.law.name().to_string(),
        scheduler: "fixed".to_string(),
        mode: "offline".to_string(),
        dt_s: resolved.scenario.dt_s,
        duration_s: resolved.scenario.duration_s,
        cycles,
        initial_gains: resolved.gains,
        outcome,
        metrics,
        timing: None,
        samples: None,
        live: None,
        rejected: None,
        faults: Vec::new(),
        gain_sets: vec![shared::contract::report::GainSetUse {
            id: 0,
            from_s: 0.0,
            gains: resolved.gains,
            source: resolved.gain_source.clone(),
        }],
    }
}

fn sim(args: SimArgs) -> anyhow::Result<i32> {
    let mut resolved = args.run.resolve()?;
    let schedule =
        GainSchedule::resolve(&args.scheduler.choice(SchedulerKind::Fixed)?, &mut resolved)?;
    let keep_rows = !args.no_trace || !args.no_plots;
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
    let dir = run_directory(args.out.as_deref(), &label)?;
    let run = simulate(&setup)?;
    let mut report = offline_report(&resolved, run.outcome.clone(), run.metrics, run.cycles);
    report.scheduler = scheduler.to_string();
    report.faults = run.faults.clone();
    report
        .gain_sets
        .extend(setup.schedule.scheduled_use(&resolved.scenario));
    let files = write_run(
        &dir,
        &report,
        &run.trace,
        OutputOptions {
            trace: !args.no_trace,
            plots: !args.no_plots,
        },
    )
    .context("writing the run's files")?;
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
