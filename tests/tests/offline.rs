//! `tuner sim` as a user runs it: outputs, exit codes, errors that name the file and field.

use crate::common::*;

#[test]
fn paper_past_its_horizon_exits_3_with_report_and_finite_trace() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("singular");
    let out = run(
        "tuner",
        &[
            "sim",
            "--scenario",
            "paper",
            "--duration",
            "2",
            "--no-plots",
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(3), "{}", text(&out));
    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "singular");
    assert!(r["outcome"]["message"].as_str().unwrap().contains("π/2"));
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let rows: Vec<&str> = trace.lines().skip(1).collect();
    assert!(
        rows.len() > 1400 && rows.len() < 1570,
        "{} rows",
        rows.len()
    );
    for row in rows {
        for field in row.split(',') {
            let v: f64 = field.parse().unwrap();
            assert!(v.is_finite(), "non-finite value in {row}");
        }
    }
}

#[test]
fn a_run_writes_every_output_the_contract_names() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("outputs");
    let out = run(
        "tuner",
        &[
            "sim",
            "--scenario",
            "slalom",
            "--duration",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let header = std::fs::read_to_string(dir.join("trace.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert_eq!(header, "t,x,y,theta,psi,v,psi_dot,v_d,psi_dot_d,e_v,e_psi_dot,tau1,tau2,sigma1,sigma2,k1,k2,t1,t2,d1,d2");
    for png in [
        "velocities",
        "errors",
        "torques",
        "macro_variables",
        "lyapunov",
        "gains",
        "path",
    ] {
        let bytes = std::fs::read(dir.join(format!("{png}.png"))).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png}.png");
    }
    let r = report(&dir);
    for key in [
        "scenario",
        "law",
        "scheduler",
        "mode",
        "dt_s",
        "duration_s",
        "cycles",
        "initial_gains",
        "outcome",
        "metrics",
    ] {
        assert!(!r[key].is_null(), "report.json lacks {key}");
    }
    for channel in ["v", "psi_dot"] {
        for m in [
            "mean_abs_error",
            "max_abs_error",
            "ise",
            "itse",
            "iae",
            "itae",
        ] {
            assert!(r["metrics"][channel][m].as_f64().unwrap() >= 0.0);
        }
    }
    assert!(String::from_utf8_lossy(&out.stdout).contains("run folder:"));
}

#[test]
fn bad_scenarios_and_gain_files_exit_2_naming_file_and_field() {
    let _machine = shared_machine();
    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("bad.toml");
    std::fs::write(
        &scenario,
        "name = \"bad\"\nduration_s = 2.0\n[reference.v]\nkind = \"constant\"\nvalue = 1.0\n[reference.psi_dot]\nkind = \"constant\"\nvalue = 1.0\n[plant]\nmass = -3.0\n",
    )
    .unwrap();
    let gains = tmp.path().join("gains.toml");
    std::fs::write(&gains, "k1 = 455\nk2 = 497\nt1 = 0.004\nt2 = 0.0001\n").unwrap();
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            vec!["--scenario".into(), scenario.display().to_string()],
            vec!["bad.toml", "plant.mass"],
        ),
        (
            vec!["--gains-file".into(), gains.display().to_string()],
            vec!["gains.toml", "t2", "sc-discrete"],
        ),
        (
            vec![
                "--gains-file".into(),
                tmp.path().join("missing.toml").display().to_string(),
            ],
            vec!["missing.toml", "cannot read"],
        ),
        (vec!["--gains".into(), "1,2,3".into()], vec!["--gains"]),
        (vec!["--duration=-1".into()], vec!["--duration"]),
        (
            vec!["--scenario".into(), "slalon".into()],
            vec!["slalom-disturbed"],
        ),
    ];
    for (args, needles) in cases {
        let mut all = vec![
            "sim".to_string(),
            "--no-plots".into(),
            "--out".into(),
            tmp.path().join("out").display().to_string(),
        ];
        all.extend(args.clone());
        let refs: Vec<&str> = all.iter().map(String::as_str).collect();
        let out = run("tuner", &refs);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        for needle in needles {
            assert!(err.contains(needle), "{args:?}: `{needle}` not in {err}");
        }
    }
}
