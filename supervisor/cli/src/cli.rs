//! The `supervisor` command line.

use crate::args::gains::GainsArgs;
use crate::args::run::SupervisorRunArgs;
use crate::args::soak::SoakArgs;
use crate::processes::{ControllerFlags, PlantFlags};
use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "supervisor",
    version,
    about = "Runs the CLMR control stack: plant and controller processes over iceoryx2 at 1 kHz"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Launch plant and controller, run a scenario, record run.mcap and write the run folder.
    Run(SupervisorRunArgs),
    /// Fault cycles for N minutes: run after run with random (seeded) fault plans, every run
    /// checked for completion, lost samples, NaN, and detection and recovery of every fault.
    Soak(SoakArgs),
    /// Hand a gain set to a running stack (bumpless by default).
    Gains(GainsArgs),
    /// The plant process (what `run` starts).
    #[command(hide = true)]
    Plant(PlantFlags),
    /// The controller process (what `run` starts).
    #[command(hide = true)]
    Controller(ControllerFlags),
}

pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Run(args) => supervisor_core::run::run(args.plan()?),
        Command::Soak(args) => supervisor_core::soak::run(&args.plan()?),
        Command::Gains(args) => supervisor_core::handover::run(&args.request()?),
        Command::Plant(flags) => plant_process::run(&flags.into()),
        Command::Controller(flags) => controller_process::run(&flags.into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller_process::ControllerConfig;
    use ipc::ProcessOptions;
    use plant_process::{Mode, PlantConfig};
    use supervisor_core::child_process::process_command;

    /// What the child parses from the argv the supervisor builds.
    fn as_child(role: &str, args: Vec<String>) -> Command {
        let argv = process_command(role, args).unwrap().args;
        let argv = std::iter::once("supervisor".to_string()).chain(argv);
        Cli::try_parse_from(argv).unwrap().command
    }

    #[test]
    fn the_plant_parses_the_argv_the_supervisor_builds() {
        let defaults = PlantConfig::for_run("r1", "slalom");
        let changed = PlantConfig {
            mode: Mode::Lockstep,
            spin_us: 50,
            failsafe_after: 7,
            handshake_timeout_ms: 1234,
            torque_timeout_ms: 99,
            process: ProcessOptions {
                rt: true,
                rt_priority: 12,
                cpu: Some(1),
                supervisor_pid: Some(4321),
            },
            ..PlantConfig::for_run("r2", "/tmp/a scenario.toml")
        };
        for args in [defaults, changed] {
            match as_child("plant", args.to_args()) {
                Command::Plant(parsed) => assert_eq!(PlantConfig::from(parsed), args),
                other => panic!("parsed as {other:?}"),
            }
        }
    }

    #[test]
    fn the_controller_parses_the_argv_the_supervisor_builds() {
        let defaults = ControllerConfig::for_run("r1", "slalom");
        let changed = ControllerConfig {
            law: contract::LawKind::ScDiscrete,
            gains: contract::GainSet::new(1.0 / 3.0, 2.5e-7, 0.1, 17.0).to_list(),
            await_scheduled_gains: true,
            process: ProcessOptions {
                rt: true,
                rt_priority: 3,
                cpu: Some(0),
                supervisor_pid: Some(4321),
            },
            ..ControllerConfig::for_run("r2", "paper")
        };
        for args in [defaults, changed] {
            match as_child("controller", args.to_args()) {
                Command::Controller(parsed) => assert_eq!(ControllerConfig::from(parsed), args),
                other => panic!("parsed as {other:?}"),
            }
        }
    }

    /// `--minutes -1` reaches our check (which names the flag) instead of clap's "unexpected
    /// argument": every flag that takes a number takes a negative one.
    #[test]
    fn every_numeric_flag_takes_a_negative_value() {
        use clap::CommandFactory;
        let not_numeric = [
            "scenario",
            "law",
            "mode",
            "scheduler",
            "out",
            "run",
            "run-id",
            "gains-file",
            "faults",
            "fuzzy-config",
            "kinds",
            "live",
            "controller-cmd",
        ];
        let refusing =
            flags::numbers::refusing_negative_values(&Cli::command(), &not_numeric, &["gains"]);
        assert_eq!(refusing, Vec::<String>::new());
    }

    #[test]
    fn a_negative_number_reaches_the_check_that_names_its_flag() {
        let parse = |args: &[&str]| {
            let argv = ["supervisor", "soak"].iter().chain(args).copied();
            match Cli::try_parse_from(argv).map(|c| c.command) {
                Ok(Command::Soak(soak)) => soak.plan().map(|_| ()).map_err(|e| e.to_string()),
                Ok(other) => panic!("parsed as {other:?}"),
                Err(e) => Err(e.to_string()),
            }
        };
        assert_eq!(
            parse(&["--minutes", "-1"]).unwrap_err(),
            "command line: field `--minutes`: is -1; it must be a finite number > 0"
        );
        let err = parse(&["--minutes", "1", "--seed", "-1"]).unwrap_err();
        assert!(
            err.starts_with(
                "error: invalid value '-1' for '--seed <SEED>': it must be a whole number >= 0"
            ),
            "{err}"
        );
    }

    #[test]
    fn the_command_line_is_well_formed() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }

    #[test]
    fn live_takes_an_optional_address_and_refuses_no_mcap() {
        let parse = |args: &[&str]| {
            let argv = ["supervisor", "run"].iter().chain(args).copied();
            match Cli::try_parse_from(argv).map(|c| c.command) {
                Ok(Command::Run(run)) => Ok(run.live),
                Ok(other) => panic!("parsed as {other:?}"),
                Err(e) => Err(e.kind()),
            }
        };
        let live = parse(&["--live", "--fixed"]).unwrap();
        assert_eq!(live.live.as_deref(), Some(crate::args::live::DEFAULT_ADDR));
        let live = parse(&["--live", "0.0.0.0:9000", "--live-rate", "50"]).unwrap();
        assert_eq!(
            (live.live.as_deref(), live.live_rate),
            (Some("0.0.0.0:9000"), Some(50.0))
        );
        assert_eq!(parse(&[]).unwrap().live, None);
        assert_eq!(
            parse(&["--live", "--no-mcap"]).unwrap_err(),
            clap::error::ErrorKind::ArgumentConflict
        );
        assert_eq!(
            parse(&["--live-rate", "50"]).unwrap_err(),
            clap::error::ErrorKind::MissingRequiredArgument
        );
    }

    #[test]
    fn gains_survive_the_command_line_to_the_last_bit() {
        let gains = contract::GainSet::new(1.0 / 3.0, std::f64::consts::PI, 1e-300, 0.1 + 0.2);
        assert_eq!(
            contract::GainSet::parse_list(&gains.to_list()).unwrap(),
            gains
        );
    }
}
