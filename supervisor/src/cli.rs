//! The `supervisor` command line.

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
    Run(crate::run::SupervisorRunArgs),
    /// Fault cycles for N minutes: run after run with random (seeded) fault plans, every run
    /// checked for completion, lost samples, NaN, and detection and recovery of every fault.
    Soak(crate::soak::SoakArgs),
    /// Hand a gain set to a running stack (bumpless by default).
    Gains(crate::handover::GainsArgs),
    /// The plant process (what `run` starts; the `plant` binary does the same).
    #[command(hide = true)]
    Plant(plant::process::PlantArgs),
    /// The controller process (what `run` starts; the `controller` binary does the same).
    #[command(hide = true)]
    Controller(controller::process::ControllerArgs),
}

pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Run(args) => crate::run::run(&args),
        Command::Soak(args) => crate::soak::run(&args),
        Command::Gains(args) => crate::handover::run(&args),
        Command::Plant(args) => plant::process::run(&args),
        Command::Controller(args) => controller::process::run(&args),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::launch::process_command;
    use controller::process::ControllerArgs;
    use plant::process::{Mode, PlantArgs};

    /// What the child parses from the argv the supervisor builds.
    fn as_child(role: &str, args: Vec<String>) -> Command {
        let argv = process_command(role, args).unwrap().args;
        let argv = std::iter::once("supervisor".to_string()).chain(argv);
        Cli::try_parse_from(argv).unwrap().command
    }

    #[test]
    fn the_plant_parses_the_argv_the_supervisor_builds() {
        let defaults = PlantArgs::for_run("r1", "slalom");
        let changed = PlantArgs {
            mode: Mode::Lockstep,
            spin_us: 50,
            failsafe_after: 7,
            handshake_timeout_ms: 1234,
            torque_timeout_ms: 99,
            rt: true,
            rt_priority: 12,
            cpu: Some(1),
            supervisor_pid: Some(4321),
            ..PlantArgs::for_run("r2", "/tmp/a scenario.toml")
        };
        for args in [defaults, changed] {
            match as_child("plant", args.to_args()) {
                Command::Plant(parsed) => assert_eq!(parsed, args),
                other => panic!("parsed as {other:?}"),
            }
        }
    }

    #[test]
    fn the_controller_parses_the_argv_the_supervisor_builds() {
        let defaults = ControllerArgs::for_run("r1", "slalom");
        let changed = ControllerArgs {
            law: shared::LawKind::ScDiscrete,
            gains: shared::GainSet::new(1.0 / 3.0, 2.5e-7, 0.1, 17.0).to_list(),
            await_scheduled_gains: true,
            rt: true,
            rt_priority: 3,
            cpu: Some(0),
            supervisor_pid: Some(4321),
            ..ControllerArgs::for_run("r2", "paper")
        };
        for args in [defaults, changed] {
            match as_child("controller", args.to_args()) {
                Command::Controller(parsed) => assert_eq!(parsed, args),
                other => panic!("parsed as {other:?}"),
            }
        }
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
        assert_eq!(live.live.as_deref(), Some(crate::live::DEFAULT_ADDR));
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
        let gains = shared::GainSet::new(1.0 / 3.0, std::f64::consts::PI, 1e-300, 0.1 + 0.2);
        assert_eq!(
            shared::GainSet::parse_list(&gains.to_list()).unwrap(),
            gains
        );
    }
}
