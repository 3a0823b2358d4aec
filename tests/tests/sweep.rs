//! `tuner sweep` and robust GWO, through the real binary: an exact sweep is N copies of
//! `tuner sim`; seeds, thread counts and shards do what they say; bad specs exit 2 naming the
//! field; robust GWO under a torque delay keeps T off its lower bound and beats the exact-model
//! set on draws it was not tuned on.

use crate::common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn sweep(dir: &Path, args: &[&str]) -> Value {
    let out_flag = dir.display().to_string();
    let mut all = vec!["sweep", "--out", &out_flag, "--no-plots"];
    all.extend_from_slice(args);
    let out = run("tuner", &all);
    assert!(out.status.success(), "tuner {all:?}: {}", text(&out));
    json(&dir.join("sweep.json"))
}

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn bytes(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("sweep.json")).unwrap()
}

fn tmp(name: &str) -> (tempfile::TempDir, PathBuf) {
    let t = tempfile::Builder::new().prefix(name).tempdir().unwrap();
    let p = t.path().to_path_buf();
    (t, p)
}

const SHORT: &[&str] = &["--scenario", "slalom", "--duration", "2"];

#[test]
fn an_exact_sweep_is_n_copies_of_tuner_sim() {
    let _machine = shared_machine();
    let (_t, root) = tmp("sweep-exact");
    let s = sweep(
        &root.join("sweep"),
        &["--uncertainty", "0", "--runs", "8", "--scenario", "slalom"],
    );
    let results = s["results"].as_array().unwrap();
    assert_eq!(results.len(), 8);
    let sim_dir = root.join("sim");
    let out = run(
        "tuner",
        &[
            "sim",
            "--scenario",
            "slalom",
            "--no-plots",
            "--no-trace",
            "--out",
            sim_dir.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let report = report(&sim_dir);
    let total = &report["metrics"]["total"];
    let torque = &report["metrics"]["torque"];
    for r in results {
        assert_eq!(r["status"], "completed");
        for c in ["ise", "itse", "iae", "itae"] {
            assert_eq!(r[c], total[c], "{c} of draw {}", r["draw"]);
        }
        let peak = torque["peak"][0]
            .as_f64()
            .unwrap()
            .max(torque["peak"][1].as_f64().unwrap());
        assert_eq!(r["peak_torque"].as_f64().unwrap(), peak);
        let tv = torque["total_variation_per_s"][0].as_f64().unwrap()
            + torque["total_variation_per_s"][1].as_f64().unwrap();
        assert_eq!(r["torque_variation"].as_f64().unwrap(), tv);
    }
    let iae = &s["summary"][0]["measures"]["iae"];
    assert_eq!(iae["p50"], iae["worst"]);
    assert_eq!(iae["p50"], total["iae"]);
}

#[test]
fn seeds_and_thread_counts_do_what_they_say() {
    let _machine = shared_machine();
    let (_t, root) = tmp("sweep-seeds");
    let args = |seed: &'static str, threads: &'static str| {
        let mut a = SHORT.to_vec();
        a.extend([
            "--uncertainty",
            "20",
            "--delay-ms",
            "2",
            "--runs",
            "12",
            "--fuzzy",
            "--gains",
            "455,497,0.004,0.003",
            "--seed",
            seed,
            "--threads",
            threads,
        ]);
        a
    };
    sweep(&root.join("a"), &args("5", "1"));
    sweep(&root.join("b"), &args("5", "2"));
    sweep(&root.join("c"), &args("6", "2"));
    assert_eq!(
        bytes(&root.join("a")),
        bytes(&root.join("b")),
        "thread count"
    );
    let (a, c) = (
        json(&root.join("a").join("sweep.json")),
        json(&root.join("c").join("sweep.json")),
    );
    assert_ne!(a["draws"], c["draws"], "another seed draws other models");
    assert_ne!(a["results"], c["results"]);
    // Common random numbers: both sources ran on each draw.
    assert_eq!(a["results"].as_array().unwrap().len(), 24);
    // The draws vary every plant parameter within ±20 %, and the worst draw replays.
    for d in a["draws"].as_array().unwrap() {
        let mass = d["values"]["plant.mass"].as_f64().unwrap();
        assert!((20.0..=30.0).contains(&mass), "{mass}");
        assert_eq!(d["values"]["actuator.delay_ms"].as_f64().unwrap(), 2.0);
    }
    let worst = &a["summary"][0]["worst_draw"];
    let file = root
        .join("a")
        .join(worst["scenario_file"].as_str().unwrap());
    // It replays the draw's mismatch: the plant as drawn, the law's model the nominal one.
    let drawn =
        contract::Scenario::parse("worst", &std::fs::read_to_string(&file).unwrap()).unwrap();
    let nominal = contract::Scenario::resolve("slalom").unwrap();
    assert_eq!(
        drawn.model,
        Some(contract::ModelParameters::of(&nominal.plant))
    );
    assert_ne!(drawn.plant.mass, nominal.plant.mass);
    let sim = root.join("worst-sim");
    let out = run(
        "tuner",
        &[
            "sim",
            "--scenario",
            file.to_str().unwrap(),
            "--gains",
            "455,497,0.004,0.003",
            "--no-plots",
            "--no-trace",
            "--out",
            sim.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let draw = worst["draw"].as_u64().unwrap();
    let record = a["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["draw"] == draw && r["source"] == 0)
        .unwrap();
    assert_eq!(report(&sim)["metrics"]["total"]["iae"], record["iae"]);
}

#[test]
fn four_shards_merged_equal_one_unsharded_sweep() {
    let _machine = shared_machine();
    let (_t, root) = tmp("sweep-shards");
    let mut base = SHORT.to_vec();
    base.extend([
        "--uncertainty",
        "10",
        "--runs",
        "10",
        "--seed",
        "3",
        "--fuzzy",
    ]);
    base.extend(["--gains", "455,497,0.004,0.003"]);
    sweep(&root.join("whole"), &base);
    let mut shard_dirs = Vec::new();
    for k in 1..=4 {
        let dir = root.join(format!("shard-{k}"));
        let spec = format!("{k}/4");
        let mut a = base.clone();
        a.extend(["--shard", &spec]);
        let s = sweep(&dir, &a);
        assert_eq!(s["shard"]["k"], k);
        shard_dirs.push(dir.display().to_string());
    }
    let merged = root.join("merged");
    let merged_flag = merged.display().to_string();
    let mut args = vec!["sweep", "merge", "--no-plots", "--out", &merged_flag];
    // Given out of order: the merge sorts by draw.
    args.extend(shard_dirs.iter().rev().map(String::as_str));
    let out = run("tuner", &args);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(bytes(&root.join("whole")), bytes(&merged));

    // A missing shard is refused, naming it.
    let out = run(
        "tuner",
        &[
            "sweep",
            "merge",
            "--no-plots",
            "--out",
            &merged_flag,
            &shard_dirs[0],
            &shard_dirs[1],
        ],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("missing shard 3/4, 4/4"),
        "{}",
        text(&out)
    );
}

#[test]
fn bad_specs_exit_2_naming_the_file_and_field() {
    let _machine = shared_machine();
    let (_t, root) = tmp("sweep-bad");
    let cases = [
        ("[plant]\nmass = { pct = 120 }\n", "plant.mass"),
        ("[plant]\nmas = { pct = 10 }\n", "plant.mas"),
        (
            "[sensor]\nnoise_std_v = { min = 0.02, max = 0.01 }\n",
            "sensor.noise_std_v.max",
        ),
        ("[sensor]\nbias_v = { pct = 10 }\n", "sensor.bias_v.pct"),
        (
            "[actuator]\ndelay_ms = { min = 0, max = 5000 }\n",
            "actuator.delay_ms",
        ),
        ("[plant]\nmass = { pct = 10, min = 1 }\n", "plant.mass"),
    ];
    for (i, (spec, field)) in cases.iter().enumerate() {
        let path = root.join(format!("spec-{i}.toml"));
        std::fs::write(&path, spec).unwrap();
        let out_dir = root.join(format!("out-{i}"));
        let out = run(
            "tuner",
            &[
                "sweep",
                "--runs",
                "2",
                "--uncertainty",
                path.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
            ],
        );
        let all = text(&out);
        assert_eq!(out.status.code(), Some(2), "{spec}: {all}");
        assert!(
            all.contains(path.to_str().unwrap()),
            "{spec}: names the file: {all}"
        );
        assert!(
            all.contains(&format!("`{field}")),
            "{spec}: names {field}: {all}"
        );
        assert!(!out_dir.join("sweep.json").exists());
    }
    let out = run("tuner", &["sweep", "--runs", "2", "--uncertainty", "150"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("--uncertainty"), "{}", text(&out));
}

/// Why tuning on the exact model misleads: with a 3 ms torque delay, T = 0.002 leaves `slalom`
/// within a quarter of a second on an unlimited actuator (0.224 s with the paper's k, 0.207 s
/// with k = 1), while T = 0.004 completes. With the shipped actuator limit (2000 N·m) the same
/// loop no longer escapes but chatters at the limit for the whole run: Σ IAE thousands of times
/// T = 0.004's.
#[test]
fn a_3_ms_delay_diverges_t_0_002_and_spares_t_0_004() {
    let _machine = shared_machine();
    let (_t, root) = tmp("sweep-delay");
    let slalom = contract::scenario::BUILTIN_SCENARIOS
        .iter()
        .find(|(name, _)| *name == "slalom")
        .unwrap()
        .1;
    let shipped_limit = "torque_limit = [2000.0, 20.0]";
    assert!(slalom.contains(shipped_limit), "{slalom}");
    let unlimited = root.join("slalom-unlimited.toml");
    std::fs::write(
        &unlimited,
        slalom.replace(shipped_limit, "torque_limit = [0.0, 0.0]"),
    )
    .unwrap();
    let delayed = |scenario: &str, out: &str| {
        let s = sweep(
            &root.join(out),
            &[
                "--scenario",
                scenario,
                "--uncertainty",
                "0",
                "--delay-ms",
                "3",
                "--runs",
                "1",
                "--gains",
                "455,497,0.002,0.002",
                "--gains",
                "455,497,0.004,0.004",
                "--gains",
                "1,1,0.002,0.002",
            ],
        );
        s["results"].as_array().unwrap().clone()
    };
    let r = delayed(unlimited.to_str().unwrap(), "unlimited");
    assert_ne!(r[0]["status"], "completed", "{}", r[0]);
    assert!(r[0]["t_s"].as_f64().unwrap() <= 0.25, "{}", r[0]);
    assert_eq!(r[1]["status"], "completed", "{}", r[1]);
    // The exact-model GWO ISE set: within 0.21 s.
    assert_ne!(r[2]["status"], "completed", "{}", r[2]);
    assert!(r[2]["t_s"].as_f64().unwrap() <= 0.21, "{}", r[2]);

    let r = delayed("slalom", "limited");
    // Both complete: T = 0.002 no longer escapes, and its IAE is a number to compare.
    assert_eq!(r[0]["status"], "completed", "{}", r[0]);
    assert_eq!(r[1]["status"], "completed", "{}", r[1]);
    let iae = |r: &serde_json::Value| f64_at(r, "/iae");
    assert!(
        iae(&r[0]) > 1000.0 * iae(&r[1]),
        "T = 0.002 chatters at the limit: {} against {}",
        r[0],
        r[1]
    );
}

#[test]
fn robust_gwo_keeps_t_inside_its_bounds_and_wins_on_held_out_draws() {
    let _machine = shared_machine();
    let (_t, root) = tmp("robust-gwo");
    let robust = root.join("robust.toml");
    let exact = root.join("exact.toml");
    let common = [
        "--criterion",
        "iae",
        "--scenario",
        "slalom",
        "--duration",
        "2",
    ];
    let small = ["--wolves", "8", "--iterations", "6", "--seed", "2"];
    let mut args = vec!["gwo"];
    args.extend(common);
    args.extend(small);
    args.extend(["--robust", "16", "--uncertainty", "20", "--delay-ms", "3"]);
    args.extend(["--out", robust.to_str().unwrap()]);
    let out = run("tuner", &args);
    assert!(out.status.success(), "{}", text(&out));
    let mut args = vec!["gwo"];
    args.extend(common);
    args.extend(small);
    args.extend(["--out", exact.to_str().unwrap()]);
    let out = run("tuner", &args);
    assert!(out.status.success(), "{}", text(&out));

    let file: toml::Table = toml::from_str(&std::fs::read_to_string(&robust).unwrap()).unwrap();
    let (t1, t2) = (
        file["t1"].as_float().unwrap(),
        file["t2"].as_float().unwrap(),
    );
    for t in [t1, t2] {
        assert!(
            t > 0.002 && t < 0.2,
            "T = {t} is not strictly inside [0.002, 0.2]"
        );
    }
    let r = file["robust"]
        .as_table()
        .expect("the spec is in the gain file");
    assert_eq!(r["draws"].as_integer(), Some(16));
    assert_eq!(
        r["uncertainty"]["actuator"]["delay_ms"].as_float(),
        Some(3.0)
    );

    // Held out: another seed's draws, both sets on each.
    let s = sweep(
        &root.join("held-out"),
        &[
            "--scenario",
            "slalom",
            "--duration",
            "2",
            "--uncertainty",
            "20",
            "--delay-ms",
            "3",
            "--runs",
            "32",
            "--seed",
            "99",
            "--gains-file",
            robust.to_str().unwrap(),
            "--gains-file",
            exact.to_str().unwrap(),
        ],
    );
    // A null p90 is +∞ (more than a tenth of the draws failed, sweep/stats.rs); a missing one
    // is a summary that lacks what it must have, not a set that lost.
    let p90 = |i: usize| {
        let pointer = format!("/summary/{i}/measures/iae/p90");
        let p90 = s
            .pointer(&pointer)
            .unwrap_or_else(|| panic!("sweep.json lacks {pointer}"));
        if p90.is_null() {
            f64::INFINITY
        } else {
            p90.as_f64().expect("p90 is a number or null")
        }
    };
    assert!(
        p90(0).is_finite(),
        "the robust set completes its held-out p90: {}",
        s["summary"][0]
    );
    assert!(p90(0) <= p90(1), "robust {} vs exact {}", p90(0), p90(1));
}

#[test]
fn compare_robust_ranks_every_column_on_held_out_draws() {
    let _machine = shared_machine();
    let (_t, root) = tmp("compare-robust");
    let dir = root.join("compare");
    let out = run(
        "tuner",
        &[
            "compare",
            "--wolves",
            "4",
            "--iterations",
            "2",
            "--robust",
            "4",
            "--uncertainty",
            "10",
            "--delay-ms",
            "3",
            "--held-out",
            "6",
            "--no-plots",
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let c = json(&dir.join("compare.json"));
    let kinds: Vec<&str> = c["contenders"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["kind"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds.iter().filter(|k| **k == "robust-gwo").count(),
        4,
        "{kinds:?}"
    );
    assert_eq!(
        kinds.iter().filter(|k| **k == "gwo").count(),
        4,
        "{kinds:?}"
    );
    assert_eq!(*kinds.last().unwrap(), "fuzzy");
    let held = &c["held_out"];
    // Held out: the draws after the 4 the robust sets were tuned on.
    assert_eq!(held["first_draw"], 4);
    assert_eq!(held["draws"], 6);
    for criterion in ["ise", "itse", "iae", "itae"] {
        assert_eq!(
            held["ranking"][criterion].as_array().unwrap().len(),
            kinds.len()
        );
    }
    let sweep = json(&dir.join("held-out").join("sweep.json"));
    assert_eq!(sweep["results"].as_array().unwrap().len(), 6 * kinds.len());
    // The exact-model ranking is still there, with the robust columns in it.
    let nominal = &c["variants"][0]["ranking"]["iae"];
    assert_eq!(nominal.as_array().unwrap().len(), kinds.len());
    let robust_file = dir.join("gwo-iae-robust.toml");
    assert!(std::fs::read_to_string(robust_file)
        .unwrap()
        .contains("[robust"));
}

/// What can be checked here of the Slurm array job: the script, run as Slurm would run each
/// task (its environment set by hand), writes shards that merge into the unsharded sweep.
/// Slurm itself (sbatch, the array's scheduling, the dependency) is not available here.
#[test]
fn the_slurm_array_script_shards_a_sweep_that_merges_back() {
    let _machine = shared_machine();
    let (_t, root) = tmp("sweep-slurm");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/sweep-array.sbatch");
    let args = [
        "--scenario",
        "slalom",
        "--duration",
        "1",
        "--runs",
        "7",
        "--uncertainty",
        "15",
    ];
    for k in 1..=3 {
        let out = std::process::Command::new("bash")
            .arg(&script)
            .args(args)
            .env("SLURM_ARRAY_TASK_ID", k.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_MAX", "3")
            .env("SLURM_ARRAY_JOB_ID", "4242")
            .env("SLURM_CPUS_PER_TASK", "1")
            .env("TUNER", bin("tuner"))
            .env("CLMR_LOG", "warn")
            .current_dir(&root)
            .output()
            .unwrap();
        assert!(out.status.success(), "task {k}: {}", text(&out));
    }
    let shards: Vec<String> = (1..=3)
        .map(|k| {
            root.join(format!("sweep-4242/shard-{k}"))
                .display()
                .to_string()
        })
        .collect();
    let merged = root.join("merged").display().to_string();
    let mut merge = vec!["sweep", "merge", "--no-plots", "--out", &merged];
    merge.extend(shards.iter().map(String::as_str));
    let out = run("tuner", &merge);
    assert!(out.status.success(), "{}", text(&out));
    sweep(&root.join("whole"), &args);
    assert_eq!(bytes(&root.join("whole")), bytes(Path::new(&merged)));
}
