//! The batched loop for plain runs: the whole closed loop in lanes, not only the plant.
//!
//! A plain run is what the sweeps and the optimiser run by the thousand: the `sc` law with one
//! gain set, no trace, no disturbance, and of the faults only the actuators' (torque delay,
//! dead band, saturation). Its cycle has no fail-safe to run (no torque is ever lost), no
//! sensor to fault (the law sees the true V) and no d to add, so what is left is the law
//! ([`SynergeticLanes`]), the metrics ([`MetricsLanes`]), the torque limits and the plant's
//! checks ([`LaneLimits`]) and the plant's RK4 ([`integrate_zoh_lanes`], pose-free), all in
//! vector lanes. What a run does rarely stays the scalar loop's own code, lane by lane: the
//! actuators' faults, the fault monitor, a check in doubt ([`check_step`]), the start and the
//! end; and the caller's `after_cycle`. Every run comes out as
//! [`ClosedLoop`](crate::simulation) gives it, bit for bit: the same operations in the same
//! order.

// A loop over the lane index reads several lane arrays at the same index: that is the form the
// compiler vectorises.
#![allow(clippy::needless_range_loop)]

use super::metrics_lanes::{MetricsLanes, MetricsSoFar};
use super::BatchMetrics;
use super::Results;
use crate::simulation::{
    completed, non_finite_law, stopped_by_caller, Continue, GainUpdates, SimulationRun,
    SimulationSetup,
};
use contract::faults::{Fault, FaultMonitor};
use contract::{MetricsAccumulator, Outcome, Reference};
use controller::lanes::{LawLanes, SynergeticLanes};
use controller::{reference_at, GainSchedule, LawKind, ReferenceAt};
use multiversion::multiversion;
use plant::lanes::{
    integrate_zoh_lanes, Integrated, LaneConstants, LaneLimits, LanePeriod, LaneStates, LANES,
};
use plant::{check_step, ModelConstants, PhysicsFaults, RobotParameters};

/// V_d and V̇_d by reference and step, each computed once a batch: the lanes of one reference
/// need the same values, but not at the same moment once runs of different lengths (a GWO
/// wolf stopped early) have handed their lanes on. A run's reference and period are told
/// apart from the others' once, when it takes a lane; a period then finds its values by a
/// group number and its step.
#[derive(Default)]
struct ReferenceCache {
    groups: Vec<ReferenceGroup>,
}

/// The runs tracking one reference with one period, and its values from step 0 on as far as
/// any of them got.
struct ReferenceGroup {
    reference: Reference,
    dt: u64,
    values: Vec<ReferenceAt>,
}

/// The steps a group keeps (32 B each); later ones are computed each time they are asked.
const REFERENCE_STEPS_KEPT: usize = 1 << 20;

impl ReferenceCache {
    /// The group of runs tracking `reference` with period `dt` for `cycles` periods.
    fn group(&mut self, reference: &Reference, dt: f64, cycles: u64) -> usize {
        let found = self
            .groups
            .iter()
            .position(|g| g.dt == dt.to_bits() && g.reference.same_bits(reference));
        found.unwrap_or_else(|| {
            let kept = (cycles as usize).min(REFERENCE_STEPS_KEPT);
            self.groups.push(ReferenceGroup {
                reference: *reference,
                dt: dt.to_bits(),
                values: Vec::with_capacity(kept),
            });
            self.groups.len() - 1
        })
    }

    /// [`reference_at`] of group `group` at `step`. A run asks for its steps in order from 0,
    /// so the first run to reach a step appends it.
    #[inline]
    fn at(&mut self, group: usize, step: u64) -> ReferenceAt {
        let g = &mut self.groups[group];
        let k = step as usize;
        if let Some(value) = g.values.get(k) {
            return *value;
        }
        let value = reference_at(&g.reference, f64::from_bits(g.dt), step);
        if k == g.values.len() && k < REFERENCE_STEPS_KEPT {
            g.values.push(value);
        }
        value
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

/// One plain run in its lane: what the scalar loop's `ClosedLoop` keeps besides what lives in
/// the lanes (the law's and the plant's state, the limits and the metrics).
struct PlainRun<'s> {
    index: usize,
    setup: &'s SimulationSetup,
    /// The cycle under way, which is also the plant's step: a plain run never skips one.
    step: u64,
    cycles: u64,
    /// The actuators' faults, if the scenario has any.
    faults: Option<PhysicsFaults>,
    monitor: FaultMonitor,
    outcome: Option<Outcome>,
    /// The metrics of a run that ended before its lane recorded the period (a non-finite
    /// law): the lane records on regardless.
    metrics_at_end: Option<MetricsAccumulator>,
    /// Its [`ReferenceCache`] group.
    reference: usize,
}

impl PlainRun<'_> {
    fn ended(&self) -> bool {
        self.outcome.is_some() || self.step >= self.cycles
    }

    fn finish(self, metrics: MetricsAccumulator) -> SimulationRun {
        let dt = self.setup.scenario.dt_s;
        SimulationRun {
            outcome: self.outcome.unwrap_or_else(|| completed(self.cycles, dt)),
            metrics: self.metrics_at_end.unwrap_or(metrics).finish(),
            cycles: self.step,
            trace: Vec::new(),
            gain_updates: GainUpdates::default(),
            faults: self.monitor.records().to_vec(),
        }
    }
}

/// Runs the plain setups `plain` (indices into `setups`), each result into `results` at its
/// index; `after_cycle` as in [`simulate_batch_while`](super::simulate_batch_while). Compiled
/// for the widest vector unit the CPU has.
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
pub(super) fn simulate_plain(
    setups: &[SimulationSetup],
    plain: &[usize],
    after_cycle: &mut impl FnMut(usize, BatchMetrics) -> Continue,
    results: &mut Results,
) {
    plain_loop(setups, plain, after_cycle, results)
}

