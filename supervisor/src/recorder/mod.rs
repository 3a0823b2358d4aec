//! MCAP recording of everything the supervisor receives, without ever waiting on disk.
//!
//! The receive loop calls [`Recorder::push`], which only stamps the record and tries a bounded
//! lock-free queue: a full queue drops the record and counts it, so a slow disk costs samples in
//! the recording, never time in the loop. A writer thread drains the queue into `run.mcap`:
//! JSON messages with a JSON Schema per topic (so Foxglove can plot every field by name),
//! zstd-compressed chunks closed at least every [`RecorderOptions::flush_interval`] (so a
//! supervisor killed with SIGKILL loses at most that much), and the summary written by
//! [`Recorder::finish`] (or, best effort, by `Drop`).
//!
//! Topics ([`TOPICS`]), each with one message type whose fields are the topic's fields and from
//! which its schema is derived, so the two cannot drift apart:
//! - `/state`: [`StateMessage`], one per plant cycle;
//! - `/torque`: [`TorqueMessage`], one per controller answer;
//! - `/gains`: [`GainsMessage`], one per gain-set handover;
//! - `/events`: [`EventMessage`], lifecycle, fault and refusal events of every process;
//! - `/timing`: [`TimingMessage`], the supervisor's running timing measurements;
//! - `/timing/histogram`: [`HistogramMessage`], wake-lateness and latency histograms, made by
//!   the writer thread itself from the states and torques it writes, every
//!   [`SNAPSHOT_INTERVAL`];
//! - `/faults`: [`FaultMessage`], each fault as it is injected, detected and recovered.
//!
//! The writer thread also offers every message it wrote, bytes as written, to the
//! [`MessageSink`] it was given (with `--live`, the live server's feed), which never blocks it:
//! one definition of each topic for the file and the sink.
//!
//! Every message carries `seq`. Non-finite floats are written as `null` and counted
//! ([`RecorderStats::nulls`]).
//!
//! Message times are the sample's `CLOCK_MONOTONIC` publish stamp shifted to wall-clock time
//! by an offset measured once at start (also stored in the `recorder` metadata record), so
//! Foxglove shows real dates while the spacing of messages is the monotonic one.
//!
//! `supervisor/foxglove/clmr-layout.json` is a Foxglove layout (import it from the layout menu)
//! plotting these fields; a test checks that every message path in it names a real topic and
//! field.

mod fields;
mod histogram;
#[cfg(test)]
mod testing;
mod topics;
mod writer;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::thread::{self, JoinHandle};

pub use fields::{FiniteOrNull, NullCount, VariantName};
pub use histogram::SNAPSHOT_INTERVAL;
pub use topics::{
    EventMessage, FaultMessage, FaultNote, GainsMessage, HistogramMessage, Record, StateMessage,
    TimingMessage, TimingRecord, Topic, TopicMessage, TorqueMessage, FAULTS_TOPIC, HISTOGRAM_TOPIC,
    TOPICS, TOPIC_TABLE,
};
use writer::{McapWriter, Shared};
pub use writer::{MessageSink, RecorderError, RecorderOptions, RecorderStats};

/// Records to an MCAP file from a thread of its own. See the module docs.
pub struct Recorder {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<RecorderStats, RecorderError>>>,
    path: PathBuf,
    clock_offset_ns: i64,
}

