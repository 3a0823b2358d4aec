//! The batch of different runs that `closed_loop`'s `slalom_10s_sc_batch` and
//! `examples/slalom_once.rs --batch` simulate.

use contract::{DisturbanceSpec, GainSet, Scenario};
use controller::LawKind;
use tuner_core::SimulationSetup;

/// `n` setups that differ in everything a sweep draws: ±20 % on m, Iθ, Iw, d, a, the initial
/// state and the gains; with `disturbed`, the paper's disturbance (eq. 43) at its own gain.
pub fn batch_setups(n: usize, disturbed: bool) -> Vec<SimulationSetup> {
    (0..n)
        .map(|i| {
            // A low-discrepancy fraction in [0, 1) per quantity, so no two setups are alike.
            let u = |j: usize| ((i * 7 + j * 13) as f64 * 0.618_033_988_749_895).fract();
            let off = |j: usize| 1.0 + 0.4 * (u(j) - 0.5);
            let mut scenario = Scenario::resolve("slalom").unwrap();
            let p = &mut scenario.plant;
            p.mass *= off(0);
            p.inertia_body *= off(1);
            p.inertia_wheel *= off(2);
            p.wheelbase *= off(3);
            p.wheel_radius *= off(4);
            if disturbed {
                scenario.disturbance = vec![DisturbanceSpec::Paper {
                    gain: [u(5), 0.5 * u(6)],
                    omega: contract::scenario::PAPER_OMEGA,
                }];
            }
            scenario.initial.v = [0.1 * u(7), 0.0];
            let g = GainSet::PAPER_DEFAULT;
            let gains = GainSet::new(g.k1 * off(8), g.k2 * off(9), g.t1 * off(10), g.t2 * off(11));
            SimulationSetup::fixed(scenario, LawKind::Sc, gains, false)
        })
        .collect()
}
