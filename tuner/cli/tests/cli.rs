//! The `tuner` binary end to end: gwo, gwo-benchmark, fuzzy-eval, sim --fuzzy, compare, and
//! the exit code 2 of bad input.

use contract::GainFile;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn tuner(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the tuner binary runs")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// Exit code 2 with every `needle` in stderr, and nothing written.
fn refused(dir: &Path, args: &[&str], needles: &[&str]) {
    let out = tuner(dir, args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{args:?}: `{needle}` not in: {stderr}"
        );
    }
    assert!(!dir.join("runs").exists(), "{args:?} wrote a run folder");
}

fn tempdir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("tuner-cli-")
        .tempdir()
        .unwrap()
}

/// serde_json reads floats to within an ulp or so, not always exactly.
fn same_number(json: &Value, exact: f64) -> bool {
    json.as_f64()
        .is_some_and(|v| (v - exact).abs() <= 1e-15 * exact.abs())
}

fn json_file(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn gwo_improves_on_its_first_iteration_and_writes_a_gain_file_that_sim_reproduces() {
    let dir = tempdir();
    let d = dir.path();
    let stdout = ok(&tuner(
        d,
        &[
            "gwo",
            "--criterion",
            "iae",
            "--wolves",
            "6",
            "--iterations",
            "5",
            "--seed",
            "3",
            "--threads",
            "2",
            "--out",
            "tuned/g.toml",
        ],
    ));
    assert!(stdout.contains("best gains"), "{stdout}");

    let csv = std::fs::read_to_string(d.join("tuned/g-convergence.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("iteration,best_fitness"));
    let curve: Vec<f64> = lines
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(curve.len(), 5);
    // The first entry is the best of the initial population.
    assert!(curve.last().unwrap() <= &curve[0], "{curve:?}");
    assert!(d.join("tuned/g-convergence.png").exists());

    let file = GainFile::load(&d.join("tuned/g.toml")).unwrap();
    assert_eq!(file.source.as_deref(), Some("gwo-iae"));
    let summary = json_file(&d.join("tuned/g-gwo.json"));
    let best = *curve.last().unwrap();
    assert!(
        same_number(&summary["fitness"], best),
        "{}",
        summary["fitness"]
    );

    ok(&tuner(
        d,
        &[
            "sim",
            "--scenario",
            "slalom",
            "--gains-file",
            "tuned/g.toml",
            "--out",
            "sim",
            "--no-plots",
        ],
    ));
    let report = json_file(&d.join("sim/report.json"));
    assert_eq!(report["gain_sets"][0]["source"], "gwo-iae");
    // The file holds the tuned gains exactly: the offline run scores the optimiser's fitness.
    let iae = &report["metrics"]["total"]["iae"];
    assert!(same_number(iae, best), "{iae} vs {best}");
}

/// A gain file, robust or not, is never silently replaced: a second run to the same file, by
/// default or by `--out`, is refused before it tunes, and `--force` replaces it.
#[test]
fn gwo_refuses_to_overwrite_a_gain_file_unless_forced() {
    let dir = tempdir();
    let d = dir.path();
    let small = [
        "--criterion",
        "iae",
        "--wolves",
        "3",
        "--iterations",
        "1",
        "--duration",
        "0.5",
    ];
    let gwo = |extra: &[&str]| {
        let args: Vec<&str> = ["gwo"].iter().chain(&small).chain(extra).copied().collect();
        tuner(d, &args)
    };
    let robust = ["--robust", "2", "--uncertainty", "10"];
    ok(&gwo(&robust));
    let default = d.join("runs/gwo-iae-1/gains.toml");
    let first = std::fs::read_to_string(&default).unwrap();
    assert!(
        first.contains("source = \"gwo-iae-robust2-mean\""),
        "{first}"
    );

    let out = gwo(&[]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "tuner: error: runs/gwo-iae-1/gains.toml: exists already (source = \"gwo-iae-robust2-mean\"); \
         tuner gwo does not overwrite it: give --out FILE to write elsewhere, or --force to \
         replace it and the files beside it\n"
    );
    assert_eq!(std::fs::read_to_string(&default).unwrap(), first);

    // Any one of the four files is kept, the gain file given by --out as well.
    std::fs::create_dir(d.join("mine")).unwrap();
    std::fs::write(d.join("mine/g-gwo.json"), "{}").unwrap();
    let out = gwo(&["--out", "mine/g.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .starts_with("tuner: error: mine/g-gwo.json: exists already;"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!d.join("mine/g.toml").exists());

    ok(&gwo(&["--force"]));
    let replaced = std::fs::read_to_string(&default).unwrap();
    assert!(replaced.contains("source = \"gwo-iae\""), "{replaced}");
}

/// The summary's fitness is what it says it is made of: over draws with `--risk p90`, the terms
/// of the one draw it takes, whose sum it is.
#[test]
fn gwo_robust_p90_prints_the_draw_its_fitness_is_made_of() {
    let dir = tempdir();
    let d = dir.path();
    let stdout = ok(&tuner(
        d,
        &[
            "gwo",
            "--criterion",
            "iae",
            "--wolves",
            "4",
            "--iterations",
            "2",
            "--duration",
            "1",
            "--robust",
            "5",
            "--uncertainty",
            "20",
            "--risk",
            "p90",
            "--out",
            "p90.toml",
        ],
    ));
    let line = stdout
        .lines()
        .find(|l| l.starts_with("fitness "))
        .unwrap_or_else(|| panic!("no fitness line in {stdout}"));
    // fitness F = p90 of 5 draws' fitness = draw I: Σ IAE C + 0 × effort E N·m/s
    let words: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(
        words[2..9],
        ["=", "p90", "of", "5", "draws'", "fitness", "="],
        "{line}"
    );
    assert_eq!(
        (words[9], words[11], words[12]),
        ("draw", "Σ", "IAE"),
        "{line}"
    );
    assert_eq!(words[14..17], ["+", "0", "×"], "{line}");
    assert_eq!(
        words[1], words[13],
        "W = 0: the fitness is the draw's Σ IAE"
    );
    let draw: usize = words[10].trim_end_matches(':').parse().unwrap();
    let summary = json_file(&d.join("p90-gwo.json"));
    assert_eq!(summary["robust"]["draw"], draw);
    assert_eq!(
        format!("{:.6e}", summary["fitness"].as_f64().unwrap()),
        words[1]
    );
}

#[test]
fn gwo_gains_depend_on_the_seed_not_on_the_thread_count() {
    let dir = tempdir();
    let d = dir.path();
    let run = |threads: &str, seed: &str| {
        let out = format!("t{threads}-s{seed}.toml");
        ok(&tuner(
            d,
            &[
                "gwo",
                "--criterion",
                "itae",
                "--wolves",
                "7",
                "--iterations",
                "3",
                "--seed",
                seed,
                "--threads",
                threads,
                "--duration",
                "2",
                "--out",
                &out,
            ],
        ));
        std::fs::read_to_string(d.join(out)).unwrap()
    };
    let one = run("1", "11");
    assert_eq!(one, run("2", "11"));
    assert_ne!(one, run("2", "12"));
}

#[test]
fn fuzzy_eval_prints_firing_consequents_and_each_output() {
    let dir = tempdir();
    let stdout = ok(&tuner(
        dir.path(),
        &["fuzzy-eval", "--e-v", "0.3", "--e-psi-dot", "-0.2"],
    ));
    let doc: Value = serde_json::from_str(&stdout).unwrap();
    let mut keys: Vec<&str> = doc
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    keys.sort_unstable();
    assert_eq!(keys, ["consequents", "firing", "k1", "k2", "t1", "t2"]);
    let firing = doc["firing"].as_array().unwrap();
    assert_eq!(firing.len(), 9);
    for rule in firing {
        let [lo, up] = [rule[0].as_f64().unwrap(), rule[1].as_f64().unwrap()];
        assert!((0.0..=1.0).contains(&lo) && lo <= up && up <= 1.0, "{rule}");
    }
    // Both errors are nearest their Z centre: rule 5 of the paper, (Z, Z), fires strongest.
    let upper = |i: usize| firing[i][1].as_f64().unwrap();
    assert!((0..9).all(|i| upper(4) >= upper(i)));
    for output in ["k1", "k2", "t1", "t2"] {
        let sets = doc["consequents"][output].as_array().unwrap();
        assert_eq!(sets.len(), 3, "{output}");
        let y = &doc[output];
        let (yl, yr, mid) = (
            y["yl"].as_f64().unwrap(),
            y["yr"].as_f64().unwrap(),
            y["y"].as_f64().unwrap(),
        );
        assert!(yl <= mid && mid <= yr, "{output}: {y}");
        assert!((mid - 0.5 * (yl + yr)).abs() <= 1e-12 * mid.abs());
    }
    assert_eq!(
        doc["consequents"]["k1"][0],
        serde_json::json!([300.0, 320.0])
    );

    // The default k sets are symmetric about 400: zero errors give 400 exactly.
    let zero: Value = serde_json::from_str(&ok(&tuner(
        dir.path(),
        &["fuzzy-eval", "--e-v", "0", "--e-psi-dot", "0"],
    )))
    .unwrap();
    assert!((zero["k2"]["y"].as_f64().unwrap() - 400.0).abs() < 1e-9);
}

/// A fuzzy configuration with one key of one output keeps every other default (TUNING.md).
#[test]
fn fuzzy_eval_takes_a_configuration_of_one_key() {
    let dir = tempdir();
    let d = dir.path();
    std::fs::write(d.join("one.toml"), "[outputs.t1]\nS = [0.001, 0.002]\n").unwrap();
    let stdout = ok(&tuner(
        d,
        &[
            "fuzzy-eval",
            "--e-v",
            "0",
            "--e-psi-dot",
            "0",
            "--config",
            "one.toml",
        ],
    ));
    let doc: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(
        doc["consequents"]["t1"],
        serde_json::json!([[0.001, 0.002], [0.0095, 0.0105], [0.018, 0.02]])
    );
    assert_eq!(
        doc["consequents"]["t2"],
        serde_json::json!([[0.002, 0.003], [0.0095, 0.0105], [0.018, 0.02]])
    );
}

#[test]
fn sim_fuzzy_reports_the_fuzzy_scheduler_and_traces_the_scheduled_gains() {
    let dir = tempdir();
    let d = dir.path();
    std::fs::write(
        d.join("fuzzy.toml"),
        "[outputs.k1]\nS = [100, 120]\nM = [190, 210]\nB = [280, 300]\n",
    )
    .unwrap();
    for (args, out) in [
        (vec!["--fuzzy"], "a"),
        (vec!["--scheduler", "fuzzy"], "b"),
        (vec!["--fuzzy-config", "fuzzy.toml"], "c"),
    ] {
        let mut all = vec!["sim", "--duration", "2", "--no-plots", "--out", out];
        all.extend(args);
        let stdout = ok(&tuner(d, &all));
        assert!(stdout.contains("0 refused"), "{stdout}");
        let report = json_file(&d.join(out).join("report.json"));
        assert_eq!(report["scheduler"], "fuzzy");
        // The initial set, then the scheduler's, one per cycle from the second on.
        let sets = report["gain_sets"].as_array().unwrap();
        assert_eq!(sets.len(), 2);
        assert_eq!(sets[1]["from_s"], 0.001);
        assert!(sets[1]["source"].as_str().unwrap().contains("every cycle"));
        let trace = std::fs::read_to_string(d.join(out).join("trace.csv")).unwrap();
        let rows = contract::trace::read_trace(&trace).unwrap();
        let k1: Vec<f64> = rows.iter().map(|r| r[15]).collect();
        assert!(same_number(&report["initial_gains"]["k1"], rows[0][15]));
        let (lo, hi) = (
            k1.iter().copied().fold(f64::MAX, f64::min),
            k1.iter().copied().fold(f64::MIN, f64::max),
        );
        assert!(hi - lo > 10.0, "k1 hardly moved: {lo}..{hi}");
        // The file's k1 sets end at 300, the defaults start there.
        assert_eq!(out == "c", hi <= 300.0, "{out}: k1 in {lo}..{hi}");
    }
    ok(&tuner(
        d,
        &[
            "sim",
            "--duration",
            "0.5",
            "--no-plots",
            "--out",
            "f",
            "--fixed",
        ],
    ));
    assert_eq!(json_file(&d.join("f/report.json"))["scheduler"], "fixed");
}

#[test]
fn gwo_benchmark_prints_its_result_as_json() {
    let dir = tempdir();
    let stdout = ok(&tuner(
        dir.path(),
        &[
            "gwo-benchmark",
            "--function",
            "f1",
            "--dim",
            "10",
            "--wolves",
            "20",
            "--iterations",
            "200",
            "--seed",
            "4",
        ],
    ));
    let doc: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(doc["function"], "F1");
    assert_eq!(doc["evaluations"], 4000);
    assert_eq!(doc["best_position"].as_array().unwrap().len(), 10);
    let best = doc["best_fitness"].as_f64().unwrap();
    assert!((0.0..1e-10).contains(&best), "{best}");

    // The floored step function stays selectable beside F6, the shifted sphere.
    let step = |function: &str| {
        let stdout = ok(&tuner(
            dir.path(),
            &[
                "gwo-benchmark",
                "--function",
                function,
                "--dim",
                "5",
                "--wolves",
                "10",
                "--iterations",
                "50",
            ],
        ));
        serde_json::from_str::<Value>(&stdout).unwrap()
    };
    assert_eq!(step("f6-step")["function"], "F6-step");
    assert_eq!(step("f6")["function"], "F6");
}

#[test]
fn bad_input_exits_2_naming_the_flag_or_the_file_and_field() {
    let dir = tempdir();
    let d = dir.path();
    for (bounds, flag) in [
        ("--k-bounds=500,1", "--k-bounds"),
        ("--k-bounds=0,500", "--k-bounds"),
        ("--k-bounds=1", "--k-bounds"),
        ("--t-bounds=0.0001,0.2", "--t-bounds"),
        ("--t-bounds=nan,0.2", "--t-bounds"),
        ("--effort-weight=-1", "--effort-weight"),
        ("--wolves=0", "--wolves"),
    ] {
        refused(d, &["gwo", "--criterion", "ise", bounds], &[flag]);
    }
    refused(
        d,
        &["gwo", "--criterion", "ise", "--law", "smc"],
        &["--law"],
    );
    refused(d, &["gwo", "--criterion", "mse"], &["--criterion"]);
    refused(d, &["gwo-benchmark", "--function", "f9"], &["--function"]);
    refused(d, &["compare", "--t-bounds", "0.0001,0.2"], &["--t-bounds"]);

    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        "[outputs.t1]\nS = [0.003, 0.002]\nM = [0.0095, 0.0105]\nB = [0.018, 0.02]\n",
    )
    .unwrap();
    let bad = bad.to_str().unwrap();
    refused(d, &["sim", "--fuzzy-config", bad], &[bad, "outputs.t1.S"]);
    refused(
        d,
        &[
            "fuzzy-eval",
            "--e-v",
            "0",
            "--e-psi-dot",
            "0",
            "--config",
            bad,
        ],
        &[bad, "outputs.t1.S"],
    );
    std::fs::write(d.join("typo.toml"), "[inputs.e_v]\nscael = 1.0\n").unwrap();
    refused(
        d,
        &["sim", "--fuzzy", "--fuzzy-config", "typo.toml"],
        &["typo.toml", "inputs.e_v", "scael"],
    );
    // Valid on its own, but law `sc` cannot run the T it can schedule.
    std::fs::write(
        d.join("fast.toml"),
        "[outputs.t2]\nS = [0.0002, 0.0003]\nM = [0.0095, 0.0105]\nB = [0.018, 0.02]\n",
    )
    .unwrap();
    refused(
        d,
        &["sim", "--fuzzy-config", "fast.toml"],
        &["fast.toml", "outputs.t2.S", "h/2"],
    );
    refused(
        d,
        &["sim", "--scheduler", "fixed", "--fuzzy-config", "fast.toml"],
        &["--fuzzy-config"],
    );
    refused(
        d,
        &["fuzzy-eval", "--e-v", "nan", "--e-psi-dot", "0"],
        &["--e-v"],
    );
}

/// A negative number after a flag is its value, refused by our check that names the flag, not
/// clap's "unexpected argument '-1' found".
#[test]
fn negative_numbers_are_values_refused_by_their_flag() {
    let dir = tempdir();
    let d = dir.path();
    refused(
        d,
        &["gwo", "--criterion", "ise", "--duration", "-1"],
        &["command line: field `--duration`: is -1; it must be a finite number of seconds > 0"],
    );
    refused(
        d,
        &["sim", "--gains", "-455,497,0.004,0.003"],
        &["command line: field `--gains k1`: is -455; it must be > 0"],
    );
    refused(
        d,
        &[
            "sweep",
            "--gains",
            "455,497,0.004,0.003",
            "--gains",
            "-1,2,3,4",
        ],
        &["command line: field `--gains k1`: is -1; it must be > 0"],
    );
    refused(
        d,
        &["replay", "somewhere", "--tolerance", "-1"],
        &["command line: field `--tolerance`: is -1; it must be a finite number of N·m >= 0"],
    );
    refused(
        d,
        &["sweep", "--runs", "-1"],
        &["invalid value '-1' for '--runs <RUNS>': it must be a whole number >= 0"],
    );
}

#[test]
fn compare_writes_the_table_the_json_and_overlay_plots_for_both_variants() {
    let dir = tempdir();
    let d = dir.path();
    let stdout = ok(&tuner(
        d,
        &[
            "compare",
            "--wolves",
            "4",
            "--iterations",
            "2",
            "--seed",
            "5",
            "--out",
            "cmp",
        ],
    ));
    let md = std::fs::read_to_string(d.join("cmp/compare.md")).unwrap();
    assert!(stdout.contains(&md), "the markdown is printed");
    for label in [
        "manual 1",
        "manual 2",
        "manual 3",
        "GWO ISE",
        "GWO ITSE",
        "GWO IAE",
        "GWO ITAE",
        "fuzzy",
        "## slalom (",
        "## slalom-disturbed (",
        "Σ ITAE",
        "settle v (s)",
        "τ1 TV",
    ] {
        assert!(md.contains(label), "`{label}` missing from\n{md}");
    }
    let doc = json_file(&d.join("cmp/compare.json"));
    let variants = doc["variants"].as_array().unwrap();
    assert_eq!(variants.len(), 2);
    assert_eq!(variants[1]["scenario"], "slalom-disturbed");
    for v in variants {
        let runs = v["runs"].as_array().unwrap();
        assert_eq!(runs.len(), 8);
        for run in runs {
            assert_eq!(run["outcome"]["status"], "completed", "{}", run["label"]);
        }
        assert_eq!(runs[7]["gain_updates"]["applied"], 9999);
    }
    // The manual columns are Tab. 3's.
    assert_eq!(
        doc["contenders"][0]["gains"],
        serde_json::json!({"k1": 10.0, "k2": 10.0, "t1": 0.1, "t2": 0.1})
    );
    for criterion in ["ise", "itse", "iae", "itae"] {
        let file = GainFile::load(&d.join(format!("cmp/gwo-{criterion}.toml"))).unwrap();
        assert_eq!(file.source, Some(format!("gwo-{criterion}")));
    }
    for variant in ["slalom", "slalom-disturbed"] {
        for plot in ["velocities", "errors", "torques", "gains"] {
            assert!(d.join(format!("cmp/{variant}_{plot}.png")).exists());
        }
    }
}
