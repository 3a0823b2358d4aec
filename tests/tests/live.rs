//! `supervisor run --live`: a Foxglove client written here, speaking the Foxglove WebSocket
//! protocol (subprotocol `foxglove.sdk.v1`) to the real supervisor, against the run.mcap of the
//! same run.

use crate::common::*;
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Child;
use std::time::{Duration, Instant};
use tokio::net::{TcpSocket, TcpStream};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// The binary opcode of a message on a subscription.
const MESSAGE_DATA: u8 = 0x01;

type Socket = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// A port no one listens on now (the OS's pick, released for the supervisor to take).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// `supervisor run --fixed --scenario slalom --duration 3 --no-plots --out <dir>` plus `extra`.
fn start_run(dir: &Path, extra: &[&str]) -> Child {
    spawn("supervisor", &fixed_slalom_run("3", dir, extra))
}

/// Waits for the run and returns its report; panics with its output if it failed.
fn finish_run(mut child: Child, dir: &Path) -> Value {
    let status = wait_with_timeout(&mut child, Duration::from_secs(30));
    let out = child.wait_with_output().expect("output");
    assert!(status.success(), "{status}: {}", text(&out));
    let r = report(dir);
    assert_eq!(r["outcome"]["status"], "completed", "{r}");
    r
}

/// Connects to the live server at `port`, retrying while the supervisor starts; with
/// `receive_buffer`, the socket's receive buffer is that small (a client that stops reading
/// then fills it soon).
async fn connect(port: u16, receive_buffer: Option<u32>) -> Socket {
    let started = Instant::now();
    loop {
        let socket = TcpSocket::new_v4().expect("socket");
        if let Some(bytes) = receive_buffer {
            socket.set_recv_buffer_size(bytes).expect("SO_RCVBUF");
        }
        match socket.connect(([127, 0, 0, 1], port).into()).await {
            Ok(stream) => {
                let mut request = format!("ws://127.0.0.1:{port}")
                    .into_client_request()
                    .unwrap();
                request
                    .headers_mut()
                    .insert("sec-websocket-protocol", SUBPROTOCOL.parse().unwrap());
                let (ws, response) =
                    tokio_tungstenite::client_async(request, MaybeTlsStream::Plain(stream))
                        .await
                        .expect("WebSocket handshake");
                assert_eq!(
                    response.headers()["sec-websocket-protocol"],
                    SUBPROTOCOL,
                    "the server speaks {SUBPROTOCOL}"
                );
                return ws;
            }
            Err(e) if started.elapsed() < Duration::from_secs(20) => {
                let _ = e;
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            Err(e) => panic!("no live server on port {port}: {e}"),
        }
    }
}

/// An advertised channel.
#[derive(Debug, Clone)]
struct Channel {
    id: u64,
    encoding: String,
    schema_name: String,
    schema_encoding: String,
    schema: Value,
}

/// Reads text messages until every topic in `topics` was advertised; checks serverInfo first.
async fn advertised(ws: &mut Socket, topics: &[&str]) -> BTreeMap<String, Channel> {
    let mut channels = BTreeMap::new();
    let mut server_info = None;
    while !topics.iter().all(|t| channels.contains_key(*t)) {
        let message = tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .expect("advertisements within 10 s")
            .expect("the connection stays open")
            .expect("a message");
        let Message::Text(text) = message else {
            continue;
        };
        let op: Value = serde_json::from_str(&text).expect("JSON");
        match op["op"].as_str() {
            Some("serverInfo") => server_info = Some(op),
            Some("advertise") => {
                for c in op["channels"].as_array().unwrap() {
                    let schema_text = c["schema"].as_str().expect("a JSON Schema as text");
                    channels.insert(
                        c["topic"].as_str().unwrap().to_string(),
                        Channel {
                            id: c["id"].as_u64().unwrap(),
                            encoding: c["encoding"].as_str().unwrap().to_string(),
                            schema_name: c["schemaName"].as_str().unwrap().to_string(),
                            schema_encoding: c["schemaEncoding"]
                                .as_str()
                                .unwrap_or_default()
                                .to_string(),
                            schema: serde_json::from_str(schema_text).expect("schema is JSON"),
                        },
                    );
                }
            }
            _ => {}
        }
    }
    let info = server_info.expect("serverInfo comes before the advertisements");
    assert!(
        info["name"].as_str().unwrap_or_default().contains("clmr"),
        "{info}"
    );
    channels
}

/// Subscribes to `channels`, subscription ids 1, 2, ... in their order.
async fn subscribe(ws: &mut Socket, channels: &[&Channel]) {
    let subscriptions: Vec<Value> = channels
        .iter()
        .enumerate()
        .map(|(i, c)| json!({"id": i + 1, "channelId": c.id}))
        .collect();
    let op = json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::Text(op.to_string().into()))
        .await
        .expect("subscribe sent");
}

