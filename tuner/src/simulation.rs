//! The offline closed loop: the same plant and controller code as the processes, no IPC.
//!
//! Period k: the plant's state at t_k = k·h goes to the controller, whose torque is held by the
//! plant over [t_k, t_{k+1}). Metrics accumulate online; the trace, when asked for, is kept in
//! memory (capacity reserved up front) and written after the loop.
//!
//! With a fuzzy [`GainSchedule`] the errors of cycle k choose the gains of cycle k+1, applied
//! at the start of that cycle without re-initialising the integral (the paper's way); see
//! [`controller::schedule`].

use contract::faults::FaultMonitor;
use contract::report::FaultRecord;
use contract::{
    FieldError, GainSet, Metrics, MetricsAccumulator, Outcome, Report, ResolvedRun, Scenario,
    Status, TraceRow,
};
use controller::{velocity_error, Controller, GainSchedule, LawKind, ReferenceMemo};
use plant::{FailSafe, Plant, PlantStop, DEFAULT_FAILSAFE_AFTER};

/// Everything one run needs.
#[derive(Debug, Clone)]
pub struct SimulationSetup {
    pub scenario: Scenario,
    pub law: LawKind,
    /// The gains of cycle 0 (and of every cycle, for [`GainSchedule::Fixed`]).
    pub gains: GainSet,
    pub schedule: GainSchedule,
    pub record_trace: bool,
}

impl SimulationSetup {
    /// A run with one gain set throughout.
    pub fn fixed(scenario: Scenario, law: LawKind, gains: GainSet, record_trace: bool) -> Self {
        Self {
            scenario,
            law,
            gains,
            schedule: GainSchedule::Fixed,
            record_trace,
        }
    }
}

/// What became of the scheduler's gain sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GainUpdates {
    /// Sets the controller took.
    pub applied: u64,
    /// Sets it refused (it kept the previous gains).
    pub refused: u64,
}

/// What one run produced.
#[derive(Debug, Clone)]
pub struct SimulationRun {
    pub outcome: Outcome,
    pub metrics: Metrics,
    /// Periods simulated.
    pub cycles: u64,
    pub trace: Vec<TraceRow>,
    pub gain_updates: GainUpdates,
    /// The scenario's physics faults: when each was detected and recovered (simulated time).
    pub faults: Vec<FaultRecord>,
}

/// Whether a run goes on after a cycle; see [`simulate_while`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Continue {
    Yes,
    /// End the run `aborted` now.
    Stop,
}

/// Runs the closed loop over the scenario's horizon. Refuses gains the law cannot use.
pub fn simulate(setup: &SimulationSetup) -> Result<SimulationRun, FieldError> {
    simulate_while(setup, |_| Continue::Yes)
}

/// [`simulate`], asking `after_cycle` after each completed cycle whether to go on: an
/// optimiser stops a run once its cost so far proves it cannot matter. A stopped run ends
/// `aborted`, its metrics covering the cycles done.
pub fn simulate_while(
    setup: &SimulationSetup,
    mut after_cycle: impl FnMut(&MetricsAccumulator) -> Continue,
) -> Result<SimulationRun, FieldError> {
    let mut run = ClosedLoop::new(setup)?;
    let mut reference = ReferenceMemo::default();
    while let Some(tau) = run.control(&mut reference) {
        let step = run.plant.step(tau);
        run.after_step(step, &mut after_cycle);
    }
    Ok(run.finish())
}

/// One run of the closed loop, cycle by cycle: [`ClosedLoop::control`] up to the torque sent to
/// the plant, the plant's step, then [`ClosedLoop::after_step`]. [`simulate_while`] steps the
/// plant with [`Plant::step`]; the batched loop ([`crate::batch`]) integrates many plants at
/// once between [`Plant::actuate`] and [`Plant::complete_step`]. Everything else a cycle does is
/// this code for both, which is why a batch equals the scalar loop.
pub(crate) struct ClosedLoop<'s> {
    setup: &'s SimulationSetup,
    controller: Controller,
    pub(crate) plant: Plant,
    cycles: u64,
    /// The cycle under way.
    k: u64,
    metrics: MetricsAccumulator,
    trace: Vec<TraceRow>,
    /// Set when the run has ended before its horizon.
    outcome: Option<Outcome>,
    updates: GainUpdates,
    scheduled: Option<GainSet>,
    // The plant process's fail-safe and the supervisor's fault monitor, cycle for cycle.
    failsafe: FailSafe,
    monitor: FaultMonitor,
}

impl<'s> ClosedLoop<'s> {
    /// Refuses gains the law cannot use.
    pub(crate) fn new(setup: &'s SimulationSetup) -> Result<Self, FieldError> {
        let scenario = &setup.scenario;
        let controller = Controller::new(setup.law, setup.gains, scenario)?;
        let cycles = scenario.cycles();
        Ok(Self {
            setup,
            controller,
            plant: Plant::new(scenario),
            cycles,
            k: 0,
            metrics: MetricsAccumulator::for_scenario(scenario),
            trace: Vec::with_capacity(if setup.record_trace {
                cycles as usize
            } else {
                0
            }),
            outcome: None,
            updates: GainUpdates::default(),
            scheduled: None,
            failsafe: FailSafe::new(DEFAULT_FAILSAFE_AFTER),
            monitor: FaultMonitor::for_scenario(scenario),
        })
    }

