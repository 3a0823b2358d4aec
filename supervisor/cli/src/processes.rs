//! The command lines of the plant and controller processes (the hidden `supervisor plant` and
//! `supervisor controller`), resolved into the process crates' plain configurations. The
//! supervisor writes the same command lines with `PlantConfig::to_args` and
//! `ControllerConfig::to_args`; the tests below parse them back.

use clap::Args;
use contract::LawKind;
use controller_process::ControllerConfig;
use flags::whole;
use ipc::ProcessOptions;
use plant_process::{Mode, PlantConfig};

/// The flags every stack process takes.
#[derive(Debug, Clone, Args)]
pub struct ProcessFlags {
    /// Ask for SCHED_FIFO, CPU affinity and mlockall.
    #[arg(long)]
    pub rt: bool,
    /// SCHED_FIFO priority (default: the plant 80, the controller 70).
    #[arg(long, allow_negative_numbers = true)]
    pub rt_priority: Option<i32>,
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub cpu: Option<usize>,
    /// The supervisor that started this process: its peers' samples are taken only from
    /// processes it started. Without it, from any publisher whose port has the peer's name.
    #[arg(long, allow_negative_numbers = true)]
    pub supervisor_pid: Option<i32>,
}

impl ProcessFlags {
    fn resolve(self, default_priority: i32) -> ProcessOptions {
        ProcessOptions {
            rt: self.rt,
            rt_priority: self.rt_priority.unwrap_or(default_priority),
            cpu: self.cpu,
            supervisor_pid: self.supervisor_pid,
        }
    }
}

/// The plant process (normally started by `supervisor run`).
#[derive(Debug, Clone, Args)]
pub struct PlantFlags {
    /// The run this process belongs to (scopes every iceoryx2 service).
    #[arg(long)]
    pub run_id: String,
    /// A built-in scenario name or a TOML file.
    #[arg(long)]
    pub scenario: String,
    #[arg(long, default_value = "realtime", value_name = "realtime|lockstep")]
    pub mode: Mode,
    /// Busy-wait the last microseconds before each deadline (tighter wakes, one core busy).
    #[arg(long, default_value_t = 0, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub spin_us: u64,
    /// Fail-safe after this many on-time cycles without fresh torque.
    #[arg(long, default_value_t = plant::DEFAULT_FAILSAFE_AFTER, value_parser = whole::<u32>, allow_negative_numbers = true)]
    pub failsafe_after: u32,
    /// How long to wait for the controller and supervisor at start-up (ms).
    #[arg(long, default_value_t = PlantConfig::DEFAULT_HANDSHAKE_TIMEOUT_MS, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub handshake_timeout_ms: u64,
    /// Lockstep: give up when the torque for a state takes longer than this (ms).
    #[arg(long, default_value_t = PlantConfig::DEFAULT_TORQUE_TIMEOUT_MS, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub torque_timeout_ms: u64,
    #[command(flatten)]
    pub process: ProcessFlags,
}

impl From<PlantFlags> for PlantConfig {
    fn from(f: PlantFlags) -> Self {
        PlantConfig {
            run_id: f.run_id,
            scenario: f.scenario,
            mode: f.mode,
            spin_us: f.spin_us,
            failsafe_after: f.failsafe_after,
            handshake_timeout_ms: f.handshake_timeout_ms,
            torque_timeout_ms: f.torque_timeout_ms,
            process: f.process.resolve(PlantConfig::DEFAULT_RT_PRIORITY),
        }
    }
}

/// The controller process (normally started by `supervisor run`).
#[derive(Debug, Clone, Args)]
pub struct ControllerFlags {
    #[arg(long)]
    pub run_id: String,
    /// A built-in scenario name or a TOML file (the reference and the model parameters).
    #[arg(long)]
    pub scenario: String,
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    /// Initial gains k1,k2,t1,t2 (gain-set id 0; default 455,497,0.004,0.003).
    #[arg(long, allow_hyphen_values = true)]
    pub gains: Option<String>,
    /// Lockstep: before answering state k+1, wait for the gain set computed from state k (the
    /// online fuzzy scheduler), so the run is deterministic.
    #[arg(long)]
    pub await_scheduled_gains: bool,
    #[command(flatten)]
    pub process: ProcessFlags,
}

impl From<ControllerFlags> for ControllerConfig {
    fn from(f: ControllerFlags) -> Self {
        let defaults = ControllerConfig::for_run(&f.run_id, &f.scenario);
        ControllerConfig {
            law: f.law,
            gains: f.gains.unwrap_or(defaults.gains.clone()),
            await_scheduled_gains: f.await_scheduled_gains,
            process: f.process.resolve(ControllerConfig::DEFAULT_RT_PRIORITY),
            ..defaults
        }
    }
}
