//! Helpers for the end-to-end tests: the real binaries and their processes. The run folders
//! are read with `output::run_folder`, the readers `supervisor soak` checks runs with; the
//! wrappers here only turn their errors into panics.
#![allow(dead_code)]

pub use output::run_folder::{self, RunFolderError, SeqStream, Trace};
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

/// Panics with the error and its causes (which name the file).
pub fn or_panic<T>(result: Result<T, RunFolderError>) -> T {
    result.unwrap_or_else(|e| {
        let mut text = e.to_string();
        let mut source = std::error::Error::source(&e);
        while let Some(s) = source {
            text += &format!(": {s}");
            source = s.source();
        }
        panic!("{text}")
    })
}

/// A run folder's report.json, as JSON.
pub fn report(dir: &Path) -> serde_json::Value {
    or_panic(run_folder::report_json(dir))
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

/// How many distinct k1 values a run folder's trace.csv holds: more than a few means the fuzzy
/// scheduler really changed the gains from cycle to cycle.
pub fn distinct_k1(dir: &Path) -> usize {
    let trace = or_panic(Trace::read(dir));
    let k1: std::collections::BTreeSet<u64> =
        trace.column("k1").iter().map(|k| k.to_bits()).collect();
    k1.len()
}

/// Whether the tests may ask for SCHED_FIFO (`--rt`); CI runs as root.
pub fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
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

/// Every JSON message of a run folder's run.mcap, by topic, in file order.
pub fn mcap_messages(dir: &Path) -> run_folder::Topics {
    or_panic(or_panic(run_folder::Mcap::read(dir)).by_topic())
}

/// True when the run folder's run.mcap was finished (it has a summary).
pub fn has_summary(dir: &Path) -> bool {
    or_panic(run_folder::Mcap::read(dir)).has_summary()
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
    start_stack_with(name, duration, &[])
}

/// [`start_stack`] with `extra` flags for `supervisor run`.
pub fn start_stack_with(
    name: &str,
    duration: &str,
    extra: &[&str],
) -> (tempfile::TempDir, PathBuf, Child) {
    let (tmp, dir) = out_dir(name);
    let child = spawn("supervisor", &fixed_slalom_run(duration, &dir, extra));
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

/// Asserts that `seqs` has no gap and at least `at_least` messages (and never fewer than two:
/// a stream of none or one has nothing to show). Returns the count.
pub fn assert_gap_free(seqs: &SeqStream, at_least: u64, what: &str) -> u64 {
    let at_least = at_least.max(2);
    assert!(
        seqs.count >= at_least,
        "{what}: {} messages, expected at least {at_least}",
        seqs.count
    );
    assert_eq!(seqs.gaps, 0, "{what}: seq gaps in {seqs:?}");
    seqs.count
}

/// A run's report.json `cycles`: its trace rows, each a state answered by a torque.
pub fn cycles(report: &serde_json::Value) -> u64 {
    report["cycles"].as_u64().expect("report.json cycles")
}

/// A run folder's trace.csv as text (runs are equal when their texts are).
pub fn trace_text(dir: &Path) -> String {
    or_panic(run_folder::trace_text(dir))
}

/// A run folder's trace.csv, columns by name.
pub fn trace(dir: &Path) -> Trace {
    or_panic(Trace::read(dir))
}

/// A run folder's scenario.toml.
pub fn scenario(dir: &Path) -> contract::Scenario {
    or_panic(run_folder::scenario(dir))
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

/// The arguments of `supervisor run <flags> --scenario <scenario> --duration <duration>
/// --no-plots --out <dir>`.
pub fn supervisor_run_args<'a>(
    flags: &[&'a str],
    scenario: &'a str,
    duration: &'a str,
    dir: &'a Path,
) -> Vec<&'a str> {
    let mut args = vec!["run"];
    args.extend_from_slice(flags);
    args.extend([
        "--scenario",
        scenario,
        "--duration",
        duration,
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ]);
    args
}

/// The arguments of `supervisor run --fixed --scenario slalom --duration <duration> --no-plots
/// --out <dir>`, then `extra`.
pub fn fixed_slalom_run<'a>(duration: &'a str, dir: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = supervisor_run_args(&["--fixed"], "slalom", duration, dir);
    args.extend_from_slice(extra);
    args
}
