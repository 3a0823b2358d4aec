//! `supervisor soak`: repeated fault cycles on the real stack, every fault detected and recovered
//! from, nothing lost, no NaN.

use crate::common::*;

#[test]
fn a_short_soak_detects_and_recovers_from_every_fault_and_loses_nothing() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("soak");
    let out = run(
        "supervisor",
        &[
            "soak",
            "--minutes",
            "0.25",
            "--run-duration",
            "5",
            "--seed",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let path = dir.join("soak.json");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("soak.json written"))
            .expect("soak.json is JSON");
    let count = |key: &str| {
        s[key]
            .as_u64()
            .unwrap_or_else(|| panic!("soak.json lacks {key}"))
    };
    assert!(count("runs") >= 1, "{s}");
    assert_eq!(count("runs_completed"), count("runs"), "{s}");
    let injected = count("faults_injected");
    assert!(injected >= 2, "{s}");
    assert_eq!(count("faults_planned"), injected, "{s}");
    assert_eq!(count("faults_detected"), injected, "{s}");
    assert_eq!(count("faults_recovered"), injected, "{s}");
    assert_eq!(count("samples_lost"), 0, "{s}");
    assert_eq!(count("nan_seen"), 0, "{s}");
    assert_eq!(s["passed"], true, "{s}");
    // Each run has its folder with what the soak checked.
    for r in s["run_results"].as_array().unwrap() {
        let run_dir = std::path::Path::new(r["dir"].as_str().unwrap());
        for file in ["report.json", "run.mcap", "trace.csv", "faults.toml"] {
            assert!(
                run_dir.join(file).exists(),
                "{} lacks {file}",
                run_dir.display()
            );
        }
        assert!(r["state_messages"].as_u64().unwrap() > 0, "{r}");
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("faults injected"), "{}", text(&out));
}

#[test]
fn soak_refuses_a_bad_duration_by_name() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("soak-bad");
    let out = run(
        "supervisor",
        &[
            "soak",
            "--minutes",
            "0.1",
            "--run-duration",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--run-duration"),
        "{}",
        text(&out)
    );
}
