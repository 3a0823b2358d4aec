//! The `tuner` command line. The run flags it shares with `supervisor run` are
//! [`flags::run::RunArgs`] and [`flags::run::SchedulerArgs`].

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use contract::{SchedulerKind, Status};
use controller::GainSchedule;
use flags::{RunArgs, SchedulerArgs};
use output::{print_faults, print_summary, run_directory, write_run, OutputOptions};
use std::path::PathBuf;
use tuner_core::simulation::{simulate, SimulationSetup};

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
    Gwo(tuner_core::commands::GwoArgs),
    /// Run the optimiser on a reference function F1-F7 of the GWO paper and print JSON.
    GwoBenchmark(tuner_core::commands::GwoBenchmarkArgs),
    /// Print the IT2 fuzzy scheduler's inference for one pair of errors as JSON.
    FuzzyEval(tuner_core::commands::FuzzyEvalArgs),
    /// Tab. 3 as a product feature: manual, GWO-tuned and fuzzy-scheduled gains on the nominal
    /// and the disturbed scenario, as markdown, JSON and overlay plots.
    Compare(tuner_core::compare::CompareArgs),
    /// Feed a recorded run's states to the controller code and compare its torques with the
    /// recorded ones (bit for bit by default); exit 1 if they differ.
    Replay(tuner_core::replay::ReplayArgs),
    /// Monte Carlo over model uncertainty: every gain source on the same N draws of the plant,
    /// disturbance, sensors, torque delay and initial state; statistics, worst draws, box plots.
    Sweep(tuner_core::sweep::SweepCommand),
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
        Command::Table(args) => tuner_core::table::run(&args.scenario, args.json),
        Command::Gwo(args) => tuner_core::commands::gwo(&args),
        Command::GwoBenchmark(args) => tuner_core::commands::gwo_benchmark(&args),
        Command::FuzzyEval(args) => tuner_core::commands::fuzzy_eval(&args),
        Command::Compare(args) => tuner_core::compare::run(&args),
        Command::Sweep(args) => tuner_core::sweep::run(&args),
        Command::Replay(args) => tuner_core::replay::run(&args),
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
    let mut report = tuner_core::simulation::offline_report(
        &resolved,
        run.outcome.clone(),
        run.metrics,
        run.cycles,
    );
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
