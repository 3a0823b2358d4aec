//! The `tuner` command line: each command's flags (in [`crate::args`]) resolved once into the
//! plain request of its command in tuner-core, which runs it and gives the exit code.

use crate::args::compare::CompareArgs;
use crate::args::fuzzy_eval::FuzzyEvalArgs;
use crate::args::gwo::GwoArgs;
use crate::args::gwo_benchmark::GwoBenchmarkArgs;
use crate::args::replay::ReplayArgs;
use crate::args::sim::SimArgs;
use crate::args::sweep::{SweepAction, SweepCommand};
use crate::args::table::TableArgs;
use clap::{Parser, Subcommand};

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
    Gwo(GwoArgs),
    /// Run the optimiser on a reference function F1-F7 of the GWO paper and print JSON.
    GwoBenchmark(GwoBenchmarkArgs),
    /// Print the IT2 fuzzy scheduler's inference for one pair of errors as JSON.
    FuzzyEval(FuzzyEvalArgs),
    /// Tab. 3 as a product feature: manual, GWO-tuned and fuzzy-scheduled gains on the nominal
    /// and the disturbed scenario, as markdown, JSON and overlay plots.
    Compare(CompareArgs),
    /// Feed a recorded run's states to the controller code and compare its torques with the
    /// recorded ones (bit for bit by default); exit 1 if they differ.
    Replay(ReplayArgs),
    /// Monte Carlo over model uncertainty: every gain source on the same N draws of the plant,
    /// disturbance, sensors, torque delay and initial state; statistics, worst draws, box plots.
    Sweep(SweepCommand),
}

/// Runs a parsed command line and returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Sim(args) => tuner_core::sim_command::run(&args.resolve()?),
        Command::Table(args) => tuner_core::table::run(&args.resolve()?),
        Command::Gwo(args) => tuner_core::gwo_command::run(&args.resolve()?),
        Command::GwoBenchmark(args) => tuner_core::gwo_benchmark::run(&args.resolve()?),
        Command::FuzzyEval(args) => tuner_core::fuzzy_eval::run(&args.resolve()?),
        Command::Compare(args) => tuner_core::compare::run(&args.resolve()?),
        Command::Replay(args) => tuner_core::replay::run(&args.resolve()?),
        Command::Sweep(command) => match &command.action {
            Some(SweepAction::Merge(args)) => tuner_core::sweep::merge(&args.resolve()),
            None => tuner_core::sweep::run(&command.args.resolve()?),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    /// `--duration -1` reaches our check (which names the flag) instead of clap's "unexpected
    /// argument": every flag that takes a number takes a negative one.
    #[test]
    fn every_numeric_flag_takes_a_negative_value() {
        let not_numeric = [
            "scenario",
            "law",
            "criterion",
            "function",
            "risk",
            "scheduler",
            "out",
            "config",
            "fuzzy-config",
            "gains-file",
            "faults",
        ];
        let lists = ["gains", "k-bounds", "t-bounds", "torque-limit", "shard"];
        let refusing =
            flags::numbers::refusing_negative_values(&Cli::command(), &not_numeric, &lists);
        assert_eq!(refusing, Vec::<String>::new());
    }

    #[test]
    fn a_negative_count_is_refused_by_its_flag() {
        let err = Cli::try_parse_from(["tuner", "gwo", "--criterion", "ise", "--wolves", "-1"])
            .unwrap_err();
        assert_eq!(err.kind(), clap::error::ErrorKind::ValueValidation);
        assert!(
            err.to_string().starts_with(
                "error: invalid value '-1' for '--wolves <WOLVES>': it must be a whole number >= 0"
            ),
            "{err}"
        );
    }

    #[test]
    fn risk_takes_its_three_names_and_only_them() {
        for (text, ok) in [
            ("mean", true),
            ("p90", true),
            ("worst", true),
            ("P90", false),
        ] {
            let parsed = Cli::try_parse_from([
                "tuner",
                "gwo",
                "--criterion",
                "ise",
                "--robust",
                "2",
                "--risk",
                text,
            ]);
            assert_eq!(parsed.is_ok(), ok, "--risk {text}");
        }
    }
}
