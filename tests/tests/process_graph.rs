//! The 1 kHz process graph, end to end: the real supervisor, plant and controller binaries.

use crate::common::*;
use contract::PlantOptions;
use output::run_folder::Row;
use std::time::Duration;

#[test]
fn lockstep_trace_equals_the_offline_simulation_exactly() {
    let _machine = shared_machine();
    let common_args = [
        "--scenario",
        "slalom",
        "--duration",
        "2",
        "--law",
        "sc",
        "--gains",
        "455,497,0.004,0.003",
        "--no-plots",
    ];
    let (_dirs, offline, stack) = offline_and_lockstep("fixed", &[], &["--fixed"], &common_args);
    let a = trace_text(&offline);
    let b = trace_text(&stack);
    assert_eq!(a.lines().count(), 2001, "header + 2000 periods");
    if a != b {
        let first = a.lines().zip(b.lines()).position(|(x, y)| x != y);
        panic!(
            "traces differ (first differing line {first:?}; lines {} vs {})",
            a.lines().count(),
            b.lines().count()
        );
    }
    let (ra, rb) = (report(&offline), report(&stack));
    assert_eq!(
        ra["metrics"], rb["metrics"],
        "the same metrics from the same trace"
    );
    assert_eq!(rb["mode"], "lockstep");
    assert_eq!(rb["samples"]["dropped"], 0);
}

/// Every physics fault kind, one after the other on `slalom`.
const PHYSICS_PLAN: &str = r#"
[[fault]]
at_s = 0.5
kind = "disturbance"
shape = "step"
value = [30.0, 0.0]
duration_s = 0.3

[[fault]]
at_s = 1.0
kind = "sensor-bias"
value = [0.0, 0.05]
duration_s = 0.3

[[fault]]
at_s = 1.5
kind = "drop-torque"
duration_s = 0.02

[[fault]]
at_s = 1.8
kind = "delay-torque"
delay_s = 0.003
duration_s = 0.1

[[fault]]
at_s = 2.1
kind = "sensor-noise"
std = [0.05, 0.05]
seed = 4
duration_s = 0.2

[[fault]]
at_s = 2.4
kind = "torque-saturation"
limit = [5.0, 0.5]
duration_s = 0.2

[[fault]]
at_s = 2.7
kind = "torque-deadband"
width = [50.0, 0.5]
duration_s = 0.1

[[fault]]
at_s = 3.0
kind = "disturbance"
shape = "impulse"
value = [0.0, 20.0]
duration_s = 0.01

[[fault]]
at_s = 3.2
kind = "disturbance"
shape = "ramp"
value = [40.0, 0.0]
duration_s = 0.2

[[fault]]
at_s = 3.5
kind = "disturbance"
shape = "paper"
value = [20.0, 20.0]
"#;

