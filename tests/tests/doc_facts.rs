//! What the docs say the programs write is what they write: the default name of a run folder
//! (`output::run_directory`) and the report.json fields a sentence names after `report.json`.

use crate::common::workspace;
use crate::docs::{code_spans, docs, without_fenced_blocks};
use contract::report::{FaultRecord, GainSetUse, LiveCounts, Rejected, SampleCounts, Timing};
use contract::{GainSet, MetricsAccumulator, Outcome, Report, Scenario, Status};
use std::collections::BTreeSet;

/// Each doc's prose (fenced blocks blanked), by path.
fn prose() -> Vec<(String, String)> {
    let root = workspace();
    docs(&root)
        .into_iter()
        .map(|doc| {
            let text = std::fs::read_to_string(root.join(&doc)).expect("doc readable");
            (doc.display().to_string(), without_fenced_blocks(&text))
        })
        .collect()
}

/// A default folder is `<label>-<time>-<pid>`: two runs started in the same second get two.
#[test]
fn the_docs_name_default_run_folders_with_the_pid() {
    let mut wrong = Vec::new();
    for (doc, text) in prose() {
        for (n, line) in text.lines().enumerate() {
            let stamps = line.match_indices("<time>").map(|(at, _)| &line[at..]);
            if stamps.into_iter().any(|s| !s.starts_with("<time>-<pid>")) {
                wrong.push(format!("{doc}:{}: {}", n + 1, line.trim()));
            }
        }
    }
    assert!(wrong.is_empty(), "without -<pid>:\n{}", wrong.join("\n"));
}

/// A sentence that names report.json and then code spans (report.json `timing.latency_us` and
/// `controller_compute_us` ...) names keys report.json has: every identifier of such a span
/// that looks like a key (lowercase, with `_` or dotted) is one, at some depth.
#[test]
fn the_docs_name_report_json_keys_that_exist() {
    let keys = report_keys();
    let mut wrong = Vec::new();
    for (doc, text) in prose() {
        for (at, _) in text.match_indices("report.json") {
            let after = &text[at + "report.json".len()..];
            // `report.json` may be a code span itself.
            let after = after.strip_prefix('`').unwrap_or(after);
            if !after.trim_start().starts_with('`') {
                continue;
            }
            let line = text[..at].matches('\n').count() + 1;
            let (spans, _) = code_spans(sentence(after));
            for (_, span) in spans {
                let unknown =
                    key_like(&span).filter(|segments| segments.iter().any(|s| !keys.contains(*s)));
                if unknown.is_some() {
                    wrong.push(format!("{doc}:{line}: `{span}`"));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "not keys of report.json:\n{}",
        wrong.join("\n")
    );
}

/// `text` up to the end of its sentence, list item or paragraph.
fn sentence(text: &str) -> &str {
    let end = [". ", ".\n", "\n\n", "\n- "]
        .iter()
        .filter_map(|stop| text.find(stop))
        .min()
        .unwrap_or(text.len());
    &text[..end]
}

/// The dot-separated segments of a span written as a report key of more than one word
/// (`timing.latency_us`, `failsafe_cycles`), or `None` for anything else: a flag, a file, an
/// event name, or one word (which may as well name a service: announced on `events`).
fn key_like(span: &str) -> Option<Vec<&str>> {
    if !span.contains(['_', '.']) {
        return None;
    }
    let segments: Vec<&str> = span.split('.').collect();
    let is_key = |s: &&str| {
        s.chars().next().is_some_and(|c| c.is_ascii_lowercase())
            && s.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    };
    segments.iter().all(is_key).then_some(segments)
}

/// Every key, at any depth, of a report.json with every optional part present.
fn report_keys() -> BTreeSet<String> {
    let json = serde_json::to_value(full_report()).expect("a report serialises");
    let mut keys = BTreeSet::new();
    let mut stack = vec![&json];
    while let Some(value) = stack.pop() {
        match value {
            serde_json::Value::Object(map) => {
                keys.extend(map.keys().cloned());
                stack.extend(map.values());
            }
            serde_json::Value::Array(items) => stack.extend(items),
            _ => {}
        }
    }
    keys
}

/// A process run's report, served live, with a fault and a gain set.
fn full_report() -> Report {
    let scenario = Scenario::resolve("slalom").expect("slalom");
    let mut metrics = MetricsAccumulator::for_scenario(&scenario);
    metrics.record(0.0, [0.1, -0.1], [0.9, 1.1], [1.0, 0.5], 0.01);
    Report {
        scenario: scenario.name.clone(),
        law: "sc".into(),
        scheduler: "fixed".into(),
        mode: "realtime".into(),
        dt_s: scenario.dt_s,
        duration_s: scenario.duration_s,
        cycles: 1,
        initial_gains: GainSet::PAPER_DEFAULT,
        outcome: Outcome {
            status: Status::Completed,
            message: String::new(),
            t_s: 0.001,
        },
        metrics: metrics.finish(),
        timing: Some(Timing::default()),
        samples: Some(SampleCounts::default()),
        live: Some(LiveCounts::default()),
        rejected: Some(Rejected::default()),
        faults: vec![FaultRecord {
            kind: "kill-controller".into(),
            at_s: 0.0,
            detected_after_ms: Some(1.0),
            recovered_after_ms: Some(2.0),
        }],
        gain_sets: vec![GainSetUse {
            id: 0,
            from_s: 0.0,
            gains: GainSet::PAPER_DEFAULT,
            source: String::new(),
        }],
    }
}

#[test]
fn sentences_end_at_a_full_stop_a_blank_line_or_a_list_item() {
    assert_eq!(sentence("`a` and `b`; `c`. Then `d`"), "`a` and `b`; `c`");
    assert_eq!(sentence("`a`\n- `b`"), "`a`");
    assert_eq!(
        key_like("timing.latency_us"),
        Some(vec!["timing", "latency_us"])
    );
    assert_eq!(key_like("--live"), None);
    assert_eq!(key_like("events"), None);
    assert_eq!(key_like("SamplesRejected"), None);
}
