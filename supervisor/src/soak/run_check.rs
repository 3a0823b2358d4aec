//! What one run of a soak showed: its outcome read back from the run folder (report.json,
//! run.mcap, trace.csv), each planned fault paired with its record, and every problem found.

use crate::recorder::TOPICS;
use contract::faults::Fault;
use contract::report::FaultRecord;
use contract::Status;
use output::run_folder::{self, McapCheck, RunFolderError, Trace};
use serde::Serialize;
use std::path::PathBuf;

/// What one run showed.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunResult {
    pub index: usize,
    pub dir: PathBuf,
    pub wall_s: f64,
    pub exit_code: Option<i32>,
    /// report.json's outcome, if it was written.
    pub status: Option<String>,
    pub completed: bool,
    pub planned: Vec<Fault>,
    /// The report's records of the planned faults, in plan order (`None`: not recorded).
    pub faults: Vec<Option<FaultRecord>>,
    /// Fault records the plan does not explain (e.g. a controller that died on its own).
    pub unplanned: Vec<FaultRecord>,
    pub state_messages: u64,
    /// /state seq numbers missing (or repeated / out of order) in run.mcap.
    pub state_seq_gaps: u64,
    /// report.json samples.dropped.
    pub dropped: u64,
    /// Non-finite values: trace.csv, report.json (null where a number belongs) and run.mcap
    /// (the recorder writes non-finite numbers as null).
    pub nan_trace: u64,
    pub nan_report: u64,
    pub nan_mcap: u64,
    pub problems: Vec<String>,
}

impl RunResult {
    pub fn injected(&self) -> usize {
        self.faults.iter().flatten().count()
    }
    pub fn detected(&self) -> usize {
        self.faults
            .iter()
            .flatten()
            .filter(|f| f.detected_after_ms.is_some())
            .count()
    }
    pub fn recovered(&self) -> usize {
        self.faults
            .iter()
            .flatten()
            .filter(|f| f.recovered_after_ms.is_some())
            .count()
    }
    pub fn lost(&self) -> u64 {
        self.state_seq_gaps + self.dropped
    }
    pub fn nan(&self) -> u64 {
        self.nan_trace + self.nan_report + self.nan_mcap
    }
}

/// Reads the run folder into `result`.
pub fn check_run(result: &mut RunResult, planned: &[Fault]) {
    let dir = result.dir.clone();
    let mut report_end = None;
    let report = run_folder::report_json(&dir).and_then(|json| {
        let nan = run_folder::non_finite_in_report(&json);
        Ok((run_folder::report_from_json(&dir, json)?, nan))
    });
    match report {
        Ok((report, nan)) => {
            report_end = Some(report.outcome.t_s);
            result.nan_report = nan;
            result.status = Some(report.outcome.status.name().to_string());
            result.completed =
                result.exit_code == Some(0) && report.outcome.status == Status::Completed;
            if !result.completed {
                result.problems.push(format!(
                    "not completed (exit {}): {}: {}",
                    result
                        .exit_code
                        .map(|c| c.to_string())
                        .unwrap_or_else(|| "none".into()),
                    report.outcome.status.name(),
                    report.outcome.message
                ));
            }
            match report.samples {
                Some(s) => result.dropped = s.dropped,
                None => result.problems.push("report.json has no `samples`".into()),
            }
            let (faults, unplanned) = match_faults(planned, report.faults);
            result.faults = faults;
            result.unplanned = unplanned;
        }
        Err(e) => {
            result.faults = vec![None; planned.len()];
            result.problems.push(describe(e));
        }
    }
    let ended_at = report_end.unwrap_or(f64::INFINITY);
    for (fault, record) in planned.iter().zip(&result.faults) {
        match record {
            None if fault.at_s() > ended_at => result.problems.push(format!(
                "{} at {} s: not reached, the run ended at {ended_at} s",
                fault.name(),
                fault.at_s()
            )),
            None => result.problems.push(format!(
                "{} at {} s: not in report.json `faults`",
                fault.name(),
                fault.at_s()
            )),
            Some(r) => {
                if r.detected_after_ms.is_none() {
                    result
                        .problems
                        .push(format!("{} at {} s: not detected", r.kind, r.at_s));
                }
                if r.recovered_after_ms.is_none() {
                    result
                        .problems
                        .push(format!("{} at {} s: not recovered", r.kind, r.at_s));
                }
            }
        }
    }
    for r in &result.unplanned {
        result.problems.push(format!(
            "unplanned fault `{}` at {} s (detected {:?} ms, recovered {:?} ms)",
            r.kind, r.at_s, r.detected_after_ms, r.recovered_after_ms
        ));
    }
    match McapCheck::read(&dir, TOPICS[0]) {
        Ok(m) => {
            result.state_messages = m.seq.count;
            result.state_seq_gaps = m.seq.gaps;
            result.nan_mcap = m.nulls;
            if let Some(e) = m.problem {
                result.problems.push(e.to_string());
            }
            if m.seq.count == 0 {
                result.problems.push("run.mcap has no /state".into());
            }
        }
        Err(e) => result.problems.push(describe(e)),
    }
    match Trace::read(&dir) {
        Ok(trace) => result.nan_trace = trace.non_finite(),
        Err(e) => result.problems.push(describe(e)),
    }
    if result.lost() > 0 {
        result.problems.push(format!(
            "{} samples lost ({} /state seq gaps in run.mcap, {} dropped in report.json)",
            result.lost(),
            result.state_seq_gaps,
            result.dropped
        ));
    }
    if result.nan() > 0 {
        result.problems.push(format!(
            "{} non-finite values (trace.csv {}, report.json {}, run.mcap {})",
            result.nan(),
            result.nan_trace,
            result.nan_report,
            result.nan_mcap
        ));
    }
}