#[test]
fn a_physics_fault_plan_in_lockstep_gives_the_trace_of_tuner_sim_and_every_fault_is_on_events() {
    let _machine = shared_machine();
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("physics.toml");
    std::fs::write(&plan, PHYSICS_PLAN).unwrap();
    let common_args = [
        "--scenario",
        "slalom",
        "--duration",
        "4",
        "--no-plots",
        "--faults",
        plan.to_str().unwrap(),
    ];
    let (_dirs, offline, stack) = offline_and_lockstep("physics", &[], &["--fixed"], &common_args);
    let (a, b) = (trace_text(&offline), trace_text(&stack));
    assert!(a == b, "traces differ");
    let (ra, rb) = (report(&offline), report(&stack));
    assert_eq!(ra["faults"], rb["faults"], "the same fault records");
    let faults = rb["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 10, "{faults:?}");
    // The faults really act: the trace differs from the same run without them.
    let (_tmp, clean) = out_dir("physics-clean");
    let out = run(
        "tuner",
        &[
            "sim",
            "--scenario",
            "slalom",
            "--duration",
            "4",
            "--no-plots",
            "--out",
            clean.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    assert_ne!(trace_text(&clean), a);
    // Most of them push |e| out of the 2 % band and the controller brings it back.
    let recovered = faults
        .iter()
        .filter(|f| f["recovered_after_ms"].as_f64().is_some())
        .count();
    assert!(recovered >= 6, "{faults:?}");
    let drop = faults.iter().find(|f| f["kind"] == "drop-torque").unwrap();
    assert!(
        drop["detected_after_ms"].as_f64().unwrap() <= 4.0,
        "fail-safe within 3 cycles: {drop}"
    );
    assert!(rb["timing"]["failsafe_cycles"].as_u64().unwrap() > 0);

    // /events: injected, detected and recovered, as the report says.
    let events = &mcap_messages(&stack)["/events"];
    let count = |kind: &str| events.iter().filter(|e| e["kind"] == kind).count();
    let detected = faults
        .iter()
        .filter(|f| !f["detected_after_ms"].is_null())
        .count();
    assert_eq!(count("Fault"), 10);
    assert_eq!(count("FaultDetected"), detected);
    assert_eq!(count("FaultRecovered"), recovered);
}

#[test]
fn lockstep_with_the_fuzzy_scheduler_equals_the_offline_fuzzy_run() {
    let _machine = shared_machine();
    let common_args = [
        "--scenario",
        "slalom-disturbed",
        "--duration",
        "1.5",
        "--no-plots",
    ];
    // The fuzzy scheduler is the supervisor's default.
    let (_dirs, offline, stack) = offline_and_lockstep("fuzzy", &["--fuzzy"], &[], &common_args);
    let (a, b) = (trace_text(&offline), trace_text(&stack));
    assert!(
        a == b,
        "fuzzy traces differ at line {:?}",
        a.lines().zip(b.lines()).position(|(x, y)| x != y)
    );
    assert_eq!(report(&stack)["scheduler"], "fuzzy");
    // The gains really change from cycle to cycle.
    let k1 = distinct_k1(&stack);
    assert!(k1 > 100, "{k1} distinct k1 values");
}

#[test]
fn with_the_fuzzy_scheduler_too_a_physics_fault_plan_in_lockstep_equals_tuner_sim() {
    let _machine = shared_machine();
    // Sensor faults change the errors the scheduler sees: the supervisor must use the sensed
    // velocities exactly as the controller does.
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("physics.toml");
    std::fs::write(&plan, PHYSICS_PLAN).unwrap();
    let common_args = [
        "--scenario",
        "slalom",
        "--duration",
        "4",
        "--no-plots",
        "--faults",
        plan.to_str().unwrap(),
    ];
    let (_dirs, offline, stack) =
        offline_and_lockstep("physics-fuzzy", &["--fuzzy"], &[], &common_args);
    assert!(
        trace_text(&offline) == trace_text(&stack),
        "fuzzy traces differ"
    );
    assert_eq!(report(&offline)["faults"], report(&stack)["faults"]);
}

#[test]
fn realtime_run_records_every_state_gap_free_and_a_complete_report() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("realtime");
    let out = run(
        "supervisor",
        &[
            "run",
            "--scenario",
            "slalom-disturbed",
            "--duration",
            "5",
            "--out",
            dir.to_str().unwrap(),
            "--no-plots",
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("run folder:") && stdout.contains("state→torque latency"),
        "{stdout}"
    );

    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "completed", "{r}");
    assert_eq!(r["mode"], "realtime");
    for key in ["tick_lateness_us", "latency_us", "controller_compute_us"] {
        for p in ["p50", "p90", "p99", "p999", "max"] {
            assert!(
                r["timing"][key][p].as_f64().is_some(),
                "timing.{key}.{p} missing: {r}"
            );
        }
    }
    assert!(r["timing"]["deadline_misses"].as_u64().is_some());
    assert!(r["timing"]["failsafe_cycles"].as_u64().is_some());
    assert!(r["metrics"]["v"]["iae"].as_f64().unwrap() > 0.0);

    assert!(has_summary(&dir));
    // Each trace row is a state answered by a torque; every period was published or counted
    // missed, and everything published is in the file, gap-free (the last state is the plant's
    // final sample).
    assert_every_period_accounted_for(&dir, 5000);
    assert!(cycles(&r) > 0);
}

#[test]
fn two_stacks_at_the_same_moment_do_not_see_each_other() {
    let _machine = shared_machine();
    let (_t1, a) = out_dir("stack-a");
    let (_t2, b) = out_dir("stack-b");
    let (_t3, offline) = out_dir("stack-offline");
    let mut first = spawn(
        "supervisor",
        &[
            "run",
            "--fixed",
            "--mode",
            "lockstep",
            "--scenario",
            "slalom",
            "--duration",
            "2",
            "--no-plots",
            "--out",
            a.to_str().unwrap(),
        ],
    );
    let mut second = spawn(
        "supervisor",
        &[
            "run",
            "--mode",
            "lockstep",
            "--scenario",
            "slalom-disturbed",
            "--duration",
            "2",
            "--no-plots",
            "--out",
            b.to_str().unwrap(),
        ],
    );
    assert!(wait_with_timeout(&mut first, Duration::from_secs(60)).success());
    assert!(wait_with_timeout(&mut second, Duration::from_secs(60)).success());
    // A stack that had seen the other's samples could not reproduce its own offline run.
    let out = run(
        "tuner",
        &[
            "sim",
            "--scenario",
            "slalom",
            "--duration",
            "2",
            "--no-plots",
            "--out",
            offline.to_str().unwrap(),
        ],
    );
    assert!(out.status.success());
    assert_eq!(trace_text(&a), trace_text(&offline));
    for dir in [&a, &b] {
        let r = report(dir);
        assert_eq!(r["outcome"]["status"], "completed");
        assert_eq!(r["cycles"], 2000);
        // 2001 states (with the final one) and 2000 torques: nothing more arrived.
        assert_eq!(r["samples"]["published"], 4001, "{}", dir.display());
    }
    assert_ne!(trace_text(&a), trace_text(&b));
}

#[test]
fn sigint_stops_the_stack_and_leaves_a_finished_recording() {
    let _machine = shared_machine();
    let (_tmp, dir, mut sup) = start_stack("sigint", "10");
    std::thread::sleep(Duration::from_millis(1500));
    let info = run_info(&dir);
    // SAFETY: a pid we started.
    unsafe { libc::kill(sup.id() as i32, libc::SIGINT) };
    let status = wait_with_timeout(&mut sup, Duration::from_secs(15));
    assert!(!status.success());
    for who in ["plant_pid", "controller_pid"] {
        let pid = info[who].as_u64().unwrap() as u32;
        assert!(!pid_alive(pid), "{who} {pid} still running");
    }
    assert!(has_summary(&dir), "the summary is written on SIGINT");
    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "aborted", "{r}");
    let t = r["outcome"]["t_s"].as_f64().unwrap();
    // The plant stops with the supervisor (1.5 s in), not 2 s of grace later.
    assert!(t > 0.5 && t < 2.5, "aborted mid-run at {t}");
    assert_eq!(r["samples"]["dropped"], 0, "{r}");
    let states = &mcap_messages(&dir)["/state"];
    assert!(states.len() > 500, "{}", states.len());
    assert_gap_free(&SeqStream::of(states), cycles(&r), "/state");
}

/// Starts a realtime run and hands it a gain set after `after`; returns the run folder.
fn run_with_handover(
    name: &str,
    gains_args: &[&str],
    after: Duration,
) -> (tempfile::TempDir, std::path::PathBuf, std::process::Output) {
    let (tmp, dir, mut sup) = start_stack(name, "4");
    std::thread::sleep(after);
    let handed = run(
        "supervisor",
        &[&["gains", "--run", dir.to_str().unwrap()], gains_args].concat(),
    );
    let status = wait_with_timeout(&mut sup, Duration::from_secs(30));
    assert!(status.success(), "the run completes");
    (tmp, dir, handed)
}

#[test]
fn a_gain_set_handed_over_mid_run_takes_effect_within_two_cycles_bumplessly() {
    let _machine = shared_machine();
    let (_tmp, dir, handed) = run_with_handover(
        "handover",
        &["--gains", "200,250,0.02,0.01"],
        Duration::from_millis(1500),
    );
    assert!(handed.status.success(), "{}", text(&handed));
    assert!(String::from_utf8_lossy(&handed.stdout).contains("applied"));

    let messages = mcap_messages(&dir);
    let gains = &messages["/gains"];
    let sent = gains
        .iter()
        .find(|g| g["k1"] == 200.0)
        .expect("the handover is on /gains");
    let id = sent["id"].as_u64().unwrap();
    let sent_ns = sent["publish_ns"].as_u64().unwrap();
    // Torques answering states published after the handover, until the new set shows.
    let torques = &messages["/torque"];
    let late: Vec<_> = torques
        .iter()
        .filter(|t| t["state_publish_ns"].as_u64().unwrap() > sent_ns)
        .take_while(|t| t["gain_set_id"].as_u64().unwrap() != id)
        .collect();
    assert!(
        late.len() <= 2,
        "{} cycles with the old gains after the handover",
        late.len()
    );

    // Bumpless: σ continuous across the switch (docs/DESIGN.md §6). With the old gains σ would have
    // gone on as σ⁺ = σ + k_old∘(e⁺ − e) + Δt·e (σ = k∘e + ∫e, eq. 23); the switch must land
    // exactly there, whatever time passed between the two answered states (a late wake in
    // realtime mode). Without the re-initialised integral it would be off by Δk∘e⁺.
    let trace = trace(&dir);
    let rows: Vec<Row> = trace.rows().collect();
    let switch = rows
        .iter()
        .position(|r| r["k1"] == 200.0)
        .expect("new gains in the trace");
    let (before, after) = (&rows[switch - 1], &rows[switch]);
    let dt = after["t"] - before["t"];
    for (i, (col, e_col, k_col)) in [("sigma1", "e_v", "k1"), ("sigma2", "e_psi_dot", "k2")]
        .into_iter()
        .enumerate()
    {
        let continued =
            before[col] + before[k_col] * (after[e_col] - before[e_col]) + dt * before[e_col];
        let miss = (after[col] - continued).abs();
        let unbumped = ((after[k_col] - before[k_col]) * after[e_col]).abs();
        assert!(
            miss <= 1e-9 * (1.0 + before[col].abs()),
            "σ{} jumped by {miss} at the switch (without bumpless: {unbumped})",
            i + 1
        );
    }
    let bound = bumpless_torque_bound(&scenario(&dir).plant, &rows, switch);
    for (i, col) in ["tau1", "tau2"].into_iter().enumerate() {
        let jump = (after[col] - before[col]).abs();
        assert!(
            jump <= bound[i],
            "τ{} jumped by {jump}, bound {}",
            i + 1,
            bound[i]
        );
    }
}

/// The bumpless bound of README "Gain handover": with σ continuous, the law
/// τ = B⁻¹[e/k + σ/(kT) + V̇_d + AV] (eq. 27) changes at the switch by exactly
/// B⁻¹[e∘Δ(1/k) + σ∘Δ(1/(k∘T))] (B at the robot's state) plus the period's ordinary change,
/// bounded by twice the largest one-period change of the 20 periods before. M and N are those
/// of the run's own plant (its scenario.toml).
fn bumpless_torque_bound(plant: &PlantOptions, rows: &[Row], switch: usize) -> [f64; 2] {
    let (before, after) = (&rows[switch - 1], &rows[switch]);
    let psi = after["psi"];
    let (m, iw, it) = (plant.mass, plant.inertia_wheel, plant.inertia_body);
    let (d, a) = (plant.wheelbase, plant.wheel_radius);
    let tan = psi.tan();
    let m11 = m + it * tan * tan / (d * d) + 8.0 * iw / (a * a);
    let m12 = 2.0 * iw * tan / d;
    let n1 = 1.0 + 1.0 / a + psi.sin().powi(2);
    // B⁻¹ = N⁻¹M.
    let binv = [[m11 / n1, m12 / n1], [m12, 2.0 * iw]];
    let pair = |row: &Row, names: [&str; 2]| names.map(|n| row[n]);
    let (k_old, t_old) = (pair(before, ["k1", "k2"]), pair(before, ["t1", "t2"]));
    let (k_new, t_new) = (pair(after, ["k1", "k2"]), pair(after, ["t1", "t2"]));
    let (e, sigma) = (
        pair(after, ["e_v", "e_psi_dot"]),
        pair(after, ["sigma1", "sigma2"]),
    );
    let delta_accel = |i: usize| {
        e[i].abs() * (1.0 / k_new[i] - 1.0 / k_old[i]).abs()
            + sigma[i].abs() * (1.0 / (k_new[i] * t_new[i]) - 1.0 / (k_old[i] * t_old[i])).abs()
    };
    let ordinary = |col: &str| {
        rows[switch - 21..switch]
            .windows(2)
            .map(|w| (w[1][col] - w[0][col]).abs())
            .fold(0.0, f64::max)
    };
    let (a0, a1) = (delta_accel(0), delta_accel(1));
    [
        binv[0][0].abs() * a0 + binv[0][1].abs() * a1 + 2.0 * ordinary("tau1") + 1e-9,
        binv[1][0].abs() * a0 + binv[1][1].abs() * a1 + 2.0 * ordinary("tau2") + 1e-9,
    ]
}

#[test]
fn an_invalid_gain_set_at_run_time_is_refused_and_the_run_completes() {
    let _machine = shared_machine();
    let (_tmp, dir, handed) = run_with_handover(
        "refused",
        &["--unchecked", "--gains", "100,nan,0.01,0.01"],
        Duration::from_millis(1000),
    );
    assert_eq!(handed.status.code(), Some(2), "{}", text(&handed));
    assert!(
        String::from_utf8_lossy(&handed.stdout).contains("refused"),
        "{}",
        text(&handed)
    );
    assert_eq!(
        String::from_utf8_lossy(&handed.stdout),
        "gain set 1 refused: k2: is NaN; it must be a finite number > 0\n",
        "{}",
        text(&handed)
    );
    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "completed");
    let events = &mcap_messages(&dir)["/events"];
    assert!(
        events
            .iter()
            .any(|e| e["kind"] == "GainSetRefused" && e["text"].as_str().unwrap().contains("k2")),
        "{events:?}"
    );
    // The old gains stayed in force for the whole run.
    let k1 = trace(&dir).column("k1");
    assert!(
        !k1.is_empty() && k1.len() as u64 == cycles(&r),
        "{} rows",
        k1.len()
    );
    assert!(k1.iter().all(|&k| k == 455.0), "{k1:?}");
}