/// A message on a subscription: opcode, subscription id, log time, payload.
fn message_data(bytes: &[u8]) -> Option<(u32, u64, &[u8])> {
    if bytes.len() < 13 || bytes[0] != MESSAGE_DATA {
        return None;
    }
    let subscription = u32::from_le_bytes(bytes[1..5].try_into().unwrap());
    let log_time = u64::from_le_bytes(bytes[5..13].try_into().unwrap());
    Some((subscription, log_time, &bytes[13..]))
}

/// The `/state` seqs of a run's run.mcap.
fn recorded_state_seqs(dir: &Path) -> Vec<u64> {
    mcap_messages(dir)["/state"]
        .iter()
        .map(|m| m["seq"].as_u64().expect("seq"))
        .collect()
}

#[test]
fn a_foxglove_client_gets_the_states_of_a_live_run_gap_free_and_valid() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("live-client");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let child = start_run(&dir, &["--live", &addr]);

    let rt = tokio::runtime::Runtime::new().unwrap();
    let (received, channel) = rt.block_on(async {
        let mut ws = connect(port, None).await;
        let channels = advertised(
            &mut ws,
            &["/state", "/torque", "/timing/histogram", "/faults"],
        )
        .await;
        for topic in [
            "/state",
            "/torque",
            "/gains",
            "/events",
            "/timing",
            "/timing/histogram",
            "/faults",
        ] {
            assert!(channels.contains_key(topic), "{topic} is not advertised");
        }
        let state = channels["/state"].clone();
        subscribe(&mut ws, &[&state]).await;
        let mut received = Vec::new();
        // Until the server closes the connection at the end of the run.
        while let Ok(Some(Ok(message))) =
            tokio::time::timeout(Duration::from_secs(15), ws.next()).await
        {
            let Message::Binary(bytes) = message else {
                continue;
            };
            let (subscription, log_time, payload) =
                message_data(&bytes).expect("binary messages are message data");
            assert_eq!(subscription, 1, "only /state was subscribed to");
            assert!(
                log_time > 1_500_000_000_000_000_000,
                "a wall-clock log time"
            );
            received.push(serde_json::from_slice::<Value>(payload).expect("JSON payload"));
        }
        (received, state)
    });
    let r = finish_run(child, &dir);

    // The advertised channel is run.mcap's: same encoding, schema name and schema.
    assert_eq!(
        (
            channel.encoding.as_str(),
            channel.schema_name.as_str(),
            channel.schema_encoding.as_str()
        ),
        ("json", "clmr.State", "jsonschema")
    );
    let validator = jsonschema::validator_for(&channel.schema).expect("a valid JSON Schema");
    for m in &received {
        let errors: Vec<String> = validator.iter_errors(m).map(|e| e.to_string()).collect();
        assert!(
            errors.is_empty(),
            "{m} breaks the advertised schema: {errors:?}"
        );
    }
    // It refuses what is not a state, so the check above could fail.
    assert!(!validator.is_valid(&json!({"seq": 1})));

    let seqs: Vec<u64> = received
        .iter()
        .map(|m| m["seq"].as_u64().unwrap())
        .collect();
    assert!(seqs.len() > 100, "{} states received", seqs.len());
    let gaps: Vec<_> = seqs.windows(2).filter(|w| w[1] != w[0] + 1).collect();
    assert!(gaps.is_empty(), "seq gaps (before, after): {gaps:?}");
    let recorded = recorded_state_seqs(&dir);
    let published_after: Vec<u64> = recorded.iter().copied().filter(|&s| s >= seqs[0]).collect();
    let share = seqs.len() as f64 / published_after.len() as f64;
    eprintln!(
        "live: {} of the {} states published after the subscription arrived ({:.2} %), first seq {}",
        seqs.len(),
        published_after.len(),
        share * 100.0,
        seqs[0]
    );
    assert!(share >= 0.95, "{share}");
    // What arrived is what was recorded, message for message.
    let recorded_messages = &mcap_messages(&dir)["/state"];
    let first = recorded_messages
        .iter()
        .position(|m| m["seq"] == seqs[0])
        .unwrap();
    assert_eq!(
        received[..],
        recorded_messages[first..first + received.len()]
    );
    // Counted as the client saw it: what it got was sent, and little was dropped (at most the
    // messages still on their way when the server closed).
    let live = &r["live"];
    assert_eq!(live["clients"], 1, "{r}");
    let (sent, dropped) = (
        live["sent"].as_u64().unwrap(),
        live["dropped"].as_u64().unwrap(),
    );
    assert!(sent >= seqs.len() as u64, "{live}");
    assert!(
        sent - dropped >= seqs.len() as u64,
        "delivered at least what arrived: {live}"
    );
    assert!(dropped * 20 <= sent, "{live}");
}

