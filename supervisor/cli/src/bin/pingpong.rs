//! Latency baselines for the stack, measured on the machine at hand.
//!
//! * Default mode: a raw iceoryx2 event-driven ping-pong of the wire payloads between two
//!   processes, at 1 kHz. The ping side (this process) sleeps to an absolute deadline, publishes a
//!   [`StateSample`] and notifies; the pong side (this binary re-executed with a hidden flag)
//!   blocks on a WaitSet, takes the sample, publishes a [`TorqueSample`] and notifies; the ping
//!   side blocks on its WaitSet for the reply. This is exactly the plant -> controller -> plant
//!   path without any control law, so it bounds what the stack's `state -> torque` latency can be.
//! * `--timer-only`: the same absolute-deadline 1 ms loop with no IPC, measuring only how late
//!   the kernel wakes us: the floor under every cycle of the plant.
//!
//! Both use the stack's own service QoS, node setup and CLOCK_MONOTONIC stamps
//! (`ipc`, `wire`), but drive the iceoryx2 ports directly so the numbers are
//! those of iceoryx2 itself. Output is one JSON object on stdout; percentiles in microseconds.
//! No assertion is made on the maximum: the VM's host stalls it for 80-175 ms now and then.

use std::process::{Command, Stdio};
use std::time::Duration;

use ::ipc::os::clock::monotonic_ns;
use ::ipc::os::realtime::{die_with_parent, set_fifo, set_timer_slack_1ns, sleep_until};
use ::ipc::{self, PortKind, PortSpec, Role, RunId, Topic};
use anyhow::{bail, Context, Result};
use clap::Parser;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde_json::{json, Value};
use wire::{StateSample, TorqueSample};

#[derive(Parser, Debug)]
#[command(about = "iceoryx2 ping-pong and timer latency baselines (JSON on stdout)")]
struct Args {
    /// Number of cycles to measure.
    #[arg(long, default_value_t = 5000)]
    iterations: u64,
    /// Cycle period in microseconds.
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// Measure only the wake lateness of a plain absolute-deadline timer loop.
    #[arg(long)]
    timer_only: bool,
    /// Run both processes with SCHED_FIFO at this priority, if permitted.
    #[arg(long)]
    fifo: Option<i32>,
    /// How long ping waits for a reply before counting a timeout.
    #[arg(long, default_value_t = 1000)]
    reply_timeout_ms: u64,
    /// Internal: act as the pong process of this run id.
    #[arg(long, hide = true)]
    pong: Option<RunId>,
}

