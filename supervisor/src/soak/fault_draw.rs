//! The fault plans of a soak, drawn at random (seeded): the kinds it draws from, one line
//! each, and how one run's plan is drawn.

use contract::faults::{DisturbanceShape, Fault, FaultPlan};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Draws one fault at `at_s`, its parameters drawn too.
pub type DrawFault = fn(&mut ChaCha8Rng, f64) -> Fault;

/// The fault kinds a soak draws from, one line each: add a line for a new kind. Each lasts at
/// most 300 ms, and its size is chosen so that its effect shows (the physics faults count as
/// detected only when the error leaves the 2 % band while they act). Left out on purpose:
/// `kill-plant` ends the run `aborted` by design; `delay-torque` has no safe size with the
/// default gains (≤ 5 ms is absorbed, never detected; 10 ms drives the run `singular`).
pub const FAULT_KINDS: &[DrawFault] = &[
    |_, at_s| Fault::KillController { at_s },
    // Longer than the plant's fail-safe delay, shorter than the supervisor's 500 ms hang report.
    |rng, at_s| Fault::HangController {
        at_s,
        duration_s: seconds(rng, 50, 300),
    },
    |rng, at_s| Fault::Disturbance {
        at_s,
        shape: DisturbanceShape::Step,
        value: [signed(rng, 10.0, 30.0), signed(rng, 2.0, 8.0)],
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::SensorNoise {
        at_s,
        std: [between(rng, 0.03, 0.1), between(rng, 0.03, 0.1)],
        seed: rng.gen_range(0..1000),
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::SensorBias {
        at_s,
        value: [signed(rng, 0.05, 0.2), signed(rng, 0.05, 0.2)],
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::TorqueSaturation {
        at_s,
        limit: [between(rng, 0.005, 0.05), between(rng, 0.005, 0.05)],
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::TorqueDeadband {
        at_s,
        width: [between(rng, 3.0, 10.0), between(rng, 1.0, 4.0)],
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::DropTorque {
        at_s,
        duration_s: seconds(rng, 50, 300),
    },
];

/// The name of the kind a [`DrawFault`] draws.
pub fn kind_name(draw: DrawFault) -> &'static str {
    draw(&mut ChaCha8Rng::seed_from_u64(0), 0.0).name()
}

/// The kind of [`FAULT_KINDS`] named `name` (a plan's `kind`, e.g. `hang-controller`).
pub fn fault_kind(name: &str) -> Option<DrawFault> {
    FAULT_KINDS
        .iter()
        .copied()
        .find(|&draw| kind_name(draw) == name)
}

/// Whole milliseconds in [lo_ms, hi_ms], as seconds.
fn seconds(rng: &mut ChaCha8Rng, lo_ms: u32, hi_ms: u32) -> f64 {
    f64::from(rng.gen_range(lo_ms..=hi_ms)) / 1e3
}

/// A value in [lo, hi] with three significant digits, so plans read well.
fn between(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let v: f64 = rng.gen_range(lo..=hi);
    let scale = 10f64.powi(2 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

/// [`between`], either sign.
fn signed(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let v = between(rng, lo, hi);
    if rng.gen_bool(0.5) {
        v
    } else {
        -v
    }
}

/// Faults of one plan: at least this far apart, from the start and from the end (s).
pub const FAULT_SPACING_S: f64 = 1.0;

/// How many faults a run gets (fewer if the run is too short for them).
const FAULTS_PER_RUN: std::ops::RangeInclusive<usize> = 2..=4;

/// The shortest run a plan fits in: a fault [`FAULT_SPACING_S`] from either end.
pub const MIN_RUN_DURATION_S: f64 = 2.0 * FAULT_SPACING_S;

/// A plan for one run of `duration_s`: a few faults at random times in
/// [spacing, duration − spacing], at least `FAULT_SPACING_S` apart, each of a kind drawn from
/// `kinds` (a selection of [`FAULT_KINDS`]). Times are whole milliseconds.
pub fn draw_plan(rng: &mut ChaCha8Rng, kinds: &[DrawFault], duration_s: f64) -> FaultPlan {
    let spacing_ms = (FAULT_SPACING_S * 1e3) as u64;
    let first_ms = spacing_ms;
    let last_ms = ((duration_s - FAULT_SPACING_S) * 1e3).floor() as u64;
    if kinds.is_empty() || last_ms < first_ms {
        return FaultPlan::default();
    }
    let room = (last_ms - first_ms) as usize / spacing_ms as usize + 1;
    let n = rng.gen_range(FAULTS_PER_RUN).min(room);
    // n points with gaps ≥ spacing: n uniform offsets in the slack, sorted, then spread out.
    let slack_ms = last_ms - first_ms - (n as u64 - 1) * spacing_ms;
    let mut offsets: Vec<u64> = (0..n).map(|_| rng.gen_range(0..=slack_ms)).collect();
    offsets.sort_unstable();
    let fault = offsets
        .iter()
        .enumerate()
        .map(|(i, off)| {
            let at_s = (first_ms + off + i as u64 * spacing_ms) as f64 / 1e3;
            kinds[rng.gen_range(0..kinds.len())](rng, at_s)
        })
        .collect();
    FaultPlan { fault }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_keep_faults_apart_and_away_from_the_ends() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for duration in [2.0, 2.5, 5.0, 10.0, 60.0] {
            for _ in 0..200 {
                let plan = draw_plan(&mut rng, FAULT_KINDS, duration);
                assert!(!plan.fault.is_empty());
                let times: Vec<f64> = plan.fault.iter().map(Fault::at_s).collect();
                assert!(times[0] >= FAULT_SPACING_S - 1e-9, "{times:?}");
                assert!(
                    *times.last().unwrap() <= duration - FAULT_SPACING_S + 1e-9,
                    "{times:?}"
                );
                assert!(
                    times
                        .windows(2)
                        .all(|w| w[1] - w[0] >= FAULT_SPACING_S - 1e-9),
                    "{times:?}"
                );
                assert!(plan.fault.iter().all(|f| f.name() != "kill-plant"));
            }
        }
    }

    #[test]
    fn plans_are_reproducible_and_round_trip_through_toml() {
        let draw = || draw_plan(&mut ChaCha8Rng::seed_from_u64(42), FAULT_KINDS, 10.0);
        assert_eq!(draw(), draw());
        let path = std::env::temp_dir().join(format!("soak-plan-{}.toml", std::process::id()));
        std::fs::write(&path, toml::to_string(&draw()).unwrap()).unwrap();
        let loaded = FaultPlan::load(&path, 10.0);
        let _ = std::fs::remove_file(&path);
        assert_eq!(loaded.unwrap(), draw());
    }

    #[test]
    fn every_kind_is_drawn() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..100 {
            seen.extend(
                draw_plan(&mut rng, FAULT_KINDS, 10.0)
                    .fault
                    .iter()
                    .map(Fault::name),
            );
        }
        assert_eq!(seen.len(), FAULT_KINDS.len(), "{seen:?}");
    }

    #[test]
    fn every_kind_is_found_by_its_name() {
        for &draw in FAULT_KINDS {
            assert_eq!(
                fault_kind(kind_name(draw)).map(kind_name),
                Some(kind_name(draw))
            );
        }
        assert!(fault_kind("kill-plant").is_none());
    }
}
