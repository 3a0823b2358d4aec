//! The process graph's timing against its baselines, measured in one sitting (BENCHMARKS.md).
//!
//! Rounds alternate baseline and stack so that a noisy neighbour hurts both alike:
//! * `pingpong` (raw iceoryx2 event-driven ping-pong of the same payloads) vs the stack's
//!   state→torque latency p50;
//! * `pingpong --timer-only` (a plain absolute-deadline 1 ms loop) vs the plant's wake lateness p99;
//! * the stack with MCAP recording vs without: latency p50;
//! * with `--live-client`: the stack served `--live` with one Foxglove client subscribed to
//!   /state and /torque at full rate vs the stack without `--live`: latency p50.
//! * with `--pool-baseline`: the stack with its loops' block pool off (`CLMR_ALLOC_POOL=off`:
//!   iceoryx2's per-sample blocks come from the system allocator) vs the stack: latency p50.
//!
//! Prints a markdown table and the medians of the ratios; `--json` prints the raw numbers.

use anyhow::{bail, Context, Result};
use clap::Parser;
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

#[derive(Parser, Debug)]
#[command(about = "Stack timing against raw iceoryx2 and plain-timer baselines")]
struct Args {
    /// Rounds of (baseline, stack) pairs.
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    /// Seconds per stack run (periods per baseline run = 1000 × this).
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    #[arg(long)]
    json: bool,
    /// Also run the stack with `--live` and one connected client reading /state and /torque.
    #[arg(long)]
    live_client: bool,
    /// Also run the stack with the loops' block pool off (CLMR_ALLOC_POOL=off).
    #[arg(long)]
    pool_baseline: bool,
}

fn sibling(name: &str) -> Result<PathBuf> {
    supervisor_core::child_process::sibling_binary(name)
}

