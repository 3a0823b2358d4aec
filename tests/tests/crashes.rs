//! Crashes of the stack's own processes: nothing that was recorded is lost, nothing is left
//! running, and the next run starts without manual cleanup.

mod common;

use common::*;
use std::time::{Duration, Instant};

/// The /state messages readable from a file that may have no summary (a killed writer):
/// their seqs and the last one's publish time (CLOCK_MONOTONIC ns).
fn readable_states(path: &std::path::Path) -> (Vec<u64>, u64) {
    let bytes = std::fs::read(path).expect("run.mcap");
    let mut seqs = Vec::new();
    let mut last_publish_ns = 0;
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP header") {
        // A killed writer leaves an unfinished chunk at the end: read up to it.
        let Ok(message) = message else { break };
        if message.channel.topic == "/state" {
            let v: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
            seqs.push(v["seq"].as_u64().unwrap());
            last_publish_ns = v["publish_ns"].as_u64().unwrap();
        }
    }
    (seqs, last_publish_ns)
}

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out-pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[test]
fn sigkill_of_the_supervisor_stops_the_children_and_keeps_the_recording_up_to_its_last_flush() {
    let (_tmp, dir, mut sup) = start_stack("kill-supervisor", "10");
    std::thread::sleep(Duration::from_millis(1500));
    let (plant, controller) = (pid_of(&dir, "plant_pid"), pid_of(&dir, "controller_pid"));
    let killed_ns = monotonic_ns();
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

    assert!(
        !has_summary(&dir.join("run.mcap")),
        "a killed writer writes no summary"
    );
    let (seqs, last_publish_ns) = readable_states(&dir.join("run.mcap"));
    // What the kill cost: the states published after the last one that reached the disk.
    let lost_ms = killed_ns.saturating_sub(last_publish_ns) as f64 / 1e6;
    eprintln!(
        "run.mcap after SIGKILL: {} states readable, about {lost_ms:.0} ms ({:.0} states) lost after the last flush",
        seqs.len(),
        lost_ms
    );
    // Readable up to the last flush: every state from the first one on, and flushes every 250 ms
    // lose at most one interval (plus a stall). Measured against the kill, not against how long
    // the stack took to start, which a busy machine stretches.
    assert_eq!(seqs.first(), Some(&0), "readable from the first state");
    assert!(
        lost_ms < 500.0,
        "{lost_ms} ms lost of {} states",
        seqs.len()
    );
    assert_gap_free(&seqs, "recorded /state");
}

#[test]
fn after_sigkill_of_every_process_the_next_run_starts_without_cleanup() {
    let (_tmp, dir, mut sup) = start_stack("kill-all", "10");
    std::thread::sleep(Duration::from_millis(800));
    for pid in ["controller_pid", "plant_pid", "supervisor_pid"].map(|who| pid_of(&dir, who)) {
        // SAFETY: pids of our own stack.
        unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    }
    let _ = sup.wait();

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
}

/// What became of one run whose controller the test killed.
#[derive(Debug)]
struct KillRun {
    completed: bool,
    restarted: bool,
    state_gap_free: bool,
    /// States from the last answered one to the first in fail-safe, less late wakes.
    failsafe_after_states: Option<u64>,
    /// max |e| over [t_r + 200 ms, t_r + 250 ms], t_r the first state back under control.
    error_after_restart: Option<f64>,
}

fn kill_controller_after(delay: Duration, name: &str) -> KillRun {
    let (_tmp, dir, mut sup) = start_stack(name, "2.5");
    std::thread::sleep(delay);
    let first = pid_of(&dir, "controller_pid");
    // SAFETY: a pid of our own stack.
    unsafe { libc::kill(first as i32, libc::SIGKILL) };
    let status = wait_with_timeout(&mut sup, Duration::from_secs(30));
    let r = report(&dir);
    let messages = mcap_messages(&dir.join("run.mcap"));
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
        trace_rows(&dir)
            .iter()
            .filter(|row| row[0] >= t_r + 0.2 && row[0] <= t_r + 0.25)
            .map(|row| row[9].abs().max(row[10].abs()))
            .reduce(f64::max)
    });
    KillRun {
        completed: status.success() && r["outcome"]["status"] == "completed",
        restarted: pid_of(&dir, "controller_pid") != first,
        state_gap_free: seqs(states).windows(2).all(|w| w[1] == w[0] + 1),
        failsafe_after_states,
        error_after_restart,
    }
}

#[test]
fn sigkill_of_the_controller_at_random_times_in_ten_runs_always_recovers() {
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
    assert!(all(&|r| r.state_gap_free), "seed {seed}: {runs:#?}");
    // The last torque answered state k; the 3 cycles after it without torque end in fail-safe,
    // so the first braking state is k + 4 at the latest.
    assert!(
        all(&|r| r.failsafe_after_states.is_some_and(|n| n <= 4)),
        "seed {seed}: {runs:#?}"
    );
    // Back within 2 % of the reference (scale 1 on both channels) 200 ms after the restart.
    let tracking = runs
        .iter()
        .filter(|r| r.error_after_restart.is_some_and(|e| e < 0.02))
        .count();
    assert!(
        tracking >= 9,
        "{tracking} of 10 tracking (seed {seed}): {runs:#?}"
    );
}

#[test]
fn a_fault_plan_kills_and_hangs_the_controller_and_the_stack_recovers_from_both() {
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
    let events = &mcap_messages(&dir.join("run.mcap"))["/events"];
    let injected = events
        .iter()
        .filter(|e| e["kind"] == "Fault" && e["text"].as_str().unwrap().contains("injected"))
        .count();
    assert_eq!(injected, 2);
    for kind in ["FaultDetected", "FaultRecovered"] {
        let n = events.iter().filter(|e| e["kind"] == kind).count();
        assert_eq!(n, 2, "{kind} events");
    }
    let seqs = seqs(&mcap_messages(&dir.join("run.mcap"))["/state"]);
    assert_gap_free(&seqs, "/state");
}

#[test]
fn a_bad_fault_plan_is_refused_before_anything_starts() {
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
    assert!(has_summary(&dir.join("run.mcap")));
    let messages = mcap_messages(&dir.join("run.mcap"));
    assert_gap_free(&seqs(&messages["/state"]), "/state");
    let rows = trace_rows(&dir);
    let last_t = rows.last().expect("trace rows")[0];
    assert!((0.9..1.5).contains(&last_t), "trace ends at {last_t}");
    assert!(rows.iter().flatten().all(|x| x.is_finite()));
}
