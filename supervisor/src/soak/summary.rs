//! The soak's summary: soak.json and the table printed at the end, from every run's result.

use super::plan::SoakPlan;
use super::run_check::RunResult;
use crate::timing::median;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Duration;

/// One fault kind over all runs.
#[derive(Debug, Clone, Default, Serialize)]
pub struct KindSummary {
    pub planned: usize,
    pub injected: usize,
    pub detected: usize,
    pub recovered: usize,
    pub detected_median_ms: Option<f64>,
    pub recovered_median_ms: Option<f64>,
}

/// soak.json.
#[derive(Debug, Clone, Serialize)]
pub struct SoakSummary {
    pub passed: bool,
    pub reasons: Vec<String>,
    pub seed: u64,
    pub scenario: String,
    pub minutes: f64,
    pub run_duration_s: f64,
    pub wall_s: f64,
    pub interrupted: bool,
    pub runs: usize,
    pub runs_completed: usize,
    pub faults_planned: usize,
    pub faults_injected: usize,
    pub faults_detected: usize,
    pub faults_recovered: usize,
    pub unplanned_faults: usize,
    /// /state seq gaps in run.mcap plus report.json samples.dropped, over all runs.
    pub samples_lost: u64,
    pub nan_seen: u64,
    pub per_kind: BTreeMap<String, KindSummary>,
    pub run_results: Vec<RunResult>,
}

/// soak.json of the runs `results`, which took `wall`.
pub fn summarise(
    soak: &SoakPlan,
    wall: Duration,
    interrupted: bool,
    results: Vec<RunResult>,
) -> SoakSummary {
    let mut per_kind: BTreeMap<String, KindSummary> = BTreeMap::new();
    let mut times: BTreeMap<String, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for r in &results {
        for (fault, record) in r.planned.iter().zip(&r.faults) {
            let kind = per_kind.entry(fault.name().to_string()).or_default();
            kind.planned += 1;
            let Some(record) = record else { continue };
            kind.injected += 1;
            let (det, rec) = times.entry(fault.name().to_string()).or_default();
            if let Some(ms) = record.detected_after_ms {
                kind.detected += 1;
                det.push(ms);
            }
            if let Some(ms) = record.recovered_after_ms {
                kind.recovered += 1;
                rec.push(ms);
            }
        }
    }
    for (name, (det, rec)) in times {
        let kind = per_kind.entry(name).or_default();
        kind.detected_median_ms = median(det);
        kind.recovered_median_ms = median(rec);
    }
    let sum = |f: &dyn Fn(&RunResult) -> usize| results.iter().map(f).sum::<usize>();
    let faults_planned = sum(&|r| r.planned.len());
    let faults_injected = sum(&|r| r.injected());
    let faults_detected = sum(&|r| r.detected());
    let faults_recovered = sum(&|r| r.recovered());
    let unplanned_faults = sum(&|r| r.unplanned.len());
    let runs_completed = sum(&|r| usize::from(r.completed));
    let samples_lost = results.iter().map(RunResult::lost).sum();
    let nan_seen = results.iter().map(RunResult::nan).sum();

    let mut reasons = Vec::new();
    if interrupted {
        reasons.push("interrupted by SIGINT/SIGTERM".to_string());
    }
    if runs_completed < results.len() {
        reasons.push(format!(
            "{} of {} runs did not complete",
            results.len() - runs_completed,
            results.len()
        ));
    }
    if samples_lost > 0 {
        reasons.push(format!("{samples_lost} samples lost"));
    }
    if nan_seen > 0 {
        reasons.push(format!("{nan_seen} non-finite values seen"));
    }
    for (name, k) in &per_kind {
        if k.injected < k.planned {
            reasons.push(format!(
                "{name}: {} of {} planned faults not injected (not in report.json, or the run ended first)",
                k.planned - k.injected,
                k.planned
            ));
        }
        if k.detected < k.injected {
            reasons.push(format!(
                "{name}: {} of {} injected faults not detected",
                k.injected - k.detected,
                k.injected
            ));
        }
        if k.recovered < k.injected {
            reasons.push(format!(
                "{name}: {} of {} injected faults not recovered",
                k.injected - k.recovered,
                k.injected
            ));
        }
    }
    if unplanned_faults > 0 {
        reasons.push(format!(
            "{unplanned_faults} faults the plans do not explain"
        ));
    }
    for r in &results {
        for p in &r.problems {
            reasons.push(format!("run {:03}: {p}", r.index));
        }
    }
    SoakSummary {
        passed: reasons.is_empty(),
        reasons,
        seed: soak.seed,
        scenario: soak.scenario.clone(),
        minutes: soak.minutes,
        run_duration_s: soak.run_duration_s,
        wall_s: wall.as_secs_f64(),
        interrupted,
        runs: results.len(),
        runs_completed,
        faults_planned,
        faults_injected,
        faults_detected,
        faults_recovered,
        unplanned_faults,
        samples_lost,
        nan_seen,
        per_kind,
        run_results: results,
    }
}

/// One run's line, printed as it ends.
pub fn print_run_line(r: &RunResult) {
    println!(
        "run {:03}: {:<9} faults {}/{}/{} (injected/detected/recovered) [{}], lost {}, NaN {}, {:.1} s",
        r.index,
        r.status.as_deref().unwrap_or("no report"),
        r.injected(),
        r.detected(),
        r.recovered(),
        r.planned
            .iter()
            .map(|f| format!("{}@{}", f.name(), f.at_s()))
            .collect::<Vec<_>>()
            .join(", "),
        r.lost(),
        r.nan(),
        r.wall_s
    );
}

/// The summary's table, printed at the end.
pub fn print_summary(s: &SoakSummary) {
    let ms = |v: Option<f64>| v.map(|v| format!("{v:.1}")).unwrap_or_else(|| "-".into());
    println!(
        "soak: {:.1} s wall, scenario {}, {} s runs, seed {}",
        s.wall_s, s.scenario, s.run_duration_s, s.seed
    );
    if s.faults_planned != s.faults_injected {
        println!("{:<18} {:>6}", "faults planned", s.faults_planned);
    }
    for (name, value) in [
        ("runs", s.runs as u64),
        ("runs completed", s.runs_completed as u64),
        ("faults injected", s.faults_injected as u64),
        ("  detected", s.faults_detected as u64),
        ("  recovered", s.faults_recovered as u64),
        ("samples lost", s.samples_lost),
        ("NaN seen", s.nan_seen),
    ] {
        println!("{name:<18} {value:>6}");
    }
    println!(
        "{:<18} {:>8} {:>8} {:>9} {:>15} {:>16}",
        "kind", "injected", "detected", "recovered", "detected p50 ms", "recovered p50 ms"
    );
    for (name, k) in &s.per_kind {
        println!(
            "{:<18} {:>8} {:>8} {:>9} {:>15} {:>16}",
            name,
            k.injected,
            k.detected,
            k.recovered,
            ms(k.detected_median_ms),
            ms(k.recovered_median_ms)
        );
    }
}
