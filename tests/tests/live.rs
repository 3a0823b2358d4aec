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

    // What arrived is what was recorded, message for message, in order: a state it lacks was
    // dropped, never reordered or changed.
    assert!(!received.is_empty(), "no state arrived");
    let recorded: BTreeMap<u64, Value> = mcap_messages(&dir)["/state"]
        .iter()
        .map(|m| (u64_at(m, "/seq"), m.clone()))
        .collect();
    let seqs: Vec<u64> = received.iter().map(|m| u64_at(m, "/seq")).collect();
    assert!(
        seqs.windows(2).all(|w| w[0] < w[1]),
        "seqs out of order: {seqs:?}"
    );
    for (seq, m) in seqs.iter().zip(&received) {
        assert_eq!(Some(m), recorded.get(seq), "state {seq}");
    }
    // Counted as the client saw it: every message handed to the server for it either reached
    // it (it read until the server closed) or is counted as dropped, and so is every state
    // published from its first one on that did not arrive.
    let live = &r["live"];
    assert_eq!(live["clients"], 1, "{r}");
    let (sent, dropped) = (u64_at(live, "/sent"), u64_at(live, "/dropped"));
    let received_count = received.len() as u64;
    assert_eq!(
        received_count + dropped,
        sent,
        "{received_count} received: {live}"
    );
    let published_since = recorded.range(seqs[0]..).count() as u64;
    eprintln!(
        "live: {received_count} of the {published_since} states published from the first one it \
         got arrived; {live}"
    );
    assert!(
        published_since - received_count <= dropped,
        "{published_since} states published from seq {}, {received_count} arrived: {live}",
        seqs[0]
    );
    // A client that keeps reading loses messages only when it falls a whole backlog behind
    // (the SDK's 1024 messages, a second of /state); a host stall is a fifth of that.
    assert!(dropped * 2 <= sent, "{live}");
}

/// What a run's viewer connection can hold of messages that no one reads: the relay's send
/// buffer to the viewer (relay.rs `VIEWER_BUFFER`, 256 kB, which the kernel doubles) and the
/// client's 4 kB receive buffer (doubled too), with room to spare for the frame being written.
const STALLED_CONNECTION_BYTES: usize = 2 * 256 * 1024 + 2 * 4096 + 64 * 1024;

#[test]
fn a_client_that_stops_reading_costs_the_run_nothing_and_its_drops_are_counted() {
    // Compares two of its runs' medians: alone on the machine.
    let _machine = whole_machine();
    // The same run without a viewer, for the medians of this machine now.
    let (_tmp0, quiet) = out_dir("live-quiet");
    let baseline = finish_run(start_run(&quiet, &[]), &quiet);
    assert!(baseline.get("live").is_none(), "no `live` without --live");

    let (_tmp, dir) = out_dir("live-stalled");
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
    finish_run(child, &dir);
    drop(stalled);

    // The run went on as runs do, whatever the client: every period published or counted
    // missed, every sample recorded, no NaN.
    let r = assert_every_period_accounted_for(&dir, 3000);
    // Within the noise of the run without a client, at the median (a host stall moves tails).
    for key in ["tick_lateness_us", "latency_us"] {
        let (with, without) = (median_us(&r, key), median_us(&baseline, key));
        eprintln!("{key} p50: {with:.1} µs with the stalled client, {without:.1} µs without");
        assert!(
            with <= 3.0 * without + 100.0,
            "{key} p50: {with} µs with the stalled client, {without} µs without"
        );
    }

    // Its drops are counted: of what was offered to it, at most what the connection's buffers
    // hold reached it, whatever the timing. It stopped reading 3 s of states and torques (6000
    // messages, 2.7 MB, fewer when a host stall swallowed periods).
    let live = &r["live"];
    eprintln!("live: {live}");
    assert_eq!(live["clients"], 1, "{r}");
    let (sent, dropped) = (u64_at(live, "/sent"), u64_at(live, "/dropped"));
    let messages = mcap_messages(&dir);
    let (states, torques) = (&messages["/state"], &messages["/torque"]);
    assert!(
        sent <= (states.len() + torques.len()) as u64,
        "offered more than was recorded: {live}"
    );
    let smallest = states
        .iter()
        .chain(torques)
        .map(|m| serde_json::to_vec(m).unwrap().len())
        .min()
        .unwrap();
    let fits = (STALLED_CONNECTION_BYTES / smallest) as u64;
    assert!(
        sent.saturating_sub(dropped) <= fits,
        "{} reached a client that never read (at most {fits} messages of {smallest} bytes fit): \
         {live}",
        sent.saturating_sub(dropped)
    );
    assert!(dropped > 0, "nothing counted as dropped: {live}");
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