/// The reason is longer than the event's 96-byte text: the numbers carry it, whole.
#[test]
fn a_refusal_reaches_supervisor_gains_whole() {
    let _machine = shared_machine();
    let (_tmp, dir, handed) = run_with_handover(
        "refused-whole",
        &["--unchecked", "--gains", "455,497,0.0002,0.003"],
        Duration::from_millis(1000),
    );
    assert_eq!(handed.status.code(), Some(2), "{}", text(&handed));
    assert_eq!(
        String::from_utf8_lossy(&handed.stdout),
        "gain set 1 refused: t1: is 0.0002, below h/2 = 0.0005 s: law `sc` sampled at h = 0.001 s \
         is unstable there (it acts like explicit Euler with step h/T1); use --law sc-discrete, \
         which is stable for every value > 0\n",
        "{}",
        text(&handed)
    );
    assert_eq!(report(&dir)["outcome"]["status"], "completed");
}

/// A run's `timing.loop_allocations`: both loops called the system allocator not once after
/// start-up, and their pool served what iceoryx2 0.10 allocates per sample (one `Rc` per loaned
/// sample, sample_mut_uninit.rs, and a little more on some receives).
fn assert_loops_never_called_the_system_allocator(dir: &std::path::Path, at_least_sent: u64) {
    let a = &report(dir)["timing"]["loop_allocations"];
    for who in ["plant", "controller"] {
        let system = a[who]
            .as_u64()
            .unwrap_or_else(|| panic!("{who} reported no count: {a}"));
        let pool_hits = a[format!("{who}_pool_hits")]
            .as_u64()
            .unwrap_or_else(|| panic!("{who} reported no pool hits: {a}"));
        let sent = a[format!("{who}_samples_sent")].as_u64().unwrap();
        assert!(sent >= at_least_sent, "{who} sent {sent}");
        assert_eq!(system, 0, "{who}: system-allocator calls in the loop: {a}");
        assert!(
            pool_hits >= sent,
            "{who}: iceoryx2 allocates at least one Rc per loaned sample, from the pool: {a}"
        );
    }
}

