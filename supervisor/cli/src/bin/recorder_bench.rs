//! Throughput of the MCAP recorder's writer thread: how many messages per second it turns into
//! compressed chunks, against the 2 000 messages/s (one state and one torque per 1 ms cycle) a
//! nominal run asks.
//!
//! Each round queues `--records` alternating state and torque records (a queue large enough that
//! none is dropped) and times from the first push until [`Recorder::finish`] has written the
//! summary: serialisation, zstd and the write to the page cache, all on the writer thread.
//! Prints one line per round and the median; `--json` prints the raw numbers.

use std::time::Instant;

use anyhow::{ensure, Result};
use clap::Parser;
use ipc::os::clock::monotonic_ns;
use supervisor_core::recorder::{Record, Recorder, RecorderOptions};
use wire::{StateSample, TorqueSample};

#[derive(Parser, Debug)]
#[command(about = "MCAP recorder writer throughput (messages/s)")]
struct Args {
    /// Records per round, half state and half torque.
    #[arg(long, default_value_t = 100_000)]
    records: u64,
    /// Rounds; the median is reported.
    #[arg(long, default_value_t = 5)]
    rounds: usize,
    #[arg(long)]
    json: bool,
}

/// A state of a car on a 1 kHz slalom: varied floats, so that formatting and compression cost
/// what they cost on a real run.
fn state(seq: u64) -> StateSample {
    let t = seq as f64 * 1e-3;
    StateSample {
        seq,
        step: seq,
        t_s: t,
        q: [
            t,
            (0.5 * t).sin(),
            0.5 * (0.5 * t).cos(),
            0.1 * t.sin(),
            3.0 * t,
        ],
        v: [1.0 + 0.01 * t.cos(), 0.1 * t.cos()],
        sensed_v: [1.0 + 0.01 * t.cos(), 0.1 * t.cos()],
        d: [0.02 * (7.0 * t).sin(), 0.0],
        publish_ns: monotonic_ns(),
        wake_lateness_ns: 10_000 + (seq % 97) as i64 * 131,
        ..Default::default()
    }
}

fn torque(seq: u64) -> TorqueSample {
    let t = seq as f64 * 1e-3;
    let publish_ns = monotonic_ns();
    TorqueSample {
        seq,
        state_seq: seq,
        tau: [2.0 * t.sin(), -0.3 * (0.5 * t).cos()],
        sigma: [0.01 * t.cos(), 0.02 * t.sin()],
        e: [0.001 * t.sin(), 0.002 * t.cos()],
        gains: [5.0, 4.0, 0.1, 0.2],
        gain_set_id: 1,
        state_publish_ns: publish_ns - 40_000 - (seq % 13) * 977,
        receive_ns: publish_ns - 30_000,
        publish_ns,
        compute_ns: 2_500 + (seq % 7) * 101,
    }
}

struct Round {
    messages_per_s: f64,
    bytes_per_message: f64,
}

fn round(records: u64) -> Result<Round> {
    let path = std::env::temp_dir().join(format!(
        "clmr-recorder-bench-{}-{}.mcap",
        std::process::id(),
        monotonic_ns()
    ));
    let options = RecorderOptions {
        capacity: records as usize,
        ..Default::default()
    };
    let recorder = Recorder::start(&path, options)?;
    let started = Instant::now();
    for seq in 0..records / 2 {
        recorder.push(Record::State(state(seq)));
        recorder.push(Record::Torque(torque(seq)));
    }
    let stats = recorder.finish()?;
    let elapsed = started.elapsed().as_secs_f64();
    std::fs::remove_file(&path).ok();
    ensure!(stats.dropped == 0, "{} records dropped", stats.dropped);
    let messages = stats.recorded_total() as f64;
    Ok(Round {
        messages_per_s: messages / elapsed,
        bytes_per_message: stats.bytes as f64 / messages,
    })
}

fn main() -> Result<()> {
    let args = Args::parse();
    ensure!(args.records >= 2 && args.rounds >= 1, "nothing to measure");
    let mut rates = Vec::new();
    let mut bytes = 0.0;
    for i in 0..args.rounds {
        let r = round(args.records)?;
        eprintln!(
            "round {i}: {:.0} messages/s, {:.1} bytes/message",
            r.messages_per_s, r.bytes_per_message
        );
        rates.push(r.messages_per_s);
        bytes = r.bytes_per_message;
    }
    let median = supervisor_core::timing::median(rates.clone()).unwrap_or(f64::NAN);
    // A nominal run records one state and one torque per 1 ms cycle.
    let nominal = 2_000.0;
    if args.json {
        let out = serde_json::json!({
            "records": args.records,
            "messages_per_s": rates,
            "median_messages_per_s": median,
            "bytes_per_message": bytes,
            "margin_over_nominal": median / nominal,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{} records/round, median {median:.0} messages/s ({:.0}x the nominal 2 000/s), {bytes:.1} bytes/message",
            args.records,
            median / nominal
        );
    }
    Ok(())
}