impl Recorder {
    /// Creates `path`, writes the header, schemas, channels and metadata (flushed at once, so
    /// even a run killed immediately leaves a readable file) and starts the writer thread.
    pub fn start(path: &Path, mut options: RecorderOptions) -> Result<Self, RecorderError> {
        if options.capacity == 0 {
            return Err(RecorderError::ZeroCapacity);
        }
        let sink = options.sink.take();
        let writer = McapWriter::create(path, &options, sink)?;
        let clock_offset_ns = writer.clock_offset_ns();
        let shared = Arc::new(Shared::new(options.capacity));
        let thread_shared = Arc::clone(&shared);
        let flush_interval = options.flush_interval;
        let thread = thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || writer.run(&thread_shared, flush_interval))
            .map_err(RecorderError::Spawn)?;
        Ok(Self {
            shared,
            thread: Some(thread),
            path: path.to_owned(),
            clock_offset_ns,
        })
    }

    /// Queues `record`; false if the queue was full and the record was dropped (and counted).
    /// Never blocks and never allocates, so the receive loop can call it on every sample.
    pub fn push(&self, record: Record) -> bool {
        self.shared.push(record)
    }

    /// Records dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped()
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `CLOCK_REALTIME − CLOCK_MONOTONIC` (ns) as measured at start; message time minus this is
    /// the monotonic stamp.
    pub fn clock_offset_ns(&self) -> i64 {
        self.clock_offset_ns
    }

    /// Writes every queued record, the summary and the footer, and closes the file. Call it on
    /// every clean stop, SIGINT and SIGTERM included: without it the file has no index.
    pub fn finish(mut self) -> Result<RecorderStats, RecorderError> {
        // The thread is taken only here and in Drop, so it is always present.
        self.shutdown()
            .unwrap_or(Err(RecorderError::WriterPanicked))
    }

    /// Stops and joins the writer thread; None if that was done already.
    fn shutdown(&mut self) -> Option<Result<RecorderStats, RecorderError>> {
        let thread = self.thread.take()?;
        self.shared.stop();
        thread.thread().unpark();
        let result = match thread.join() {
            Ok(result) => result,
            Err(_) => Err(RecorderError::WriterPanicked),
        };
        Some(result.map(|mut stats| {
            stats.dropped = self.dropped();
            stats
        }))
    }
}

