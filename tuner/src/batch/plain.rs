//! The batched loop for plain runs: the whole closed loop in lanes, not only the plant.
//!
//! A plain run is what the sweeps and the optimiser run by the thousand: the `sc` law with one
//! gain set, no trace, no disturbance, and of the faults only the actuators' (torque delay,
//! dead band, saturation). Its cycle has no fail-safe to run (no torque is ever lost), no
//! sensor to fault (the law sees the true V) and no d to add, so what is left is the law
//! ([`SynergeticLanes`]), the plant's RK4 ([`integrate_zoh_lanes`], pose-free), the metrics
//! and the plant's checks. The first two run in vector lanes; the metrics, the actuators'
//! faults, the plant's checks ([`check_step`]) and the caller's `after_cycle` are the scalar
//! loop's own code, lane by lane. Every run comes out as [`ClosedLoop`](crate::simulation)
//! gives it, bit for bit: the same operations in the same order.

use super::Results;
use crate::simulation::{
    completed, non_finite_law, stopped_by_caller, Continue, GainUpdates, SimulationRun,
    SimulationSetup,
};
use controller::lanes::SynergeticLanes;
use controller::{reference_at, GainSchedule, LawKind, ReferenceAt};
use plant::lanes::{integrate_zoh_lanes, Integrated, LaneConstants, LanePeriod, LaneStates, LANES};
use plant::{check_step, saturate, Angle, ModelConstants, PhysicsFaults, RobotParameters};
use shared::contract::faults::{Fault, FaultMonitor};
use shared::{MetricsAccumulator, Outcome, Reference};

/// V_d and V̇_d by reference and step: lanes of one scenario at one step share one libm call a
/// period (GWO's wolves start together, a sweep's draws differ only in the plant). A run's
/// reference and period are told apart from the others' once, when it takes a lane; a period
/// then finds its entry by a group number.
#[derive(Default)]
struct ReferenceCache {
    /// The distinct (reference, h) of the runs so far.
    groups: Vec<(Reference, u64)>,
    /// By step, modulo the entries: a run that starts while others are under way does not
    /// evict theirs.
    entries: [Option<(usize, u64, ReferenceAt)>; 8],
}

impl ReferenceCache {
    /// The group of runs tracking `reference` with period `dt`.
    fn group(&mut self, reference: &Reference, dt: f64) -> usize {
        let found = self
            .groups
            .iter()
            .position(|(r, h)| *h == dt.to_bits() && r.same_bits(reference));
        found.unwrap_or_else(|| {
            self.groups.push((*reference, dt.to_bits()));
            self.groups.len() - 1
        })
    }

    /// [`reference_at`] of group `group` at `step`.
    #[inline]
    fn at(&mut self, group: usize, step: u64) -> ReferenceAt {
        let entry = &mut self.entries[step as usize % 8];
        match entry {
            Some((g, k, value)) if *g == group && *k == step => *value,
            _ => {
                let (reference, dt) = &self.groups[group];
                let value = reference_at(reference, f64::from_bits(*dt), step);
                *entry = Some((group, step, value));
                value
            }
        }
    }
}

/// Whether `setup` is a plain run (see the module's documentation).
pub(super) fn is_plain(setup: &SimulationSetup) -> bool {
    let s = &setup.scenario;
    setup.law == LawKind::Sc
        && matches!(setup.schedule, GainSchedule::Fixed)
        && !setup.record_trace
        && s.disturbance.is_empty()
        && s.physics_faults().all(|f| {
            matches!(
                f,
                Fault::DelayTorque { .. }
                    | Fault::TorqueDeadband { .. }
                    | Fault::TorqueSaturation { .. }
            )
        })
}

/// One plain run in its lane: what the scalar loop's `ClosedLoop` keeps besides the law's and
/// the plant's state, which live in the lanes.
struct PlainRun<'s> {
    index: usize,
    setup: &'s SimulationSetup,
    /// The cycle under way, which is also the plant's step: a plain run never skips one.
    step: u64,
    cycles: u64,
    metrics: MetricsAccumulator,
    /// The actuators' faults, if the scenario has any.
    faults: Option<PhysicsFaults>,
    monitor: FaultMonitor,
    outcome: Option<Outcome>,
    /// Its [`ReferenceCache`] group.
    reference: usize,
}

impl PlainRun<'_> {
    fn ended(&self) -> bool {
        self.outcome.is_some() || self.step >= self.cycles
    }

    fn finish(self) -> SimulationRun {
        let dt = self.setup.scenario.dt_s;
        SimulationRun {
            outcome: self.outcome.unwrap_or_else(|| completed(self.cycles, dt)),
            metrics: self.metrics.finish(),
            cycles: self.step,
            trace: Vec::new(),
            gain_updates: GainUpdates::default(),
            faults: self.monitor.records().to_vec(),
        }
    }
}