/// Pairs each planned fault with the first unused record of its kind; the records left over
/// are unplanned.
fn match_faults(
    planned: &[Fault],
    records: Vec<FaultRecord>,
) -> (Vec<Option<FaultRecord>>, Vec<FaultRecord>) {
    let mut left: Vec<Option<FaultRecord>> = records.into_iter().map(Some).collect();
    let matched = planned
        .iter()
        .map(|f| {
            left.iter_mut()
                .find(|r| r.as_ref().is_some_and(|r| r.kind == f.name()))
                .and_then(Option::take)
        })
        .collect();
    (matched, left.into_iter().flatten().collect())
}

/// A run-folder error with its causes, as the soak reports it.
fn describe(e: RunFolderError) -> String {
    format!("{:#}", anyhow::Error::from(e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_run_folder_is_reported_file_by_file_with_the_cause() {
        let dir = std::env::temp_dir().join(format!("soak-empty-{}", std::process::id()));
        let mut result = RunResult {
            dir: dir.clone(),
            exit_code: Some(1),
            ..Default::default()
        };
        check_run(&mut result, &[Fault::KillController { at_s: 1.0 }]);
        let cannot_read = |file: &str| {
            format!(
                "cannot read {}: No such file or directory (os error 2)",
                dir.join(file).display()
            )
        };
        assert_eq!(
            result.problems,
            [
                cannot_read("report.json"),
                "kill-controller at 1 s: not in report.json `faults`".into(),
                cannot_read("run.mcap"),
                cannot_read("trace.csv"),
            ]
        );
        assert_eq!(result.faults, [None]);
        assert!(!result.completed);
    }

    #[test]
    fn faults_match_the_plan_by_kind_and_the_rest_is_unplanned() {
        let rec = |kind: &str, at_s| FaultRecord {
            kind: kind.into(),
            at_s,
            detected_after_ms: Some(1.0),
            recovered_after_ms: None,
        };
        let planned = [
            Fault::KillController { at_s: 1.0 },
            Fault::HangController {
                at_s: 2.0,
                duration_s: 0.1,
            },
            Fault::KillController { at_s: 3.0 },
        ];
        let (matched, unplanned) = match_faults(
            &planned,
            vec![
                rec("kill-controller", 1.0),
                rec("controller-exit", 1.5),
                rec("hang-controller", 2.0),
            ],
        );
        assert_eq!(matched[0].as_ref().unwrap().at_s, 1.0);
        assert_eq!(matched[1].as_ref().unwrap().kind, "hang-controller");
        assert!(matched[2].is_none());
        assert_eq!(unplanned.len(), 1);
        assert_eq!(unplanned[0].kind, "controller-exit");
    }
}
