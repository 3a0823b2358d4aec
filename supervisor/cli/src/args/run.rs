//! `supervisor run`: its flags, resolved into a [`RunPlan`] before anything starts.

use super::live::LiveArgs;
use clap::Args;
use contract::{ConfigError, SchedulerKind};
use controller::GainSchedule;
use flags::{whole, ControllerCommandArgs, RunArgs, SchedulerArgs};
use output::OutputOptions;
use plant_process::Mode;
use std::path::PathBuf;
use std::time::Duration;
use supervisor_core::run::{
    ControllerProgram, RestartPolicy, RunPlan, StackPlan, DEFAULT_MAX_RESTARTS,
};

#[derive(Debug, Clone, Args)]
pub struct SupervisorRunArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// The gain scheduler; the IT2 fuzzy scheduler unless `--fixed` (or `--scheduler fixed`).
    #[command(flatten)]
    pub scheduler: SchedulerArgs,
    /// realtime: simulated time follows the wall clock; lockstep: deterministic, equal to `tuner sim`.
    #[arg(long, default_value = "realtime", value_name = "realtime|lockstep")]
    pub mode: Mode,
    /// Output folder (default: runs/run-<scenario>-<time>-<pid>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Ask for SCHED_FIFO, CPU affinity and mlockall for every process, and report what was granted.
    #[arg(long)]
    pub rt: bool,
    /// The plant busy-waits the last microseconds before each deadline.
    #[arg(long, default_value_t = 0, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub spin_us: u64,
    /// The plant brakes on its own after this many on-time cycles without fresh torque.
    #[arg(long, default_value_t = plant::DEFAULT_FAILSAFE_AFTER, value_parser = whole::<u32>, allow_negative_numbers = true)]
    pub failsafe_after: u32,
    #[arg(long)]
    pub no_plots: bool,
    #[arg(long)]
    pub no_trace: bool,
    /// Do not record run.mcap (to measure what recording costs). The live view is fed by the
    /// recorder, so not with `--live`.
    #[arg(long, conflicts_with = "live")]
    pub no_mcap: bool,
    /// How often a controller that dies mid-run is restarted.
    #[arg(long, default_value_t = DEFAULT_MAX_RESTARTS, value_parser = whole::<u32>, allow_negative_numbers = true)]
    pub max_restarts: u32,
    /// Wait before the first restart (ms); doubled for each further one.
    #[arg(long, default_value_t = 20, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub restart_backoff_ms: u64,
    #[command(flatten)]
    pub live: LiveArgs,
    #[command(flatten)]
    pub controller: ControllerCommandArgs,
}

impl SupervisorRunArgs {
    /// Scenario, gains and schedule, then the controller command and the live address: each
    /// loaded and checked, in this order, before anything is created.
    pub fn plan(&self) -> Result<RunPlan, ConfigError> {
        let mut resolved = self.run.resolve()?;
        let choice = self.scheduler.choice(SchedulerKind::Fuzzy)?;
        let schedule = GainSchedule::resolve(&choice, &mut resolved)?;
        // argv() is `Some` exactly when `--controller-cmd` is given.
        let controller = match (self.controller.argv()?, &self.controller.controller_cmd) {
            (Some(argv), Some(command)) => ControllerProgram::Foreign {
                command: command.clone(),
                argv,
            },
            _ => ControllerProgram::Ours,
        };
        let live = self.live.resolve()?;
        Ok(RunPlan {
            resolved,
            schedule,
            stack: StackPlan {
                mode: self.mode,
                out: self.out.clone(),
                rt: self.rt,
                spin_us: self.spin_us,
                failsafe_after: self.failsafe_after,
                mcap: !self.no_mcap,
                live,
                controller,
            },
            restart: RestartPolicy {
                max_restarts: self.max_restarts,
                backoff: Duration::from_millis(self.restart_backoff_ms),
            },
            outputs: OutputOptions {
                trace: !self.no_trace,
                plots: !self.no_plots,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Run {
        #[command(flatten)]
        args: SupervisorRunArgs,
    }

    fn plan(args: &[&str]) -> RunPlan {
        let argv = std::iter::once("run").chain(args.iter().copied());
        Run::try_parse_from(argv).unwrap().args.plan().unwrap()
    }

    #[test]
    fn every_flag_reaches_its_field_of_the_plan() {
        let defaults = plan(&[]);
        assert_eq!(defaults.schedule.kind(), SchedulerKind::Fuzzy);
        assert_eq!(defaults.stack.mode, Mode::Realtime);
        assert_eq!(defaults.stack.controller, ControllerProgram::Ours);
        assert!(defaults.stack.mcap && defaults.stack.live.is_none() && !defaults.stack.rt);
        assert!(defaults.outputs.trace && defaults.outputs.plots);
        assert_eq!(defaults.restart.max_restarts, DEFAULT_MAX_RESTARTS);
        assert_eq!(defaults.restart.backoff, Duration::from_millis(20));

        let given = plan(&[
            "--fixed",
            "--mode",
            "lockstep",
            "--duration",
            "1.5",
            "--out",
            "/tmp/somewhere",
            "--rt",
            "--spin-us",
            "30",
            "--failsafe-after",
            "9",
            "--no-plots",
            "--no-trace",
            "--no-mcap",
            "--max-restarts",
            "5",
            "--restart-backoff-ms",
            "7",
            "--controller-cmd",
            "sh -c 'exec true'",
        ]);
        assert_eq!(given.schedule.kind(), SchedulerKind::Fixed);
        assert_eq!(given.resolved.scenario.duration_s, 1.5);
        let stack = &given.stack;
        assert_eq!(stack.mode, Mode::Lockstep);
        assert_eq!(
            stack.out.as_deref(),
            Some(std::path::Path::new("/tmp/somewhere"))
        );
        assert!(stack.rt && !stack.mcap);
        assert_eq!((stack.spin_us, stack.failsafe_after), (30, 9));
        assert_eq!(
            stack.controller,
            ControllerProgram::Foreign {
                command: "sh -c 'exec true'".to_string(),
                argv: vec!["sh".into(), "-c".into(), "exec true".into()],
            }
        );
        assert!(!given.outputs.trace && !given.outputs.plots);
        assert_eq!(given.restart.max_restarts, 5);
        assert_eq!(given.restart.backoff, Duration::from_millis(7));

        let live = plan(&["--live", "127.0.0.1:0", "--live-rate", "50"]);
        let options = live.stack.live.unwrap();
        assert_eq!((options.addr.port(), options.rate_hz), (0, Some(50.0)));
    }
}
