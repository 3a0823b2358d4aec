//! Helpers for the end-to-end tests: the real binaries, their run folders, run.mcap.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A workspace binary built by the same `cargo test` (target/<profile>/<name>).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    let path = profile_dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: build the binaries first (`cargo build --release --workspace --bins`)",
        path.display()
    );
    path
}

pub fn command(name: &str) -> Command {
    let mut c = Command::new(bin(name));
    c.env("CLMR_LOG", "warn");
    c
}

pub fn run(name: &str, args: &[&str]) -> Output {
    command(name).args(args).output().expect("binary runs")
}

pub fn spawn(name: &str, args: &[&str]) -> Child {
    command(name)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary starts")
}

pub fn text(out: &Output) -> String {
    format!(
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

pub fn report(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json written");
    serde_json::from_str(&text).expect("report.json is JSON")
}

/// Waits until `path` exists (a child writes it), or panics after `timeout`.
pub fn wait_for_file(path: &Path, timeout: Duration) {
    let start = Instant::now();
    while !path.exists() {
        assert!(
            start.elapsed() < timeout,
            "{} did not appear within {timeout:?}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

pub fn wait_with_timeout(child: &mut Child, timeout: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return status;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("process did not finish within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn pid_alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks for existence.
    let alive = unsafe { libc::kill(pid as i32, 0) } == 0;
    // A zombie still answers kill(0): look at its state.
    alive
        && std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map(|s| s.split_whitespace().nth(2).is_none_or(|st| st != "Z"))
            .unwrap_or(false)
}

/// Every JSON message of every channel in an MCAP file, by topic, in file order.
pub fn mcap_messages(path: &Path) -> BTreeMap<String, Vec<serde_json::Value>> {
    let bytes = std::fs::read(path).expect("run.mcap");
    let mut out: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let message = message.expect("readable message");
        let value: serde_json::Value = serde_json::from_slice(&message.data).expect("json message");
        out.entry(message.channel.topic.clone())
            .or_default()
            .push(value);
    }
    out
}

pub fn has_summary(path: &Path) -> bool {
    let bytes = std::fs::read(path).expect("run.mcap");
    matches!(mcap::Summary::read(&bytes), Ok(Some(_)))
}

/// A fresh folder for one test's outputs.
pub fn out_dir(name: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::Builder::new()
        .prefix(name)
        .tempdir()
        .expect("tempdir");
    let dir = tmp.path().join("run");
    (tmp, dir)
}

/// Starts `supervisor run --fixed --scenario slalom --duration <duration> --no-plots` into a
/// fresh folder and waits until the stack is up (its run.json exists).
pub fn start_stack(name: &str, duration: &str) -> (tempfile::TempDir, PathBuf, Child) {
    let (tmp, dir) = out_dir(name);
    let child = spawn("supervisor", &fixed_slalom_run(duration, &dir, &[]));
    wait_for_file(&dir.join("run.json"), Duration::from_secs(20));
    (tmp, dir, child)
}

/// A run folder's run.json.
pub fn run_info(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).expect("run.json"))
        .expect("run.json is JSON")
}

/// The pid run.json gives for `who` (`supervisor_pid`, `plant_pid`, `controller_pid`).
pub fn pid_of(dir: &Path, who: &str) -> u32 {
    run_info(dir)[who]
        .as_u64()
        .unwrap_or_else(|| panic!("run.json lacks {who}")) as u32
}

/// The `seq` fields of recorded messages.
pub fn seqs(messages: &[serde_json::Value]) -> Vec<u64> {
    messages
        .iter()
        .map(|m| m["seq"].as_u64().expect("seq"))
        .collect()
}

pub fn assert_gap_free(seqs: &[u64], what: &str) {
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1),
        "gap in {what} seq"
    );
}

pub fn trace_text(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("trace.csv")).expect("trace.csv written")
}

/// trace.csv's rows as numbers (columns as in TRACE_HEADER: t, x, y, θ, ψ, v, ψ̇, v_d, ψ̇_d,
/// e_v, e_ψ̇, ...).
pub fn trace_rows(dir: &Path) -> Vec<Vec<f64>> {
    trace_text(dir)
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect()
}

/// `supervisor run --fixed --scenario slalom --duration <duration> --no-plots` (realtime) with
/// the fault plan `plan` (TOML text); returns the temp folder, the run folder and the output.
pub fn run_with_fault_plan(plan: &str, duration: &str) -> (tempfile::TempDir, PathBuf, Output) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let plan_path = tmp.path().join("faults.toml");
    std::fs::write(&plan_path, plan).expect("fault plan written");
    let dir = tmp.path().join("run");
    let faults = ["--faults", plan_path.to_str().unwrap()];
    let out = run("supervisor", &fixed_slalom_run(duration, &dir, &faults));
    (tmp, dir, out)
}

/// The arguments of `supervisor run --fixed --scenario slalom --duration <duration> --no-plots
/// --out <dir>`, then `extra`.
fn fixed_slalom_run<'a>(duration: &'a str, dir: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "run",
        "--fixed",
        "--scenario",
        "slalom",
        "--duration",
        duration,
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    args
}
