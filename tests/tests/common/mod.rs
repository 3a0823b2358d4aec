//! Helpers for the end-to-end tests: the real binaries and their processes. The run folders
//! are read with `output::run_folder`, the readers `supervisor soak` checks runs with; the
//! wrappers here only turn their errors into panics.
#![allow(dead_code)]

pub use output::run_folder::{self, RunFolderError, SeqStream, Trace};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::{Duration, Instant};

/// The machine the tests' processes run on. libtest runs the tests on parallel threads of this
/// one process, so each test that starts a process holds the machine for its whole length:
/// [`shared_machine`] beside other tests, or [`whole_machine`] for a test that must be alone
/// on it: one that loads every core, sweeps every run's files regardless of age, or compares
/// the timing of two of its own runs (another test's stack would skew one and not the other).
static MACHINE: RwLock<()> = RwLock::new(());

thread_local! {
    /// Whether this test's thread holds [`MACHINE`]: [`bin`] refuses to start a process
    /// without it, so that a test cannot forget to take it.
    static HOLDS_MACHINE: Cell<bool> = const { Cell::new(false) };
}

/// A test's hold on [`MACHINE`], released when the test ends (a failed one included).
pub struct Machine {
    _guard: MachineGuard,
}

enum MachineGuard {
    Shared(#[allow(dead_code)] RwLockReadGuard<'static, ()>),
    Whole(#[allow(dead_code)] RwLockWriteGuard<'static, ()>),
}

impl Drop for Machine {
    fn drop(&mut self) {
        HOLDS_MACHINE.with(|h| h.set(false));
    }
}

fn hold(take: impl FnOnce() -> MachineGuard) -> Machine {
    // A second hold on the same thread would wait for itself when a whole hold is queued.
    assert!(
        !HOLDS_MACHINE.with(Cell::get),
        "this test already holds the machine"
    );
    let guard = take();
    HOLDS_MACHINE.with(|h| h.set(true));
    Machine { _guard: guard }
}

/// The machine beside other tests' processes.
pub fn shared_machine() -> Machine {
    // A test that panicked while it held the machine left nothing to repair.
    hold(|| MachineGuard::Shared(MACHINE.read().unwrap_or_else(|e| e.into_inner())))
}

/// The machine to this test alone: it waits for the tests that hold it to end, and the tests
/// that come after wait for it.
pub fn whole_machine() -> Machine {
    hold(|| MachineGuard::Whole(MACHINE.write().unwrap_or_else(|e| e.into_inner())))
}

/// The workspace root (the folder of the root Cargo.toml).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace holds the tests crate")
        .to_path_buf()
}

/// A workspace binary built by the same `cargo test` (target/<profile>/<name>).
pub fn bin(name: &str) -> PathBuf {
    assert!(
        HOLDS_MACHINE.with(Cell::get),
        "a test starts {name} without holding the machine: take common::shared_machine() (or \
         whole_machine()) first"
    );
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

/// The run id run.json gives (its iceoryx2 prefix is `clmr_<run_id>_`).
pub fn run_id(dir: &Path) -> String {
    run_info(dir)["run_id"]
        .as_str()
        .expect("run.json run_id")
        .to_owned()
}

/// Waits until `pid` is gone (reaped by its parent or by init), or panics after `timeout`.
pub fn wait_gone(pid: u32, timeout: Duration) {
    let start = Instant::now();
    while pid_alive(pid) {
        assert!(
            start.elapsed() < timeout,
            "{pid} still alive after {timeout:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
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

/// Runs `tuner sim` with `tuner_args` and a lockstep `supervisor run` with `supervisor_args`,
/// both with `common`; returns both run folders.
pub fn offline_and_lockstep(
    name: &str,
    tuner_args: &[&str],
    supervisor_args: &[&str],
    common: &[&str],
) -> ([tempfile::TempDir; 2], PathBuf, PathBuf) {
    let (tmp, offline) = out_dir(&format!("{name}-offline"));
    let (tmp2, stack) = out_dir(&format!("{name}-lockstep"));
    let out = run(
        "tuner",
        &[
            &["sim", "--out", offline.to_str().unwrap()],
            tuner_args,
            common,
        ]
        .concat(),
    );
    assert!(out.status.success(), "{}", text(&out));
    let lockstep = [
        "run",
        "--mode",
        "lockstep",
        "--out",
        stack.to_str().unwrap(),
    ];
    let out = run(
        "supervisor",
        &[&lockstep[..], supervisor_args, common].concat(),
    );
    assert!(out.status.success(), "{}", text(&out));
    ([tmp, tmp2], offline, stack)
}

/// A number report.json (or a recorded message) must have: a missing or mistyped field fails
/// the test rather than stand in as 0.
pub fn u64_at(value: &serde_json::Value, pointer: &str) -> u64 {
    value
        .pointer(pointer)
        .and_then(serde_json::Value::as_u64)
        .unwrap_or_else(|| panic!("no whole number at {pointer} in {value}"))
}

/// [`u64_at`] for a real number.
pub fn f64_at(value: &serde_json::Value, pointer: &str) -> f64 {
    value
        .pointer(pointer)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or_else(|| panic!("no number at {pointer} in {value}"))
}

/// What a completed realtime run of `periods` periods guarantees however loaded the host is:
/// every period of the plant's clock was published as a state or counted as missed (report and
/// the last state agree on how many); every state and torque published is recorded, gap-free;
/// every state but the final one was answered or counted unanswered by the controller; nothing
/// was dropped on the way to the recording, and nothing but a stranger's samples left out of it;
/// a trace row per cycle; and no NaN anywhere.
/// Returns the report.
pub fn assert_every_period_accounted_for(dir: &Path, periods: u64) -> serde_json::Value {
    let r = report(dir);
    assert_eq!(r["outcome"]["status"], "completed", "{r}");
    let messages = mcap_messages(dir);
    let states = &messages["/state"];
    let state_seqs = SeqStream::of(states);
    let published_states = assert_gap_free(&state_seqs, cycles(&r), "/state");
    assert_eq!(state_seqs.first, Some(0), "/state from the first one on");
    let last = states.last().expect("/state recorded");
    assert_eq!(
        u64_at(last, "/flags") & 1,
        1,
        "the final sample closes the stream"
    );
    let misses = u64_at(&r, "/timing/deadline_misses");
    assert_eq!(u64_at(last, "/missed_cycles"), misses, "report vs /state");
    let steps = u64_at(last, "/step");
    assert_eq!(steps, periods, "the final state is the last period's");
    assert_eq!(
        published_states - 1 + misses,
        steps,
        "every period is either published or counted as missed"
    );
    // A controller that woke to several states after a host stall answers only the newest, so
    // there may be fewer torques than states, each unanswered one counted by its loop.
    let torques = assert_gap_free(&SeqStream::of(&messages["/torque"]), cycles(&r), "/torque");
    let unanswered = u64_at(&r, "/timing/states_unanswered");
    assert_eq!(
        torques + unanswered + 1,
        published_states,
        "{torques} torques + {unanswered} unanswered states + the final one = the states published"
    );
    let recorded = u64_at(&r, "/samples/recorded");
    assert_eq!(recorded, published_states + torques, "{r}");
    // The supervisor's subscribers see a stranger's torques too (hostile.rs), which the plant
    // counts as foreign and the recording leaves out.
    let foreign = u64_at(&r, "/rejected/plant/foreign");
    assert_eq!(
        u64_at(&r, "/samples/published"),
        recorded + foreign,
        "published = recorded + foreign: {r}"
    );
    assert_eq!(u64_at(&r, "/samples/dropped"), 0, "{r}");
    let trace = trace(dir);
    assert_eq!(trace.len() as u64, cycles(&r), "a trace row per cycle");
    assert_eq!(trace.non_finite(), 0, "NaN in trace.csv");
    assert_eq!(run_folder::non_finite_in_report(&r), 0, "NaN in {r}");
    for topic in ["/state", "/torque"] {
        let nulls: u64 = messages[topic].iter().map(run_folder::count_nulls).sum();
        assert_eq!(nulls, 0, "NaN (null) in the recorded {topic}");
    }
    r
}

/// A run's `timing.<key>.p50`, in µs.
pub fn median_us(report: &serde_json::Value, key: &str) -> f64 {
    f64_at(report, &format!("/timing/{key}/p50"))
}
