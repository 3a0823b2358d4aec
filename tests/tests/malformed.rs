//! Malformed inputs everywhere, refused before anything starts.
//!
//! Scenario files, fault plans (`supervisor run --faults`), fuzzy configurations
//! (`--fuzzy-config`) and gain files (`--gains-file`), each with one defect: a wrong type, an
//! unknown key, NaN or inf, a zero or negative value, a time outside the horizon, a missing file.
//! Each must exit 2 with stderr naming the file, the exact dotted field and the reason, and must
//! not create the output folder (so no report.json, no run.mcap). `offline.rs` covers six more
//! (`tuner sim` with a negative `plant.mass`, T2 < h/2 for `sc`, a missing gain file, `--gains`
//! with three numbers, a negative `--duration`, an unknown scenario name).

use crate::common::*;
use std::path::Path;
use std::time::{Duration, Instant};

/// A valid scenario: every scenario case changes one thing in it.
const SCENARIO: &str = r#"name = "malformed"
duration_s = 2.0
dt_s = 0.001

[reference.v]
kind = "cosine"
amplitude = 0.5
omega = 1.0
offset = 1.0

[reference.psi_dot]
kind = "cosine"
amplitude = 1.0
omega = 2.0
"#;

/// A valid fuzzy configuration (the defaults of docs/DESIGN.md §4, written out in part).
const FUZZY: &str = r#"type_reduction = "km"

[inputs.e_v]
scale = 1.0
N = { centre = -1.0, sigma = [0.4, 0.6] }

[inputs.e_psi_dot]
scale = 1.0
Z = { centre = 0.0, sigma = [0.4, 0.6] }

[outputs.k1]
S = [300, 320]
M = [390, 410]
B = [480, 500]

[outputs.t2]
S = [0.002, 0.003]
M = [0.0095, 0.0105]
B = [0.018, 0.020]
"#;

/// A valid gain file (the paper's Tab. 3 GWO/TISE set).
const GAINS: &str = "k1 = 455\nk2 = 497\nt1 = 0.004\nt2 = 0.003\nsource = \"manual\"\n";

