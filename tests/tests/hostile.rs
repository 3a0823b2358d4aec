//! Hostile samples: a stray process publishes on a live run's torque and gains services
//! through ports named like the real ones. The plant takes torque only from the run's
//! controller and the controller gain sets only from the supervisor, so the run goes on as if
//! the stranger were not there, and every one of its samples is counted.

use crate::common::*;
use std::process::Stdio;
use std::time::Duration;

/// A 6 s slalom run with fixed gains in `mode`: its report, and what the hostile publisher
/// said it sent (none for the clean run). It starts 1 s into a realtime run, and at once in
/// lockstep, which runs faster than the wall clock.
fn slalom_run(
    name: &str,
    mode: &str,
    hostile: Option<&str>,
) -> (
    serde_json::Value,
    Option<serde_json::Value>,
    std::path::PathBuf,
    tempfile::TempDir,
) {
    // With SCHED_FIFO (as root) the stranger, at normal priority, cannot take the loops' CPU:
    // what is left to compare is what the plant took from whom. Without it, deadline misses
    // (one run 20, the next 260 on this 2-core VM) move the steady-state IAE by more than 10 %.
    let mut flags = vec!["--mode", mode];
    if mode == "realtime" && is_root() {
        flags.push("--rt");
    }
    let (tmp, dir, mut sup) = start_stack_with(name, "6", &flags);
    let sent = hostile.map(|kind| {
        if mode == "realtime" {
            std::thread::sleep(Duration::from_millis(1000));
        }
        let id = run_id(&dir);
        let out = command("hostile_publisher")
            .args(["--run-id", &id, "--kind", kind, "--seconds", "2"])
            .stdin(Stdio::null())
            .output()
            .expect("hostile publisher runs");
        assert!(out.status.success(), "{}", text(&out));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).expect("it prints what it sent")
    });
    let status = wait_with_timeout(&mut sup, Duration::from_secs(40));
    assert!(status.success(), "supervisor: {status}");
    (report(&dir), sent, dir, tmp)
}

/// IAE of `column` (e_v or e_psi_dot) from `from_s` on, from trace.csv. A realtime run's IAE
/// is mostly its first 50 ms (the initial error of 1), which a late first wake changes by tens
/// of percent; the stranger acts from 1 s on.
fn iae_from(dir: &std::path::Path, column: &str, from_s: f64) -> f64 {
    let trace = Trace::read(dir).expect("trace.csv");
    let (t, e) = (trace.column("t"), trace.column(column));
    let dt = t[1] - t[0];
    t.iter()
        .zip(&e)
        .filter(|(t, _)| **t >= from_s)
        .map(|(_, e)| e.abs() * dt)
        .sum()
}

