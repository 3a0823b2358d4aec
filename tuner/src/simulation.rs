//! The offline closed loop: the same plant and controller code as the processes, no IPC.
//!
//! Period k: the plant's state at t_k = k·h goes to the controller, whose torque is held by the
//! plant over [t_k, t_{k+1}). Metrics accumulate online; the trace, when asked for, is kept in
//! memory (capacity reserved up front) and written after the loop.

use controller::{Controller, LawKind};
use plant::{Plant, PlantStop};
use shared::{
    FieldError, GainSet, Metrics, MetricsAccumulator, Outcome, Scenario, Status, TraceRow,
};

/// Everything one run needs.
#[derive(Debug, Clone)]
pub struct SimulationSetup {
    pub scenario: Scenario,
    pub law: LawKind,
    pub gains: GainSet,
    pub record_trace: bool,
}

/// What one run produced.
#[derive(Debug, Clone)]
pub struct SimulationRun {
    pub outcome: Outcome,
    pub metrics: Metrics,
    /// Periods simulated.
    pub cycles: u64,
    pub trace: Vec<TraceRow>,
}

/// One trace row from the plant's sample and the controller's answer to it. The supervisor
/// builds its rows with the same function, which is what makes lockstep equal offline.
#[inline]
pub fn trace_row(sample: &plant::PlantSample, out: &controller::ControlOutput) -> TraceRow {
    let q = &sample.state.q;
    TraceRow {
        t: sample.t_s,
        pose: [q[0], q[1], q[2], q[3]],
        v: sample.state.v,
        v_d: out.v_d,
        e: out.e,
        tau: out.tau,
        sigma: out.sigma,
        gains: out.gains.to_array(),
        d: sample.d,
    }
}

/// The metrics accumulator a scenario calls for.
pub fn metrics_for(scenario: &Scenario) -> MetricsAccumulator {
    let r = &scenario.reference;
    MetricsAccumulator::new(
        scenario.dt_s,
        r.scale(),
        [r.v.constant_value(), r.psi_dot.constant_value()],
        scenario.initial.v,
    )
}

/// Runs the closed loop over the scenario's horizon. Refuses gains the law cannot use.
pub fn simulate(setup: &SimulationSetup) -> Result<SimulationRun, FieldError> {
    let scenario = &setup.scenario;
    let mut controller = Controller::new(setup.law, setup.gains, scenario)?;
    let mut plant = Plant::new(scenario);
    let cycles = scenario.cycles();
    let mut metrics = metrics_for(scenario);
    let mut trace = Vec::with_capacity(if setup.record_trace {
        cycles as usize
    } else {
        0
    });
    let mut outcome = Outcome {
        status: Status::Completed,
        message: format!("completed {cycles} periods"),
        t_s: cycles as f64 * scenario.dt_s,
    };
    for _ in 0..cycles {
        let sample = plant.sample();
        let out = controller.compute(sample.step, &sample.state);
        if !out.is_finite() {
            outcome = Outcome {
                status: Status::Diverged,
                message: format!(
                    "the law produced a non-finite torque at t = {:.3} s",
                    sample.t_s
                ),
                t_s: sample.t_s,
            };
            break;
        }
        metrics.record(sample.t_s, out.e, sample.state.v, out.tau, out.lyapunov);
        if setup.record_trace {
            trace.push(trace_row(&sample, &out));
        }
        if let Err(stop) = plant.step(out.tau) {
            outcome = stop_outcome(&stop);
            break;
        }
    }
    Ok(SimulationRun {
        outcome,
        metrics: metrics.finish(),
        cycles: plant.step_index(),
        trace,
    })
}