fn main() -> Result<()> {
    let args = Args::parse();
    ipc::init_logging();
    set_timer_slack_1ns();
    let sched = args.fifo.map(|p| set_fifo(p).map(|()| p));
    if let Some(run) = &args.pong {
        return pong(run);
    }
    let report = if args.timer_only {
        timer_only(&args)?
    } else {
        ping(&args)?
    };
    let mut report = report;
    report["sched_fifo"] = match sched {
        None => Value::Null,
        Some(Ok(p)) => json!(p),
        Some(Err(e)) => json!(format!("refused: {e}")),
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

fn histogram() -> Histogram<u64> {
    // 1 ns .. 60 s at 3 significant digits.
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

fn percentiles_us(h: &Histogram<u64>) -> Value {
    if h.is_empty() {
        return Value::Null;
    }
    let us = |ns: u64| ns as f64 / 1e3;
    json!({
        "p50": us(h.value_at_quantile(0.50)),
        "p90": us(h.value_at_quantile(0.90)),
        "p99": us(h.value_at_quantile(0.99)),
        "p999": us(h.value_at_quantile(0.999)),
        "max": us(h.max()),
        "count": h.len(),
    })
}

/// Advances an absolute deadline by one period; after a late wake it skips the periods that
/// are already over (like the plant in realtime mode) instead of bursting to catch up.
fn next_deadline(deadline: u64, period: u64, missed: &mut u64) -> u64 {
    let next = deadline + period;
    let now = monotonic_ns();
    if now <= next {
        return next;
    }
    let behind = (now - next) / period + 1;
    *missed += behind;
    next + behind * period
}

fn timer_only(args: &Args) -> Result<Value> {
    let period = args.period_us * 1000;
    let mut wake = histogram();
    let mut missed = 0;
    let mut deadline = monotonic_ns() + period;
    for _ in 0..args.iterations {
        sleep_until(deadline, 0);
        wake.saturating_record(monotonic_ns().saturating_sub(deadline).max(1));
        deadline = next_deadline(deadline, period, &mut missed);
    }
    Ok(json!({
        "mode": "timer-only",
        "iterations": args.iterations,
        "period_us": args.period_us,
        "latency_us": Value::Null,
        "wake_lateness_us": percentiles_us(&wake),
        "missed_cycles": missed,
    }))
}

fn port_name(role: Role) -> Result<PortName> {
    Ok(PortName::new(role.as_str())?)
}

fn ping(args: &Args) -> Result<Value> {
    let run = RunId::new(&format!("pingpong-{}", std::process::id()))?;
    let node = ipc::create_node(&run, Role::Plant)?;
    let name = port_name(Role::Plant)?;

    // Readers first, so nothing the pong sends can be missed.
    let torque_listener = ipc::open_event(&node, &run, Topic::Torque)?
        .listener_builder()
        .name(&name)
        .create()?;
    let torque_sub = ipc::open_pubsub::<TorqueSample>(&node, &run, Topic::Torque)?
        .subscriber_builder()
        .name(&name)
        .create()?;
    let state_notifier = ipc::open_event(&node, &run, Topic::State)?
        .notifier_builder()
        .name(&name)
        .create()?;
    let state_pub = ipc::open_pubsub::<StateSample>(&node, &run, Topic::State)?
        .publisher_builder()
        .name(&name)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()?;

    let mut child_cmd = Command::new(std::env::current_exe()?);
    child_cmd.arg("--pong").arg(run.as_str());
    if let Some(p) = args.fifo {
        child_cmd.arg("--fifo").arg(p.to_string());
    }
    let mut child = child_cmd
        .stdin(Stdio::null())
        .spawn()
        .context("spawn pong process")?;

    // The pong's reader ports must exist before the first ping (history 0 would lose it).
    let wanted = [
        PortSpec {
            role: Role::Controller,
            topic: Topic::State,
            kind: PortKind::Listener,
        },
        PortSpec {
            role: Role::Controller,
            topic: Topic::State,
            kind: PortKind::Subscriber,
        },
    ];
    if let Err(e) = ipc::await_ports(&node, &run, &wanted, Duration::from_secs(10)) {
        stop_child(&child);
        let _ = child.wait();
        return Err(e.into());
    }

    let waitset = ipc::waitset()?;
    let guard = waitset.attach_notification(&torque_listener)?;

    let period = args.period_us * 1000;
    let reply_timeout = Duration::from_millis(args.reply_timeout_ms);
    let (mut latency, mut one_way, mut rtt, mut wake) =
        (histogram(), histogram(), histogram(), histogram());
    let (mut missed, mut timeouts) = (0u64, 0u64);
    let mut terminated = false;
    let mut deadline = monotonic_ns() + period;

    for i in 0..args.iterations {
        sleep_until(deadline, 0);
        let woke = monotonic_ns();
        wake.saturating_record(woke.saturating_sub(deadline).max(1));

        let state = StateSample {
            seq: i,
            step: i,
            t_s: i as f64 * args.period_us as f64 * 1e-6,
            wake_lateness_ns: woke as i64 - deadline as i64,
            flags: if i + 1 == args.iterations {
                StateSample::FLAG_FINAL
            } else {
                0
            },
            publish_ns: monotonic_ns(),
            ..Default::default()
        };
        state_pub.loan_uninit()?.write_payload(state).send()?;
        state_notifier.notify()?;

        // Wait for the torque that answers this state; older, late replies are discarded.
        let wait_start = monotonic_ns();
        let mut reply: Option<(TorqueSample, u64)> = None;
        while reply.is_none() {
            let waited = Duration::from_nanos(monotonic_ns() - wait_start);
            let Some(left) = reply_timeout.checked_sub(waited) else {
                timeouts += 1;
                break;
            };
            let result = waitset.wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&guard) {
                        // Drain the wake-ups first, then the samples (see ipc docs).
                        let _ = torque_listener.try_wait(|_| {});
                        while let Ok(Some(t)) = torque_sub.receive() {
                            if t.state_seq == i {
                                reply = Some((*t, monotonic_ns()));
                            }
                        }
                    }
                    CallbackProgression::Continue
                },
                left,
            )?;
            match result {
                WaitSetRunResult::TerminationRequest => terminated = true,
                // Some signal broke the wait: a termination only if it was SIGINT/SIGTERM.
                WaitSetRunResult::Interrupt => terminated = ipc::termination_requested(&node),
                WaitSetRunResult::StopRequest | WaitSetRunResult::AllEventsHandled => {}
            }
            if terminated {
                break;
            }
        }
        if terminated {
            break;
        }
        if let Some((t, received)) = reply {
            latency.saturating_record(t.publish_ns.saturating_sub(state.publish_ns).max(1));
            one_way.saturating_record(t.receive_ns.saturating_sub(state.publish_ns).max(1));
            rtt.saturating_record(received.saturating_sub(state.publish_ns).max(1));
        }
        deadline = next_deadline(deadline, period, &mut missed);
    }
    drop(guard);

    if terminated {
        stop_child(&child);
    }
    let status = child.wait()?;
    if !status.success() && !terminated {
        bail!("pong process failed: {status}");
    }
    Ok(json!({
        "mode": "pingpong",
        "iterations": args.iterations,
        "period_us": args.period_us,
        "latency_us": percentiles_us(&latency),
        "one_way_us": percentiles_us(&one_way),
        "round_trip_us": percentiles_us(&rtt),
        "wake_lateness_us": percentiles_us(&wake),
        "missed_cycles": missed,
        "timeouts": timeouts,
        "terminated": terminated,
        "notes": "latency = pong publish_ns - ping publish_ns; one_way = pong receive_ns - ping publish_ns; round_trip = ping receive - ping publish",
    }))
}

