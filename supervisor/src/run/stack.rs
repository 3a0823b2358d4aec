//! Step 1: the run folder, the recorder, the children and the start-up handshake.

use super::{RunInfo, SupervisorRunArgs};
use crate::child_process::{process_command, ChildProcess, ProcessCommand};
use crate::live::{LiveFeed, LiveServer};
use crate::recorder::{MessageSink, Recorder, RecorderOptions};
use anyhow::Context;
use contract::report::RealtimeGranted;
use contract::ResolvedRun;
use controller::GainSchedule;
use controller_process::ControllerConfig;
use ipc::controller_env::ControllerEnvironment;
use ipc::ProcessOptions;
use ipc::{self, Role, RunId, StackNode, SupervisorPorts};
use output::run_directory;
use plant_process::{Mode, PlantConfig};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A launched stack: its folder, the supervisor's ports and the two children.
pub struct Stack {
    pub dir: PathBuf,
    pub run_id: RunId,
    pub node: StackNode,
    pub ports: SupervisorPorts,
    pub children: Children,
    /// Taken by the collector once the watch starts.
    pub recorder: Option<Recorder>,
    /// What the supervisor itself was granted with `--rt`.
    pub granted: RealtimeGranted,
    /// The live server (`--live`), finished after the recorder.
    pub live: Option<LiveServer>,
}

/// The two child processes, and what it takes to start the controller again.
pub struct Children {
    pub plant: ChildProcess,
    pub controller: ChildProcess,
    /// What starts the controller (again, after a crash): ours, or `--controller-cmd`'s.
    pub controller_command: ProcessCommand,
    /// What run.json says; rewritten with a restarted controller's pid.
    pub info: RunInfo,
    pub info_path: PathBuf,
}

