//! `tuner sim`: the run flags it shares with `supervisor run` ([`flags::RunArgs`],
//! [`flags::SchedulerArgs`]) and its own outputs.

use clap::Args;
use contract::{ConfigError, SchedulerKind};
use controller::GainSchedule;
use flags::{RunArgs, SchedulerArgs};
use output::OutputOptions;
use std::path::PathBuf;
use tuner_core::sim_command::SimRequest;

#[derive(Debug, Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub scheduler: SchedulerArgs,
    /// Output folder (default: runs/sim-<scenario>-<time>-<pid>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Do not write trace.csv.
    #[arg(long)]
    pub no_trace: bool,
}

impl SimArgs {
    /// The run and its schedule (a fuzzy run without given gains starts from the scheduler's).
    pub fn resolve(&self) -> Result<SimRequest, ConfigError> {
        let mut run = self.run.resolve()?;
        let schedule =
            GainSchedule::resolve(&self.scheduler.choice(SchedulerKind::Fixed)?, &mut run)?;
        Ok(SimRequest {
            run,
            schedule,
            out: self.out.clone(),
            output: OutputOptions {
                trace: !self.no_trace,
                plots: !self.no_plots,
            },
        })
    }
}