#[test]
fn a_client_that_stops_reading_costs_the_run_nothing_and_its_drops_are_counted() {
    // Compares two of its runs' deadline misses: alone on the machine.
    let _machine = whole_machine();
    let misses = |r: &Value| r["timing"]["deadline_misses"].as_u64().unwrap();
    // The same run without a viewer, for the deadline misses of this machine now. A host stall
    // in one of the pair and not the other says nothing about the client: such a sitting is run
    // again, up to three times (the assertions below hold the last).
    let mut sitting = None;
    for _ in 0..3 {
        let (tmp0, quiet) = out_dir("live-quiet");
        let baseline = finish_run(start_run(&quiet, &[]), &quiet);
        assert!(baseline.get("live").is_none(), "no `live` without --live");

        let (tmp, dir) = out_dir("live-stalled");
        let port = free_port();
        let child = start_run(&dir, &["--live", &format!("127.0.0.1:{port}")]);
        let rt = tokio::runtime::Runtime::new().unwrap();
        let stalled = rt.block_on(async {
            let mut ws = connect(port, Some(4096)).await;
            let channels = advertised(&mut ws, &["/state", "/torque"]).await;
            subscribe(&mut ws, &[&channels["/state"], &channels["/torque"]]).await;
            // From here on it never reads, and keeps the connection open until the run is over.
            ws
        });
        let r = finish_run(child, &dir);
        drop(stalled);
        let quiet_sitting =
            misses(&r) <= 3 * misses(&baseline) + 30 && cycles(&r) * 10 >= cycles(&baseline) * 6;
        drop(tmp0);
        sitting = Some((baseline, r, dir, tmp));
        if quiet_sitting {
            break;
        }
    }
    let (baseline, r, dir, _tmp) = sitting.unwrap();

    // The recording lost nothing and the run ended as runs do.
    let messages = mcap_messages(&dir);
    let states = assert_gap_free(&SeqStream::of(&messages["/state"]), cycles(&r), "/state");
    assert_gap_free(
        &SeqStream::of(&messages["/torque"]),
        cycles(&r) * 9 / 10,
        "/torque",
    );
    assert_eq!(r["samples"]["dropped"], 0, "{r}");
    assert_eq!(r["samples"]["recorded"], r["samples"]["published"], "{r}");
    // The plant's clock skips the cycles a host stall swallows (80–175 ms here, several per
    // run on a busy VM), so the floor is the run without a client, measured just before.
    let quiet_states = cycles(&baseline);
    assert!(
        states * 10 >= quiet_states * 6,
        "{states} states in 3 s, {quiet_states} without the client"
    );
    // Deadline misses within the noise of the run without a client: counts, generous margins.
    let (with, without) = (misses(&r), misses(&baseline));
    eprintln!("deadline misses: {with} with the stalled client, {without} without");
    assert!(
        with <= 3 * without + 30,
        "{with} misses with the stalled client, {without} without"
    );
    // The client's drops are counted.
    let live = &r["live"];
    eprintln!("live: {live}");
    assert_eq!(live["clients"], 1, "{r}");
    let (sent, dropped) = (
        live["sent"].as_u64().unwrap(),
        live["dropped"].as_u64().unwrap(),
    );
    assert!(dropped <= sent, "{live}");
    // It stopped reading 3 s of states and torques (6000 messages, 2.7 MB, fewer when a host
    // stall swallowed periods) with a 4 kB receive buffer: at most what the connection's
    // buffers hold (~0.5 MB) reached it. Nearly all of what was published was offered to it.
    let published = r["samples"]["published"].as_u64().unwrap();
    assert!(sent * 6 >= published * 5, "{live}, {published} published");
    assert!(dropped * 2 >= sent, "{live}");
}

