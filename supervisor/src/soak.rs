//! `supervisor soak`: fault cycles on the real stack, run after run, for a given wall time.
//!
//! Each run is `supervisor run` (realtime, `--fixed`, `--no-plots`) started as a child process,
//! so a crash of one run cannot take the soak down, with a fault plan drawn at random (seeded)
//! from [`FAULT_KINDS`]. After each run the soak reads the run folder: report.json (outcome,
//! faults, dropped samples), run.mcap (/state gap-free by `seq`, non-finite values) and trace.csv
//! (non-finite values). The summary goes to stdout and to `<soak>/soak.json`; the exit code is 0
//! only if every run completed, nothing was lost, no NaN was seen and every injected fault was
//! detected and recovered from.

use crate::live::LiveArgs;
use crate::recorder::TOPICS;
use crate::timing::median;
use anyhow::Context;
use clap::Args;
use contract::config::ConfigError;
use contract::faults::{DisturbanceShape, Fault, FaultPlan};
use contract::inputs::{resolve_scenario, COMMAND_LINE};
use contract::report::FaultRecord;
use contract::Status;
use indicatif::{ProgressBar, ProgressStyle};
use ipc::os::signals::{count_termination_signals, termination_signals};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use output::run_directory;
use output::run_folder::{self, McapCheck, RunFolderError, Trace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Args)]
pub struct SoakArgs {
    /// Wall time to soak for (minutes, e.g. 0.5); the run in progress is finished, and there is
    /// always at least one run.
    #[arg(long)]
    pub minutes: f64,
    /// The soak folder (default: runs/soak-<time>); each run goes to <out>/run-NNN.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A built-in scenario or a TOML file, for every run.
    #[arg(long, default_value = "slalom")]
    pub scenario: String,
    /// Simulated length of each run (s); faults fall in [1 s, duration − 1 s].
    #[arg(long, default_value_t = 10.0)]
    pub run_duration: f64,
    /// Seed of the fault plans (default: from the clock; soak.json records it).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Draw only these fault kinds (comma-separated; default: every kind the soak knows).
    #[arg(long, value_delimiter = ',')]
    pub kinds: Vec<String>,
    /// Serve every run live (`--live [ADDR]`, `--live-rate HZ`): one server per run, at the
    /// address given, so a Foxglove connection picks up each run in turn.
    #[command(flatten)]
    pub live: LiveArgs,
}

/// Draws one fault at `at_s`, its parameters drawn too.
pub type DrawFault = fn(&mut ChaCha8Rng, f64) -> Fault;

