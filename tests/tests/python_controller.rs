//! A foreign controller in our controller's place: `supervisor run --controller-cmd` with
//! controller/examples/python/sc_controller.py on the official iceoryx2 Python bindings,
//! written from docs/WIRE.md. The stack around it (handshake, recording, timing, gain
//! handover, watchdog and process faults) is the one our controller runs in.
//!
//! The interpreter is `target/wire-venv/bin/python` (made by scripts/python-venv.sh, which
//! `.ci/run` and the README's test command run first) or `$CLMR_PYTHON`.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The venv's interpreter; a missing one fails the test, naming the script that makes it.
fn python() -> PathBuf {
    let path = std::env::var_os("CLMR_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("target/wire-venv/bin/python"));
    assert!(
        path.exists(),
        "{} is missing: run scripts/python-venv.sh first (it makes the venv with the pinned \
         iceoryx2 bindings), or set CLMR_PYTHON",
        path.display()
    );
    path
}

fn script() -> PathBuf {
    workspace().join("controller/examples/python/sc_controller.py")
}

/// `--controller-cmd` for the Python example (paths quoted, as a shell would need them).
fn controller_cmd() -> String {
    controller_cmd_of(&script())
}

/// `--controller-cmd` for the Python script `script`.
fn controller_cmd_of(script: &Path) -> String {
    format!("'{}' '{}'", python().display(), script.display())
}

/// [`offline_and_lockstep`] with the Python controller `script` in our controller's place.
fn offline_and_python_lockstep(
    script: &Path,
    name: &str,
    tuner_args: &[&str],
    supervisor_args: &[&str],
    common: &[&str],
) -> ([tempfile::TempDir; 2], PathBuf, PathBuf) {
    let cmd = controller_cmd_of(script);
    let supervisor_args = [&["--controller-cmd", cmd.as_str()], supervisor_args].concat();
    offline_and_lockstep(name, tuner_args, &supervisor_args, common)
}

/// Every value of every row within 1e-9 (relative to the value, absolute below 1); returns
/// how many rows are equal to the bit.
fn assert_traces_match(offline: &Path, stack: &Path) -> usize {
    let (a, b) = (trace(offline), trace(stack));
    assert_eq!(a.columns(), b.columns());
    assert_eq!(a.rows().len(), b.rows().len(), "rows");
    let mut equal = 0;
    for (i, (ra, rb)) in a.rows().zip(b.rows()).enumerate() {
        let mut same = true;
        for c in a.columns() {
            let (x, y) = (ra[c.as_str()], rb[c.as_str()]);
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                "row {i} column {c}: tuner sim {x:e}, python {y:e}"
            );
            same &= x.to_bits() == y.to_bits();
        }
        equal += same as usize;
    }
    equal
}

#[test]
fn the_python_mirrors_have_the_layout_of_the_rust_wire_structs() {
    let _machine = shared_machine();
    let out = std::process::Command::new(python())
        .arg(script())
        .arg("--print-layout")
        .output()
        .expect("python runs");
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        wire::layout::layout_text()
    );
}

#[test]
fn in_lockstep_the_python_controller_gives_the_trace_of_tuner_sim() {
    let _machine = shared_machine();
    let common_args = [
        "--scenario",
        "slalom",
        "--duration",
        "3",
        "--law",
        "sc",
        "--gains",
        "455,497,0.004,0.003",
        "--no-plots",
    ];
    let (_dirs, offline, stack) =
        offline_and_python_lockstep(&script(), "py-fixed", &[], &["--fixed"], &common_args);
    let rows = trace(&stack).rows().len();
    assert_eq!(rows, 3000);
    let equal = assert_traces_match(&offline, &stack);
    eprintln!("{equal} of {rows} rows equal to the bit");
    let r = report(&stack);
    assert_eq!(r["outcome"]["status"], "completed");
    assert_eq!(r["samples"]["dropped"], 0);
    assert_eq!(
        run_info(&stack)["controller_cmd"].as_str(),
        Some(controller_cmd().as_str())
    );
}

