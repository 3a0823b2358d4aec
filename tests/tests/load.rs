//! The stack under load: one CPU hog per core, started and ended by the test itself.
//!
//! Each test holds the whole machine ([`whole_machine`]) while its hogs run, so they never
//! share it with another test's stack. Each hog is a bash busy loop that ends itself after
//! [`HOG_LIFETIME_S`] even if this process dies; [`CpuHogs`] ends each by its pid (kill, then
//! wait) when dropped, a failed test included.

use crate::common::*;
use std::path::Path;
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

fn lateness_p99_us(dir: &Path) -> f64 {
    report(dir)["timing"]["tick_lateness_us"]["p99"]
        .as_f64()
        .expect("tick_lateness_us.p99")
}

#[test]
#[ignore = "needs root"]
fn with_rt_a_loaded_run_wakes_within_three_times_the_idle_p99() {
    assert!(
        is_root(),
        "--rt needs root for SCHED_FIFO and mlockall: run this test as root (CI does)"
    );
    let _machine = whole_machine();
    // A host stall in one run and not the other moves a p99 of 5000 wakes by more than 3x
    // (CI has seen hundreds of misses with --rt in an idle run), so a stalled sitting is run
    // again, up to three times; without --rt the loaded p99 is ~85x the idle one, every time.
    let mut sittings = Vec::new();
    for _ in 0..3 {
        let (idle_tmp, idle) = realtime_run("load-rt-idle", "5", true);
        let idle_p99 = lateness_p99_us(&idle);
        let idle_misses = report(&idle)["timing"]["deadline_misses"].clone();

        let (tmp, loaded, r) = loaded_run("load-rt", "5", true);
        assert_eq!(r["timing"]["realtime"]["sched_fifo"], true, "{r}");
        let load_p99 = lateness_p99_us(&loaded);
        eprintln!(
            "--rt wake lateness p99: idle {idle_p99:.1} µs, under load {load_p99:.1} µs; deadline \
             misses idle {idle_misses}, under load {}",
            r["timing"]["deadline_misses"]
        );
        let within = load_p99 <= 3.0 * idle_p99;
        sittings.push((idle_p99, load_p99));
        drop((idle_tmp, tmp));
        if within {
            break;
        }
    }
    let (idle_p99, load_p99) = *sittings.last().unwrap();
    assert!(
        load_p99 <= 3.0 * idle_p99,
        "wake lateness p99 under load > 3 × idle in every sitting (idle, load µs): {sittings:?}"
    );
}

#[test]
fn without_rt_a_loaded_run_completes_counts_its_misses_and_records_everything() {
    let _machine = whole_machine();
    let (_tmp, dir, r) = loaded_run("load-nort", "8", false);
    let messages = mcap_messages(&dir);
    let states = &messages["/state"];
    let torques = &messages["/torque"];

    // Deadline misses: report.json has the plant's own count, which the last state carries
    // (each state carries the count so far: one without it fails, rather than count as 0).
    let misses = u64_at(&r, "/timing/deadline_misses");
    let last_missed = states
        .iter()
        .map(|s| u64_at(s, "/missed_cycles"))
        .max()
        .expect("/state recorded");
    assert_eq!(misses, last_missed, "report vs /state");

    // Fail-safe: the report's cycles are the states sent while braking, and /events tells of
    // every entry (and exit) the states show. A state without its `failsafe` or `flags` fails
    // the test rather than count as not braking.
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
        "without --rt under load: {misses} deadline misses, wake p99 {:.1} µs, {failsafe_cycles} \
         fail-safe cycles ({entered} entries)",
        lateness_p99_us(&dir)
    );

    // Nothing lost on the way to the recording.
    assert_gap_free(&SeqStream::of(states), cycles(&r) / 2, "/state");
    assert_gap_free(&SeqStream::of(torques), cycles(&r) / 2, "/torque");
    assert_eq!(r["samples"]["dropped"], 0, "{r}");
}