impl Drop for Recorder {
    /// A recorder abandoned on an error path still gets its summary: better a complete file
    /// than one that needs recovery.
    fn drop(&mut self) {
        match self.shutdown() {
            Some(Ok(stats)) => tracing::debug!(?stats, "recorder finished on drop"),
            Some(Err(e)) => tracing::warn!("recorder dropped without finish: {e}"),
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::io::{BufRead, BufReader, Write as _};
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};

    use super::testing::{
        assert_gap_free, json, read_messages, state, temp_path, torque, violations,
    };
    use super::*;
    use ipc::os::clock::monotonic_ns;
    use wire::{EventKind, EventSample, GainSample, RawEvent};

    /// A recording of every topic: `n` states and torques, three gain sets (one of an unknown
    /// source), two events (one of an unknown kind) and two timing records.
    fn record_every_topic(path: &Path, n: u64) -> RecorderStats {
        let options = RecorderOptions {
            metadata: BTreeMap::from([("scenario".to_owned(), "slalom".to_owned())]),
            ..Default::default()
        };
        let rec = Recorder::start(path, options).unwrap();
        for seq in 0..n {
            assert!(rec.push(Record::State(state(seq))));
            assert!(rec.push(Record::Torque(torque(seq))));
        }
        for id in 0..3 {
            let g = GainSample {
                id,
                gains: [5.0, 4.0, 0.1, 0.2],
                bumpless: 1,
                source: id as u32 + 1, // Fuzzy, Gwo, then an unknown source
                publish_ns: monotonic_ns(),
                state_seq: if id == 0 {
                    GainSample::NOT_FROM_STATE
                } else {
                    id * 10
                },
            };
            assert!(rec.push(Record::Gains(g)));
        }
        let raw = RawEvent {
            kind: EventKind::Started as u32,
            code: 0,
            values: [1.0, 2.0, 3.0, 4.0],
        };
        let mut event = EventSample::from_raw(raw, 0.0, "go \"now\"");
        event.publish_ns = monotonic_ns();
        assert!(rec.push(Record::Event(event)));
        let raw = RawEvent {
            kind: 999,
            code: 0,
            values: [0.0; 4],
        };
        let mut unknown = EventSample::from_raw(raw, 0.0, "");
        unknown.seq = 1;
        assert!(rec.push(Record::Event(unknown)));
        for seq in 0..2 {
            let timing = TimingRecord {
                seq,
                latency_p50_us: 42.5,
                ..Default::default()
            };
            assert!(rec.push(Record::Timing(timing)));
        }
        let fault = contract::report::FaultRecord {
            kind: "kill-controller".into(),
            at_s: 1.0,
            detected_after_ms: None,
            recovered_after_ms: None,
        };
        let note = FaultNote::new(0, contract::faults::FaultTransition::Injected, &fault, 1.0);
        assert!(rec.push(Record::Fault(note)));
        rec.finish().unwrap()
    }

    #[test]
    fn records_everything_and_reads_back() {
        let path = temp_path("roundtrip");
        let n = 5_000;
        let stats = record_every_topic(&path, n);
        assert_eq!(stats.recorded[..5], [n, n, 3, 2, 2]);
        assert!(
            stats.recorded[HISTOGRAM_TOPIC] >= 1,
            "at least the final snapshot"
        );
        assert_eq!(stats.recorded[FAULTS_TOPIC], 1);
        assert_eq!((stats.dropped, stats.nulls), (0, 0));

        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(stats.bytes, bytes.len() as u64);
        let (messages, error) = read_messages(&bytes);
        assert!(error.is_none(), "{error:?}");
        let counts: Vec<u64> = messages.iter().map(|m| m.len() as u64).collect();
        assert_eq!(counts, stats.recorded);
        for (topic, def) in messages.iter().zip(&TOPIC_TABLE) {
            let channel = &topic[0].channel;
            assert_eq!(channel.message_encoding, "json");
            let schema = channel.schema.as_ref().expect("every channel has a schema");
            assert_eq!(schema.name, def.schema_name());
            assert_eq!(schema.encoding, "jsonschema");
            let parsed: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            assert_eq!(parsed, serde_json::to_value(def.json_schema()).unwrap());
        }
        assert_gap_free(&messages[0]);

        let s = json(&messages[0][1234]);
        assert_eq!(s["x"], 1234.0 * 1e-3);
        assert_eq!(s["wake_lateness_us"], 12.345);
        let t = json(&messages[1][77]);
        assert_eq!(t["tau1"], 38.5);
        assert_eq!(t["latency_us"], 40.0);
        assert_eq!(t["k2"], 4.0);
        let g: Vec<_> = messages[2].iter().map(json).collect();
        assert_eq!(g[0]["source_name"], "Fuzzy");
        assert_eq!(g[2]["source_name"], "3");
        assert_eq!(g[2]["seq"], 2);
        assert_eq!(
            (&g[0]["state_seq"], &g[1]["state_seq"]),
            (&(-1).into(), &10.into())
        );
        let e = json(&messages[3][0]);
        assert_eq!(e["kind"], "Started");
        assert_eq!(e["text"], "go \"now\"");
        assert_eq!(e["values"], serde_json::json!([1.0, 2.0, 3.0, 4.0]));
        assert_eq!(json(&messages[3][1])["kind"], "999");
        assert_eq!(json(&messages[4][1])["latency_p50_us"], 42.5);
        // The last histogram snapshot holds every state after the first and every torque.
        let h = json(messages[HISTOGRAM_TOPIC].last().unwrap());
        assert_eq!(
            (h["lateness_total"].as_u64(), h["latency_total"].as_u64()),
            (Some(n - 1), Some(n))
        );
        let f = json(&messages[FAULTS_TOPIC][0]);
        assert_eq!(
            (&f["transition"], &f["kind"]),
            (&"injected".into(), &"kill-controller".into())
        );

        // Times are wall-clock dates, and timing records (no stamp) get the push time.
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos() as u64;
        for m in [&messages[0][0], &messages[4][0], &messages[3][1]] {
            assert!(m.log_time.abs_diff(now) < 60_000_000_000, "{}", m.log_time);
            assert_eq!(m.log_time, m.publish_time);
        }

        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("summary present");
        let st = summary.stats.as_ref().unwrap();
        assert_eq!(st.message_count, stats.recorded_total());
        assert_eq!((st.channel_count, st.schema_count), (7, 7));
        assert!(st.chunk_count >= 1);
        let names: Vec<&str> = summary
            .metadata_indexes
            .iter()
            .map(|m| m.name.as_str())
            .collect();
        assert_eq!(names, ["config", "recorder"]);
        let config = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
        assert_eq!(config.metadata["scenario"], "slalom");
        std::fs::remove_file(&path).ok();
    }

    /// Every message of a recording is valid against the schema its own channel carries.
    #[test]
    fn every_recorded_message_matches_its_channel_schema() {
        let path = temp_path("schemas");
        let stats = record_every_topic(&path, 500);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).ok();
        let (messages, error) = read_messages(&bytes);
        assert!(error.is_none(), "{error:?}");
        let mut checked = 0;
        for m in messages.iter().flatten() {
            let schema = m.channel.schema.as_ref().unwrap();
            let schema: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            let found = violations(&schema, &json(m));
            assert!(
                found.is_empty(),
                "{} #{}: {found:?}",
                m.channel.topic,
                m.sequence
            );
            checked += 1;
        }
        assert_eq!(checked, stats.recorded_total());
    }

