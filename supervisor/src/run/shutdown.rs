//! Step 3: the end of a run. Children stop by themselves after the final sample; asked to stop
//! (SIGINT/SIGTERM), the supervisor stops them first (the plant sends its final sample on
//! SIGTERM). Either way it keeps draining, so nothing they still send is dropped. Then run.mcap
//! is finished.

use super::collector::Collector;
use super::stack::Stack;
use super::watch::{drain, WatchEnd};
use anyhow::Context;
use contract::report::{LiveCounts, SampleCounts};
use nix::sys::signal::Signal;
use std::time::{Duration, Instant};

/// How long the children get to stop by themselves.
const GRACE: Duration = Duration::from_secs(2);

/// How long to wait for the children's Stopped events once they exited.
const TAIL: Duration = Duration::from_millis(300);

/// What the run's sinks counted: samples (report.json `samples`) and the live server's traffic
/// (`live`, with `--live`).
#[derive(Debug, Clone, Copy)]
pub struct Counts {
    pub samples: SampleCounts,
    pub live: Option<LiveCounts>,
}

pub fn shutdown(
    stack: &mut Stack,
    collector: &mut Collector,
    end: &WatchEnd,
) -> anyhow::Result<Counts> {
    collector.progress.finish();
    if matches!(end, WatchEnd::Terminated) {
        stack.children.plant.signal(Signal::SIGTERM);
        stack.children.controller.signal(Signal::SIGTERM);
    }
    let grace_until = Instant::now() + GRACE;
    while Instant::now() < grace_until
        && (stack.children.plant.poll().is_none() || stack.children.controller.poll().is_none())
    {
        drain(&stack.ports, collector)?;
        std::thread::sleep(Duration::from_millis(5));
    }
    let tail_until = Instant::now() + TAIL;
    while Instant::now() < tail_until && !collector.children.both_stopped() {
        drain(&stack.ports, collector)?;
        std::thread::sleep(Duration::from_millis(5));
    }
    drain(&stack.ports, collector)?;
    stack.children.plant.stop(Duration::from_millis(500));
    stack.children.controller.stop(Duration::from_millis(500));

    let state = stack.ports.state.stats();
    let torque = stack.ports.torque.stats();
    let recorder = match collector.recording.take_recorder() {
        Some(r) => Some(r.finish().context("finishing run.mcap")?),
        None => None,
    };
    // After the recorder: its writer thread has offered the live feed its last message.
    let live = stack.live.take().map(|server| server.finish());
    let samples = SampleCounts {
        published: state.received + state.lost + torque.received + torque.lost,
        recorded: recorder
            .as_ref()
            .map(|s| s.recorded[0] + s.recorded[1])
            .unwrap_or(0),
        dropped: state.lost + torque.lost + recorder.as_ref().map(|s| s.dropped).unwrap_or(0),
    };
    Ok(Counts { samples, live })
}