/// The loop of [`simulate_plain`]. Compiled for a vector unit, its lane loops (the law's
/// output tested, the torque saturated, the plant's checks) vectorise; what a run does rarely
/// (an actuator fault, a fault monitor, a check in doubt, an end) stays the scalar loop's code,
/// lane by lane.
#[inline(always)]
fn plain_loop(
    setups: &[SimulationSetup],
    plain: &[usize],
    after_cycle: &mut impl FnMut(usize, BatchMetrics) -> Continue,
    results: &mut Results,
) {
    let mut pending = plain.iter().copied();
    let mut lanes: [Option<PlainRun>; LANES] = std::array::from_fn(|_| None);
    let mut law = SynergeticLanes::default();
    // The law's output, written in place each period (returned by value, it was a memcpy).
    let mut out = LawLanes::default();
    let mut constants = LaneConstants::default();
    let mut limits = LaneLimits::default();
    let mut states = LaneStates::default();
    let mut period = LanePeriod::default();
    let mut metrics = MetricsLanes::<LANES>::default();
    let mut reference = ReferenceCache::default();
    let (mut v_d, mut v_d_dot) = ([[0.0; LANES]; 2], [[0.0; LANES]; 2]);
    let mut t = [0.0; LANES];
    loop {
        let mut running = [false; LANES];
        for (lane, slot) in lanes.iter_mut().enumerate() {
            // Until the lane holds a run with a cycle to go, or no setup is left.
            while slot.as_ref().is_none_or(PlainRun::ended) {
                if let Some(run) = slot.take() {
                    let index = run.index;
                    results[index] = Some(Ok(run.finish(metrics.get(lane))));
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
                limits.set(lane, &scenario.plant);
                states.set(
                    lane,
                    &plant::RobotState {
                        q: scenario.initial.q,
                        v: scenario.initial.v,
                    },
                );
                period.set(lane, [0.0; 2], scenario.dt_s);
                metrics.set(lane, &MetricsAccumulator::for_scenario(scenario));
                let faults = PhysicsFaults::new(&scenario.fault, scenario.dt_s);
                *slot = Some(PlainRun {
                    index: i,
                    setup,
                    step: 0,
                    cycles: scenario.cycles(),
                    faults: (!faults.is_empty()).then_some(faults),
                    monitor: FaultMonitor::for_scenario(scenario),
                    outcome: None,
                    metrics_at_end: None,
                    reference: reference.group(
                        &scenario.reference,
                        scenario.dt_s,
                        scenario.cycles(),
                    ),
                });
            }
            if let Some(run) = slot {
                let (value, derivative) = reference.at(run.reference, run.step);
                for c in 0..2 {
                    v_d[c][lane] = value[c];
                    v_d_dot[c][lane] = derivative[c];
                }
                t[lane] = run.step as f64 * period.h[lane];
                running[lane] = true;
            }
        }
        if !running.contains(&true) {
            break;
        }
        law.compute(&states.v, &states.q[3], &v_d, &v_d_dot, &mut out);
        // The scalar loop's test of the law's output, then its metrics, before the actuators.
        let mut finite = [true; LANES];
        for lane in 0..LANES {
            for c in 0..2 {
                finite[lane] &= out.tau[c][lane].is_finite() & out.sigma[c][lane].is_finite();
            }
        }
        let mut stepping = running;
        for lane in 0..LANES {
            if let (true, false, Some(run)) = (running[lane], finite[lane], &mut lanes[lane]) {
                run.metrics_at_end = Some(metrics.get(lane));
                run.outcome = Some(non_finite_law(t[lane]));
                stepping[lane] = false;
            }
        }
        metrics.record(&t, &out.e, &states.v, &out.tau, &out.lyapunov);
        let mut held = out.tau;
        for lane in 0..LANES {
            let (true, Some(run)) = (stepping[lane], &mut lanes[lane]) else {
                continue;
            };
            if !run.monitor.is_empty() {
                // The law sees the true V: its e is the monitor's.
                let e = [out.e[0][lane], out.e[1][lane]];
                run.monitor.observe(t[lane], e, false, |_, _| {});
            }
            if let Some(faults) = &mut run.faults {
                let tau = faults.actuate(t[lane], [out.tau[0][lane], out.tau[1][lane]]);
                for c in 0..2 {
                    held[c][lane] = tau[c];
                }
            }
        }
        // A lane with no period to step holds no torque: an idle lane's plant stays at rest.
        for c in 0..2 {
            for lane in 0..LANES {
                held[c][lane] = if stepping[lane] { held[c][lane] } else { 0.0 };
            }
        }
        period.tau = limits.saturate(&held);
        period.set_steering_lanes(&states.q[3], &out.sin_psi, &out.cos_psi);
        integrate_zoh_lanes(
            &constants,
            &mut states,
            &period,
            Integrated::SteeringAndVelocities,
        );
        let pass = limits.check(&mut states);
        for (lane, slot) in lanes.iter_mut().enumerate() {
            let (true, Some(run)) = (stepping[lane], slot) else {
                continue;
            };
            let dt = period.h[lane];
            if !pass[lane] {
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
            }
            run.step += 1;
            if run.step < run.cycles
                && after_cycle(run.index, MetricsSoFar::Lane(&metrics, lane)) == Continue::Stop
            {
                run.outcome = Some(stopped_by_caller(run.step as f64 * dt));
            }
        }
    }
}