/// The fault kinds a soak draws from, one line each: add a line for a new kind. Each lasts at
/// most 300 ms, and its size is chosen so that its effect shows (the physics faults count as
/// detected only when the error leaves the 2 % band while they act). Left out on purpose:
/// `kill-plant` ends the run `aborted` by design; `delay-torque` has no safe size with the
/// default gains (≤ 5 ms is absorbed, never detected; 10 ms drives the run `singular`).
pub const FAULT_KINDS: &[DrawFault] = &[
    |_, at_s| Fault::KillController { at_s },
    // Longer than the plant's fail-safe delay, shorter than the supervisor's 500 ms hang report.
    |rng, at_s| Fault::HangController {
        at_s,
        duration_s: seconds(rng, 50, 300),
    },
    |rng, at_s| Fault::Disturbance {
        at_s,
        shape: DisturbanceShape::Step,
        value: [signed(rng, 10.0, 30.0), signed(rng, 2.0, 8.0)],
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::SensorNoise {
        at_s,
        std: [between(rng, 0.03, 0.1), between(rng, 0.03, 0.1)],
        seed: rng.gen_range(0..1000),
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::SensorBias {
        at_s,
        value: [signed(rng, 0.05, 0.2), signed(rng, 0.05, 0.2)],
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::TorqueSaturation {
        at_s,
        limit: [between(rng, 0.005, 0.05), between(rng, 0.005, 0.05)],
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::TorqueDeadband {
        at_s,
        width: [between(rng, 3.0, 10.0), between(rng, 1.0, 4.0)],
        duration_s: Some(seconds(rng, 100, 300)),
    },
    |rng, at_s| Fault::DropTorque {
        at_s,
        duration_s: seconds(rng, 50, 300),
    },
];

/// The name of the kind a [`DrawFault`] draws.
fn kind_name(draw: DrawFault) -> &'static str {
    draw(&mut ChaCha8Rng::seed_from_u64(0), 0.0).name()
}

/// The kinds named in `--kinds`, or every kind.
fn select_kinds(names: &[String]) -> Result<Vec<DrawFault>, ConfigError> {
    if names.is_empty() {
        return Ok(FAULT_KINDS.to_vec());
    }
    names
        .iter()
        .map(|name| {
            FAULT_KINDS
                .iter()
                .copied()
                .find(|&draw| kind_name(draw) == name.trim())
                .ok_or_else(|| {
                    let known: Vec<&str> = FAULT_KINDS.iter().map(|&d| kind_name(d)).collect();
                    ConfigError::new(
                        COMMAND_LINE,
                        "--kinds",
                        format!(
                            "`{name}` is not a fault kind the soak draws (it draws {})",
                            known.join(", ")
                        ),
                    )
                })
        })
        .collect()
}

/// Whole milliseconds in [lo_ms, hi_ms], as seconds.
fn seconds(rng: &mut ChaCha8Rng, lo_ms: u32, hi_ms: u32) -> f64 {
    f64::from(rng.gen_range(lo_ms..=hi_ms)) / 1e3
}

/// A value in [lo, hi] with three significant digits, so plans read well.
fn between(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let v: f64 = rng.gen_range(lo..=hi);
    let scale = 10f64.powi(2 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

/// [`between`], either sign.
fn signed(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let v = between(rng, lo, hi);
    if rng.gen_bool(0.5) {
        v
    } else {
        -v
    }
}

/// Faults of one plan: at least this far apart, from the start and from the end (s).
const FAULT_SPACING_S: f64 = 1.0;

/// How many faults a run gets (fewer if the run is too short for them).
const FAULTS_PER_RUN: std::ops::RangeInclusive<usize> = 2..=4;

/// A run that has not ended this long after its simulated duration is killed.
const RUN_TIMEOUT_MARGIN: Duration = Duration::from_secs(60);

/// A plan for one run of `duration_s`: a few faults at random times in
/// [spacing, duration − spacing], at least `FAULT_SPACING_S` apart, each of a kind drawn from
/// `kinds` (a selection of [`FAULT_KINDS`]). Times are whole milliseconds.
pub fn draw_plan(rng: &mut ChaCha8Rng, kinds: &[DrawFault], duration_s: f64) -> FaultPlan {
    let spacing_ms = (FAULT_SPACING_S * 1e3) as u64;
    let first_ms = spacing_ms;
    let last_ms = ((duration_s - FAULT_SPACING_S) * 1e3).floor() as u64;
    if kinds.is_empty() || last_ms < first_ms {
        return FaultPlan::default();
    }
    let room = (last_ms - first_ms) as usize / spacing_ms as usize + 1;
    let n = rng.gen_range(FAULTS_PER_RUN).min(room);
    // n points with gaps ≥ spacing: n uniform offsets in the slack, sorted, then spread out.
    let slack_ms = last_ms - first_ms - (n as u64 - 1) * spacing_ms;
    let mut offsets: Vec<u64> = (0..n).map(|_| rng.gen_range(0..=slack_ms)).collect();
    offsets.sort_unstable();
    let fault = offsets
        .iter()
        .enumerate()
        .map(|(i, off)| {
            let at_s = (first_ms + off + i as u64 * spacing_ms) as f64 / 1e3;
            kinds[rng.gen_range(0..kinds.len())](rng, at_s)
        })
        .collect();
    FaultPlan { fault }
}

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
    fn injected(&self) -> usize {
        self.faults.iter().flatten().count()
    }
    fn detected(&self) -> usize {
        self.faults
            .iter()
            .flatten()
            .filter(|f| f.detected_after_ms.is_some())
            .count()
    }
    fn recovered(&self) -> usize {
        self.faults
            .iter()
            .flatten()
            .filter(|f| f.recovered_after_ms.is_some())
            .count()
    }
    fn lost(&self) -> u64 {
        self.state_seq_gaps + self.dropped
    }
    fn nan(&self) -> u64 {
        self.nan_trace + self.nan_report + self.nan_mcap
    }
}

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

/// SIGINT/SIGTERM received: the first lets the run in progress finish, the second stops it.
fn interrupted() -> bool {
    termination_signals() > 0
}

pub fn run(args: &SoakArgs) -> anyhow::Result<i32> {
    if !(args.minutes.is_finite() && args.minutes > 0.0) {
        return Err(ConfigError::new(
            COMMAND_LINE,
            "--minutes",
            format!("is {}; it must be a finite number > 0", args.minutes),
        )
        .into());
    }
    let min_duration = 2.0 * FAULT_SPACING_S;
    if !(args.run_duration.is_finite() && args.run_duration >= min_duration) {
        return Err(ConfigError::new(
            COMMAND_LINE,
            "--run-duration",
            format!(
                "is {}; it must be ≥ {min_duration} s, to leave room for a fault {FAULT_SPACING_S} s from either end",
                args.run_duration
            ),
        )
        .into());
    }
    // Bad scenarios fail here, once, not in every run.
    resolve_scenario(&args.scenario, Some(args.run_duration))?;
    let kinds = select_kinds(&args.kinds)?;
    args.live.resolve()?;
    let seed = args.seed.unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0)
    });
    let soak_dir = run_directory(args.out.as_deref(), "soak")?;
    let exe = std::env::current_exe().context("cannot find the supervisor executable")?;
    // SIGINT/SIGTERM: finish the run in progress (a second one stops it), write the summary.
    // The soak opens no iceoryx2 node, so the signals are counted by a handler of its own.
    count_termination_signals()?;

    let budget = Duration::from_secs_f64(args.minutes * 60.0);
    let progress = ProgressBar::new(budget.as_secs_f64().ceil() as u64);
    progress.set_style(
        ProgressStyle::with_template("{msg:24} [{bar:40}] {pos}/{len} s ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let start = Instant::now();
    let mut results = Vec::new();
    eprintln!(
        "soak: {} min of {} s runs on `{}`, seed {seed}: {}",
        args.minutes,
        args.run_duration,
        args.scenario,
        soak_dir.display()
    );
    loop {
        let index = results.len() + 1;
        let plan = draw_plan(&mut rng, &kinds, args.run_duration);
        progress.set_message(format!("run {index} ({} faults)", plan.fault.len()));
        let result = soak_run(&exe, args, &soak_dir, index, plan, &progress, start, budget)?;
        progress.suspend(|| print_run_line(&result));
        results.push(result);
        if start.elapsed() >= budget || interrupted() {
            break;
        }
    }
    progress.finish_and_clear();

    let summary = summarise(args, seed, start.elapsed(), interrupted(), results);
    let path = soak_dir.join("soak.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    print_summary(&summary);
    println!("soak folder: {}", soak_dir.display());
    if summary.passed {
        println!("soak passed");
        Ok(0)
    } else {
        for reason in &summary.reasons {
            eprintln!("soak failed: {reason}");
        }
        Ok(1)
    }
}

/// One run as a child `supervisor run`, then the checks of its folder.
#[allow(clippy::too_many_arguments)]
fn soak_run(
    exe: &Path,
    args: &SoakArgs,
    soak_dir: &Path,
    index: usize,
    plan: FaultPlan,
    progress: &ProgressBar,
    soak_start: Instant,
    budget: Duration,
) -> anyhow::Result<RunResult> {
    let dir = soak_dir.join(format!("run-{index:03}"));
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create run folder {}", dir.display()))?;
    let plan_path = dir.join("faults.toml");
    std::fs::write(
        &plan_path,
        toml::to_string(&plan).context("serialising the fault plan")?,
    )
    .with_context(|| format!("cannot write {}", plan_path.display()))?;
    let log_path = dir.join("supervisor.log");
    let log = std::fs::File::create(&log_path)
        .with_context(|| format!("cannot create {}", log_path.display()))?;
    let kills = plan
        .fault
        .iter()
        .filter(|f| matches!(f, Fault::KillController { .. }))
        .count();
    let mut result = RunResult {
        index,
        dir: dir.clone(),
        planned: plan.fault.clone(),
        ..Default::default()
    };

    let run_start = Instant::now();
    let mut child = Command::new(exe)
        .arg("run")
        .args(["--mode", "realtime", "--fixed", "--no-plots"])
        .args(["--scenario", &args.scenario])
        .args(["--duration", &args.run_duration.to_string()])
        .arg("--faults")
        .arg(&plan_path)
        .args([
            "--max-restarts",
            &kills
                .max(crate::run::DEFAULT_MAX_RESTARTS as usize)
                .to_string(),
        ])
        .args(args.live.to_args())
        .arg("--out")
        .arg(&dir)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let timeout = Duration::from_secs_f64(args.run_duration) + RUN_TIMEOUT_MARGIN;
    let mut warned = false;
    let mut forwarded = false;
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break Some(status);
        }
        let elapsed = soak_start.elapsed();
        progress.set_position(elapsed.as_secs().min(budget.as_secs_f64().ceil() as u64));
        if elapsed >= budget {
            progress.set_message(format!("finishing run {index}"));
        }
        if interrupted() && !warned {
            warned = true;
            progress.suspend(|| {
                eprintln!("soak: interrupted; finishing run {index} (interrupt again to stop it)")
            });
        }
        if termination_signals() > 1 && !forwarded {
            forwarded = true;
            let _ = kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM);
        }
        if run_start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            result.problems.push(format!(
                "did not end within {timeout:?}: killed (log: {})",
                log_path.display()
            ));
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    result.wall_s = run_start.elapsed().as_secs_f64();
    result.exit_code = status.and_then(|s| s.code());
    if let Some(s) = status.filter(|s| s.code().is_none()) {
        result.problems.push(format!("supervisor run ended by {s}"));
    }
    check_run(&mut result, &plan.fault);
    Ok(result)
}

/// Reads the run folder into `result`.
fn check_run(result: &mut RunResult, planned: &[Fault]) {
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

fn summarise(
    args: &SoakArgs,
    seed: u64,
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
        seed,
        scenario: args.scenario.clone(),
        minutes: args.minutes,
        run_duration_s: args.run_duration,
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

fn print_run_line(r: &RunResult) {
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

fn print_summary(s: &SoakSummary) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_keep_faults_apart_and_away_from_the_ends() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for duration in [2.0, 2.5, 5.0, 10.0, 60.0] {
            for _ in 0..200 {
                let plan = draw_plan(&mut rng, FAULT_KINDS, duration);
                assert!(!plan.fault.is_empty());
                let times: Vec<f64> = plan.fault.iter().map(Fault::at_s).collect();
                assert!(times[0] >= FAULT_SPACING_S - 1e-9, "{times:?}");
                assert!(
                    *times.last().unwrap() <= duration - FAULT_SPACING_S + 1e-9,
                    "{times:?}"
                );
                assert!(
                    times
                        .windows(2)
                        .all(|w| w[1] - w[0] >= FAULT_SPACING_S - 1e-9),
                    "{times:?}"
                );
                assert!(plan.fault.iter().all(|f| f.name() != "kill-plant"));
            }
        }
    }

    #[test]
    fn plans_are_reproducible_and_round_trip_through_toml() {
        let draw = || draw_plan(&mut ChaCha8Rng::seed_from_u64(42), FAULT_KINDS, 10.0);
        assert_eq!(draw(), draw());
        let path = std::env::temp_dir().join(format!("soak-plan-{}.toml", std::process::id()));
        std::fs::write(&path, toml::to_string(&draw()).unwrap()).unwrap();
        let loaded = FaultPlan::load(&path, 10.0);
        let _ = std::fs::remove_file(&path);
        assert_eq!(loaded.unwrap(), draw());
    }

    #[test]
    fn every_kind_is_drawn() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..100 {
            seen.extend(
                draw_plan(&mut rng, FAULT_KINDS, 10.0)
                    .fault
                    .iter()
                    .map(Fault::name),
            );
        }
        assert_eq!(seen.len(), FAULT_KINDS.len(), "{seen:?}");
    }

    #[test]
    fn kinds_are_selected_by_name() {
        let kinds = select_kinds(&["hang-controller".into(), " drop-torque".into()]).unwrap();
        let names: Vec<&str> = kinds.iter().map(|&d| kind_name(d)).collect();
        assert_eq!(names, ["hang-controller", "drop-torque"]);
        let err = select_kinds(&["kill-plant".into()]).unwrap_err();
        assert_eq!(err.field, "--kinds");
        assert!(err.reason.contains("kill-controller"), "{err}");
        assert_eq!(select_kinds(&[]).unwrap().len(), FAULT_KINDS.len());
    }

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