/// The counting-allocator test: a 2 s lockstep run, 0 system-allocator calls in either loop.
#[test]
fn loops_allocate_only_what_iceoryx2_allocates_per_sample() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("alloc");
    let out = run(
        "supervisor",
        &supervisor_run_args(&["--mode", "lockstep"], "slalom-disturbed", "2", &dir),
    );
    assert!(out.status.success(), "{}", text(&out));
    // Counted from the end of each loop's first cycle (its warm-up).
    assert_loops_never_called_the_system_allocator(&dir, 1990);
    // The event the counts came from is in the recording, one per loop.
    let events = &mcap_messages(&dir)["/events"];
    let loop_memory = events.iter().filter(|e| e["kind"] == "LoopMemory").count();
    assert_eq!(loop_memory, 2, "{events:?}");
}

/// The same in realtime with the online fuzzy scheduler: the supervisor hands over a gain set
/// every cycle, so the controller's gains inlet works on every cycle too.
#[test]
fn a_realtime_run_with_the_fuzzy_scheduler_never_calls_the_system_allocator_in_its_loops() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("alloc-fuzzy");
    let out = run(
        "supervisor",
        &supervisor_run_args(
            &["--fuzzy", "--mode", "realtime"],
            "slalom-disturbed",
            "5",
            &dir,
        ),
    );
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(report(&dir)["scheduler"], "fuzzy");
    // A stalled VM makes the plant skip periods: it still sends most of its 5000 states.
    assert_loops_never_called_the_system_allocator(&dir, 2500);
}