/// The report outcome for a plant that refused to go on.
pub fn stop_outcome(stop: &PlantStop) -> Outcome {
    match stop {
        PlantStop::Singular { t_s, .. } => Outcome {
            status: Status::Singular,
            message: stop.to_string(),
            t_s: *t_s,
        },
        PlantStop::Diverged { t_s, .. } => Outcome {
            status: Status::Diverged,
            message: stop.to_string(),
            t_s: *t_s,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(name: &str, law: LawKind, gains: GainSet) -> SimulationSetup {
        SimulationSetup {
            scenario: Scenario::resolve(name).unwrap(),
            law,
            gains,
            record_trace: true,
        }
    }

    /// e(t) = α e^{−t/k} + β e^{−t/T}, α = e₀T/(T − k), β = e₀ − α (DESIGN.md §4).
    fn exact_error(e0: f64, k: f64, t_: f64, t: f64) -> f64 {
        let alpha = e0 * t_ / (t_ - k);
        alpha * (-t / k).exp() + (e0 - alpha) * (-t / t_).exp()
    }

    fn max_deviation_from_closed_form(dt: f64) -> f64 {
        let mut s = setup("slalom", LawKind::Sc, GainSet::new(10.0, 10.0, 0.1, 0.1));
        s.scenario.dt_s = dt;
        let run = simulate(&s).unwrap();
        assert_eq!(run.outcome.status, Status::Completed);
        let mut worst: f64 = 0.0;
        for row in &run.trace {
            for i in 0..2 {
                worst = worst.max((row.e[i] - exact_error(1.0, 10.0, 0.1, row.t)).abs());
            }
        }
        worst
    }

    #[test]
    fn sc_follows_the_closed_form_error_to_first_order_in_h() {
        let coarse = max_deviation_from_closed_form(1e-3);
        let fine = max_deviation_from_closed_form(1e-4);
        assert!(coarse < 3e-3, "h = 1 ms: {coarse}");
        assert!(fine < 4e-4, "h = 0.1 ms: {fine}");
        // First order: ten times smaller step, about ten times smaller error.
        let ratio = coarse / fine;
        assert!((7.0..14.0).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn sc_discrete_is_stable_below_half_h_where_sc_is_refused() {
        let gains = GainSet::new(10.0, 10.0, 0.0002, 0.0002);
        assert!(simulate(&setup("slalom", LawKind::Sc, gains)).is_err());
        let run = simulate(&setup("slalom", LawKind::ScDiscrete, gains)).unwrap();
        assert_eq!(
            run.outcome.status,
            Status::Completed,
            "{}",
            run.outcome.message
        );
        let last = run.trace.last().unwrap();
        assert!(
            last.e[0].abs() < 1e-3 && last.e[1].abs() < 1e-2,
            "{:?}",
            last.e
        );
        assert!(run.metrics.v.max_abs_error <= 1.0 + 1e-12);
    }

    #[test]
    fn lyapunov_never_increases_under_sc_discrete_on_the_nominal_model() {
        for gains in [
            GainSet::new(10.0, 10.0, 0.1, 0.1),
            GainSet::PAPER_DEFAULT,
            GainSet::new(2.0, 3.0, 0.0002, 0.05),
        ] {
            let run = simulate(&setup("slalom", LawKind::ScDiscrete, gains)).unwrap();
            assert_eq!(run.outcome.status, Status::Completed);
            let l: Vec<f64> = run
                .trace
                .iter()
                .map(|r| controller::lyapunov(r.sigma))
                .collect();
            let scale = l[0];
            for (k, w) in l.windows(2).enumerate() {
                // Rounding of σ near zero is the only allowed increase.
                assert!(
                    w[1] <= w[0] + 1e-24 * scale.max(1.0),
                    "L rose at step {k} with {gains}: {} -> {}",
                    w[0],
                    w[1]
                );
            }
        }
    }

    #[test]
    fn paper_past_its_horizon_ends_singular_without_non_finite_values() {
        let mut s = setup("paper", LawKind::Sc, GainSet::PAPER_DEFAULT);
        s.scenario.duration_s = 2.0;
        let run = simulate(&s).unwrap();
        assert_eq!(
            run.outcome.status,
            Status::Singular,
            "{}",
            run.outcome.message
        );
        assert!(
            run.outcome.t_s > 1.4 && run.outcome.t_s < 1.57,
            "{}",
            run.outcome.t_s
        );
        assert!(run.trace.iter().all(TraceRow::is_finite));
    }

    #[test]
    fn smc_chatters_at_least_ten_times_more_than_sc() {
        let sc = simulate(&setup("slalom", LawKind::Sc, GainSet::PAPER_DEFAULT)).unwrap();
        let smc = simulate(&setup("slalom", LawKind::Smc, GainSet::PAPER_DEFAULT)).unwrap();
        assert_eq!(smc.outcome.status, Status::Completed);
        for i in 0..2 {
            let (a, b) = (
                sc.metrics.torque.total_variation_per_s[i],
                smc.metrics.torque.total_variation_per_s[i],
            );
            assert!(b >= 10.0 * a, "channel {i}: smc {b} vs sc {a}");
        }
    }

    #[test]
    fn pi_baseline_tracks_the_slalom() {
        let run = simulate(&setup(
            "slalom",
            LawKind::Pi,
            GainSet::new(10.0, 10.0, 0.1, 0.1),
        ))
        .unwrap();
        assert_eq!(run.outcome.status, Status::Completed);
        assert!(run.metrics.v.mean_abs_error < 0.1, "{:?}", run.metrics.v);
    }
}
