//! Crashes of the stack's own processes: nothing that was recorded is lost, nothing is left
//! running, and the next run starts without manual cleanup.

mod common;

use common::*;
use std::time::{Duration, Instant};

/// The /state messages readable from a file that may have no summary (a killed writer).
fn readable_states(path: &std::path::Path) -> Vec<u64> {
    let bytes = std::fs::read(path).expect("run.mcap");
    let mut seqs = Vec::new();
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP header") {
        // A killed writer leaves an unfinished chunk at the end: read up to it.
        let Ok(message) = message else { break };
        if message.channel.topic == "/state" {
            let v: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
            seqs.push(v["seq"].as_u64().unwrap());
        }
    }
    seqs
}

#[test]
fn sigkill_of_the_supervisor_stops_the_children_and_keeps_the_recording_up_to_its_last_flush() {
    let (_tmp, dir, mut sup) = start_stack("kill-supervisor", "10");
    std::thread::sleep(Duration::from_millis(1500));
    let (plant, controller) = (pid_of(&dir, "plant_pid"), pid_of(&dir, "controller_pid"));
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
    let seqs = readable_states(&dir.join("run.mcap"));
    // 1.5 s ran; flushes every 250 ms lose at most one interval (plus a stall).
    assert!(seqs.len() > 900, "only {} states readable", seqs.len());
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

#[test]
fn a_fault_plan_kills_and_hangs_the_controller_and_the_stack_recovers_from_both() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("faults.toml");
    std::fs::write(
        &plan,
        "[[fault]]\nat_s = 2.5\nkind = \"hang-controller\"\nduration_s = 0.05\n\n[[fault]]\nat_s = 1.0\nkind = \"kill-controller\"\n",
    )
    .unwrap();
    let dir = tmp.path().join("run");
    let out = run(
        "supervisor",
        &[
            "run",
            "--fixed",
            "--scenario",
            "slalom",
            "--duration",
            "4",
            "--no-plots",
            "--faults",
            plan.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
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