pub fn launch(
    args: &SupervisorRunArgs,
    resolved: &ResolvedRun,
    schedule: &GainSchedule,
) -> anyhow::Result<Stack> {
    // Before anything is created: a bad controller command, a bad address or a port in use is
    // bad input (exit 2).
    let foreign_controller = args.controller.argv()?;
    let (live, live_feed) = match args.live.resolve()? {
        Some(options) => {
            let (server, feed) = LiveServer::start(&options)?;
            eprintln!(
                "live: ws://{} (in Foxglove: Open connection)",
                server.addr()
            );
            (Some(server), Some(feed))
        }
        None => (None, None),
    };
    let run_id = RunId::generate();
    let dir = run_directory(
        args.out.as_deref(),
        &format!("run-{}", resolved.scenario.name),
    )?;
    // The children read the whole scenario, fault plan included, from the run folder.
    let scenario_toml = toml::to_string(&resolved.scenario).context("serialising the scenario")?;
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, &scenario_toml)
        .with_context(|| format!("cannot write {}", scenario_path.display()))?;

    let node = ipc::create_node(&run_id, Role::Supervisor)?;
    // Plant and controller share the last CPU, the supervisor takes the first; counted before
    // the supervisor pins itself, which narrows what available_parallelism reports.
    let child_cpu = std::thread::available_parallelism()
        .map(|n| n.get() - 1)
        .unwrap_or(0);
    let granted = if args.rt {
        ipc::os::realtime::request_realtime(40, Some(0))
    } else {
        RealtimeGranted::default()
    };
    let recorder = if args.no_mcap {
        None
    } else {
        Some(start_recorder(
            args,
            resolved,
            schedule,
            &run_id,
            &scenario_toml,
            &dir,
            live_feed,
        )?)
    };

    let scenario_arg = scenario_path.display().to_string();
    let cpu = args.rt.then_some(child_cpu);
    let process = |rt_priority| ProcessOptions {
        rt: args.rt,
        rt_priority,
        cpu,
        supervisor_pid: Some(std::process::id() as i32),
    };
    let controller_args = ControllerConfig {
        law: resolved.law,
        gains: resolved.gains.to_list(),
        await_scheduled_gains: matches!(schedule, GainSchedule::Fuzzy(_))
            && args.mode == Mode::Lockstep,
        process: process(ControllerConfig::DEFAULT_RT_PRIORITY),
        ..ControllerConfig::for_run(&run_id.to_string(), &scenario_arg)
    };
    let plant_args = PlantConfig {
        mode: args.mode,
        spin_us: args.spin_us,
        failsafe_after: args.failsafe_after,
        process: process(PlantConfig::DEFAULT_RT_PRIORITY),
        ..PlantConfig::for_run(&run_id.to_string(), &scenario_arg)
    };
    // Ours and a user's controller are told the run alike and started, watched and restarted
    // by the same code: only the program differs.
    let environment = ControllerEnvironment {
        run_id: run_id.clone(),
        scenario: scenario_arg.clone(),
        mode: args.mode.name(),
        dt_s: resolved.scenario.dt_s,
        law: resolved.law,
        gains: resolved.gains,
        await_scheduled_gains: controller_args.await_scheduled_gains,
        rt: controller_args.process.rt,
        rt_priority: controller_args.process.rt_priority,
        cpu: controller_args.process.cpu,
    };
    let controller_command = match &foreign_controller {
        None => process_command("controller", controller_args.to_args())?,
        Some(argv) => ProcessCommand::foreign(argv)?,
    }
    .with_env(environment.vars());
    let plant_command = process_command("plant", plant_args.to_args())?;

    let mut controller = ChildProcess::spawn("controller", &controller_command)?;
    // The controller's ports first: iceoryx2 notifies listeners in the order they connected,
    // so the plant's every state wakes the controller before the supervisor.
    ipc::await_ports(
        &node,
        &run_id,
        ipc::role_ports(Role::Controller),
        ipc::DEFAULT_HANDSHAKE_TIMEOUT,
    )
    .map_err(|e| {
        let status = controller
            .poll()
            .map(|s| format!(" (controller: {s})"))
            .unwrap_or_default();
        anyhow::anyhow!("the controller did not open its ports: {e}{status}")
    })?;
    let ports = SupervisorPorts::open(&node, &run_id)?;
    ports.announce_ready()?;
    let plant = ChildProcess::spawn("plant", &plant_command)?;
    let info = RunInfo {
        run_id: run_id.to_string(),
        supervisor_pid: std::process::id(),
        plant_pid: plant.pid(),
        controller_pid: controller.pid(),
        scenario: resolved.scenario.name.clone(),
        mode: args.mode.name().to_string(),
        law: resolved.law.name().to_string(),
        controller_cmd: args.controller.controller_cmd.clone(),
    };
    info.write(&dir.join("run.json"))?;
    eprintln!(
        "run {} ({} mode): {}",
        run_id,
        args.mode.name(),
        dir.display()
    );
    Ok(Stack {
        dir: dir.clone(),
        run_id,
        node,
        ports,
        children: Children {
            plant,
            controller,
            controller_command,
            info,
            info_path: dir.join("run.json"),
        },
        recorder,
        granted,
        live,
    })
}

/// run.mcap, its metadata saying what ran.
fn start_recorder(
    args: &SupervisorRunArgs,
    resolved: &ResolvedRun,
    schedule: &GainSchedule,
    run_id: &RunId,
    scenario_toml: &str,
    dir: &std::path::Path,
    live: Option<LiveFeed>,
) -> anyhow::Result<Recorder> {
    let metadata = BTreeMap::from([
        ("run_id".to_string(), run_id.to_string()),
        ("scenario".to_string(), scenario_toml.to_string()),
        ("law".to_string(), resolved.law.name().to_string()),
        ("gains".to_string(), resolved.gains.to_string()),
        ("gain_source".to_string(), resolved.gain_source.clone()),
        ("mode".to_string(), args.mode.name().to_string()),
        ("scheduler".to_string(), schedule.name().to_string()),
        (
            "controller".to_string(),
            args.controller
                .controller_cmd
                .clone()
                .unwrap_or_else(|| "clmr".to_string()),
        ),
    ]);
    Ok(Recorder::start(
        &dir.join("run.mcap"),
        RecorderOptions {
            metadata,
            sink: live.map(|feed| Box::new(feed) as Box<dyn MessageSink>),
            ..Default::default()
        },
    )?)
}
