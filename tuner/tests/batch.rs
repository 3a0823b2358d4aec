//! The batched offline loop equals the scalar one bit for bit, run by run: trace, metrics,
//! outcome and fault records, on lanes that differ in scenario, plant, faults, law, gains and
//! schedule, that end at different times and hand their lane to the next setup.

use contract::faults::FaultPlan;
use contract::{DisturbanceSpec, GainSet, Scenario, Status};
use controller::fuzzy::{FuzzyConfig, It2FuzzyScheduler};
use controller::LawKind;
use tuner_core::{
    simulate, simulate_batch, simulate_batch_while, simulate_while, Continue, GainSchedule,
    SimulationSetup,
};

/// Sensor noise and bias, a 3 ms torque delay, and dropped torque long enough (20 periods)
/// for the fail-safe to brake.
const FAULTS: &str = r#"
[[fault]]
at_s = 0.5
kind = "sensor-noise"
std = [0.02, 0.05]
seed = 11
duration_s = 1.0

[[fault]]
at_s = 1.0
kind = "sensor-bias"
value = [0.01, -0.03]
duration_s = 2.0

[[fault]]
at_s = 1.2
kind = "delay-torque"
delay_s = 0.003
duration_s = 0.5

[[fault]]
at_s = 2.0
kind = "drop-torque"
duration_s = 0.02

[[fault]]
at_s = 2.5
kind = "torque-saturation"
limit = [40.0, 2.0]
duration_s = 0.2
"#;

fn scenario(name: &str) -> Scenario {
    Scenario::resolve(name).unwrap()
}

fn setup(scenario: Scenario, law: LawKind, gains: GainSet) -> SimulationSetup {
    SimulationSetup::fixed(scenario, law, gains, true)
}

fn with_faults(mut s: Scenario, text: &str) -> Scenario {
    s.fault = toml::from_str::<FaultPlan>(text).unwrap().fault;
    s
}

/// A slalom on a plant off by some percent, with its own disturbance and initial state.
fn perturbed(scale: f64) -> Scenario {
    let mut s = scenario("slalom-disturbed");
    s.plant.mass *= 1.0 + 0.2 * scale;
    s.plant.inertia_body *= 1.0 - 0.15 * scale;
    s.plant.inertia_wheel *= 1.0 + 0.1 * scale;
    s.plant.wheelbase *= 1.0 - 0.1 * scale;
    s.plant.wheel_radius *= 1.0 + 0.05 * scale;
    s.disturbance = vec![
        DisturbanceSpec::Paper {
            gain: [1.0 + scale, 0.5 * scale],
            // Another ω per lane, as a sweep draws it.
            omega: std::f64::consts::PI * (1.0 + 0.2 * scale),
        },
        DisturbanceSpec::Noise {
            std: [0.1 * scale, 0.02],
            seed: 5,
        },
    ];
    s.initial.v = [0.2 * scale, -0.1];
    s.initial.q[2] = 0.3 * scale;
    s
}

/// T = 2 ms under a 3 ms torque delay: on an unlimited actuator the slalom diverges (at
/// 0.224 s with the paper's k); with the shipped limit it chatters at ±2000 N·m to the end.
fn delayed(unlimited: bool) -> SimulationSetup {
    let mut s = with_faults(
        scenario("slalom"),
        "[[fault]]\nat_s = 0.0\nkind = \"delay-torque\"\ndelay_s = 0.003\nduration_s = 10.0\n",
    );
    if unlimited {
        s.plant.torque_limit = [0.0; 2];
    }
    setup(s, LawKind::Sc, GainSet::new(455.0, 497.0, 0.002, 0.002))
}

fn diverging() -> SimulationSetup {
    delayed(true)
}

fn fuzzy(s: Scenario) -> SimulationSetup {
    let mut out = setup(s, LawKind::Sc, GainSet::PAPER_DEFAULT);
    out.schedule = GainSchedule::Fuzzy(Box::new(
        It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap(),
    ));
    out.gains = out.schedule.initial_gains(&out.scenario).unwrap();
    out
}

/// More setups than lanes, ending at different times.
fn setups() -> Vec<SimulationSetup> {
    let mut coarse = scenario("slalom");
    coarse.dt_s = 2e-3;
    let mut short = scenario("slalom-disturbed");
    short.duration_s = 1.5;
    // Past its horizon the paper's run reaches the steering singularity near 1.55 s.
    let mut paper = scenario("paper");
    paper.duration_s = 2.0;
    vec![
        setup(scenario("slalom"), LawKind::Sc, GainSet::PAPER_DEFAULT),
        diverging(),
        setup(
            scenario("slalom-disturbed"),
            LawKind::Sc,
            GainSet::new(10.0, 10.0, 0.1, 0.1),
        ),
        setup(
            with_faults(scenario("slalom"), FAULTS),
            LawKind::Sc,
            GainSet::PAPER_DEFAULT,
        ),
        setup(
            perturbed(1.0),
            LawKind::Sc,
            GainSet::new(50.0, 5.0, 0.01, 0.03),
        ),
        // Refused by the law: an error in its place, the lane goes to the next setup.
        setup(
            scenario("slalom"),
            LawKind::Sc,
            GainSet::new(10.0, 10.0, 0.0002, 0.1),
        ),
        setup(
            with_faults(perturbed(-0.5), FAULTS),
            LawKind::Sc,
            GainSet::new(200.0, 30.0, 0.004, 0.15),
        ),
        setup(coarse, LawKind::Sc, GainSet::new(3.0, 7.0, 0.05, 0.02)),
        fuzzy(scenario("slalom-disturbed")),
        setup(short, LawKind::ScDiscrete, GainSet::PAPER_DEFAULT),
        setup(scenario("slalom"), LawKind::Smc, GainSet::PAPER_DEFAULT),
        setup(
            with_faults(scenario("slalom"), FAULTS),
            LawKind::Pi,
            GainSet::new(10.0, 10.0, 0.1, 0.1),
        ),
        diverging(),
        setup(
            perturbed(0.3),
            LawKind::Sc,
            GainSet::new(1.0, 500.0, 0.2, 0.002),
        ),
        setup(paper, LawKind::Sc, GainSet::PAPER_DEFAULT),
        delayed(false),
        setup(
            mismatched(),
            LawKind::Sc,
            GainSet::new(500.0, 500.0, 0.01, 0.01),
        ),
    ]
}

