//! The `tuner` command line: argument types shared with the supervisor, and exit codes.

use crate::output::{run_directory, write_run, OutputOptions};
use crate::simulation::{simulate, SimulationSetup};
use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use controller::LawKind;
use shared::{ConfigError, GainFile, GainSet, Metrics, Report, Scenario, Status};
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
}

/// What to run: scenario, law and gains. The supervisor's `run` takes the same flags.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// A built-in scenario (paper, paper-disturbed, slalom, slalom-disturbed) or a TOML file.
    #[arg(long, default_value = "slalom-disturbed")]
    pub scenario: String,
    /// Control law: sc, sc-discrete, pi or smc.
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    /// Gains as k1,k2,t1,t2 (default 455,497,0.004,0.003).
    #[arg(long, conflicts_with = "gains_file")]
    pub gains: Option<String>,
    /// A gain file (TOML with k1, k2, t1, t2 and an optional source), e.g. from `tuner gwo`.
    #[arg(long)]
    pub gains_file: Option<PathBuf>,
    /// Override the scenario's horizon (s).
    #[arg(long)]
    pub duration: Option<f64>,
}

/// The inputs of a run, resolved and validated.
#[derive(Debug, Clone)]
pub struct ResolvedRun {
    pub scenario: Scenario,
    pub law: LawKind,
    pub gains: GainSet,
    /// Where the gains came from (`default`, `command line`, a file's `source`).
    pub gain_source: String,
}

const COMMAND_LINE: &str = "command line";

impl RunArgs {
    /// Loads and validates everything before anything starts; errors name the file and field.
    pub fn resolve(&self) -> Result<ResolvedRun, ConfigError> {
        let mut scenario = Scenario::resolve(&self.scenario)?;
        if let Some(duration) = self.duration {
            if !(duration.is_finite() && duration > 0.0) {
                return Err(ConfigError::new(
                    COMMAND_LINE,
                    "--duration",
                    format!("is {duration}; it must be a finite number of seconds > 0"),
                ));
            }
            if duration < scenario.dt_s {
                return Err(ConfigError::new(
                    COMMAND_LINE,
                    "--duration",
                    format!("is shorter than one period ({} s)", scenario.dt_s),
                ));
            }
            scenario.duration_s = duration;
        }
        let (gains, gain_source) = match (&self.gains, &self.gains_file) {
            (Some(list), _) => (
                GainSet::parse_list(list).map_err(|e| {
                    ConfigError::new(COMMAND_LINE, format!("--gains {}", e.field), e.reason)
                })?,
                "command line".to_string(),
            ),
            (None, Some(path)) => {
                let file = GainFile::load(path)?;
                let source = file
                    .source
                    .clone()
                    .unwrap_or_else(|| path.display().to_string());
                (file.gains(), source)
            }
            (None, None) => (
                GainSet::PAPER_DEFAULT,
                "default (paper Tab. 3, GWO/TISE)".to_string(),
            ),
        };
        let file = match (&self.gains, &self.gains_file) {
            (None, Some(path)) => path.display().to_string(),
            _ => COMMAND_LINE.to_string(),
        };
        controller::validate_gains(self.law, &gains, scenario.dt_s).map_err(|e| e.in_file(file))?;
        Ok(ResolvedRun {
            scenario,
            law: self.law,
            gains,
            gain_source,
        })
    }
}

#[derive(Debug, Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunArgs,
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

pub use shared::exit_code_for;

/// Runs a parsed command line and returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Sim(args) => sim(args),
        Command::Table(args) => crate::table::run(&args),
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
        faults: Vec::new(),
        gain_sets: vec![shared::report::GainSetUse {
            id: 0,
            from_s: 0.0,
            gains: resolved.gains,
            source: resolved.gain_source.clone(),
        }],
    }
}

fn sim(args: SimArgs) -> anyhow::Result<i32> {
    let resolved = args.run.resolve()?;
    let keep_rows = !args.no_trace || !args.no_plots;
    let setup = SimulationSetup {
        scenario: resolved.scenario.clone(),
        law: resolved.law,
        gains: resolved.gains,
        record_trace: keep_rows,
    };
    let dir = run_directory(
        args.out.as_deref(),
        &format!("sim-{}", resolved.scenario.name),
    )?;
    let run = simulate(&setup)?;
    let report = offline_report(&resolved, run.outcome.clone(), run.metrics, run.cycles);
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
    println!("run folder: {}", files.dir.display());
    if report.outcome.status != Status::Completed {
        eprintln!("error: {}", report.outcome.message);
    }
    Ok(report.outcome.status.exit_code())
}

/// The short table printed after every run.
pub fn print_summary(report: &Report) {
    let m = &report.metrics;
    println!(
        "{} | law {} | {} | gains {} | outcome {} after {} periods ({:.3} s)",
        report.scenario,
        report.law,
        report.scheduler,
        report.initial_gains,
        serde_json::to_value(report.outcome.status)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default(),
        report.cycles,
        report.outcome.t_s
    );
    println!(
        "{:<8} {:>11} {:>11} {:>11} {:>11} {:>11} {:>11} {:>9} {:>9}",
        "channel", "mean|e|", "max|e|", "ISE", "ITSE", "IAE", "ITAE", "rise s", "settle s"
    );
    for (name, c) in [("v", &m.v), ("psi_dot", &m.psi_dot)] {
        println!(
            "{:<8} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e} {:>9} {:>9}",
            name,
            c.mean_abs_error,
            c.max_abs_error,
            c.ise,
            c.itse,
            c.iae,
            c.itae,
            optional_seconds(c.rise_time_s),
            optional_seconds(c.settling_time_s)
        );
    }
    println!(
        "torque peak [{:.4e}, {:.4e}] N·m, total variation [{:.4e}, {:.4e}] N·m/s, Lyapunov {:.3e} -> {:.3e}",
        m.torque.peak[0],
        m.torque.peak[1],
        m.torque.total_variation_per_s[0],
        m.torque.total_variation_per_s[1],
        m.lyapunov.initial,
        m.lyapunov.final_value
    );
}

pub fn optional_seconds(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.3}"))
        .unwrap_or_else(|| "-".to_string())
}