#[test]
fn bad_live_flags_exit_2_naming_the_flag() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("live-bad");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let taken_addr = taken.local_addr().unwrap().to_string();
    for (args, flag) in [
        (vec!["--live", "nowhere"], "--live"),
        (vec!["--live", "127.0.0.1:99999"], "--live"),
        (vec!["--live", &taken_addr], "--live"),
        (vec!["--live", "--live-rate", "0"], "--live-rate"),
        (vec!["--live", "--live-rate", "fast"], "--live-rate"),
        (vec!["--live-rate", "10"], "--live"),
        (vec!["--live", "--no-mcap"], "--no-mcap"),
    ] {
        let mut all = vec![
            "run",
            "--fixed",
            "--duration",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ];
        all.extend_from_slice(&args);
        let out = run("supervisor", &all);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(flag),
            "{args:?} does not name {flag}: {stderr}"
        );
        assert!(!dir.join("report.json").exists(), "{args:?} ran");
    }
    drop(taken);
}

#[test]
fn live_runs_in_lockstep_with_a_fault_plan_and_puts_each_fault_on_faults() {
    let _machine = shared_machine();
    let (tmp, dir) = out_dir("live-lockstep");
    let plan = tmp.path().join("kill.toml");
    std::fs::write(&plan, "[[fault]]\nat_s = 1.0\nkind = \"kill-controller\"\n").unwrap();
    let port = free_port().to_string();
    let r = finish_run(
        start_run(
            &dir,
            &[
                "--mode",
                "lockstep",
                "--faults",
                plan.to_str().unwrap(),
                "--live",
                &format!("127.0.0.1:{port}"),
            ],
        ),
        &dir,
    );
    assert_eq!(r["live"]["clients"], 0, "{r}");
    assert_eq!(r["faults"][0]["kind"], "kill-controller", "{r}");
    let faults = &mcap_messages(&dir)["/faults"];
    assert!(
        faults
            .iter()
            .any(|f| f.to_string().contains("kill-controller")),
        "{faults:?}"
    );
    // The lockstep run with its restart replays bit for bit.
    let out = run("tuner", &["replay", dir.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let replay: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (&replay["identical"], &replay["controllers"]),
        (&Value::Bool(true), &Value::from(2))
    );
}