    #[test]
    fn non_finite_floats_become_counted_nulls() {
        let path = temp_path("nan");
        let rec = Recorder::start(&path, RecorderOptions::default()).unwrap();
        let mut s = state(0);
        s.q[0] = f64::NAN;
        s.v[0] = f64::INFINITY;
        rec.push(Record::State(s));
        let stats = rec.finish().unwrap();
        assert_eq!((stats.recorded[0], stats.nulls), (1, 2));
        let bytes = std::fs::read(&path).unwrap();
        let (messages, _) = read_messages(&bytes);
        let m = json(&messages[0][0]);
        assert!(m["x"].is_null() && m["v"].is_null() && m["y"] == 0.5);
        // The schema keeps Foxglove's one type per field ("number"), so the nulls, and they
        // only, are what a strict validator flags.
        let schema = messages[0][0].channel.schema.as_ref().unwrap();
        let schema: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(
            violations(&schema, &m),
            [
                "/v: null is not of type \"number\"",
                "/x: null is not of type \"number\""
            ]
        );
        std::fs::remove_file(&path).ok();
    }

    #[test]
    fn drop_without_finish_still_writes_the_summary() {
        let path = temp_path("drop");
        let rec = Recorder::start(&path, RecorderOptions::default()).unwrap();
        for seq in 0..10 {
            rec.push(Record::State(state(seq)));
        }
        drop(rec);
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("summary present");
        assert_eq!(
            summary.stats.unwrap().message_count,
            11,
            "10 states and the final histogram snapshot"
        );
        std::fs::remove_file(&path).ok();
    }

    #[test]
    fn full_queue_drops_and_counts_instead_of_blocking() {
        let path = temp_path("full");
        let options = RecorderOptions {
            capacity: 16,
            ..Default::default()
        };
        let rec = Recorder::start(&path, options).unwrap();
        let pushed = 100_000u64;
        let mut refused = 0;
        let started = Instant::now();
        for seq in 0..pushed / 2 {
            refused += u64::from(!rec.push(Record::State(state(seq))));
            refused += u64::from(!rec.push(Record::Torque(torque(seq))));
        }
        let elapsed = started.elapsed();
        assert!(refused > 0, "the writer kept up with a tight loop?");
        assert_eq!(rec.dropped(), refused);
        let stats = rec.finish().unwrap();
        assert_eq!(stats.dropped, refused);
        let samples = stats.recorded[0] + stats.recorded[1];
        assert_eq!(samples + stats.dropped, pushed);
        eprintln!(
            "capacity 16: {pushed} pushes in {elapsed:?}, {refused} dropped, {samples} recorded"
        );
        // What was recorded is in order (seq increasing), just not gap-free.
        let bytes = std::fs::read(&path).unwrap();
        let (messages, error) = read_messages(&bytes);
        assert!(error.is_none());
        let seqs: Vec<u64> = messages[0]
            .iter()
            .map(|m| json(m)["seq"].as_u64().unwrap())
            .collect();
        assert!(seqs.windows(2).all(|w| w[0] < w[1]));
        std::fs::remove_file(&path).ok();
    }