/// With `--rt` (mlockall) both loops take no page fault: what they touch (stack, pool arena,
/// shared memory) is resident before they start.
#[test]
#[ignore = "needs root"]
fn with_rt_the_loops_take_no_page_fault() {
    assert!(
        is_root(),
        "--rt needs root for SCHED_FIFO and mlockall: run this test as root (CI does)"
    );
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("rt-faults");
    let out = run("supervisor", &fixed_slalom_run("3", &dir, &["--rt"]));
    assert!(out.status.success(), "{}", text(&out));
    let r = report(&dir);
    assert_eq!(r["timing"]["realtime"]["mlockall"], true, "{r}");
    let faults = &r["timing"]["loop_page_faults"];
    for who in ["plant", "controller"] {
        assert_eq!(
            (faults[who]["minor"].as_u64(), faults[who]["major"].as_u64()),
            (Some(0), Some(0)),
            "{who}: {faults}"
        );
    }
    assert_loops_never_called_the_system_allocator(&dir, 1500);
}

#[test]
fn bad_input_is_refused_before_anything_starts() {
    let _machine = shared_machine();
    let (_tmp, dir) = out_dir("bad");
    let out = run(
        "supervisor",
        &[
            "run",
            "--gains",
            "1,2,0.0001,0.1",
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("t1") && err.contains("sc-discrete"), "{err}");
    assert!(!dir.join("run.mcap").exists(), "nothing started");
}

#[test]
fn a_controller_stopped_for_50_ms_puts_the_plant_in_fail_safe_and_control_resumes_without_a_restart(
) {
    let _machine = shared_machine();
    let (_tmp, dir, mut sup) = start_stack("failsafe", "3");
    std::thread::sleep(Duration::from_millis(1200));
    let controller = pid_of(&dir, "controller_pid");
    // SAFETY: a pid of our own stack.
    unsafe { libc::kill(controller as i32, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(50));
    // SAFETY: as above.
    unsafe { libc::kill(controller as i32, libc::SIGCONT) };
    assert!(wait_with_timeout(&mut sup, Duration::from_secs(30)).success());

    let r = report(&dir);
    assert_eq!(r["outcome"]["status"], "completed");
    assert!(r["timing"]["failsafe_cycles"].as_u64().unwrap() > 10, "{r}");
    // Recovered without a restart: the same controller to the end, no exit seen.
    assert_eq!(pid_of(&dir, "controller_pid"), controller);
    assert!(
        r["faults"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f["kind"] != "controller-exit"),
        "{r}"
    );
    let messages = mcap_messages(&dir);
    let kinds: Vec<&str> = messages["/events"]
        .iter()
        .map(|e| e["kind"].as_str().unwrap())
        .collect();
    let entered = kinds
        .iter()
        .position(|k| *k == "FailSafeEntered")
        .expect("fail-safe entered");
    assert!(kinds[entered..].contains(&"FailSafeExited"), "{kinds:?}");
    // Within 3 on-time cycles of the last answered state, the plant brakes on its own.
    let torques = &messages["/torque"];
    let states = &messages["/state"];
    let first_failsafe = states.iter().position(|s| s["failsafe"] == 1).unwrap();
    let failsafe_seq = states[first_failsafe]["seq"].as_u64().unwrap();
    let last_answered = torques
        .iter()
        .map(|t| t["state_seq"].as_u64().unwrap())
        .filter(|&s| s < failsafe_seq)
        .max()
        .unwrap();
    // Only on-time cycles count towards the fail-safe: a wake more than a period late (the VM
    // stalls now and then) is the plant's own delay, not the controller's silence.
    let late_wakes = states
        .iter()
        .filter(|s| {
            let seq = s["seq"].as_u64().unwrap();
            seq > last_answered
                && seq <= failsafe_seq
                && s["wake_lateness_us"].as_f64().unwrap() > 1000.0
        })
        .count() as u64;
    assert!(
        failsafe_seq - last_answered <= 4 + late_wakes,
        "fail-safe {} states after the last torque ({late_wakes} late wakes)",
        failsafe_seq - last_answered
    );
    // Control resumed: the run ends tracking again.
    let last = states
        .iter()
        .rev()
        .find(|s| s["failsafe"] == 0 && s["flags"] == 0)
        .unwrap();
    assert!((last["v"].as_f64().unwrap() - 1.0).abs() < 0.02, "{last}");
}
