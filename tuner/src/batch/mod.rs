//! The offline closed loop for many runs at once: [`simulate_batch`] and
//! [`simulate_batch_while`] give each setup the [`SimulationRun`] that
//! [`simulate`](crate::simulate) and [`simulate_while`](crate::simulate_while) give it, bit for
//! bit, at a fraction of the instructions per run (BENCHMARKS.md, "The batched offline loop"
//! and the rounds after it).
//!
//! Plain runs (the `sc` law with one gain set, no trace, no disturbance, actuator faults only:
//! what sweeps and GWO run) go through `plain`, which runs the law, the metrics, the plant's
//! limits and checks and its RK4 of up to [`LANES`] runs in vector lanes. Every other setup goes through the loop below, where the
//! plants are integrated together, one run per lane of structure-of-arrays state
//! ([`plant::lanes`]), which performs every lane's RK4 stages (eq. 1, 13, 14; docs/DESIGN.md §2) in
//! the scalar integrator's operation order, and everything else a cycle does (the law, the
//! fuzzy schedule, the sensor, actuator and disturbance faults, the fail-safe, the fault
//! monitor, the metrics, the trace) is the scalar loop's own code, run per lane
//! ([`ClosedLoop`]). In both, a run that ends (completed, diverged, singular, stopped) hands
//! its lane to the next setup, so the lanes stay full until the setups run out.
//!
//! Any setup may be batched: the runs may differ in scenario (plant parameters, the law's
//! model, period, horizon, disturbances, faults, initial state), law, gains and schedule. A
//! period with no tracing lane integrates ψ and V alone ([`Integrated::SteeringAndVelocities`]:
//! the pose feeds nothing back). Process faults are ignored, as [`simulate`](crate::simulate)
//! ignores them.
//!
//! Single-threaded: a caller with many setups parallelises over chunks of them.

pub mod metrics_lanes;
mod plain;

use crate::simulation::{ClosedLoop, Continue, SimulationRun, SimulationSetup};
use contract::FieldError;
use controller::ReferenceMemo;
use metrics_lanes::MetricsSoFar;
use plant::lanes::{integrate_zoh_lanes, Integrated, LaneConstants, LanePeriod, LaneStates, LANES};
use plant::ModelConstants;

/// A batched run's metrics so far, as `after_cycle` sees them.
pub type BatchMetrics<'a> = MetricsSoFar<'a, LANES>;

/// Running lanes up to which a period that integrates the pose is integrated lane by lane with
/// the scalar integrator. Without the pose the lanes are cheaper even for one run (one
/// division a stage in vector code against three in scalar code, which the latency of the
/// divisions orders one after the other), so they are used whatever the number running.
const SCALAR_BELOW: usize = 2;

/// Each setup's result, by index, once it has one.
type Results = Vec<Option<Result<SimulationRun, FieldError>>>;

/// [`simulate`](crate::simulate) of every setup: element i equals `simulate(&setups[i])`.
pub fn simulate_batch(setups: &[SimulationSetup]) -> Vec<Result<SimulationRun, FieldError>> {
    simulate_batch_while(setups, |_, _| Continue::Yes)
}

/// [`simulate_while`](crate::simulate_while) of every setup, with `after_cycle(i, metrics)`
/// asked after each completed cycle of setup i: element i equals `simulate_while(&setups[i], |m|
/// after_cycle(i, MetricsSoFar::Run(m)))` as long as `after_cycle` answers each run from that
/// run's metrics alone (the calls of different runs interleave).
pub fn simulate_batch_while(
    setups: &[SimulationSetup],
    mut after_cycle: impl FnMut(usize, BatchMetrics) -> Continue,
) -> Vec<Result<SimulationRun, FieldError>> {
    let mut results: Results = (0..setups.len()).map(|_| None).collect();
    let (plain, other): (Vec<usize>, Vec<usize>) =
        (0..setups.len()).partition(|&i| plain::is_plain(&setups[i]));
    plain::simulate_plain(setups, &plain, &mut after_cycle, &mut results);
    let mut pending = other.into_iter().map(|i| (i, &setups[i]));
    let mut lanes: [Option<(usize, ClosedLoop)>; LANES] = std::array::from_fn(|_| None);
    // Whether each lane's run has a disturbance; d stays +0 in the lanes of those without.
    let mut disturbed = [false; LANES];
    let mut constants = LaneConstants::default();
    let mut states = LaneStates::default();
    let mut period = LanePeriod::default();
    // Lanes of one scenario are at the same step: one reference a period for all of them.
    let mut reference = ReferenceMemo::default();
    loop {
        let mut active = [false; LANES];
        for (lane, slot) in lanes.iter_mut().enumerate() {
            // Until the lane holds a run whose plant is to step, or no setup is left.
            loop {
                let Some((i, run)) = slot else {
                    let Some((i, setup)) = pending.next() else {
                        break;
                    };
                    match ClosedLoop::new(setup) {
                        Ok(run) => {
                            constants.set(lane, &ModelConstants::new(run.plant.parameters()));
                            disturbed[lane] = run.plant.is_disturbed();
                            period.set_disturbances(lane, &Default::default());
                            *slot = Some((i, run));
                        }
                        Err(refused) => results[i] = Some(Err(refused)),
                    }
                    continue;
                };
                let Some(tau) = run.control(&mut reference) else {
                    let (i, run) = slot.take().expect("the lane holds a run");
                    results[i] = Some(Ok(run.finish()));
                    continue;
                };
                match run.plant.actuate(tau) {
                    Ok(applied) => {
                        let plant = &run.plant;
                        states.set(lane, &plant.state());
                        period.set(lane, applied, plant.dt());
                        // The law's sine and cosine of ψ, if it measured the true ψ.
                        period.set_steering(lane, run.steering_angle());
                        if disturbed[lane] {
                            period.set_disturbances(lane, &plant.stage_disturbances());
                        }
                        active[lane] = true;
                        break;
                    }
                    // The run has ended; the next pass through the loop collects it.
                    Err(stop) => {
                        let i = *i;
                        run.after_step(Err(stop), |m| after_cycle(i, MetricsSoFar::Run(m)));
                    }
                }
            }
        }
        let running = active.iter().filter(|&&a| a).count();
        if running == 0 {
            break;
        }
        // The pose feeds nothing back: only a trace needs it.
        let tracing = lanes
            .iter()
            .zip(active)
            .any(|(slot, a)| a && slot.as_ref().is_some_and(|(_, run)| run.records_trace()));
        // With the pose, the lanes cost all of their width whichever are running: once the
        // setups run out and the last runs are few, the scalar integrator (the same bits) is
        // cheaper.
        let vector = !tracing || running > SCALAR_BELOW;
        if vector {
            let what = if tracing {
                Integrated::Everything
            } else {
                Integrated::SteeringAndVelocities
            };
            integrate_zoh_lanes(&constants, &mut states, &period, what);
        }
        for (lane, slot) in lanes.iter_mut().enumerate() {
            if let (true, Some((i, run))) = (active[lane], slot) {
                let next = if vector {
                    states.get(lane)
                } else {
                    let p = &period;
                    run.plant.integrate([p.tau[0][lane], p.tau[1][lane]])
                };
                let step = run.plant.complete_step(next);
                let i = *i;
                run.after_step(step, |m| after_cycle(i, MetricsSoFar::Run(m)));
            }
        }
    }
    results
        .into_iter()
        .map(|r| r.expect("every setup was run"))
        .collect()
}
