//! Step 1: the stack launched: the run folder, the recorder, the live server, the children and
//! the start-up handshake.

use super::plan::{ControllerProgram, StackPlan};
use super::run_info::RunInfo;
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

/// Starts the stack of `plan` for the run `resolved` with the gain schedule `schedule`.
pub fn launch(
    plan: &StackPlan,
    resolved: &ResolvedRun,
    schedule: &GainSchedule,
) -> anyhow::Result<Stack> {
    // Before anything is created: a live port in use is bad input (exit 2).
    let (live, live_feed) = match &plan.live {
        Some(options) => {
            let (server, feed) = LiveServer::start(options)?;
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
        plan.out.as_deref(),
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
    let granted = if plan.rt {
        ipc::os::realtime::request_realtime(40, Some(0))
    } else {
        RealtimeGranted::default()
    };
    let recorder = if plan.mcap {
        Some(start_recorder(
            plan,
            resolved,
            schedule,
            &run_id,
            &scenario_toml,
            &dir,
            live_feed,
        )?)
    } else {
        None
    };

    let scenario_arg = scenario_path.display().to_string();
    let cpu = plan.rt.then_some(child_cpu);
    let process = |rt_priority| ProcessOptions {
        rt: plan.rt,
        rt_priority,
        cpu,
        supervisor_pid: Some(std::process::id() as i32),
    };
    let controller_config = ControllerConfig {
        law: resolved.law,
        gains: resolved.gains.to_list(),
        await_scheduled_gains: matches!(schedule, GainSchedule::Fuzzy(_))
            && plan.mode == Mode::Lockstep,
        process: process(ControllerConfig::DEFAULT_RT_PRIORITY),
        ..ControllerConfig::for_run(&run_id.to_string(), &scenario_arg)
    };
    let plant_config = PlantConfig {
        mode: plan.mode,
        spin_us: plan.spin_us,
        failsafe_after: plan.failsafe_after,
        process: process(PlantConfig::DEFAULT_RT_PRIORITY),
        ..PlantConfig::for_run(&run_id.to_string(), &scenario_arg)
    };
    // Ours and a user's controller are told the run alike and started, watched and restarted
    // by the same code: only the program differs.
    let environment = ControllerEnvironment {
        run_id: run_id.clone(),
        scenario: scenario_arg.clone(),
        mode: plan.mode.name(),
        dt_s: resolved.scenario.dt_s,
        law: resolved.law,
        gains: resolved.gains,
        await_scheduled_gains: controller_config.await_scheduled_gains,
        rt: controller_config.process.rt,
        rt_priority: controller_config.process.rt_priority,
        cpu: controller_config.process.cpu,
    };
    let controller_command = match &plan.controller {
        ControllerProgram::Ours => process_command("controller", controller_config.to_args())?,
        ControllerProgram::Foreign { argv, .. } => ProcessCommand::foreign(argv)?,
    }
    .with_env(environment.vars());
    let plant_command = process_command("plant", plant_config.to_args())?;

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
        mode: plan.mode.name().to_string(),
        law: resolved.law.name().to_string(),
        controller_cmd: plan.controller.command().map(str::to_string),
    };
    info.write(&dir.join("run.json"))?;
    eprintln!(
        "run {} ({} mode): {}",
        run_id,
        plan.mode.name(),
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
    plan: &StackPlan,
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
        ("mode".to_string(), plan.mode.name().to_string()),
        ("scheduler".to_string(), schedule.name().to_string()),
        (
            "controller".to_string(),
            plan.controller.command().unwrap_or("clmr").to_string(),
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
