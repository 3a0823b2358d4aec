//! `tuner replay`: a realtime run's recorded states fed to the controller code give back the
//! recorded torques bit for bit, with fixed gains, with the fuzzy scheduler and across a
//! controller restart; a changed controller diverges where a direct computation says; a file cut
//! short replays its readable part.

use crate::common::*;
use contract::{GainSet, LawKind};
use controller::Controller;
use plant::RobotState;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// One 5 s realtime run with fixed gains, shared by the tests that only read it.
fn fixed_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::Builder::new()
            .prefix("replay-fixed")
            .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
            .expect("tempdir")
            .keep()
            .join("run");
        slalom_5s(&dir, "--fixed");
        dir
    })
}

/// `supervisor run <scheduler> --scenario slalom --duration 5` (realtime) into `dir`.
fn slalom_5s(dir: &Path, scheduler: &str) {
    let out = run(
        "supervisor",
        &supervisor_run_args(&[scheduler], "slalom", "5", dir),
    );
    assert!(out.status.success(), "{}", text(&out));
}

/// `tuner replay <target> --json <extra>`: exit code and replay.json's object.
fn replay(target: &Path, extra: &[&str]) -> (Option<i32>, Value) {
    let out = run(
        "tuner",
        &[&["replay", target.to_str().unwrap(), "--json"], extra].concat(),
    );
    let json = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("replay prints JSON ({e}): {}", text(&out)));
    (out.status.code(), json)
}

fn torques(dir: &Path) -> Vec<Value> {
    mcap_messages(dir).remove("/torque").expect("/torque")
}

fn assert_identical_over_every_cycle(dir: &Path) -> Value {
    let (code, json) = replay(dir, &[]);
    assert_eq!(code, Some(0), "{json}");
    assert_eq!(json["identical"], true, "{json}");
    assert_eq!(json["first_divergence"], Value::Null);
    assert_eq!(json["max_abs_dtau"], serde_json::json!([0.0, 0.0]));
    assert_eq!(json["truncated"], false);
    assert_eq!(json["skipped"], 0);
    assert_eq!(json["source"]["replaced"], false);
    let recorded = torques(dir).len() as u64;
    // A loaded machine answers fewer states; replay must cover whatever was recorded.
    assert!(recorded > 1000, "{recorded} torques in 5 s");
    assert_eq!(
        json["cycles"].as_u64(),
        Some(recorded),
        "every recorded cycle"
    );
    json
}

#[test]
fn a_realtime_run_replayed_with_nothing_replaced_is_identical_bit_for_bit() {
    let _machine = shared_machine();
    let dir = fixed_run();
    assert_identical_over_every_cycle(dir);

    // The same with --out: replay.json holds the printed object, beside the plot.
    let out = tempfile::tempdir().unwrap();
    let (code, printed) = replay(dir, &["--out", out.path().to_str().unwrap()]);
    assert_eq!(code, Some(0));
    let written: Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("replay.json")).unwrap())
            .unwrap();
    assert_eq!(written, printed);
    assert!(
        std::fs::metadata(out.path().join("replay.png"))
            .unwrap()
            .len()
            > 1000
    );
}

#[test]
fn a_fuzzy_run_replays_identically_with_each_torques_own_gains() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("replay-fuzzy");
    slalom_5s(&dir, "--fuzzy");
    let sets: std::collections::BTreeSet<u64> = torques(&dir)
        .iter()
        .map(|t| t["gain_set_id"].as_u64().unwrap())
        .collect();
    assert!(
        sets.len() > 1000,
        "the scheduler changed the gains: {}",
        sets.len()
    );
    assert_identical_over_every_cycle(&dir);

    // The scheduler itself replayed, not the recorded gains: each set from the state the
    // recorded one came from, handed over at the cycle it arrived, late or not.
    let (code, json) = replay(&dir, &["--fuzzy"]);
    assert_eq!(code, Some(0), "{json}");
    assert_eq!(json["identical"], true, "{json}");
    assert_eq!(json["source"]["replaced"], true);
}

