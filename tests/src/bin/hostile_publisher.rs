//! A stray process on a live run's services, as a user's script might be: it answers every
//! state on `torque` with bad samples and hands `gains` a set of its own, both through ports
//! named like the real ones (`controller`, `supervisor`), for `--seconds`. It prints what it sent
//! as JSON, so a test can check that the plant and the controller counted every sample.
//!
//! With `--kind all` each state gets one answer of every kind, the NaN last of those that
//! answer it: a plant that took the newest answer would brake (fail-safe) every cycle.

use clap::{Parser, ValueEnum};
use ipc::{self, Inlet, Outlet, Role, RunId, Topic};
use std::time::{Duration, Instant};
use wire::{GainSample, GainSource, StateSample, TorqueSample};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Kind {
    /// NaN torques for the newest state.
    Nan,
    /// 1e7 N·m for the newest state.
    Huge,
    /// (1, 0) N·m for the newest state: plausible, wrong.
    Plausible,
    /// Answers to a state five samples old.
    OldState,
    /// Answers to a state not yet sent.
    FutureState,
    /// One of each of the above per state.
    All,
}

#[derive(Debug, Parser)]
struct Args {
    #[arg(long)]
    run_id: String,
    #[arg(long, value_enum, default_value = "all")]
    kind: Kind,
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
    /// Also hand over a gain set every this many ms (0: none).
    #[arg(long, default_value_t = 10)]
    gains_every_ms: u64,
}

/// `--kind all`, in sending order.
const KINDS: [Kind; 5] = [
    Kind::Plausible,
    Kind::Huge,
    Kind::Nan,
    Kind::OldState,
    Kind::FutureState,
];

fn bad_answer(kind: Kind, state: &StateSample) -> TorqueSample {
    let (tau, state_seq) = match kind {
        Kind::Nan => ([f64::NAN; 2], state.seq),
        Kind::Huge => ([1e7, -1e7], state.seq),
        Kind::Plausible | Kind::All => ([1.0, 0.0], state.seq),
        Kind::OldState => ([1.0, 0.0], state.seq.saturating_sub(5)),
        Kind::FutureState => ([1.0, 0.0], state.seq + 1000),
    };
    TorqueSample {
        state_seq,
        tau,
        state_publish_ns: state.publish_ns,
        ..Default::default()
    }
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    ipc::init_logging();
    let run = RunId::new(&args.run_id)?;
    let node = ipc::create_node(&run, Role::Controller)?;
    // Port names are the real ones: only the publisher's process gives it away.
    let states: Inlet<StateSample> = Inlet::open(&node, &run, Topic::State, Role::Controller)?;
    let torque: Outlet<TorqueSample> = Outlet::open(&node, &run, Topic::Torque, Role::Controller)?;
    let gains: Outlet<GainSample> = Outlet::open(&node, &run, Topic::Gains, Role::Supervisor)?;

    let start = Instant::now();
    let until = Duration::from_secs_f64(args.seconds);
    let gains_every = Duration::from_millis(args.gains_every_ms);
    let mut next_gains = start;
    let (mut torques, mut sets) = (0u64, 0u64);
    while start.elapsed() < until {
        let _ = states
            .listener()
            .timed_wait(|_| {}, Duration::from_millis(5));
        if let Some((state, _)) = states.take_latest()? {
            if state.is_final() {
                break;
            }
            let kinds = match args.kind {
                Kind::All => &KINDS[..],
                kind => &[kind][..],
            };
            for kind in kinds {
                torque.send(bad_answer(*kind, &state))?;
                torques += 1;
            }
        }
        if args.gains_every_ms > 0 && Instant::now() >= next_gains {
            next_gains += gains_every;
            gains.send(GainSample {
                gains: [1.0, 1.0, 0.5, 0.5],
                bumpless: 0,
                source: GainSource::FileOrCli as u32,
                state_seq: GainSample::NOT_FROM_STATE,
                ..Default::default()
            })?;
            sets += 1;
        }
    }
    println!(
        "{}",
        serde_json::json!({ "torques": torques, "gain_sets": sets })
    );
    Ok(())
}