/// `base` with `from` replaced by `to`; panics if `from` is not there, so that every case
/// really changes what it says it changes.
fn edit(base: &str, from: &str, to: &str) -> String {
    assert!(base.contains(from), "`{from}` is not in the base file");
    base.replacen(from, to, 1)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Cmd {
    /// `tuner sim --duration 1 --no-plots --out DIR`
    TunerSim,
    /// `supervisor run --mode lockstep --duration 1 --no-plots --out DIR`
    SupervisorRun,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Input {
    Scenario,
    Faults,
    FuzzyConfig,
    GainsFile,
}

impl Input {
    fn flags(self) -> &'static [&'static str] {
        match self {
            Input::Scenario => &["--scenario"],
            Input::Faults => &["--faults"],
            Input::FuzzyConfig => &["--fuzzy-config"],
            // --fixed: the gain file is the run's one gain set.
            Input::GainsFile => &["--fixed", "--gains-file"],
        }
    }
}

struct Case {
    name: &'static str,
    cmd: Cmd,
    input: Input,
    /// The file's name in the case folder.
    file: &'static str,
    /// Its text; `None`: the file does not exist.
    text: Option<String>,
    /// The dotted field stderr must name as field `…` (`None` for a missing file).
    field: Option<&'static str>,
    /// A piece of the reason.
    reason: &'static str,
}

fn case(
    name: &'static str,
    cmd: Cmd,
    input: Input,
    file: &'static str,
    text: impl Into<String>,
    field: &'static str,
    reason: &'static str,
) -> Case {
    Case {
        name,
        cmd,
        input,
        file,
        text: Some(text.into()),
        field: Some(field),
        reason,
    }
}

fn missing(name: &'static str, cmd: Cmd, input: Input, file: &'static str) -> Case {
    Case {
        name,
        cmd,
        input,
        file,
        text: None,
        field: None,
        reason: "cannot read file",
    }
}

fn cases() -> Vec<Case> {
    use Cmd::{SupervisorRun as Sup, TunerSim as Sim};
    use Input::{Faults, FuzzyConfig as Fuzzy, GainsFile as Gains, Scenario};
    let fault = |kind: &str, rest: &str| format!("[[fault]]\nkind = \"{kind}\"\n{rest}");
    vec![
        // ---- scenario files
        case(
            "scenario: wrong type",
            Sim,
            Scenario,
            "wheelbase-string.toml",
            format!("{SCENARIO}\n[plant]\nwheelbase = \"long\"\n"),
            "plant.wheelbase",
            "invalid type: string \"long\", expected f64",
        ),
        case(
            "scenario: wrong type inside a signal",
            Sup,
            Scenario,
            "offset-string.toml",
            edit(SCENARIO, "offset = 1.0", "offset = \"one\""),
            "reference.v.offset",
            "invalid type: string \"one\", expected f64",
        ),
        case(
            "scenario: unknown key",
            Sim,
            Scenario,
            "initial-w.toml",
            format!("{SCENARIO}\n[initial]\nw = [1.0, 0.0]\n"),
            "initial.w",
            "unknown field `w`",
        ),
        case(
            "scenario: unknown key inside a signal",
            Sup,
            Scenario,
            "signal-period.toml",
            edit(SCENARIO, "omega = 2.0", "omega = 2.0\nperiod = 3.0"),
            "reference.psi_dot.period",
            "unknown field `period`",
        ),
        case(
            "scenario: NaN",
            Sup,
            Scenario,
            "omega-nan.toml",
            edit(SCENARIO, "omega = 2.0", "omega = nan"),
            "reference.psi_dot.omega",
            "is NaN",
        ),
        case(
            "scenario: inf",
            Sim,
            Scenario,
            "amplitude-inf.toml",
            edit(SCENARIO, "amplitude = 0.5", "amplitude = inf"),
            "reference.v.amplitude",
            "is inf; it must be a finite number",
        ),
        case(
            "scenario: zero",
            Sup,
            Scenario,
            "inertia-zero.toml",
            format!("{SCENARIO}\n[plant]\ninertia_wheel = 0.0\n"),
            "plant.inertia_wheel",
            "is 0; it must be > 0",
        ),
        case(
            "scenario: negative",
            Sim,
            Scenario,
            "dt-negative.toml",
            edit(SCENARIO, "dt_s = 0.001", "dt_s = -0.001"),
            "dt_s",
            "is -0.001; it must be > 0",
        ),
        case(
            "scenario: negative torque limit",
            Sup,
            Scenario,
            "torque-limit-negative.toml",
            format!("{SCENARIO}\n[plant]\ntorque_limit = [50.0, -1.0]\n"),
            "plant.torque_limit[1]",
            "is -1; it must be >= 0",
        ),
        case(
            "scenario: disturbance outside the horizon",
            Sup,
            Scenario,
            "ramp-late.toml",
            format!(
                "{SCENARIO}\n[[disturbance]]\nkind = \"ramp\"\nat_s = 3.5\nslope = [1.0, 0.0]\n"
            ),
            "disturbance[0].at_s",
            "is 3.5 s, outside the horizon of 2 s",
        ),
        case(
            "scenario: wrong type inside a disturbance",
            Sim,
            Scenario,
            "step-value-bool.toml",
            format!(
                "{SCENARIO}\n[[disturbance]]\nkind = \"step\"\nat_s = 0.5\nvalue = [1.0, true]\n"
            ),
            "disturbance[0].value[1]",
            "invalid type: boolean `true`, expected f64",
        ),
        missing("scenario: missing file", Sup, Scenario, "no-scenario.toml"),
        // ---- fault plans (`--duration 1`: the horizon is 1 s)
        case(
            "faults: wrong type",
            Sup,
            Faults,
            "at-string.toml",
            fault("kill-plant", "at_s = \"soon\"\n"),
            "fault[0].at_s",
            "invalid type: string \"soon\", expected f64",
        ),
        case(
            "faults: unknown key",
            Sup,
            Faults,
            "kill-signal.toml",
            fault("kill-controller", "at_s = 0.2\nsignal = 9\n"),
            "fault[0].signal",
            "unknown field `signal`",
        ),
        case(
            "faults: key of another kind",
            Sup,
            Faults,
            "kill-duration.toml",
            fault("kill-controller", "at_s = 0.2\nduration_s = 0.1\n"),
            "fault[0].duration_s",
            "unknown field `duration_s`",
        ),
        case(
            "faults: missing key",
            Sup,
            Faults,
            "hang-no-duration.toml",
            fault("hang-controller", "at_s = 0.5\n"),
            "fault[0].duration_s",
            "missing field `duration_s`",
        ),
        case(
            "faults: unknown kind",
            Sup,
            Faults,
            "freeze.toml",
            fault("freeze-plant", "at_s = 0.5\n"),
            "fault[0].kind",
            "unknown variant `freeze-plant`",
        ),
        case(
            "faults: NaN",
            Sup,
            Faults,
            "at-nan.toml",
            fault("kill-plant", "at_s = nan\n"),
            "fault[0].at_s",
            "is NaN",
        ),
        case(
            "faults: inf, in the second entry",
            Sup,
            Faults,
            "hang-inf.toml",
            format!(
                "{}\n{}",
                fault("kill-controller", "at_s = 0.2\n"),
                fault("hang-controller", "at_s = 0.5\nduration_s = inf\n")
            ),
            "fault[1].duration_s",
            "is inf; it must be finite and > 0",
        ),
        case(
            "faults: negative",
            Sup,
            Faults,
            "hang-negative.toml",
            fault("hang-controller", "at_s = 0.5\nduration_s = -0.1\n"),
            "fault[0].duration_s",
            "is -0.1; it must be > 0",
        ),
        case(
            "faults: outside the horizon",
            Sup,
            Faults,
            "kill-late.toml",
            fault("kill-controller", "at_s = 1.5\n"),
            "fault[0].at_s",
            "is 1.5 s, outside the horizon of 1 s",
        ),
        case(
            "faults: before the start",
            Sup,
            Faults,
            "kill-early.toml",
            fault("kill-plant", "at_s = -0.5\n"),
            "fault[0].at_s",
            "is -0.5; it must be >= 0",
        ),
        case(
            "faults: zero, offline",
            Sim,
            Faults,
            "hang-zero.toml",
            fault("hang-controller", "at_s = 0.5\nduration_s = 0.0\n"),
            "fault[0].duration_s",
            "is 0; it must be > 0",
        ),
        case(
            "faults: physics, negative noise",
            Sup,
            Faults,
            "noise-negative.toml",
            fault("sensor-noise", "at_s = 0.5\nstd = [0.01, -0.01]\n"),
            "fault[0].std[1]",
            "is -0.01; it must be >= 0",
        ),
        case(
            "faults: physics, zero saturation, offline",
            Sim,
            Faults,
            "saturation-zero.toml",
            fault("torque-saturation", "at_s = 0.5\nlimit = [0.0, 1.0]\n"),
            "fault[0].limit[0]",
            "is 0; it must be > 0",
        ),
        case(
            "faults: physics, unknown disturbance shape",
            Sim,
            Faults,
            "shape-sine.toml",
            fault(
                "disturbance",
                "at_s = 0.5\nshape = \"sine\"\nvalue = [1.0, 0.0]\n",
            ),
            "fault[0].shape",
            "unknown variant `sine`",
        ),
        case(
            "faults: physics, delay NaN",
            Sup,
            Faults,
            "delay-nan.toml",
            fault(
                "delay-torque",
                "at_s = 0.5\ndelay_s = nan\nduration_s = 0.1\n",
            ),
            "fault[0].delay_s",
            "is NaN",
        ),
        case(
            "scenario: its own fault outside the horizon",
            Sup,
            Scenario,
            "own-fault-late.toml",
            format!(
                "{SCENARIO}\n[[fault]]\nkind = \"drop-torque\"\nat_s = 1.5\nduration_s = 0.1\n"
            ),
            "fault[0].at_s",
            "outside the horizon of 1 s",
        ),
        case(
            "scenario: a disturbance outside the --duration horizon",
            Sup,
            Scenario,
            "step-late.toml",
            format!(
                "{SCENARIO}\n[[disturbance]]\nkind = \"step\"\nat_s = 1.5\nvalue = [1.0, 0.0]\n"
            ),
            "disturbance[0].at_s",
            "outside the horizon of 1 s",
        ),
        missing("faults: missing file", Sup, Faults, "no-faults.toml"),
        // ---- fuzzy configurations
        case(
            "fuzzy: wrong type",
            Sim,
            Fuzzy,
            "scale-string.toml",
            edit(FUZZY, "scale = 1.0", "scale = \"fast\""),
            "inputs.e_v.scale",
            "invalid type: string \"fast\", expected f64",
        ),
        case(
            "fuzzy: unknown key",
            Sup,
            Fuzzy,
            "sigma-width.toml",
            edit(
                FUZZY,
                "Z = { centre = 0.0, sigma = [0.4, 0.6] }",
                "Z = { centre = 0.0, sigma = [0.4, 0.6], width = 1.0 }",
            ),
            "inputs.e_psi_dot.Z.width",
            "unknown field `width`",
        ),
        case(
            "fuzzy: unknown type reduction",
            Sim,
            Fuzzy,
            "ekm.toml",
            edit(FUZZY, "\"km\"", "\"ekm\""),
            "type_reduction",
            "unknown variant `ekm`",
        ),
        case(
            "fuzzy: NaN",
            Sim,
            Fuzzy,
            "centroid-nan.toml",
            edit(FUZZY, "M = [0.0095, 0.0105]", "M = [0.0095, nan]"),
            "outputs.t2.M[1]",
            "is NaN",
        ),
        case(
            "fuzzy: inf",
            Sup,
            Fuzzy,
            "centre-inf.toml",
            edit(FUZZY, "centre = -1.0", "centre = -inf"),
            "inputs.e_v.N.centre",
            "is -inf; it must be a finite number",
        ),
        case(
            "fuzzy: zero",
            Sup,
            Fuzzy,
            "centroid-zero.toml",
            edit(FUZZY, "S = [300, 320]", "S = [0, 320]"),
            "outputs.k1.S[0]",
            "is 0; it must be > 0",
        ),
        case(
            "fuzzy: negative",
            Sim,
            Fuzzy,
            "scale-negative.toml",
            edit(FUZZY, "scale = 1.0", "scale = -2.0"),
            "inputs.e_v.scale",
            "is -2; it must be > 0",
        ),
        case(
            "fuzzy: a T that law `sc` cannot run",
            Sup,
            Fuzzy,
            "t-below-half-h.toml",
            edit(FUZZY, "S = [0.002, 0.003]", "S = [0.0001, 0.003]"),
            "outputs.t2.S",
            "below h/2",
        ),
        missing("fuzzy: missing file", Sim, Fuzzy, "no-fuzzy.toml"),
        // ---- gain files
        case(
            "gains: wrong type",
            Sup,
            Gains,
            "t2-string.toml",
            edit(GAINS, "t2 = 0.003", "t2 = \"0.003\""),
            "t2",
            "invalid type: string \"0.003\", expected f64",
        ),
        case(
            "gains: unknown key",
            Sim,
            Gains,
            "capital-t1.toml",
            format!("{GAINS}T1 = 0.004\n"),
            "T1",
            "unknown field `T1`",
        ),
        case(
            "gains: missing key",
            Sup,
            Gains,
            "no-t2.toml",
            edit(GAINS, "t2 = 0.003\n", ""),
            "t2",
            "missing field `t2`",
        ),
        case(
            "gains: NaN",
            Sup,
            Gains,
            "k1-nan.toml",
            edit(GAINS, "k1 = 455", "k1 = nan"),
            "k1",
            "is NaN",
        ),
        case(
            "gains: inf",
            Sim,
            Gains,
            "k2-inf.toml",
            edit(GAINS, "k2 = 497", "k2 = -inf"),
            "k2",
            "is -inf; it must be finite and > 0",
        ),
        case(
            "gains: zero",
            Sup,
            Gains,
            "t1-zero.toml",
            edit(GAINS, "t1 = 0.004", "t1 = 0"),
            "t1",
            "is 0; it must be > 0",
        ),
        case(
            "gains: negative",
            Sim,
            Gains,
            "k1-negative.toml",
            edit(GAINS, "k1 = 455", "k1 = -455"),
            "k1",
            "is -455; it must be > 0",
        ),
        missing("gains: missing file", Sup, Gains, "no-gains.toml"),
    ]
}

/// Runs one case; `Err` lists everything that did not hold.
fn check(case: &Case, dir: &Path) -> Result<(), String> {
    let path = dir.join(case.file);
    if let Some(text) = &case.text {
        std::fs::write(&path, text).expect("write the case file");
    }
    let out_dir = dir.join(format!("out-{}", case.file.trim_end_matches(".toml")));
    let path_text = path.display().to_string();
    let out_text = out_dir.display().to_string();
    let (name, mut args) = match case.cmd {
        Cmd::TunerSim => ("tuner", vec!["sim"]),
        Cmd::SupervisorRun => ("supervisor", vec!["run", "--mode", "lockstep"]),
    };
    args.extend(["--duration", "1", "--no-plots", "--out", &out_text]);
    args.extend(case.input.flags());
    args.push(&path_text);

    let start = Instant::now();
    let out = run(name, &args);
    let elapsed = start.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);

    let mut problems = Vec::new();
    if out.status.code() != Some(2) {
        problems.push(format!("exit {:?}, not 2", out.status.code()));
    }
    let mut needles = vec![path_text.clone(), case.reason.to_string()];
    if let Some(field) = case.field {
        needles.push(format!("field `{field}`"));
    }
    for needle in needles {
        if !stderr.contains(&needle) {
            problems.push(format!("stderr lacks `{needle}`"));
        }
    }
    if stderr.contains("panicked") {
        problems.push("it panicked".into());
    }
    if out_dir.exists() {
        let made: Vec<String> = std::fs::read_dir(&out_dir)
            .map(|entries| {
                entries
                    .filter_map(Result::ok)
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        problems.push(format!("the output folder was created, with {made:?}"));
    }
    // Nothing starts, so a refusal takes milliseconds; the bound is loose for a VM that
    // stalls now and then.
    if elapsed > Duration::from_secs(5) {
        problems.push(format!("took {elapsed:?}: did something start?"));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} ({name} {}):\n    {}\n    stderr: {}",
            case.name,
            args.join(" "),
            problems.join("\n    "),
            stderr.trim_end()
        ))
    }
}

