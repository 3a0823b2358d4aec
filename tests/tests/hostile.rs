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

/// The monotonic time (ns) of the first `SamplesRejected` event of `role` (0 the plant, 1 the
/// controller) for `reason` (0 a foreign sample) in a run's /events.
fn first_rejection_ns(events: &[serde_json::Value], role: i64, reason: i64) -> Option<u64> {
    events
        .iter()
        .filter(|e| e["kind"] == "SamplesRejected")
        .find(|e| {
            e["code"].as_i64() == Some(role) && e["values"][0].as_f64() == Some(reason as f64)
        })
        .map(|e| u64_at(e, "/publish_ns"))
}

/// The run time (s) of the first state published at or after the monotonic time `ns`.
fn run_time_at(states: &[serde_json::Value], ns: u64) -> f64 {
    let s = states
        .iter()
        .find(|s| u64_at(s, "/publish_ns") >= ns)
        .expect("a state after the moment");
    f64_at(s, "/t_s")
}

/// The median of |`column`| (e_v or e_psi_dot) over the trace rows with t in `window`.
fn median_abs(dir: &std::path::Path, column: &str, window: std::ops::Range<f64>) -> f64 {
    let trace = trace(dir);
    let mut e: Vec<f64> = trace
        .rows()
        .filter(|row| window.contains(&row["t"]))
        .map(|row| row[column].abs())
        .collect();
    assert!(e.len() > 100, "{} rows in {window:?}", e.len());
    e.sort_by(f64::total_cmp);
    e[e.len() / 2]
}

#[test]
fn a_stray_publisher_changes_nothing_and_every_sample_it_sends_is_counted() {
    // Compares its run with the stranger to one without: alone on the machine.
    let _machine = whole_machine();
    let (clean, _, clean_dir, _tmp_clean) = slalom_run("clean", "realtime", None);
    let (r, sent, dir, _tmp) = slalom_run("hostile", "realtime", Some("all"));
    let sent = sent.unwrap();
    let torques = u64_at(&sent, "/torques");
    let sets = u64_at(&sent, "/gain_sets");
    assert!(
        torques > 2500,
        "it answered the states of 2 s, 5 times each (fewer when a host stall swallows periods): {sent}"
    );
    assert!(sets > 100, "{sent}");

    // The run went on as runs do: every period published or counted missed, every sample of
    // its own recorded, no NaN.
    assert_every_period_accounted_for(&dir, 6000);
    assert_every_period_accounted_for(&clean_dir, 6000);

    // Tracking while the stranger acts (from the plant's first refusal of it, for the 2 s it
    // sends), at the median, against the same window of the run without it. Before the gate
    // its actuated (1, 0) and NaN answers multiplied the steady-state error 50-80 times and
    // put the plant into fail-safe ~2000 times; a host stall moves a few hundred of the 2000
    // rows, not the median.
    let messages = mcap_messages(&dir);
    let since = first_rejection_ns(&messages["/events"], 0, 0).expect("the stranger was refused");
    let from = run_time_at(&messages["/state"], since);
    let window = from..from + 2.0;
    for column in ["e_v", "e_psi_dot"] {
        let (h, c) = (
            median_abs(&dir, column, window.clone()),
            median_abs(&clean_dir, column, window.clone()),
        );
        eprintln!("median |{column}| over {window:?} s: {h:e} with the stranger, {c:e} without");
        assert!(
            h <= 3.0 * c + 1e-5,
            "median |{column}| over {window:?} s: {h} with the stranger, {c} without"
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

    // The record holds the run's own samples only; /events was told, briefly.
    let torque = &messages["/torque"];
    let tau = |t: &serde_json::Value, i: usize| t[format!("tau{i}")].as_f64();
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
