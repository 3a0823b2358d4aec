//! Step 4: the run folder's report.json, trace.csv and plots, and the summary printed after.

use super::collector::Collector;
use super::loop_timing::LoopTiming;
use super::shutdown::Counts;
use super::stack::Stack;
use super::watch::{WatchEnd, PLANT_SILENCE_LIMIT};
use anyhow::Context;
use contract::report::{PageFaults, Timing};
use contract::{Outcome, Report, Status};
use output::plots::{write_latency_histogram, LatencySeries};
use output::{micros, print_faults, print_summary, write_run, OutputOptions};
use plant_process::Mode;
use std::path::Path;

/// The run folder's files and the summary of a run in `mode`; `outputs` says which of the
/// optional files.
pub fn write_report(
    mode: Mode,
    outputs: OutputOptions,
    stack: &Stack,
    collector: Collector,
    end: &WatchEnd,
    counts: Counts,
) -> anyhow::Result<Report> {
    let resolved = &collector.resolved;
    let scenario = &resolved.scenario;
    let (rows, metrics) = collector.recording.trace_and_metrics(scenario);
    let report = Report {
        scenario: scenario.name.clone(),
        law: resolved.law.name().to_string(),
        scheduler: collector.scheduling.schedule().name().to_string(),
        mode: mode.name().to_string(),
        dt_s: scenario.dt_s,
        duration_s: scenario.duration_s,
        cycles: rows.len() as u64,
        initial_gains: resolved.gains,
        outcome: outcome(&collector, end),
        metrics,
        timing: Some(collector.timing_report(stack.granted.clone())),
        samples: Some(counts.samples),
        live: counts.live,
        rejected: Some(collector.children.rejected),
        faults: collector.faults.records(),
        gain_sets: collector.scheduling.gain_sets().to_vec(),
    };
    let files = write_run(&stack.dir, &report, &rows, outputs)?;
    if let (true, Some(timing)) = (outputs.plots, &report.timing) {
        write_latency_plot(&collector, timing, &stack.dir.join("latency.png"))?;
    }
    print_summary(&report);
    print_faults(&report.faults);
    print_timing(&report);
    println!("run folder: {}", files.dir.display());
    if report.outcome.status != Status::Completed {
        eprintln!(
            "{}: {}",
            report.outcome.status.name(),
            report.outcome.message
        );
    }
    Ok(report)
}

/// How the run ended, from why the watch stopped and the plant's final state.
fn outcome(c: &Collector, end: &WatchEnd) -> Outcome {
    let scenario = &c.resolved.scenario;
    let t_s = c.recording.last_state().map(|s| s.t_s).unwrap_or(0.0);
    let aborted = |message: String| Outcome {
        status: Status::Aborted,
        message,
        t_s,
    };
    match end {
        WatchEnd::Terminated => aborted("aborted by SIGINT/SIGTERM".to_string()),
        WatchEnd::PlantDied(m) => aborted(m.clone()),
        WatchEnd::PlantHung => aborted(format!(
            "the plant sent no state for {PLANT_SILENCE_LIMIT:?}"
        )),
        WatchEnd::Final => {
            let s = c.recording.final_state.expect("final state seen");
            if s.is_singular() {
                // The event's text is cut to fit its buffer: say it in full here.
                plant::PlantStop::Singular {
                    t_s,
                    psi: s.q[3],
                    margin: scenario.plant.singularity_margin,
                }
                .outcome()
            } else if s.is_diverged() {
                Outcome {
                    status: Status::Diverged,
                    message: c
                        .children
                        .end_event
                        .map(|e| e.text().to_string())
                        .unwrap_or_default(),
                    t_s,
                }
            } else if s.step >= scenario.cycles() {
                Outcome {
                    status: Status::Completed,
                    message: format!("completed {} periods", s.step),
                    t_s,
                }
            } else {
                aborted(format!(
                    "the plant stopped at step {} of {}",
                    s.step,
                    scenario.cycles()
                ))
            }
        }
    }
}

/// The timing table's rows, by name, as the summary prints them and latency.png labels them.
const LATENESS: &str = "plant wake lateness";
const LATENCY: &str = "state→torque latency";
const WAKE: &str = "  of which: wake-up";
const COMPUTE: &str = "controller compute";

fn write_latency_plot(c: &Collector, timing: &Timing, path: &Path) -> anyhow::Result<()> {
    let series = latency_series(&c.timing, timing);
    if series.is_empty() {
        return Ok(());
    }
    write_latency_histogram(
        path,
        &format!("{} / {}", c.resolved.scenario.name, c.resolved.law),
        &series,
    )
    .with_context(|| format!("cannot write {}", path.display()))
}

/// The plotted distributions, each with the summary the timing table prints for it (report.json
/// `timing`), so that the legend quotes the table's numbers and not its histogram's bucket edges.
fn latency_series(histograms: &LoopTiming, timing: &Timing) -> Vec<LatencySeries> {
    [
        (LATENESS, &histograms.lateness, timing.tick_lateness_us),
        (LATENCY, &histograms.latency, timing.latency_us),
        (COMPUTE, &histograms.compute, timing.controller_compute_us),
    ]
    .into_iter()
    .filter(|(_, h, _)| h.count() > 0)
    .map(|(name, h, summary)| LatencySeries {
        name: name.to_string(),
        buckets: h.buckets_us(),
        summary,
    })
    .collect()
}