    /// The law's ψ of this cycle with its sine and cosine ([`Controller::steering_angle`]).
    pub(crate) fn steering_angle(&self) -> Option<plant::Angle> {
        self.controller.steering_angle()
    }

    pub(crate) fn records_trace(&self) -> bool {
        self.setup.record_trace
    }

    /// The current cycle up to the plant's step: the torque to command over the period, or
    /// `None` once the run has ended (horizon reached, or stopped). The law's reference comes
    /// through `reference`, which runs stepped together share.
    #[inline]
    pub(crate) fn control(&mut self, reference: &mut ReferenceMemo) -> Option<[f64; 2]> {
        if self.outcome.is_some() || self.k >= self.cycles {
            return None;
        }
        // The set chosen from the previous cycle's errors, at this cycle's start.
        if let Some(gains) = self.scheduled.take() {
            match self.controller.set_gains(gains, false) {
                Ok(()) => self.updates.applied += 1,
                Err(_) => self.updates.refused += 1,
            }
        }
        let plant = &self.plant;
        // d is only the trace's.
        let sample = if self.setup.record_trace {
            plant.sample()
        } else {
            plant.sample_without_disturbance()
        };
        let v_d = reference.at(&self.controller, sample.step);
        let out = self
            .controller
            .compute_with_reference(sample.step, &sample.sensed(), v_d);
        if !out.is_finite() {
            self.outcome = Some(non_finite_law(sample.t_s));
            return None;
        }
        self.metrics
            .record(sample.t_s, out.e, sample.state.v, out.tau, out.lyapunov);
        if self.setup.record_trace {
            self.trace.push(TraceRow::of_cycle(
                sample.t_s,
                &sample.state.q,
                sample.state.v,
                sample.d,
                &out,
            ));
        }
        self.scheduled = self.setup.schedule.next_gains(out.e);
        if !self.monitor.is_empty() {
            let e_true = velocity_error(out.v_d, sample.state.v);
            self.monitor
                .observe(sample.t_s, e_true, self.failsafe.is_active(), |_, _| {});
        }
        if plant.torque_lost() {
            self.failsafe.missing();
        } else {
            self.failsafe.fresh(out.tau);
        }
        Some(self.failsafe.torque(plant))
    }

    /// The rest of the cycle once the plant has stepped (or refused to): a stop ends the run
    /// with the plant's outcome, otherwise `after_cycle` may end it `aborted`.
    #[inline]
    pub(crate) fn after_step(
        &mut self,
        step: Result<(), PlantStop>,
        after_cycle: impl FnOnce(&MetricsAccumulator) -> Continue,
    ) {
        if let Err(stop) = step {
            self.outcome = Some(stop.outcome());
            return;
        }
        if self.k + 1 < self.cycles && after_cycle(&self.metrics) == Continue::Stop {
            self.outcome = Some(stopped_by_caller(self.plant.time()));
        }
        self.k += 1;
    }

    pub(crate) fn finish(self) -> SimulationRun {
        let cycles = self.cycles;
        let dt = self.setup.scenario.dt_s;
        SimulationRun {
            outcome: self.outcome.unwrap_or_else(|| completed(cycles, dt)),
            metrics: self.metrics.finish(),
            cycles: self.plant.step_index(),
            trace: self.trace,
            gain_updates: self.updates,
            faults: self.monitor.records().to_vec(),
        }
    }
}

/// The outcome of a run that reached its horizon of `cycles` periods of `dt`.
pub(crate) fn completed(cycles: u64, dt: f64) -> Outcome {
    Outcome {
        status: Status::Completed,
        message: format!("completed {cycles} periods"),
        t_s: cycles as f64 * dt,
    }
}

/// The outcome of a run its caller stopped at t_s ([`Continue::Stop`]).
pub(crate) fn stopped_by_caller(t_s: f64) -> Outcome {
    Outcome {
        status: Status::Aborted,
        message: format!("stopped by the caller at t = {t_s:.3} s"),
        t_s,
    }
}

/// The outcome of a run whose law produced a non-finite torque or σ at t_s.
pub(crate) fn non_finite_law(t_s: f64) -> Outcome {
    Outcome {
        status: Status::Diverged,
        message: format!("the law produced a non-finite torque at t = {t_s:.3} s"),
        t_s,
    }
}