/// The plant off by some percent from the model the law inverts (a sweep's draw), with a
/// steering limit the slalom runs into.
fn mismatched() -> Scenario {
    let mut s = scenario("slalom");
    s.model = Some(contract::ModelParameters::of(&s.plant));
    s.plant.mass *= 1.2;
    s.plant.inertia_body *= 0.8;
    s.plant.wheelbase *= 1.1;
    s.plant.steering_limit = 0.2;
    s
}

/// `{:?}` prints every f64 so that it reads back bit for bit, signed zeros included: equal
/// text is equal bits.
fn bits<T: std::fmt::Debug>(x: &T) -> String {
    format!("{x:?}")
}

#[test]
fn a_batch_equals_the_scalar_loop_bit_for_bit() {
    let setups = setups();
    let batch = simulate_batch(&setups);
    assert_eq!(batch.len(), setups.len());
    for (i, (setup, got)) in setups.iter().zip(&batch).enumerate() {
        let expected = simulate(setup);
        assert!(
            bits(got) == bits(&expected),
            "setup {i} ({}): the batch differs from the scalar loop",
            setup.scenario.name
        );
    }
    // The cases the batch must cover did happen.
    let status = |i: usize| batch[i].as_ref().unwrap().outcome.status;
    assert_eq!(status(0), Status::Completed);
    let diverged = batch[1].as_ref().unwrap();
    assert_eq!(diverged.outcome.status, Status::Diverged);
    assert!(diverged.outcome.t_s < 0.25, "{}", diverged.outcome.t_s);
    assert!(batch[5].is_err());
    let faulty = batch[3].as_ref().unwrap();
    assert_eq!(faulty.outcome.status, Status::Completed);
    assert!(!faulty.faults.is_empty());
    assert_eq!(status(14), Status::Singular);
    let saturated = batch[15].as_ref().unwrap();
    assert_eq!(
        saturated.outcome.status,
        Status::Completed,
        "the limit holds it"
    );
    let peak = saturated
        .trace
        .iter()
        .map(|r| r.tau[0].abs())
        .fold(0.0, f64::max);
    assert!(
        peak > 2000.0,
        "the law asks for more than the actuators give: {peak}"
    );
    assert!(batch[8].as_ref().unwrap().gain_updates.applied > 0);
    let limited = batch[16].as_ref().unwrap();
    let steering = limited
        .trace
        .iter()
        .map(|r| r.pose[3].abs())
        .fold(0.0, f64::max);
    assert_eq!(steering, 0.2, "the steering limit stopped ψ");
}

#[test]
fn the_fail_safe_engages_in_a_batched_run() {
    // Dropped torque brakes the robot: the batched run's torque during the drop is the
    // fail-safe's, not the held one.
    let s = setup(
        with_faults(scenario("slalom"), FAULTS),
        LawKind::Sc,
        GainSet::PAPER_DEFAULT,
    );
    let mut plain = s.clone();
    plain
        .scenario
        .fault
        .retain(|f| !matches!(f, contract::faults::Fault::DropTorque { .. }));
    let batch = simulate_batch(&[s.clone(), plain.clone()]);
    let (with_drop, without) = (batch[0].as_ref().unwrap(), batch[1].as_ref().unwrap());
    assert_eq!(bits(&batch[0]), bits(&simulate(&s)));
    assert_eq!(bits(&batch[1]), bits(&simulate(&plain)));
    // Rows from 2.0 s on differ once the fail-safe has acted on the plant.
    let k = 2025;
    assert_ne!(with_drop.trace[k].v, without.trace[k].v);
}

#[test]
fn a_batch_with_early_stops_equals_simulate_while() {
    for traced in [true, false] {
        let mut setups = setups();
        for s in &mut setups {
            s.record_trace = traced;
        }
        early_stops_equal_simulate_while(&setups);
    }
}

fn early_stops_equal_simulate_while(setups: &[SimulationSetup]) {
    let stop_after = |i: usize| 50 + 977 * i as u64;
    let batch = simulate_batch_while(setups, |i, m| {
        if m.samples() >= stop_after(i) {
            Continue::Stop
        } else {
            Continue::Yes
        }
    });
    let mut aborted = 0;
    for (i, (setup, got)) in setups.iter().zip(&batch).enumerate() {
        let expected = simulate_while(setup, |m| {
            if m.samples() >= stop_after(i) {
                Continue::Stop
            } else {
                Continue::Yes
            }
        });
        assert!(bits(got) == bits(&expected), "setup {i}");
        if let Ok(run) = got {
            aborted += (run.outcome.status == Status::Aborted) as usize;
        }
    }
    assert!(aborted >= 6, "{aborted}");
}

#[test]
fn a_batch_without_traces_keeps_none_and_an_empty_batch_is_empty() {
    let mut setups = setups();
    for s in &mut setups {
        s.record_trace = false;
    }
    for (setup, got) in setups.iter().zip(simulate_batch(&setups)) {
        assert_eq!(bits(&got), bits(&simulate(setup)));
        if let Ok(run) = got {
            assert!(run.trace.is_empty());
        }
    }
    assert!(simulate_batch(&[]).is_empty());
}
