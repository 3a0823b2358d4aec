//! The offline loop against the loop before its speed-ups: `tuner sim` of 3 s of `slalom` and
//! `slalom-disturbed` under a fault plan (data/previous_loop_faults.toml) gives the trace that
//! the build of commit 1753f01 gave, to 1e-12 of each column's size. That build's traces are
//! kept in data/ (every 10th row, as it printed them). The speed-ups reorder the model's
//! arithmetic (one division per RK4 stage instead of three), so the bits may differ; the
//! dynamics may not.

use std::path::Path;
use std::process::Command;

/// Rows of a trace.csv by their `t` as printed, with the header.
fn read(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn trace_now(scenario: &str, dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let faults = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/previous_loop_faults.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_tuner"))
        .args([
            "sim",
            "--scenario",
            scenario,
            "--duration",
            "3",
            "--no-plots",
            "--faults",
        ])
        .arg(&faults)
        .arg("--out")
        .arg(dir)
        .output()
        .expect("tuner runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    read(&dir.join("trace.csv"))
}

fn compare(scenario: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let (header, now) = trace_now(scenario, tmp.path());
    let golden_path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("tests/data/previous_loop_{scenario}.csv"));
    let (golden_header, golden) = read(&golden_path);
    assert_eq!(header, golden_header);
    assert_eq!(now.len(), 3000, "3 s at 1 kHz");
    assert_eq!(golden.len(), 300);
    let numeric: Vec<usize> = (0..header.len())
        .filter(|&j| golden[0][j].parse::<f64>().is_ok())
        .collect();
    let value = |row: &[String], j: usize| row[j].parse::<f64>().unwrap();
    // Each column's size over the run: the error of a value that crosses zero is measured
    // against the signal's, not against itself.
    let scale: Vec<f64> = (0..header.len())
        .map(|j| {
            if numeric.contains(&j) {
                golden
                    .iter()
                    .map(|r| value(r, j).abs())
                    .fold(0.0, f64::max)
                    .max(1e-300)
            } else {
                0.0
            }
        })
        .collect();
    let mut worst = (0.0f64, String::new());
    for (k, want) in golden.iter().enumerate() {
        let got = &now[10 * k];
        assert_eq!(got[0], want[0], "row {} is t = {}", 10 * k, want[0]);
        for &j in &numeric {
            let err = (value(got, j) - value(want, j)).abs() / scale[j];
            if err > worst.0 {
                worst = (err, format!("{} at t = {}", header[j], want[0]));
            }
        }
    }
    eprintln!(
        "{scenario}: largest difference {:e} of the column's size ({})",
        worst.0, worst.1
    );
    assert!(worst.0 <= 1e-12, "{scenario}: {:e} ({})", worst.0, worst.1);
}

#[test]
fn slalom_under_faults_is_the_previous_loop_to_1e_12() {
    compare("slalom");
}

#[test]
fn slalom_disturbed_under_faults_is_the_previous_loop_to_1e_12() {
    compare("slalom-disturbed");
}