/// Runs the plain setups `plain` (indices into `setups`), each result into `results` at its
/// index; `after_cycle` as in [`simulate_batch_while`](super::simulate_batch_while).
pub(super) fn simulate_plain(
    setups: &[SimulationSetup],
    plain: &[usize],
    after_cycle: &mut impl FnMut(usize, &MetricsAccumulator) -> Continue,
    results: &mut Results,
) {
    let mut pending = plain.iter().copied();
    let mut lanes: [Option<PlainRun>; LANES] = std::array::from_fn(|_| None);
    let mut law = SynergeticLanes::default();
    let mut constants = LaneConstants::default();
    let mut states = LaneStates::default();
    let mut period = LanePeriod::default();
    let mut reference = ReferenceCache::default();
    let (mut v_d, mut v_d_dot) = ([[0.0; LANES]; 2], [[0.0; LANES]; 2]);
    loop {
        let mut running = false;
        for (lane, slot) in lanes.iter_mut().enumerate() {
            // Until the lane holds a run with a cycle to go, or no setup is left.
            while slot.as_ref().is_none_or(PlainRun::ended) {
                if let Some(run) = slot.take() {
                    let index = run.index;
                    results[index] = Some(Ok(run.finish()));
                }
                let Some(i) = pending.next() else {
                    // An idle lane integrates a plant at rest, whose stages stay in the
                    // series' range (a diverged one would send every lane to libm).
                    states.set(lane, &Default::default());
                    period.set(lane, [0.0; 2], 1e-3);
                    break;
                };
                let setup = &setups[i];
                let scenario = &setup.scenario;
                if let Err(refused) = law.start(lane, setup.gains, scenario) {
                    results[i] = Some(Err(refused));
                    continue;
                }
                let parameters = RobotParameters::from(&scenario.plant);
                constants.set(lane, &ModelConstants::new(&parameters));
                states.set(
                    lane,
                    &plant::RobotState {
                        q: scenario.initial.q,
                        v: scenario.initial.v,
                    },
                );
                let faults = PhysicsFaults::new(&scenario.fault, scenario.dt_s);
                *slot = Some(PlainRun {
                    index: i,
                    setup,
                    step: 0,
                    cycles: scenario.cycles(),
                    metrics: MetricsAccumulator::for_scenario(scenario),
                    faults: (!faults.is_empty()).then_some(faults),
                    monitor: FaultMonitor::for_scenario(scenario),
                    outcome: None,
                    reference: reference.group(&scenario.reference, scenario.dt_s),
                });
            }
            if let Some(run) = slot {
                let (value, derivative) = reference.at(run.reference, run.step);
                for c in 0..2 {
                    v_d[c][lane] = value[c];
                    v_d_dot[c][lane] = derivative[c];
                }
                running = true;
            }
        }
        if !running {
            break;
        }
        let out = law.compute(&states.v, &states.q[3], &v_d, &v_d_dot);
        let mut stepping = [false; LANES];
        for (lane, slot) in lanes.iter_mut().enumerate() {
            let Some(run) = slot else { continue };
            let dt = run.setup.scenario.dt_s;
            let t = run.step as f64 * dt;
            let tau = [out.tau[0][lane], out.tau[1][lane]];
            let sigma = [out.sigma[0][lane], out.sigma[1][lane]];
            if !tau.iter().chain(&sigma).all(|x| x.is_finite()) {
                run.outcome = Some(non_finite_law(t));
                continue;
            }
            let e = [out.e[0][lane], out.e[1][lane]];
            let v = [states.v[0][lane], states.v[1][lane]];
            run.metrics.record(t, e, v, tau, out.lyapunov[lane]);
            if !run.monitor.is_empty() {
                // The law sees the true V: its e is the monitor's.
                run.monitor.observe(t, e, false, |_, _| {});
            }
            let held = match &mut run.faults {
                Some(faults) => faults.actuate(t, tau),
                None => tau,
            };
            period.set(lane, saturate(&run.setup.scenario.plant, held), dt);
            period.set_steering(
                lane,
                Some(Angle {
                    value: states.q[3][lane],
                    sin: out.sin_psi[lane],
                    cos: out.cos_psi[lane],
                }),
            );
            stepping[lane] = true;
        }
        integrate_zoh_lanes(
            &constants,
            &mut states,
            &period,
            Integrated::SteeringAndVelocities,
        );
        for (lane, slot) in lanes.iter_mut().enumerate() {
            let (true, Some(run)) = (stepping[lane], slot) else {
                continue;
            };
            let dt = run.setup.scenario.dt_s;
            let mut next = states.get(lane);
            if let Err(stop) = check_step(
                &run.setup.scenario.plant,
                (run.step + 1) as f64 * dt,
                &mut next,
            ) {
                run.outcome = Some(stop.outcome());
                continue;
            }
            states.set(lane, &next);
            run.step += 1;
            if run.step < run.cycles && after_cycle(run.index, &run.metrics) == Continue::Stop {
                run.outcome = Some(stopped_by_caller(run.step as f64 * dt));
            }
        }
    }
}