#[test]
fn a_stray_publisher_changes_nothing_and_every_sample_it_sends_is_counted() {
    // Compares its run with the stranger to one without: alone on the machine.
    let _machine = whole_machine();
    // The host stalls this VM now and then (80-175 ms, hundreds of missed deadlines even with
    // --rt), which moves the steady-state IAE of both runs by tens of percent: such a sitting
    // says nothing about the stranger, so the pair is run again, up to three times.
    let mut pair = None;
    for _ in 0..3 {
        let clean = slalom_run("clean", "realtime", None);
        let hostile = slalom_run("hostile", "realtime", Some("all"));
        let misses = |r: &serde_json::Value| r["timing"]["deadline_misses"].as_u64().unwrap();
        let quiet = misses(&clean.0) < 100 && misses(&hostile.0) < 100;
        pair = Some((clean, hostile));
        if quiet {
            break;
        }
    }
    let ((clean, _, clean_dir, _tmp_clean), (r, sent, dir, _tmp)) = pair.unwrap();
    let sent = sent.unwrap();
    let torques = sent["torques"].as_u64().unwrap();
    let sets = sent["gain_sets"].as_u64().unwrap();
    assert!(
        torques > 2500,
        "it answered the states of 2 s, 5 times each (fewer when a host stall swallows periods): {sent}"
    );
    assert!(sets > 100, "{sent}");

    assert_eq!(r["outcome"]["status"], "completed", "{r}");
    // Before the gate, the newest answer was its NaN and put the plant into fail-safe ~2000
    // times; now it causes none (scheduling noise on 2 cores, a VM stall, may brake a few
    // cycles in either run).
    let failsafe = |r: &serde_json::Value| r["timing"]["failsafe_cycles"].as_u64().unwrap();
    assert!(
        failsafe(&r) <= failsafe(&clean) + 20,
        "hostile {} vs clean {}",
        failsafe(&r),
        failsafe(&clean)
    );
    for column in ["e_v", "e_psi_dot"] {
        let (h, c) = (
            iae_from(&dir, column, 0.5),
            iae_from(&clean_dir, column, 0.5),
        );
        // Before the gate, the stranger's actuated (1, 0) doubled the whole run's IAE, which is
        // 50-80x this steady-state part, and settling took 2.16 s instead of 0.014 s. A noisy sitting moves it up to 3x either
        // way (CI saw 647 and 516 misses, the stranger's run at a third of the clean one's),
        // so the bound is one-sided and wide.
        assert!(
            h <= 4.0 * c,
            "IAE of {column} after 0.5 s: {h} with the stranger, {c} without (deadline misses {} and {}, stale answers {} and {})",
            r["timing"]["deadline_misses"],
            clean["timing"]["deadline_misses"],
            r["rejected"]["plant"]["stale_state"],
            clean["rejected"]["plant"]["stale_state"]
        );
    }

    // Every sample is counted, as a stranger's: none of its torques or sets got further.
    let rejected = &r["rejected"];
    assert_eq!(
        rejected["plant"]["foreign"].as_u64(),
        Some(torques),
        "{rejected}"
    );
    assert_eq!(
        rejected["controller"]["foreign"].as_u64(),
        Some(sets),
        "{rejected}"
    );
    // A late answer of the run's own controller (a VM stall) is a stale one, and counted.
    let stale = rejected["plant"]["stale_state"].as_u64().unwrap();
    assert!(
        stale < 60,
        "{stale} late answers in 6000 cycles: {rejected}"
    );
    for reason in [
        "non_finite",
        "beyond_limits",
        "future_state",
        "repeated_seq",
    ] {
        assert_eq!(
            rejected["plant"][reason], 0,
            "the run's own controller sent only good torque: {rejected}"
        );
    }
    assert_eq!(clean["rejected"]["plant"]["foreign"], 0);

    // The record holds the run's own samples only, all finite; /events was told, briefly.
    let trace = Trace::read(&dir).expect("trace.csv");
    assert_eq!(trace.non_finite(), 0);
    let messages = mcap_messages(&dir);
    let torque = &messages["/torque"];
    let tau = |t: &serde_json::Value, i: usize| t[format!("tau{i}")].as_f64();
    // A host stall swallows whole periods (CI recorded 4707 of a nominal 6000), so the count is
    // held to the states of this run: each has its controller's answer, bar the late ones.
    let states = messages["/state"].len();
    assert!(
        torque.len() * 20 >= states * 19 && states > 0,
        "{} torques recorded for {states} states",
        torque.len()
    );
    assert!(
        torque.iter().all(|t| [1, 2]
            .iter()
            .all(|i| tau(t, *i).is_some_and(|v| v.abs() < 1e6))),
        "a torque recorded was NaN or huge"
    );
    assert!(
        torque
            .iter()
            .all(|t| (tau(t, 1), tau(t, 2)) != (Some(1.0), Some(0.0))),
        "a stranger's (1, 0) was recorded"
    );
    assert!(
        messages
            .get("/gains")
            .is_none_or(|gains| gains.iter().all(|g| g["t1"] != 0.5)),
        "a stranger's gain set was recorded"
    );
    // Announced without flooding: per process and reason the first, at most one a second of
    // the 6 s run, and the tally.
    let mut announced: std::collections::BTreeMap<(i64, i64), u64> = Default::default();
    for e in messages["/events"]
        .iter()
        .filter(|e| e["kind"] == "SamplesRejected")
    {
        let key = (
            e["code"].as_i64().unwrap(),
            e["values"][0].as_f64().unwrap() as i64,
        );
        *announced.entry(key).or_default() += 1;
    }
    assert!(
        announced.contains_key(&(0, 0)) && announced.contains_key(&(1, 0)),
        "{announced:?}"
    );
    assert!(
        announced.values().all(|n| (2..=9).contains(n)),
        "{announced:?}"
    );
}

/// In lockstep the run is a pure function of its inputs, so a stranger that changes nothing
/// leaves the trace bit for bit as it was: before the gate, its first plausible answer to a
/// state released the plant with the stranger's torque.
#[test]
fn in_lockstep_a_stray_publisher_leaves_the_trace_bit_for_bit_as_it_was() {
    let _machine = shared_machine();
    let (clean, _, clean_dir, _t1) = slalom_run("lockstep-clean", "lockstep", None);
    let (r, sent, dir, _t2) = slalom_run("lockstep-hostile", "lockstep", Some("all"));
    let sent = sent.unwrap();
    assert!(sent["torques"].as_u64().unwrap() > 100, "{sent}");
    assert_eq!(r["outcome"]["status"], "completed", "{r}");
    assert_eq!(r["metrics"], clean["metrics"]);
    let trace = |d: &std::path::Path| std::fs::read_to_string(d.join("trace.csv")).unwrap();
    assert!(trace(&dir) == trace(&clean_dir), "the traces differ");
    // Its answers to the last states may come after the plant's last look.
    let foreign = r["rejected"]["plant"]["foreign"].as_u64().unwrap();
    let torques = sent["torques"].as_u64().unwrap();
    assert!(
        foreign <= torques && foreign + 100 >= torques,
        "{foreign} counted of {torques}: {}",
        r["rejected"]
    );
}
