//! Crashes of the stack's own processes: nothing that was recorded is lost, nothing is left
//! running, and the next run starts without manual cleanup.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

/// The /state messages readable from a run.mcap that may have no summary: a killed writer
/// leaves an unfinished chunk at the end, read up to it.
fn readable_states(dir: &Path) -> Vec<serde_json::Value> {
    let mcap = or_panic(run_folder::Mcap::read(dir));
    let (mut topics, stopped) = or_panic(mcap.readable_by_topic());
    if let Some(e) = stopped {
        assert!(
            matches!(e, RunFolderError::UnreadableMessage { .. }),
            "only the unfinished end may be unreadable: {e}"
        );
    }
    topics
        .remove("/state")
        .expect("/state in the readable part of run.mcap")
}

#[test]
fn sigkill_of_the_supervisor_stops_the_children_and_keeps_the_recording_up_to_its_last_flush() {
    let _machine = shared_machine();
    let (_tmp, dir, mut sup) = start_stack("kill-supervisor", "10");
    std::thread::sleep(Duration::from_millis(1500));
    let (plant, controller) = (pid_of(&dir, "plant_pid"), pid_of(&dir, "controller_pid"));
    let killed_ns = ipc::os::clock::monotonic_ns();
    sup.kill().unwrap();
    let _ = sup.wait();
    let killed = Instant::now();
    while (pid_alive(plant) || pid_alive(controller)) && killed.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let stopped_after = killed.elapsed();
    assert!(
        !pid_alive(plant) && !pid_alive(controller),
        "children still running"
    );
    assert!(
        stopped_after < Duration::from_secs(1),
        "children stopped after {stopped_after:?}"
    );

    assert!(!has_summary(&dir), "a killed writer writes no summary");
    let states = readable_states(&dir);
    let seqs = SeqStream::of(&states);
    let last = states.last().expect("states readable");
    let last_publish_ns = last["publish_ns"].as_u64().unwrap();
    // What the kill cost: the states published after the last one that reached the disk.
    let lost_ms = killed_ns.saturating_sub(last_publish_ns) as f64 / 1e6;
    eprintln!(
        "run.mcap after SIGKILL: {} states readable, about {lost_ms:.0} ms ({:.0} states) lost after the last flush",
        seqs.count,
        lost_ms
    );
    // Readable up to the last flush: every state from the first one on, and flushes every 250 ms
    // lose at most one interval (plus a stall). Measured against the kill, not against how long
    // the stack took to start, which a busy machine stretches.
    assert_eq!(seqs.first, Some(0), "readable from the first state");
    assert!(
        lost_ms < 500.0,
        "{lost_ms} ms lost of {} states",
        seqs.count
    );
    // Every state the plant published up to the last readable one: each cycle is published
    // or counted missed, so that is its step less its misses, plus the first.
    let published = last["step"].as_u64().unwrap() - last["missed_cycles"].as_u64().unwrap() + 1;
    assert_gap_free(&seqs, published, "recorded /state");
}

/// Where iceoryx2 keeps a run's files besides /dev/shm: nodes, services, locks (its default
/// config's root, which every process of the stack uses).
const ICEORYX2_ROOT: &str = "/tmp/iceoryx2";

/// Every file and folder in /dev/shm and under [`ICEORYX2_ROOT`] whose name contains `run_id`
/// (the run's prefix is `clmr_<run_id>_`).
fn files_of_run(run_id: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, run_id: &str, found: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if entry.file_name().to_string_lossy().contains(run_id) {
                found.push(path.clone());
            }
            if entry.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&path, run_id, found);
            }
        }
    }
    let mut found = Vec::new();
    walk(Path::new("/dev/shm"), run_id, &mut found);
    walk(Path::new(ICEORYX2_ROOT), run_id, &mut found);
    found
}