    const CRASH_ENV: &str = "CLMR_RECORDER_CRASH_FILE";

    /// The child of `sigkill_loses_at_most_one_flush_interval`: records state/torque pairs at
    /// 1 kHz with default options and reports its progress until it is killed.
    #[test]
    #[ignore = "run as a child process by sigkill_loses_at_most_one_flush_interval"]
    fn crash_child() {
        let Some(path) = std::env::var_os(CRASH_ENV) else {
            return;
        };
        let rec = Recorder::start(Path::new(&path), RecorderOptions::default()).unwrap();
        let mut out = std::io::stdout().lock();
        let start = Instant::now();
        for seq in 0..10_000u64 {
            // Absolute deadlines: 1 kHz on average whatever the sleep overshoot.
            let deadline = start + Duration::from_micros(1_000 * seq);
            if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
                thread::sleep(wait);
            }
            rec.push(Record::State(state(seq)));
            rec.push(Record::Torque(torque(seq)));
            // A write error means the parent is gone: stop.
            if seq % 10 == 9
                && (writeln!(out, "pushed {}", seq + 1).is_err() || out.flush().is_err())
            {
                break;
            }
        }
    }

    /// A supervisor killed with SIGKILL leaves a file readable up to its last flush: at most
    /// one flush interval (250 ms, ~250 state/torque pairs) is lost.
    #[test]
    fn sigkill_loses_at_most_one_flush_interval() {
        let path = temp_path("sigkill");
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args([
                "recorder::tests::crash_child",
                "--exact",
                "--ignored",
                "--nocapture",
            ])
            .env(CRASH_ENV, &path)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = BufReader::new(child.stdout.take().unwrap());
        let mut pushed = 0u64;
        for line in stdout.lines() {
            let Ok(line) = line else { break };
            if let Some(n) = line.strip_prefix("pushed ") {
                pushed = n.parse().unwrap();
                if pushed >= 900 {
                    break;
                }
            }
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        assert!(pushed >= 900, "child stopped early after {pushed} pairs");

        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).ok();
        assert!(
            !matches!(mcap::Summary::read(&bytes), Ok(Some(_))),
            "a killed writer cannot have written the summary"
        );
        let (messages, error) = read_messages(&bytes);
        let (states, torques) = (messages[0].len() as u64, messages[1].len() as u64);
        eprintln!(
            "SIGKILL after >= {pushed} state/torque pairs: file {} bytes, {states} states and \
             {torques} torques readable, lost <= {} pairs, stream ended with {error:?}",
            bytes.len(),
            pushed.saturating_sub(states),
        );
        assert_gap_free(&messages[0]);
        // At most one flush interval (~250 pairs at 1 kHz) plus scheduling slack is lost.
        assert!(
            states + 400 > pushed,
            "{states} of {pushed} states survived"
        );
        assert!(
            torques + 400 > pushed,
            "{torques} of {pushed} torques survived"
        );
        assert!(states <= pushed + 50);
    }

    #[test]
    fn zero_capacity_is_refused() {
        let options = RecorderOptions {
            capacity: 0,
            ..Default::default()
        };
        let err = Recorder::start(&temp_path("zero"), options).err().unwrap();
        assert!(matches!(err, RecorderError::ZeroCapacity));
    }
}
