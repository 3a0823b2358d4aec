//! `supervisor soak`: fault cycles on the real stack, run after run, for a given wall time.
//!
//! Each run is `supervisor run` (realtime, `--fixed`, `--no-plots`) started as a child process,
//! so a crash of one run cannot take the soak down, with a fault plan drawn at random (seeded)
//! from [`FAULT_KINDS`]. After each run the soak reads the run folder: report.json (outcome,
//! faults, dropped samples), run.mcap (/state gap-free by `seq`, non-finite values) and trace.csv
//! (non-finite values). The summary goes to stdout and to `<soak>/soak.json`; the exit code is 0
//! only if every run completed, nothing was lost, no NaN was seen and every injected fault was
//! detected and recovered from.
//!
//! One module per step: [`fault_draw`] (the plans), [`child_run`] (one run, started and
//! watched), [`run_check`] (its folder read back), [`summary`] (soak.json and the table); what
//! the soak is asked is a [`SoakPlan`].

pub mod child_run;
pub mod fault_draw;
pub mod plan;
pub mod run_check;
pub mod summary;

pub use fault_draw::{
    draw_plan, fault_kind, kind_name, DrawFault, FAULT_KINDS, FAULT_SPACING_S, MIN_RUN_DURATION_S,
};
pub use plan::SoakPlan;
pub use run_check::RunResult;
pub use summary::{KindSummary, SoakSummary};

use anyhow::Context;
use child_run::interrupted;
use indicatif::{ProgressBar, ProgressStyle};
use ipc::os::signals::count_termination_signals;
use output::run_directory;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};
use summary::{print_run_line, print_summary, summarise};

/// Runs the soak; its exit code is 0 only if it passed.
pub fn run(soak: &SoakPlan) -> anyhow::Result<i32> {
    let soak_dir = run_directory(soak.out.as_deref(), "soak")?;
    let exe = std::env::current_exe().context("cannot find the supervisor executable")?;
    // SIGINT/SIGTERM: finish the run in progress (a second one stops it), write the summary.
    // The soak opens no iceoryx2 node, so the signals are counted by a handler of its own.
    count_termination_signals()?;

    let budget = Duration::from_secs_f64(soak.minutes * 60.0);
    let progress = ProgressBar::new(budget.as_secs_f64().ceil() as u64);
    progress.set_style(
        ProgressStyle::with_template("{msg:24} [{bar:40}] {pos}/{len} s ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(soak.seed);
    let start = Instant::now();
    let mut results = Vec::new();
    eprintln!(
        "soak: {} min of {} s runs on `{}`, seed {}: {}",
        soak.minutes,
        soak.run_duration_s,
        soak.scenario,
        soak.seed,
        soak_dir.display()
    );
    loop {
        let index = results.len() + 1;
        let plan = draw_plan(&mut rng, &soak.kinds, soak.run_duration_s);
        progress.set_message(format!("run {index} ({} faults)", plan.fault.len()));
        let result =
            child_run::run_one(&exe, soak, &soak_dir, index, plan, &progress, start, budget)?;
        progress.suspend(|| print_run_line(&result));
        results.push(result);
        if start.elapsed() >= budget || interrupted() {
            break;
        }
    }
    progress.finish_and_clear();

    let summary = summarise(soak, start.elapsed(), interrupted(), results);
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