#[test]
fn after_sigkill_of_every_process_the_next_run_starts_without_cleanup() {
    let _machine = shared_machine();
    let (_tmp, dir, mut sup) = start_stack("kill-all", "10");
    std::thread::sleep(Duration::from_millis(800));
    let killed_run = run_id(&dir);
    for pid in ["controller_pid", "plant_pid", "supervisor_pid"].map(|who| pid_of(&dir, who)) {
        // SAFETY: pids of our own stack.
        unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    }
    let _ = sup.wait();
    let left = files_of_run(&killed_run);
    assert!(
        left.iter().any(|p| p.starts_with("/dev/shm")),
        "SIGKILL leaves the run's segments behind: {left:?}"
    );
    // The next node's cleanup removes a dead run's last segment only once it is a minute old
    // (so a run that is just starting is never touched): age them rather than wait.
    let an_hour_ago = SystemTime::now() - Duration::from_secs(3600);
    for path in left.iter().filter(|p| p.starts_with("/dev/shm")) {
        match std::fs::File::open(path).and_then(|f| f.set_modified(an_hour_ago)) {
            // Another test's node may have cleaned it up already: gone is what we age it for.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            result => result.unwrap_or_else(|e| panic!("cannot age {}: {e}", path.display())),
        }
    }

    let (_tmp2, next) = out_dir("after-kill");
    let out = run(
        "supervisor",
        &[
            "run",
            "--mode",
            "lockstep",
            "--scenario",
            "slalom",
            "--duration",
            "1",
            "--no-plots",
            "--out",
            next.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(report(&next)["outcome"]["status"], "completed");
    // The next run's nodes removed everything the killed one left.
    let left = files_of_run(&killed_run);
    assert!(
        left.is_empty(),
        "{} files of the killed run remain, among them {:?}",
        left.len(),
        &left[..left.len().min(5)]
    );
}

/// What became of one run whose controller the test killed.
#[derive(Debug)]
struct KillRun {
    completed: bool,
    restarted: bool,
    /// The recorded /state seqs, and the report's cycles (each needs a state).
    states: SeqStream,
    cycles: u64,
    /// States from the last answered one to the first in fail-safe, less late wakes.
    failsafe_after_states: Option<u64>,
    /// max |e| over [t_r + 200 ms, t_r + 250 ms], t_r the first state back under control;
    /// `None` if the run ended before that window.
    error_after_restart: Option<f64>,
}

fn kill_controller_after(delay: Duration, name: &str) -> KillRun {
    // 3.5 s: a kill at up to 1.7 s after launch and a restart on a slow host still leave the
    // 250 ms after the restart inside the run.
    let (_tmp, dir, mut sup) = start_stack(name, "3.5");
    std::thread::sleep(delay);
    let first = pid_of(&dir, "controller_pid");
    // SAFETY: a pid of our own stack.
    unsafe { libc::kill(first as i32, libc::SIGKILL) };
    let status = wait_with_timeout(&mut sup, Duration::from_secs(30));
    let r = report(&dir);
    let messages = mcap_messages(&dir);
    let states = &messages["/state"];
    let answered: Vec<u64> = messages["/torque"]
        .iter()
        .map(|t| t["state_seq"].as_u64().unwrap())
        .collect();
    let entered = states.iter().position(|s| s["failsafe"] == 1);
    let failsafe_after_states = entered.map(|i| {
        let seq = states[i]["seq"].as_u64().unwrap();
        let last = answered
            .iter()
            .copied()
            .filter(|&a| a < seq)
            .max()
            .unwrap_or(0);
        // Only on-time cycles count towards the fail-safe: a wake a period late is the plant's
        // own delay (the VM stalls now and then), not the controller's silence.
        let late = states
            .iter()
            .filter(|s| {
                let q = s["seq"].as_u64().unwrap();
                q > last && q <= seq && s["wake_lateness_us"].as_f64().unwrap() > 1000.0
            })
            .count() as u64;
        (seq - last).saturating_sub(late)
    });
    let back = entered.and_then(|i| states[i..].iter().find(|s| s["failsafe"] == 0));
    let error_after_restart = back.and_then(|s| {
        let t_r = s["t_s"].as_f64().unwrap();
        trace(&dir)
            .rows()
            .filter(|row| row["t"] >= t_r + 0.2 && row["t"] <= t_r + 0.25)
            .map(|row| row["e_v"].abs().max(row["e_psi_dot"].abs()))
            .reduce(f64::max)
    });
    KillRun {
        completed: status.success() && r["outcome"]["status"] == "completed",
        restarted: pid_of(&dir, "controller_pid") != first,
        states: SeqStream::of(states),
        cycles: cycles(&r),
        failsafe_after_states,
        error_after_restart,
    }
}

#[test]
fn sigkill_of_the_controller_at_random_times_in_ten_runs_always_recovers() {
    let _machine = shared_machine();
    use rand::{Rng, SeedableRng};
    let seed = std::env::var("CLMR_TEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20261212u64);
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let runs: Vec<KillRun> = (0..10)
        .map(|i| {
            let delay = Duration::from_millis(rng.gen_range(300..1700));
            kill_controller_after(delay, &format!("kill-{i}"))
        })
        .collect();
    eprintln!("seed {seed}: {runs:?}");
    let all = |f: &dyn Fn(&KillRun) -> bool| runs.iter().all(f);
    assert!(all(&|r| r.completed), "seed {seed}: {runs:#?}");
    assert!(all(&|r| r.restarted), "seed {seed}: {runs:#?}");
    for (i, r) in runs.iter().enumerate() {
        assert_gap_free(
            &r.states,
            r.cycles,
            &format!("seed {seed}, run {i}: /state"),
        );
    }
    // The last torque answered state k; the 3 cycles after it without torque end in fail-safe,
    // so the first braking state is k + 4 at the latest.
    assert!(
        all(&|r| r.failsafe_after_states.is_some_and(|n| n <= 4)),
        "seed {seed}: {runs:#?}"
    );
    // Back within 2 % of the reference (scale 1 on both channels) 200 ms after the restart,
    // in all but one of the runs whose restart left that moment inside the run (a restart
    // delayed by a host stall may not).
    let measured: Vec<f64> = runs.iter().filter_map(|r| r.error_after_restart).collect();
    let tracking = measured.iter().filter(|&&e| e < 0.02).count();
    assert!(
        measured.len() >= 8 && tracking + 1 >= measured.len(),
        "{tracking} of {} measured tracking (seed {seed}): {runs:#?}",
        measured.len()
    );
}

/// In lockstep the plant waits for every torque, so a hung controller stops simulated time
/// with it: nothing brakes, nothing is detected, and the trace is the offline run's.
#[test]
fn a_hang_in_lockstep_stops_simulated_time_and_changes_nothing() {
    let _machine = shared_machine();
    let tmp = tempfile::tempdir().expect("tempdir");
    let plan = tmp.path().join("hang.toml");
    std::fs::write(
        &plan,
        "[[fault]]\nat_s = 0.5\nkind = \"hang-controller\"\nduration_s = 0.2\n",
    )
    .unwrap();
    let common = ["--scenario", "slalom", "--duration", "1", "--no-plots"];
    let supervisor = ["--fixed", "--faults", plan.to_str().unwrap()];
    let (_dirs, offline, stack) = offline_and_lockstep("hang", &[], &supervisor, &common);
    assert!(trace_text(&offline) == trace_text(&stack), "traces differ");
    let r = report(&stack);
    assert_eq!(u64_at(&r, "/timing/failsafe_cycles"), 0, "no braking");
    let faults = r["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    assert_eq!(faults[0]["kind"], "hang-controller");
    assert_eq!(faults[0]["detected_after_ms"], serde_json::Value::Null);
    assert_eq!(faults[0]["recovered_after_ms"], serde_json::Value::Null);
}

#[test]
fn a_fault_plan_kills_and_hangs_the_controller_and_the_stack_recovers_from_both() {
    let _machine = shared_machine();
    let (_tmp, dir, out) = run_with_fault_plan(
        "[[fault]]\nat_s = 2.5\nkind = \"hang-controller\"\nduration_s = 0.05\n\n[[fault]]\nat_s = 1.0\nkind = \"kill-controller\"\n",
        "4",
    );
    assert!(out.status.success(), "{}", text(&out));
    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "completed");
    let faults = r["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 2, "{faults:?}");
    let (kill, hang) = (&faults[0], &faults[1]);
    assert_eq!(kill["kind"], "kill-controller");
    assert_eq!(hang["kind"], "hang-controller");
    assert!((kill["at_s"].as_f64().unwrap() - 1.0).abs() < 0.1);
    for f in [kill, hang] {
        let detected = f["detected_after_ms"].as_f64().expect("detected");
        let recovered = f["recovered_after_ms"].as_f64().expect("recovered");
        assert!(detected <= recovered, "{f}");
        assert!(recovered < 2000.0, "{f}");
    }
    // The hang lasts 50 ms: control cannot come back sooner, and no restart is needed.
    assert!(
        hang["recovered_after_ms"].as_f64().unwrap() >= 50.0,
        "{hang}"
    );
    let events = &mcap_messages(&dir)["/events"];
    let injected = events
        .iter()
        .filter(|e| e["kind"] == "Fault" && e["text"].as_str().unwrap().contains("injected"))
        .count();
    assert_eq!(injected, 2);
    for kind in ["FaultDetected", "FaultRecovered"] {
        let n = events.iter().filter(|e| e["kind"] == kind).count();
        assert_eq!(n, 2, "{kind} events");
    }
    let states = SeqStream::of(&mcap_messages(&dir)["/state"]);
    assert_gap_free(&states, cycles(&r), "/state");
}

#[test]
fn a_bad_fault_plan_is_refused_before_anything_starts() {
    let _machine = shared_machine();
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("faults.toml");
    std::fs::write(
        &plan,
        "[[fault]]\nat_s = 30.0\nkind = \"kill-controller\"\n",
    )
    .unwrap();
    let dir = tmp.path().join("run");
    let out = run(
        "supervisor",
        &[
            "run",
            "--faults",
            plan.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("faults.toml") && err.contains("fault[0].at_s") && err.contains("horizon"),
        "{err}"
    );
    assert!(!dir.exists(), "nothing started");
}

#[test]
fn a_killed_plant_ends_the_run_aborted_with_everything_up_to_it_kept() {
    let _machine = shared_machine();
    let (_tmp, dir, out) =
        run_with_fault_plan("[[fault]]\nat_s = 1.0\nkind = \"kill-plant\"\n", "3");
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "aborted");
    assert!(
        r["outcome"]["message"]
            .as_str()
            .unwrap()
            .contains("without a final sample"),
        "{r}"
    );
    let fault = &r["faults"][0];
    assert_eq!(fault["kind"], "kill-plant");
    assert!(fault["detected_after_ms"].as_f64().is_some(), "{fault}");
    // The run has no plant to recover with: nothing claims it did.
    assert!(fault["recovered_after_ms"].is_null(), "{fault}");
    assert!(
        !pid_alive(pid_of(&dir, "controller_pid")),
        "controller left running"
    );
    // What ran is kept: a finished recording and a trace up to the kill.
    assert!(has_summary(&dir));
    let messages = mcap_messages(&dir);
    assert_gap_free(&SeqStream::of(&messages["/state"]), cycles(&r), "/state");
    let trace = trace(&dir);
    assert_eq!(trace.len() as u64, cycles(&r), "a row per cycle");
    let last_t = trace.rows().last().expect("trace rows")["t"];
    assert!((0.9..1.5).contains(&last_t), "trace ends at {last_t}");
    assert_eq!(trace.non_finite(), 0);
}