/// Builds the report of an offline run.
pub fn offline_report(
    resolved: &ResolvedRun,
    outcome: Outcome,
    metrics: Metrics,
    cycles: u64,
) -> Report {
    Report {
        scenario: resolved.scenario.name.clone(),
        law: resolved.law.name().to_string(),
        scheduler: "fixed".to_string(),
        mode: "offline".to_string(),
        dt_s: resolved.scenario.dt_s,
        duration_s: resolved.scenario.duration_s,
        cycles,
        initial_gains: resolved.gains,
        outcome,
        metrics,
        timing: None,
        samples: None,
        live: None,
        rejected: None,
        faults: Vec::new(),
        gain_sets: vec![contract::report::GainSetUse {
            id: 0,
            from_s: 0.0,
            gains: resolved.gains,
            source: resolved.gain_source.clone(),
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::fuzzy::{FuzzyConfig, It2FuzzyScheduler};
    use controller::schedule::scheduled_gains;

    fn fuzzy(name: &str, law: LawKind, config: FuzzyConfig) -> SimulationSetup {
        let scheduler = It2FuzzyScheduler::new(config).unwrap();
        let mut s = setup(name, law, GainSet::PAPER_DEFAULT);
        s.schedule = GainSchedule::Fuzzy(Box::new(scheduler));
        s.gains = s.schedule.initial_gains(&s.scenario).unwrap();
        s
    }

    #[test]
    fn fuzzy_gains_apply_exactly_one_cycle_after_the_errors_that_chose_them() {
        let s = fuzzy("slalom-disturbed", LawKind::Sc, FuzzyConfig::default());
        let GainSchedule::Fuzzy(scheduler) = &s.schedule else {
            unreachable!()
        };
        let run = simulate(&s).unwrap();
        assert_eq!(run.outcome.status, Status::Completed);
        assert_eq!(run.trace[0].gains, s.gains.to_array());
        for k in 1..run.trace.len() {
            let expected = scheduled_gains(scheduler, run.trace[k - 1].e).to_array();
            assert_eq!(run.trace[k].gains, expected, "cycle {k}");
            // Not a vacuous check: the same-cycle schedule would differ.
            if k == 1 {
                assert_ne!(
                    scheduled_gains(scheduler, run.trace[k].e).to_array(),
                    expected
                );
            }
        }
        assert_eq!(
            run.gain_updates,
            GainUpdates {
                applied: run.cycles - 1,
                refused: 0
            }
        );
        let t1: Vec<f64> = run.trace.iter().map(|r| r.gains[2]).collect();
        let spread = t1.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - t1.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(spread > 1e-3, "T1 hardly moved: {spread}");
    }

    #[test]
    fn fuzzy_sc_beats_the_papers_first_manual_set_on_iae_under_disturbance() {
        let fuzzy = simulate(&fuzzy(
            "slalom-disturbed",
            LawKind::Sc,
            FuzzyConfig::default(),
        ))
        .unwrap();
        let manual = simulate(&setup(
            "slalom-disturbed",
            LawKind::Sc,
            GainSet::new(10.0, 10.0, 0.1, 0.1),
        ))
        .unwrap();
        assert_eq!(fuzzy.outcome.status, Status::Completed);
        assert_eq!(manual.outcome.status, Status::Completed);
        let (f, m) = (fuzzy.metrics.total.iae, manual.metrics.total.iae);
        assert!(f < m, "fuzzy IAE {f} vs manual {m}");
    }

    #[test]
    fn refused_scheduled_sets_are_counted_and_the_old_gains_kept() {
        let mut config = FuzzyConfig::default();
        // Every T1 below h/2 = 0.5 ms, which law `sc` refuses.
        config.outputs.t1.s = [0.0001, 0.0002];
        config.outputs.t1.m = [0.0002, 0.0003];
        config.outputs.t1.b = [0.0003, 0.0004];
        let mut s = fuzzy("slalom", LawKind::Sc, config);
        s.gains = GainSet::PAPER_DEFAULT;
        let run = simulate(&s).unwrap();
        assert_eq!(run.outcome.status, Status::Completed);
        assert_eq!(
            run.gain_updates,
            GainUpdates {
                applied: 0,
                refused: run.cycles - 1
            }
        );
        assert!(run
            .trace
            .iter()
            .all(|r| r.gains == GainSet::PAPER_DEFAULT.to_array()));
        // The same configuration under sc-discrete, which takes any T > 0, is applied.
        s.law = LawKind::ScDiscrete;
        s.scenario.duration_s = 0.1;
        let run = simulate(&s).unwrap();
        assert_eq!(run.gain_updates.refused, 0);
        assert!(run.trace[1].gains[2] < 0.0005);
    }

    #[test]
    fn a_caller_can_stop_a_run_early() {
        let s = setup("slalom", LawKind::Sc, GainSet::PAPER_DEFAULT);
        let run = simulate_while(&s, |m| {
            if m.samples() >= 100 {
                Continue::Stop
            } else {
                Continue::Yes
            }
        })
        .unwrap();
        assert_eq!(run.outcome.status, Status::Aborted);
        assert_eq!(run.cycles, 100);
        assert_eq!(run.metrics.samples, 100);
    }

    fn setup(name: &str, law: LawKind, gains: GainSet) -> SimulationSetup {
        SimulationSetup::fixed(Scenario::resolve(name).unwrap(), law, gains, true)
    }

    /// e(t) = α e^{−t/k} + β e^{−t/T}, α = e₀T/(T − k), β = e₀ − α (docs/DESIGN.md §4).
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