fn run_json(program: &str, args: &[String]) -> Result<Value> {
    let out = Command::new(sibling(program)?)
        .args(args)
        .output()
        .with_context(|| format!("running {program}"))?;
    if !out.status.success() {
        bail!(
            "{program} {args:?} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    serde_json::from_slice(&out.stdout).with_context(|| format!("{program} printed no JSON"))
}

/// One realtime run of the stack; `fixed` gains unless `fuzzy` (the supervisor then wakes per
/// state to schedule the gains, which is not part of the raw ping-pong it is compared with).
fn stack(seconds: f64, mcap: bool, fuzzy: bool) -> Result<Value> {
    Ok(stack_run(seconds, mcap, fuzzy, &[], |_| Ok(()))?["timing"].clone())
}

/// One realtime run of the stack (fixed gains, MCAP) with the loops' block pool off.
fn stack_without_pool(seconds: f64) -> Result<Value> {
    std::env::set_var(ipc::os::loop_memory::ALLOC_POOL_ENV, "off");
    let report = stack_run(seconds, true, false, &[], |_| Ok(()));
    std::env::remove_var(ipc::os::loop_memory::ALLOC_POOL_ENV);
    Ok(report?["timing"].clone())
}

/// One realtime run of the stack with `extra` flags, `during` called once it started; returns
/// its report.
fn stack_run(
    seconds: f64,
    mcap: bool,
    fuzzy: bool,
    extra: &[String],
    during: impl FnOnce(&mut std::process::Child) -> Result<()>,
) -> Result<Value> {
    let dir = tempdir()?;
    let mut args = vec![
        "run".to_string(),
        if fuzzy { "--fuzzy" } else { "--fixed" }.into(),
        "--scenario".into(),
        "slalom-disturbed".into(),
        "--duration".into(),
        seconds.to_string(),
        "--no-plots".into(),
        "--no-trace".into(),
        "--out".into(),
        dir.display().to_string(),
    ];
    if !mcap {
        args.push("--no-mcap".into());
    }
    args.extend_from_slice(extra);
    let mut child = Command::new(sibling("supervisor")?)
        .args(&args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()?;
    let during = during(&mut child);
    let out = child.wait_with_output()?;
    during?;
    if !out.status.success() {
        bail!(
            "supervisor run failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let report: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json"))?)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(report)
}

/// The stack served `--live` on a free port with one client subscribed to /state and /torque,
/// reading every message; returns the report and the messages the client got.
fn stack_with_live_client(seconds: f64) -> Result<(Value, u64)> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let extra = [format!("--live=127.0.0.1:{port}")];
    let mut received = 0;
    let report = stack_run(seconds, true, false, &extra, |child| {
        received = live_client::read_state_and_torque(port, child)?;
        Ok(())
    })?;
    Ok((report, received))
}

/// A minimal Foxglove WebSocket client: subscribes to /state and /torque and reads until the
/// server closes the connection at the end of the run.
mod live_client {
    use anyhow::{bail, Context, Result};
    use serde_json::{json, Value};
    use std::time::{Duration, Instant};
    use tungstenite::client::IntoClientRequest;
    use tungstenite::Message;

    pub fn read_state_and_torque(port: u16, child: &mut std::process::Child) -> Result<u64> {
        let started = Instant::now();
        let mut ws = loop {
            let mut request = format!("ws://127.0.0.1:{port}").into_client_request()?;
            request
                .headers_mut()
                .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse()?);
            match tungstenite::connect(request) {
                Ok((ws, _)) => break ws,
                Err(e) => {
                    if started.elapsed() > Duration::from_secs(20) || child.try_wait()?.is_some() {
                        bail!("no live server on port {port}: {e}");
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        };
        let mut wanted = Vec::new();
        while wanted.len() < 2 {
            if let Message::Text(text) = ws.read().context("reading the advertisements")? {
                let op: Value = serde_json::from_str(&text)?;
                if op["op"] == "advertise" {
                    for c in op["channels"].as_array().into_iter().flatten() {
                        if c["topic"] == "/state" || c["topic"] == "/torque" {
                            wanted.push(c["id"].clone());
                        }
                    }
                }
            }
        }
        let subscriptions: Vec<Value> = wanted
            .iter()
            .enumerate()
            .map(|(i, id)| json!({"id": i + 1, "channelId": id}))
            .collect();
        let op = json!({"op": "subscribe", "subscriptions": subscriptions});
        ws.send(Message::Text(op.to_string().into()))?;
        let mut received = 0;
        while let Ok(message) = ws.read() {
            received += u64::from(message.is_binary());
        }
        Ok(received)
    }
}

fn tempdir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!(
        "clmr-bench-{}-{}",
        std::process::id(),
        ipc::os::clock::monotonic_ns()
    ));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

fn get(v: &Value, path: &[&str]) -> f64 {
    path.iter()
        .fold(v, |v, k| &v[*k])
        .as_f64()
        .unwrap_or(f64::NAN)
}

fn median(xs: Vec<f64>) -> f64 {
    supervisor_core::timing::median(xs).unwrap_or(f64::NAN)
}

fn main() -> Result<()> {
    let args = Args::parse();
    let iterations = ((args.seconds * 1000.0) as u64).to_string();
    let mut rows = Vec::new();
    for round in 0..args.rounds {
        let ping = run_json("pingpong", &["--iterations".into(), iterations.clone()])?;
        let timer = run_json(
            "pingpong",
            &[
                "--timer-only".into(),
                "--iterations".into(),
                iterations.clone(),
            ],
        )?;
        let with_mcap = stack(args.seconds, true, false)?;
        let without_mcap = stack(args.seconds, false, false)?;
        let fuzzy = stack(args.seconds, true, true)?;
        let live = if args.live_client {
            Some(stack_with_live_client(args.seconds)?)
        } else {
            None
        };
        let without_pool = if args.pool_baseline {
            Some(stack_without_pool(args.seconds)?)
        } else {
            None
        };
        let mut row = serde_json::json!({
            "round": round,
            "pingpong_latency_p50_us": get(&ping, &["latency_us", "p50"]),
            "stack_latency_p50_us": get(&with_mcap, &["latency_us", "p50"]),
            "stack_no_mcap_latency_p50_us": get(&without_mcap, &["latency_us", "p50"]),
            "timer_lateness_p99_us": get(&timer, &["wake_lateness_us", "p99"]),
            "plant_lateness_p99_us": get(&with_mcap, &["tick_lateness_us", "p99"]),
            "plant_deadline_misses": get(&with_mcap, &["deadline_misses"]),
            "stack_fuzzy_latency_p50_us": get(&fuzzy, &["latency_us", "p50"]),
        });
        if let Some((report, received)) = &live {
            row["stack_live_latency_p50_us"] = get(report, &["timing", "latency_us", "p50"]).into();
            row["stack_live_deadline_misses"] = get(report, &["timing", "deadline_misses"]).into();
            row["live"] = report["live"].clone();
            row["live_client_received"] = (*received).into();
        }
        if let Some(timing) = &without_pool {
            row["stack_no_pool_latency_p50_us"] = get(timing, &["latency_us", "p50"]).into();
            row["stack_no_pool_system_allocations"] = timing["loop_allocations"].clone();
            row["stack_loop_allocations"] = with_mcap["loop_allocations"].clone();
        }
        eprintln!("round {round}: {row}");
        rows.push(row);
    }
    let col = |k: &str| {
        rows.iter()
            .map(|r| r[k].as_f64().unwrap_or(f64::NAN))
            .collect::<Vec<_>>()
    };
    let ratio = |a: &str, b: &str| median(col(a).iter().zip(col(b)).map(|(x, y)| x / y).collect());
    let mut summary = serde_json::json!({
        "rounds": rows,
        "latency_ratio_stack_over_pingpong": ratio("stack_latency_p50_us", "pingpong_latency_p50_us"),
        "lateness_ratio_plant_over_timer_p99": ratio("plant_lateness_p99_us", "timer_lateness_p99_us"),
        "latency_ratio_mcap_over_no_mcap": ratio("stack_latency_p50_us", "stack_no_mcap_latency_p50_us"),
    });
    if args.live_client {
        summary["latency_ratio_live_client_over_no_live"] =
            ratio("stack_live_latency_p50_us", "stack_latency_p50_us").into();
    }
    if args.pool_baseline {
        summary["latency_ratio_pool_over_no_pool"] =
            ratio("stack_latency_p50_us", "stack_no_pool_latency_p50_us").into();
        summary["latency_ratio_no_pool_over_pingpong"] =
            ratio("stack_no_pool_latency_p50_us", "pingpong_latency_p50_us").into();
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(());
    }
    println!("| round | pingpong p50 µs | stack p50 µs | stack w/o MCAP p50 µs | stack fuzzy p50 µs | timer p99 µs | plant p99 µs |");
    println!("|---|---|---|---|---|---|---|");
    for r in &rows {
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
            r["round"],
            f("pingpong_latency_p50_us"),
            f("stack_latency_p50_us"),
            f("stack_no_mcap_latency_p50_us"),
            f("stack_fuzzy_latency_p50_us"),
            f("timer_lateness_p99_us"),
            f("plant_lateness_p99_us")
        );
    }
    println!();
    println!(
        "median ratio, stack / pingpong latency p50: {:.2}",
        summary["latency_ratio_stack_over_pingpong"]
            .as_f64()
            .unwrap_or(f64::NAN)
    );
    println!(
        "median ratio, plant / timer wake lateness p99: {:.2}",
        summary["lateness_ratio_plant_over_timer_p99"]
            .as_f64()
            .unwrap_or(f64::NAN)
    );
    println!(
        "median ratio, with / without MCAP latency p50: {:.3}",
        summary["latency_ratio_mcap_over_no_mcap"]
            .as_f64()
            .unwrap_or(f64::NAN)
    );
    if args.pool_baseline {
        println!();
        println!("| round | pingpong p50 µs | stack (pool) p50 µs | stack (pool off) p50 µs |");
        println!("|---|---|---|---|");
        for r in &rows {
            let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
            println!(
                "| {} | {:.1} | {:.1} | {:.1} |",
                r["round"],
                f("pingpong_latency_p50_us"),
                f("stack_latency_p50_us"),
                f("stack_no_pool_latency_p50_us")
            );
        }
        println!();
        for (what, key) in [
            ("pool / pool off", "latency_ratio_pool_over_no_pool"),
            ("pool off / pingpong", "latency_ratio_no_pool_over_pingpong"),
        ] {
            println!(
                "median ratio, {what} latency p50: {:.3}",
                summary[key].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    if args.live_client {
        println!();
        println!("| round | stack p50 µs | stack --live + 1 client p50 µs | misses w/o / with | client received | live sent / dropped |");
        println!("|---|---|---|---|---|---|");
        for r in &rows {
            let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
            println!(
                "| {} | {:.1} | {:.1} | {} / {} | {} | {} / {} |",
                r["round"],
                f("stack_latency_p50_us"),
                f("stack_live_latency_p50_us"),
                f("plant_deadline_misses"),
                f("stack_live_deadline_misses"),
                r["live_client_received"],
                r["live"]["sent"],
                r["live"]["dropped"]
            );
        }
        println!();
        println!(
            "median ratio, with a live client / without --live latency p50: {:.3}",
            summary["latency_ratio_live_client_over_no_live"]
                .as_f64()
                .unwrap_or(f64::NAN)
        );
    }
    Ok(())
}