/// SIGTERM, not SIGKILL: the pong's WaitSet turns it into a termination request and the process
/// removes its iceoryx2 resources on the way out.
fn stop_child(child: &std::process::Child) {
    let _ = kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM);
}

fn pong(run: &RunId) -> Result<()> {
    // Die with the ping process (SIGTERM is turned into a termination request by iceoryx2).
    die_with_parent(Signal::SIGTERM);
    let node = ipc::create_node(run, Role::Controller)?;
    let name = port_name(Role::Controller)?;
    let state_listener = ipc::open_event(&node, run, Topic::State)?
        .listener_builder()
        .name(&name)
        .create()?;
    let state_sub = ipc::open_pubsub::<StateSample>(&node, run, Topic::State)?
        .subscriber_builder()
        .name(&name)
        .create()?;
    let torque_notifier = ipc::open_event(&node, run, Topic::Torque)?
        .notifier_builder()
        .name(&name)
        .create()?;
    let torque_pub = ipc::open_pubsub::<TorqueSample>(&node, run, Topic::Torque)?
        .publisher_builder()
        .name(&name)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()?;

    let waitset = ipc::waitset()?;
    let guard = waitset.attach_notification(&state_listener)?;
    let mut seq = 0u64;
    let mut error: Option<anyhow::Error> = None;
    let result = waitset.wait_and_process(|id| {
        if !id.has_event_from(&guard) {
            return CallbackProgression::Continue;
        }
        let _ = state_listener.try_wait(|_| {});
        let mut stop = false;
        let mut reply = |s: &StateSample| -> Result<()> {
            let receive_ns = monotonic_ns();
            let t = TorqueSample {
                seq,
                state_seq: s.seq,
                state_publish_ns: s.publish_ns,
                receive_ns,
                publish_ns: monotonic_ns(),
                ..Default::default()
            };
            torque_pub.loan_uninit()?.write_payload(t).send()?;
            torque_notifier.notify()?;
            seq += 1;
            Ok(())
        };
        loop {
            match state_sub.receive() {
                Ok(Some(s)) => {
                    if let Err(e) = reply(&s) {
                        error = Some(e);
                        return CallbackProgression::Stop;
                    }
                    stop |= s.is_final();
                }
                Ok(None) => break,
                Err(e) => {
                    error = Some(e.into());
                    return CallbackProgression::Stop;
                }
            }
        }
        if stop {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    })?;
    drop(guard);
    if let Some(e) = error {
        return Err(e);
    }
    // StopRequest: final sample answered. TerminationRequest/Interrupt: ping went away.
    let _ = result;
    Ok(())
}