/// The fuzzy scheduler hands a gain set over every cycle, and in lockstep the controller
/// waits for the one computed from the previous state (CLMR_AWAIT_SCHEDULED_GAINS).
#[test]
fn in_lockstep_with_the_fuzzy_scheduler_the_python_controller_gives_the_trace_of_tuner_sim() {
    let _machine = shared_machine();
    let common_args = [
        "--scenario",
        "slalom-disturbed",
        "--duration",
        "1.5",
        "--no-plots",
    ];
    let (_dirs, offline, stack) =
        offline_and_python_lockstep(&script(), "py-fuzzy", &["--fuzzy"], &[], &common_args);
    assert_traces_match(&offline, &stack);
    assert_eq!(report(&stack)["scheduler"], "fuzzy");
    let k1 = distinct_k1(&stack);
    assert!(k1 > 100, "{k1} distinct k1 values");
}

/// Realtime at 1 kHz: the run completes with the Python controller's latency in report.json,
/// it answers nearly every state as ours does in the same test, and it applies a valid
/// handover from `supervisor gains` and refuses an invalid one.
#[test]
fn in_realtime_the_python_controller_keeps_up_and_takes_gain_handovers() {
    // Compares the share of states two of its runs answered: alone on the machine.
    let _machine = whole_machine();
    let cmd = controller_cmd();
    let runs: Vec<_> = [None, Some(cmd.as_str())]
        .into_iter()
        .map(|controller| {
            let (tmp, dir) = out_dir("py-realtime");
            // With SCHED_FIFO (as root) both controllers get their CPU when a state comes;
            // without it the count compares the two-core VM's scheduling noise in two runs.
            let mut extra = vec![];
            if is_root() {
                extra.push("--rt");
            }
            if let Some(c) = controller {
                extra.extend(["--controller-cmd", c]);
            }
            let mut child = spawn("supervisor", &fixed_slalom_run("4", &dir, &extra));
            wait_for_file(&dir.join("run.json"), Duration::from_secs(20));
            std::thread::sleep(Duration::from_millis(1500));
            let handover = |gains: &[&str]| {
                run(
                    "supervisor",
                    &[&["gains", "--run", dir.to_str().unwrap()], gains].concat(),
                )
            };
            let applied = handover(&["--gains", "400,450,0.005,0.004"]);
            // Refused by the controller itself (t1 below h/2), not by the command.
            let refused = handover(&["--gains", "400,450,0.0001,0.004", "--unchecked"]);
            let status = wait_with_timeout(&mut child, Duration::from_secs(60));
            let out = child.wait_with_output().expect("output");
            assert!(status.success(), "{}", text(&out));
            (tmp, dir, applied, refused)
        })
        .collect();
    // The share of the plant's states each controller answered: a run's state count itself
    // moves with the plant's deadline misses, which are not the controller's.
    let answered = |dir: &Path| {
        let states = mcap_messages(dir)["/state"].len();
        (trace(dir).rows().len() as f64 / states as f64, states)
    };
    let (rust_share, rust_states) = answered(&runs[0].1);
    let (_, dir, applied, refused) = &runs[1];
    assert!(applied.status.success(), "{}", text(applied));
    assert!(!refused.status.success(), "{}", text(refused));
    assert!(
        text(refused).contains("t1"),
        "the refusal names the field: {}",
        text(refused)
    );
    let r = report(dir);
    assert_eq!(r["outcome"]["status"], "completed");
    let latency = &r["timing"]["latency_us"];
    let (p50, p99) = (
        latency["p50"].as_f64().unwrap(),
        latency["p99"].as_f64().unwrap(),
    );
    assert!(p50 > 0.0 && p50 <= p99, "{latency}");
    assert!(
        r["timing"]["controller_compute_us"]["p50"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    let (share, states) = answered(dir);
    // 0.9, not 1: the two runs meet the host's stalls at different moments.
    assert!(
        share >= 0.9 * rust_share,
        "python answered {share:.3} of {states} states, ours {rust_share:.3} of {rust_states}"
    );
    // The Python loop counts what it left unanswered as ours does (report.json's figure).
    let torques = mcap_messages(dir)["/torque"].len() as u64;
    let unanswered = r["timing"]["states_unanswered"].as_u64().unwrap();
    assert_eq!(
        torques + unanswered + 1,
        states as u64,
        "{torques} torques + {unanswered} unanswered + the final state"
    );
    let k1 = trace(dir).column("k1");
    assert!(k1.contains(&400.0), "the handed-over set is in the trace");
    assert!(!k1.contains(&0.0001));
}

#[test]
fn a_killed_python_controller_is_restarted_like_ours() {
    let _machine = shared_machine();
    let tmp = tempfile::tempdir().expect("tempdir");
    let plan = tmp.path().join("faults.toml");
    std::fs::write(&plan, "[[fault]]\nat_s = 1.0\nkind = \"kill-controller\"\n").unwrap();
    let dir = tmp.path().join("run");
    let cmd = controller_cmd();
    let out = run(
        "supervisor",
        &fixed_slalom_run(
            "4",
            &dir,
            &["--faults", plan.to_str().unwrap(), "--controller-cmd", &cmd],
        ),
    );
    assert!(out.status.success(), "{}", text(&out));
    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "completed");
    let faults = r["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    assert_eq!(faults[0]["kind"], "kill-controller");
    assert!(
        faults[0]["recovered_after_ms"].as_f64().is_some(),
        "{}",
        faults[0]
    );
    let events = &mcap_messages(&dir)["/events"];
    let restarted = events
        .iter()
        .filter(|e| {
            e["text"]
                .as_str()
                .is_some_and(|t| t.contains("controller restarted"))
        })
        .count();
    assert_eq!(restarted, 1);
    // The restarted one is the Python program again: the last controller's Stopped (the
    // killed one sent none) says so. (A ready event sent before the supervisor subscribed
    // reaches it only with the sender's next sample, which a killed controller never sends.)
    let python_stopped = events
        .iter()
        .filter(|e| {
            e["kind"] == "Stopped"
                && e["text"]
                    .as_str()
                    .is_some_and(|t| t.contains("controller stopped (python)"))
        })
        .count();
    assert_eq!(python_stopped, 1, "{events:?}");
    let trace = trace(&dir);
    let t = trace.column("t");
    assert!(
        *t.last().unwrap() > 3.9,
        "control came back: last answered t = {:?}",
        t.last()
    );
}

#[test]
fn an_empty_or_unparsable_controller_command_exits_2_naming_the_flag() {
    let _machine = shared_machine();
    for bad in ["", "  ", "python3 'unclosed", "/no/such/controller --flag"] {
        let (_tmp, dir) = out_dir("py-bad-cmd");
        let out = run(
            "supervisor",
            &fixed_slalom_run("1", &dir, &["--controller-cmd", bad]),
        );
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {}", text(&out));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--controller-cmd"),
            "{bad:?}: {}",
            text(&out)
        );
        assert!(!dir.exists(), "{bad:?}: nothing is started");
    }
}

