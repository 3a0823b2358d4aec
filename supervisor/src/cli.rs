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