#[test]
fn a_run_whose_controller_was_killed_and_restarted_replays_identically() {
    let _machine = shared_machine();
    let (_tmp, dir, out) =
        run_with_fault_plan("[[fault]]\nat_s = 2.0\nkind = \"kill-controller\"\n", "5");
    assert!(out.status.success(), "{}", text(&out));
    let json = assert_identical_over_every_cycle(&dir);
    assert_eq!(json["controllers"], 2, "the restart was replayed: {json}");
}

#[test]
fn another_gain_set_diverges_at_the_first_cycle_by_what_a_direct_computation_gives() {
    let _machine = shared_machine();
    let dir = fixed_run();
    let other = GainSet::new(200.0, 250.0, 0.02, 0.01);
    let (code, json) = replay(dir, &["--gains", "200,250,0.02,0.01"]);
    assert_eq!(code, Some(1), "{json}");
    assert_eq!(json["identical"], false);
    assert_eq!(json["first_divergence"], 0);
    assert_eq!(json["source"]["replaced"], true);
    assert_eq!(json["source"]["gains"], "200,250,0.02,0.01");

    // The direct computation: the law with the other set on every recorded state that a
    // torque answered, in the order they were answered.
    let states: std::collections::BTreeMap<u64, Value> = mcap_messages(dir)
        .remove("/state")
        .unwrap()
        .into_iter()
        .map(|s| (s["seq"].as_u64().unwrap(), s))
        .collect();
    let mut law = Controller::new(LawKind::Sc, other, &scenario(dir)).unwrap();
    let mut max = [0.0f64; 2];
    for t in torques(dir) {
        let s = &states[&t["state_seq"].as_u64().unwrap()];
        let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
        let state = RobotState {
            q: ["x", "y", "theta", "psi", "phi"].map(|k| f(s, k)),
            v: [f(s, "sensed_v"), f(s, "sensed_psi_dot")],
        };
        let tau = law.compute(s["step"].as_u64().unwrap(), &state).tau;
        max[0] = max[0].max((tau[0] - f(&t, "tau1")).abs());
        max[1] = max[1].max((tau[1] - f(&t, "tau2")).abs());
    }
    assert!(max[0] > 0.0 && max[1] > 0.0);
    assert_eq!(json["max_abs_dtau"], serde_json::json!(max), "{json}");

    // Within a tolerance above that difference it counts as the same.
    let tolerance = (max[0].max(max[1]) * 1.01).to_string();
    let (code, json) = replay(
        dir,
        &["--gains", "200,250,0.02,0.01", "--tolerance", &tolerance],
    );
    assert_eq!((code, &json["identical"]), (Some(0), &Value::Bool(true)));
}

#[test]
fn a_recording_cut_short_replays_its_readable_part_and_says_truncated() {
    let _machine = shared_machine();
    let dir = fixed_run();
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let cut = tmp.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let (code, json) = replay(&cut, &[]);
    assert_eq!(code, Some(0), "{json}");
    assert_eq!(json["truncated"], true);
    assert_eq!(json["identical"], true);
    let cycles = json["cycles"].as_u64().unwrap();
    let all = torques(dir).len() as u64;
    assert!(cycles > 100 && cycles < all, "{cycles} of {all}");
}

#[test]
fn bad_input_exits_2_naming_the_file_and_the_reason() {
    let _machine = shared_machine();
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("nowhere.mcap");
    let text_file = tmp.path().join("notes.mcap");
    std::fs::write(&text_file, "not an mcap\n").unwrap();
    for (path, reason) in [(&missing, "no such file"), (&text_file, "not an MCAP")] {
        let out = run("tuner", &["replay", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{}", text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(path.to_str().unwrap()) && err.contains(reason),
            "{err}"
        );
    }
    let out = run(
        "tuner",
        &["replay", fixed_run().to_str().unwrap(), "--tolerance=-1"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("--tolerance"), "{}", text(&out));
}
