//! Shared memory and iceoryx2 files of a run: user-only while it runs, nothing left after it
//! ends cleanly, and nothing left of a SIGKILLed run once the next run has swept it (with the
//! stale-age threshold lowered by `CLMR_STALE_AGE_S`); nor of a `supervisor gains` that found
//! no run to hand its set to.

use crate::common::*;
use ipc::{run_files, RunId, STALE_AGE_ENV};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn run_id_of(dir: &Path) -> RunId {
    RunId::new(&run_id(dir)).expect("a run id")
}

/// A short lockstep run into `dir`, with `env` set.
fn short_run(dir: &Path, env: &[(&str, &str)]) -> std::process::Output {
    command("supervisor")
        .args(fixed_slalom_run("0.5", dir, &["--mode", "lockstep"]))
        .envs(env.iter().copied())
        .output()
        .expect("supervisor runs")
}

fn modes(files: &[PathBuf]) -> Vec<(PathBuf, u32)> {
    files
        .iter()
        .filter_map(|f| {
            let mode = std::fs::metadata(f).ok()?.permissions().mode() & 0o777;
            Some((f.clone(), mode))
        })
        .collect()
}

#[test]
fn a_run_s_files_are_user_only_while_it_runs_and_gone_after_it_ends() {
    let _machine = shared_machine();
    let (_tmp, dir, mut sup) = start_stack("shm-clean", "2");
    let run = run_id_of(&dir);
    // Up and running: every port, segment and the management segment exist.
    std::thread::sleep(Duration::from_millis(500));
    let during = run_files(&run);
    assert!(
        during
            .iter()
            .any(|f| f.to_string_lossy().ends_with(".global_mgmt")),
        "the management segment exists while the run runs: {during:?}"
    );
    assert!(during.len() > 10, "{during:?}");
    let open = modes(&during)
        .into_iter()
        .filter(|(_, mode)| mode & 0o077 != 0)
        .collect::<Vec<_>>();
    assert!(open.is_empty(), "files others may read or write: {open:?}");

    assert!(wait_with_timeout(&mut sup, Duration::from_secs(30)).success());
    assert_eq!(report(&dir)["outcome"]["status"], "completed");
    assert_eq!(run_files(&run), Vec::<PathBuf>::new(), "left behind");
}

#[test]
fn a_killed_run_is_gone_after_the_next_run_and_the_stale_age() {
    // Its next run sweeps every run without nodes at stale age 0, a run of another test that is
    // just starting (its management segment made, its first node not yet listed) included.
    let _machine = whole_machine();
    let (_tmp, dir, mut sup) = start_stack("shm-killed", "10");
    let run = run_id_of(&dir);
    std::thread::sleep(Duration::from_millis(1000));
    let pids = ["controller_pid", "plant_pid", "supervisor_pid"].map(|who| pid_of(&dir, who));
    for pid in pids {
        // SAFETY: pids of our own stack.
        unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    }
    let _ = sup.wait();
    for pid in pids {
        wait_gone(pid, Duration::from_secs(10));
    }
    let killed = run_files(&run);
    assert!(
        !killed.is_empty(),
        "a SIGKILL leaves the run's files behind"
    );

    let (_tmp2, next) = out_dir("shm-next");
    let out = short_run(&next, &[(STALE_AGE_ENV, "0")]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(
        run_files(&run),
        Vec::<PathBuf>::new(),
        "left of the killed run (it had {} files)",
        killed.len()
    );
    // The next run left nothing of its own either.
    assert_eq!(run_files(&run_id_of(&next)), Vec::<PathBuf>::new());
}

/// `supervisor gains --run RUN --gains … EXTRA`, which must exit 2 (bad input): its stderr.
fn refused_handover(run: &str, extra: &[&str]) -> String {
    let out = command("supervisor")
        .args(["gains", "--run", run, "--gains", "455,497,0.004,0.003"])
        .args(extra)
        .output()
        .expect("supervisor runs");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `supervisor gains` to a run id no process has: refused as bad input, and what its own visit
/// made of the run (the node, the services and the management segment) is gone with it.
#[test]
fn a_handover_to_a_run_without_processes_leaves_nothing_behind() {
    let _machine = shared_machine();
    let id = format!("no-such-run-{}", std::process::id());
    let run = RunId::new(&id).unwrap();
    assert_eq!(run_files(&run), Vec::<PathBuf>::new(), "before");
    assert_eq!(
        refused_handover(&id, &["--timeout-ms", "100"]),
        format!(
            "supervisor: error: command line: field `--run`: no process of run {id} is running \
             (it has ended, or never started); nothing answered within 100 ms\n"
        )
    );
    assert_eq!(run_files(&run), Vec::<PathBuf>::new(), "left behind");
}

/// `supervisor gains --run DIR` on a finished run says so from its report.json, without a visit
/// to the run's shared memory.
#[test]
fn a_handover_to_a_finished_run_folder_is_refused_by_its_report() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("shm-finished");
    let out = short_run(&dir, &[]);
    assert!(out.status.success(), "{}", text(&out));
    let run = run_id_of(&dir);
    let t_s = &report(&dir)["outcome"]["t_s"];
    assert_eq!(
        refused_handover(dir.to_str().unwrap(), &[]),
        format!(
            "supervisor: error: command line: field `--run`: {} is a run that has finished: its \
             report.json says it ended `completed` at {t_s} s; a gain set goes to a run that is \
             still going\n",
            dir.display()
        )
    );
    assert_eq!(run_files(&run), Vec::<PathBuf>::new(), "left behind");
}
