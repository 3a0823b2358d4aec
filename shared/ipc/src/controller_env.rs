//! The environment the supervisor starts the controller with (docs/WIRE.md, *Environment*).
//!
//! `supervisor run --controller-cmd "PROGRAM ARGS..."` puts any program in our controller's
//! place. It learns the run from these variables, not from our command-line flags, so a
//! controller in another language needs no parser of ours. Our own controller gets the same
//! variables (it reads its flags): one launch path, only the command differs.

use crate::services::{service_name, RunId, Topic};
use contract::gains::GainSet;
use contract::law::LawKind;
use wire::Role;

/// The run id: letters, digits and `-` (it scopes every service name and iceoryx2 file).
pub const RUN_ID: &str = "CLMR_RUN_ID";
/// The iceoryx2 `global.prefix` of the run, `clmr_<run_id>_`: set it in the iceoryx2 config
/// before creating the node, or no service of the run is visible.
pub const IOX2_PREFIX: &str = "CLMR_IOX2_PREFIX";
/// `clmr/<run_id>/state`: plant states (subscribe).
pub const SERVICE_STATE: &str = "CLMR_SERVICE_STATE";
/// `clmr/<run_id>/torque`: torque answers (publish).
pub const SERVICE_TORQUE: &str = "CLMR_SERVICE_TORQUE";
/// `clmr/<run_id>/gains`: gain-set handovers (subscribe).
pub const SERVICE_GAINS: &str = "CLMR_SERVICE_GAINS";
/// `clmr/<run_id>/events`: lifecycle and gain-set events (publish).
pub const SERVICE_EVENTS: &str = "CLMR_SERVICE_EVENTS";
/// The name every port of the controller must carry: `controller`.
pub const PORT_NAME: &str = "CLMR_PORT_NAME";
/// `realtime` or `lockstep`.
pub const MODE: &str = "CLMR_MODE";
/// The sampling period h (s), as the shortest decimal that reads back to the same f64.
pub const DT_S: &str = "CLMR_DT_S";
/// The law asked for: `sc`, `sc-discrete`, `pi` or `smc`.
pub const LAW: &str = "CLMR_LAW";
/// The initial gain set (id 0) as `k1,k2,t1,t2`, each the shortest decimal of its f64.
pub const GAINS: &str = "CLMR_GAINS";
/// `1`: lockstep with the fuzzy scheduler, wait for the set computed from the previous state
/// before answering a state; `0` otherwise.
pub const AWAIT_SCHEDULED_GAINS: &str = "CLMR_AWAIT_SCHEDULED_GAINS";
/// The run's scenario.toml (reference, model parameters, torque limits, horizon).
pub const SCENARIO: &str = "CLMR_SCENARIO";
/// `1` when the run has `--rt` (ask for SCHED_FIFO, affinity and mlockall), else `0`.
pub const RT: &str = "CLMR_RT";
/// The SCHED_FIFO priority to ask for with `--rt`.
pub const RT_PRIORITY: &str = "CLMR_RT_PRIORITY";
/// The CPU to pin to with `--rt`; empty when none.
pub const CPU: &str = "CLMR_CPU";

/// Every variable, in the order docs/WIRE.md lists them.
pub const ALL: [&str; 16] = [
    RUN_ID,
    IOX2_PREFIX,
    SERVICE_STATE,
    SERVICE_TORQUE,
    SERVICE_GAINS,
    SERVICE_EVENTS,
    PORT_NAME,
    MODE,
    DT_S,
    LAW,
    GAINS,
    AWAIT_SCHEDULED_GAINS,
    SCENARIO,
    RT,
    RT_PRIORITY,
    CPU,
];

/// What a controller of one run is told.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerEnvironment {
    pub run_id: RunId,
    /// The scenario file the controller reads (the run folder's scenario.toml).
    pub scenario: String,
    /// `realtime` or `lockstep`.
    pub mode: &'static str,
    pub dt_s: f64,
    pub law: LawKind,
    pub gains: GainSet,
    pub await_scheduled_gains: bool,
    pub rt: bool,
    pub rt_priority: i32,
    pub cpu: Option<usize>,
}

impl ControllerEnvironment {
    /// The variables and their values, in [`ALL`]'s order.
    pub fn vars(&self) -> Vec<(&'static str, String)> {
        let flag = |b: bool| if b { "1" } else { "0" }.to_string();
        let service = |t: Topic| service_name(&self.run_id, t);
        vec![
            (RUN_ID, self.run_id.to_string()),
            (IOX2_PREFIX, self.run_id.prefix()),
            (SERVICE_STATE, service(Topic::State)),
            (SERVICE_TORQUE, service(Topic::Torque)),
            (SERVICE_GAINS, service(Topic::Gains)),
            (SERVICE_EVENTS, service(Topic::Events)),
            (PORT_NAME, Role::Controller.as_str().to_string()),
            (MODE, self.mode.to_string()),
            (DT_S, self.dt_s.to_string()),
            (LAW, self.law.name().to_string()),
            (GAINS, self.gains.to_list()),
            (AWAIT_SCHEDULED_GAINS, flag(self.await_scheduled_gains)),
            (SCENARIO, self.scenario.clone()),
            (RT, flag(self.rt)),
            (RT_PRIORITY, self.rt_priority.to_string()),
            (CPU, self.cpu.map(|c| c.to_string()).unwrap_or_default()),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variable_is_set_in_order_and_documented() {
        let env = ControllerEnvironment {
            run_id: RunId::new("r1").unwrap(),
            scenario: "/runs/r1/scenario.toml".into(),
            mode: "lockstep",
            dt_s: 1e-3,
            law: LawKind::Sc,
            gains: GainSet::new(455.0, 497.0, 0.004, 0.1 + 0.2),
            await_scheduled_gains: true,
            rt: false,
            rt_priority: 70,
            cpu: None,
        };
        let vars = env.vars();
        assert_eq!(vars.iter().map(|(k, _)| *k).collect::<Vec<_>>(), ALL);
        let get = |k: &str| vars.iter().find(|(n, _)| *n == k).unwrap().1.clone();
        assert_eq!(get(IOX2_PREFIX), "clmr_r1_");
        assert_eq!(get(SERVICE_TORQUE), "clmr/r1/torque");
        assert_eq!(get(PORT_NAME), "controller");
        assert_eq!(get(DT_S), "0.001");
        assert_eq!(
            GainSet::parse_list(&get(GAINS)).unwrap(),
            env.gains,
            "to the last bit"
        );
        assert_eq!(get(AWAIT_SCHEDULED_GAINS), "1");
        assert_eq!(get(CPU), "");
        let wire = include_str!("../../../docs/WIRE.md");
        for name in ALL {
            assert!(
                wire.contains(&format!("`{name}`")),
                "{name} is not in docs/WIRE.md"
            );
        }
    }
}