#[test]
fn malformed_inputs_exit_2_naming_file_field_and_reason_before_anything_starts() {
    let _machine = shared_machine();
    let cases = cases();
    assert!(cases.len() >= 20, "only {} cases", cases.len());
    let tmp = tempfile::tempdir().expect("tempdir");
    // Every kind of input through both commands.
    for (kind, cmd) in [
        (Input::Scenario, Cmd::TunerSim),
        (Input::Scenario, Cmd::SupervisorRun),
        (Input::Faults, Cmd::TunerSim),
        (Input::Faults, Cmd::SupervisorRun),
        (Input::FuzzyConfig, Cmd::TunerSim),
        (Input::FuzzyConfig, Cmd::SupervisorRun),
        (Input::GainsFile, Cmd::TunerSim),
        (Input::GainsFile, Cmd::SupervisorRun),
    ] {
        assert!(
            cases.iter().any(|c| c.input == kind && c.cmd == cmd),
            "no {kind:?} case for {cmd:?}"
        );
    }
    let failures: Vec<String> = cases
        .iter()
        .filter_map(|case| check(case, tmp.path()).err())
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} malformed inputs were not refused as they should be:\n\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n\n")
    );
}

/// The base files the cases change are valid: each case is refused for its one defect.
#[test]
fn the_unchanged_files_are_accepted() {
    let _machine = shared_machine();
    let tmp = tempfile::tempdir().expect("tempdir");
    let write = |name: &str, text: &str| {
        let path = tmp.path().join(name);
        std::fs::write(&path, text).expect("write");
        path.display().to_string()
    };
    let scenario = write("scenario.toml", SCENARIO);
    let fuzzy = write("fuzzy.toml", FUZZY);
    let gains = write("gains.toml", GAINS);
    let out = tmp.path().join("out");
    let out = run(
        "tuner",
        &[
            "sim",
            "--scenario",
            &scenario,
            "--fuzzy-config",
            &fuzzy,
            "--gains-file",
            &gains,
            "--duration",
            "0.05",
            "--no-plots",
            "--no-trace",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
}