fn print_timing(report: &Report) {
    let Some(t) = &report.timing else { return };
    println!(
        "{:<22} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "timing (µs)", "p50", "p90", "p99", "p99.9", "max", "count"
    );
    for (name, p) in [
        (LATENESS, &t.tick_lateness_us),
        (LATENCY, &t.latency_us),
        (WAKE, &t.controller_wake_us),
        (COMPUTE, &t.controller_compute_us),
    ] {
        let [p50, p90, p99, p999, max] = [p.p50, p.p90, p.p99, p.p999, p.max].map(micros);
        println!(
            "{:<22} {p50:>9} {p90:>9} {p99:>9} {p999:>9} {max:>9} {:>8}",
            name, p.count
        );
    }
    let fmt_alloc = |a: Option<u64>| a.map(|a| a.to_string()).unwrap_or_else(|| "?".into());
    let fmt_faults = |f: Option<PageFaults>| {
        f.map(|f| format!("{} minor, {} major", f.minor, f.major))
            .unwrap_or_else(|| "?".into())
    };
    let a = &t.loop_allocations;
    println!(
        "deadline misses {}, fail-safe cycles {}, states unanswered {}, loop system allocations: plant {} (pool hits {}, samples sent {}), controller {} (pool hits {}, samples sent {})",
        t.deadline_misses,
        t.failsafe_cycles,
        fmt_alloc(t.states_unanswered),
        fmt_alloc(a.plant),
        fmt_alloc(a.plant_pool_hits),
        fmt_alloc(a.plant_samples_sent),
        fmt_alloc(a.controller),
        fmt_alloc(a.controller_pool_hits),
        fmt_alloc(a.controller_samples_sent)
    );
    println!(
        "loop page faults: plant {}, controller {}",
        fmt_faults(t.loop_page_faults.plant),
        fmt_faults(t.loop_page_faults.controller)
    );
    if t.realtime.requested {
        println!(
            "real-time: SCHED_FIFO {} (priority {}), affinity {:?}, mlockall {}{}",
            t.realtime.sched_fifo,
            t.realtime.priority,
            t.realtime.affinity,
            t.realtime.mlockall,
            if t.realtime.notes.is_empty() {
                String::new()
            } else {
                format!(" — {}", t.realtime.notes.join("; "))
            }
        );
    }
    if let Some(s) = &report.samples {
        println!(
            "samples: published {}, recorded {}, dropped {}",
            s.published, s.recorded, s.dropped
        );
    }
    if let Some(r) = &report.rejected {
        for (who, counts) in [
            ("plant (torque)", &r.plant),
            ("controller (gains)", &r.controller),
        ] {
            if counts.total() > 0 {
                let by_reason: Vec<String> = wire::admission::Rejection::ALL
                    .iter()
                    .filter(|reason| counts.get(**reason) > 0)
                    .map(|reason| format!("{} {}", reason.as_str(), counts.get(*reason)))
                    .collect();
                println!("rejected by the {who}: {}", by_reason.join(", "));
            }
        }
    }
    if let Some(l) = &report.live {
        println!(
            "live: {} client(s), {} messages sent, {} dropped for slow clients",
            l.clients, l.sent, l.dropped
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contract::report::{LoopAllocations, LoopPageFaults, RealtimeGranted};
    use wire::{StateSample, TorqueSample};

    /// latency.png's legend and the printed table read one summary: report.json's `timing`.
    #[test]
    fn the_plotted_series_carry_the_printed_summary() {
        let mut loop_timing = LoopTiming::new(1e-3);
        for step in 0..200u64 {
            loop_timing.on_state(&StateSample {
                seq: step,
                step,
                wake_lateness_ns: 1_000 + 37 * step as i64,
                ..Default::default()
            });
            loop_timing.on_torque(&TorqueSample {
                seq: step,
                state_publish_ns: 1_000_000 * step,
                receive_ns: 1_000_000 * step + 5_000,
                publish_ns: 1_000_000 * step + 17_400 + 11 * step * step,
                compute_ns: 2_000 + step,
                ..Default::default()
            });
        }
        let timing = loop_timing.report(
            0,
            None,
            RealtimeGranted::default(),
            LoopAllocations::default(),
            LoopPageFaults::default(),
        );
        let series = latency_series(&loop_timing, &timing);
        let names: Vec<&str> = series.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, [LATENESS, LATENCY, COMPUTE]);
        let summaries: Vec<_> = series.iter().map(|s| s.summary).collect();
        assert_eq!(
            summaries,
            [
                timing.tick_lateness_us,
                timing.latency_us,
                timing.controller_compute_us
            ]
        );
        // The state at step 0 has no deadline before it.
        let counts: Vec<u64> = series
            .iter()
            .map(|s| s.buckets.iter().map(|b| b.1).sum())
            .collect();
        assert_eq!(counts, [199, 200, 200]);
        assert_eq!(series[1].summary.count, 200);
    }
}
