//! The stack under load: one CPU hog per core, started and ended by the test itself.
//!
//! Each test holds the whole machine ([`whole_machine`]) while its hogs run, so they never
//! share it with another test's stack. Each hog is a bash busy loop that ends itself after
//! [`HOG_LIFETIME_S`] even if this process dies; [`CpuHogs`] ends each by its pid (kill, then
//! wait) when dropped, a failed test included.
//!
//! What is asserted is what the stack guarantees however the load and the host's stalls
//! (80-175 ms on a busy VM) fall: every period accounted for, every sample recorded, no NaN, and
//! medians with generous bounds; never a maximum or a tail percentile.

use crate::common::*;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// The longest a hog lives, whatever becomes of the test (bash's `$SECONDS`: no fork per turn).
const HOG_LIFETIME_S: u32 = 90;

/// One busy process per core, ended by pid on drop.
struct CpuHogs(Vec<Child>);

impl CpuHogs {
    fn one_per_core() -> Self {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let hogs = (0..cores)
            .map(|_| {
                Command::new("bash")
                    .args([
                        "-c",
                        &format!("while [ $SECONDS -lt {HOG_LIFETIME_S} ]; do :; done"),
                    ])
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .expect("bash starts")
            })
            .collect();
        // Let the scheduler see them busy before the run starts.
        std::thread::sleep(Duration::from_millis(300));
        Self(hogs)
    }

    fn pids(&self) -> Vec<u32> {
        self.0.iter().map(Child::id).collect()
    }
}

impl Drop for CpuHogs {
    fn drop(&mut self) {
        for hog in &mut self.0 {
            let _ = hog.kill();
            let _ = hog.wait();
        }
    }
}

/// A realtime `supervisor run --fixed --scenario slalom` of `seconds` into a fresh folder.
fn realtime_run(name: &str, seconds: &str, rt: bool) -> (tempfile::TempDir, std::path::PathBuf) {
    let (tmp, dir) = out_dir(name);
    let rt_flag: &[&str] = if rt { &["--rt"] } else { &[] };
    let out = run("supervisor", &fixed_slalom_run(seconds, &dir, rt_flag));
    assert!(out.status.success(), "{}", text(&out));
    (tmp, dir)
}

/// [`realtime_run`] with one CPU hog per core throughout; the run completed, and its report.
fn loaded_run(
    name: &str,
    seconds: &str,
    rt: bool,
) -> (tempfile::TempDir, std::path::PathBuf, serde_json::Value) {
    let hogs = CpuHogs::one_per_core();
    let (tmp, dir) = realtime_run(name, seconds, rt);
    let still_busy = hogs.pids().into_iter().all(pid_alive);
    drop(hogs);
    assert!(still_busy, "a hog ended before the run did");
    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "completed", "{r}");
    (tmp, dir, r)
}

#[test]
#[ignore = "needs root"]
fn with_rt_a_loaded_run_wakes_at_the_median_as_an_idle_one_and_accounts_for_every_period() {
    assert!(
        is_root(),
        "--rt needs root for SCHED_FIFO and mlockall: run this test as root (CI does)"
    );
    let _machine = whole_machine();
    let (_idle_tmp, idle) = realtime_run("load-rt-idle", "5", true);
    let idle_report = assert_every_period_accounted_for(&idle, 5000);
    let (_tmp, loaded, r) = loaded_run("load-rt", "5", true);
    for granted in ["sched_fifo", "mlockall"] {
        assert_eq!(r["timing"]["realtime"][granted], true, "{granted}: {r}");
    }
    assert_every_period_accounted_for(&loaded, 5000);
    // At SCHED_FIFO the loops take their CPU from the hogs at once: the median period is on
    // time (fewer than half are missed) and the median wake is the idle one's. Without --rt the
    // hogs make most periods late (5500 of 8000 missed, in the test below); a host stall takes
    // a few hundred periods, and moves a tail, not the median.
    let misses = u64_at(&r, "/timing/deadline_misses");
    let (idle_p50, load_p50) = (
        median_us(&idle_report, "tick_lateness_us"),
        median_us(&r, "tick_lateness_us"),
    );
    eprintln!(
        "--rt wake lateness p50: idle {idle_p50:.1} µs, under load {load_p50:.1} µs; deadline \
         misses idle {}, under load {misses}",
        idle_report["timing"]["deadline_misses"]
    );
    assert!(
        misses * 2 < 5000,
        "{misses} of 5000 periods missed under load"
    );
    assert!(
        load_p50 <= 3.0 * idle_p50 + 100.0,
        "wake lateness p50 under load {load_p50} µs, idle {idle_p50} µs"
    );
}

#[test]
fn without_rt_a_loaded_run_completes_counts_its_misses_and_records_everything() {
    let _machine = whole_machine();
    let (_tmp, dir, r) = loaded_run("load-nort", "8", false);
    // Every period published or counted missed, and recorded: whatever the hogs took.
    assert_every_period_accounted_for(&dir, 8000);
    let messages = mcap_messages(&dir);
    let states = &messages["/state"];

    // Deadline misses: each state carries the plant's count so far, which only grows.
    let missed: Vec<u64> = states.iter().map(|s| u64_at(s, "/missed_cycles")).collect();
    assert!(
        missed.windows(2).all(|w| w[0] <= w[1]),
        "missed_cycles went back"
    );
    let misses = u64_at(&r, "/timing/deadline_misses");

    // Fail-safe: the report's cycles are the states sent while braking, and /events tells of
    // every entry (and exit) the states show.
    let failsafe_cycles = u64_at(&r, "/timing/failsafe_cycles");
    let braking = |s: &serde_json::Value| match u64_at(s, "/failsafe") {
        0 => false,
        1 => true,
        other => panic!("failsafe = {other} in {s}"),
    };
    // The supervisor counts the states of the run, not the final one (flag 1).
    let final_state = |s: &serde_json::Value| u64_at(s, "/flags") & 1 != 0;
    let braking_states = states
        .iter()
        .filter(|s| braking(s) && !final_state(s))
        .count() as u64;
    assert_eq!(failsafe_cycles, braking_states, "report vs /state");
    let events = &messages["/events"];
    let count = |kind: &str| events.iter().filter(|e| e["kind"] == kind).count() as u64;
    let (entered, exited) = (count("FailSafeEntered"), count("FailSafeExited"));
    let entries_in_states = states
        .windows(2)
        .filter(|w| !braking(&w[0]) && braking(&w[1]))
        .count() as u64;
    assert_eq!(
        entered, entries_in_states,
        "/events vs /state: {entered} entries"
    );
    assert!(
        exited == entered || exited + 1 == entered,
        "{entered} in, {exited} out"
    );
    assert_eq!(entered > 0, failsafe_cycles > 0);
    eprintln!(
        "without --rt under load: {misses} deadline misses, wake p50 {:.1} µs, \
         {failsafe_cycles} fail-safe cycles ({entered} entries)",
        median_us(&r, "tick_lateness_us")
    );
}
