//! One run of a soak: a child `supervisor run` (realtime, `--fixed`, `--no-plots`, the run's
//! fault plan), so a crash of one run cannot take the soak down; watched until it ends, killed
//! if it outlives its duration by far, stopped on a second SIGINT/SIGTERM; then checked.

use super::plan::SoakPlan;
use super::run_check::{check_run, RunResult};
use crate::live::LiveOptions;
use crate::run::DEFAULT_MAX_RESTARTS;
use anyhow::Context;
use contract::faults::{Fault, FaultPlan};
use indicatif::ProgressBar;
use ipc::os::signals::termination_signals;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A run that has not ended this long after its simulated duration is killed.
const RUN_TIMEOUT_MARGIN: Duration = Duration::from_secs(60);

/// SIGINT/SIGTERM received: the first lets the run in progress finish, the second stops it.
pub fn interrupted() -> bool {
    termination_signals() > 0
}

/// The live flags of a child `supervisor run`: every run served at the same address.
fn live_flags(live: &LiveOptions) -> Vec<String> {
    let mut flags = vec![format!("--live={}", live.addr)];
    if let Some(hz) = live.rate_hz {
        flags.push(format!("--live-rate={hz}"));
    }
    flags
}

/// Run `index` of `soak`, with the fault plan `plan`, as a child `supervisor run` (the program
/// `exe`); then the checks of its folder.
#[allow(clippy::too_many_arguments)]
pub fn run_one(
    exe: &Path,
    soak: &SoakPlan,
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
        .args(["--scenario", &soak.scenario])
        .args(["--duration", &soak.run_duration_s.to_string()])
        .arg("--faults")
        .arg(&plan_path)
        .args([
            "--max-restarts",
            &kills.max(DEFAULT_MAX_RESTARTS as usize).to_string(),
        ])
        .args(soak.live.as_ref().map(live_flags).unwrap_or_default())
        .arg("--out")
        .arg(&dir)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let timeout = Duration::from_secs_f64(soak.run_duration_s) + RUN_TIMEOUT_MARGIN;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_live_options_pass_to_a_child_run() {
        let live = |rate_hz| LiveOptions {
            addr: "0.0.0.0:8765".parse().unwrap(),
            rate_hz,
        };
        assert_eq!(live_flags(&live(None)), ["--live=0.0.0.0:8765"]);
        assert_eq!(
            live_flags(&live(Some(25.0))),
            ["--live=0.0.0.0:8765", "--live-rate=25"]
        );
    }
}