/// The run's own controller sends, before each right answer, a NaN torque, an answer to a state
/// not yet sent, one to the previous state and a repeated seq (tests/python/). The plant
/// refuses every one of them by its reason and takes the right answer: in lockstep the trace
/// is still `tuner sim`'s.
#[test]
fn the_plant_refuses_each_wrong_sample_of_its_own_controller_by_reason_and_takes_the_right_one() {
    let _machine = shared_machine();
    let misbehaving = workspace().join("tests/python/misbehaving_controller.py");
    let common_args = [
        "--scenario",
        "slalom",
        "--duration",
        "1",
        "--gains",
        "455,497,0.004,0.003",
        "--no-plots",
    ];
    let (_dirs, offline, stack) =
        offline_and_python_lockstep(&misbehaving, "py-wrong", &[], &["--fixed"], &common_args);
    assert_traces_match(&offline, &stack);
    let r = report(&stack);
    assert_eq!(r["outcome"]["status"], "completed", "{r}");
    assert_eq!(r["timing"]["failsafe_cycles"], 0, "{r}");
    let states = r["cycles"].as_u64().unwrap();
    assert_eq!(states, 1000);
    let rejected = &r["rejected"]["plant"];
    for (reason, count) in [
        ("non_finite", states),
        ("future_state", states),
        ("stale_state", states - 1),
        ("repeated_seq", states),
        ("foreign", 0),
        ("beyond_limits", 0),
    ] {
        assert_eq!(
            rejected[reason].as_u64(),
            Some(count),
            "{reason}: {rejected}"
        );
    }
    // trace.csv is what the plant took (it equals tuner sim's above); run.mcap's /torque is what
    // the controller sent, but for what the plant refuses whatever the state: no NaN (a JSON
    // null), no repeated seq.
    let messages = mcap_messages(&stack);
    let torque = &messages["/torque"];
    assert!(torque.iter().all(|t| t["tau1"].as_f64().is_some()));
    let seqs: Vec<u64> = torque.iter().map(|t| t["seq"].as_u64().unwrap()).collect();
    assert!(
        seqs.windows(2).all(|w| w[0] < w[1]),
        "a repeated seq was recorded"
    );
}
