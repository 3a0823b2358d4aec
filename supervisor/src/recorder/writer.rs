//! The queue between the receive loop and the writer thread, and the writer thread: it drains
//! the queue into `run.mcap`, closes a chunk at least every flush interval and writes the
//! summary when told to stop.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use crossbeam::queue::ArrayQueue;
use ipc::os::clock::monotonic_ns;
use mcap::records::{MessageHeader, Metadata};
use mcap::{McapError, WriteOptions};

use super::fields::NullCount;
use super::histogram::{TimingHistograms, SNAPSHOT_INTERVAL};
use super::topics::{encode, Record, HISTOGRAM_TOPIC, TOPIC_TABLE};
use super::{RecorderError, RecorderOptions, RecorderStats};
use crate::live::LiveFeed;

/// Target uncompressed chunk size. Nominal traffic (2 kHz of ~400-byte messages) fills about
/// 200 kB per 250 ms, so chunks are closed by the flush timer; size only closes them while the
/// writer catches up on a backlog.
const CHUNK_SIZE: u64 = 4 << 20;

/// How long the writer thread sleeps when the queue is empty: short enough that the queue
/// never fills at 2 kHz, long enough that an idle recorder costs nothing.
const IDLE_SLEEP: Duration = Duration::from_millis(5);

/// A queued record with the monotonic time it was pushed (used for `/timing` and for samples
/// that carry no publish stamp).
#[derive(Clone, Copy)]
struct Entry {
    record: Record,
    pushed_ns: u64,
}

/// State shared by the pushing side and the writer thread.
pub(super) struct Shared {
    queue: ArrayQueue<Entry>,
    dropped: AtomicU64,
    stop: AtomicBool,
}

impl Shared {
    pub(super) fn new(capacity: usize) -> Self {
        Self {
            queue: ArrayQueue::new(capacity),
            dropped: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        }
    }

    /// Stamps and queues `record`; false if the queue was full and the record was dropped (and
    /// counted). Lock-free and allocation-free: the queue's slots were allocated up front.
    pub(super) fn push(&self, record: Record) -> bool {
        let entry = Entry {
            record,
            pushed_ns: monotonic_ns(),
        };
        match self.queue.push(entry) {
            Ok(()) => true,
            Err(_) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    pub(super) fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Asks the writer thread to write what is queued and finish (it must then be unparked).
    pub(super) fn stop(&self) {
        self.stop.store(true, Ordering::Release);
    }
}

/// The writer thread's side: the MCAP writer and its bookkeeping.
pub(super) struct Sink {
    writer: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    channels: [u16; TOPIC_TABLE.len()],
    clock_offset_ns: i64,
    /// The message being written, reused so that steady state allocates nothing.
    buf: Vec<u8>,
    nulls: NullCount,
    recorded: [u64; TOPIC_TABLE.len()],
    /// When the oldest record of the open chunk was written; None when nothing is unflushed.
    oldest_unflushed: Option<Instant>,
    /// The first write error; later records are discarded (the writer cannot recover).
    failed: Option<McapError>,
    /// `/timing/histogram`, from the recorded states and torques.
    histograms: TimingHistograms,
    last_snapshot: Instant,
    /// The live server's intake (`--live`): every message written is offered to it too.
    live: Option<LiveFeed>,
}

impl Sink {
    /// Creates `path` and writes the header, schemas, channels and metadata, flushed at once so
    /// that even a run killed immediately leaves a readable file.
    pub(super) fn create(
        path: &Path,
        options: &RecorderOptions,
        live: Option<LiveFeed>,
    ) -> Result<Self, RecorderError> {
        let clock_offset_ns = clock_offset_ns();
        let file = File::create(path).map_err(|source| RecorderError::Create {
            path: path.to_owned(),
            source,
        })?;
        let write_err = |source| RecorderError::Write {
            path: path.to_owned(),
            source,
        };
        let mut writer = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            // Compress on this thread only: zstd workers would compete with the plant and
            // controller for the machine's few CPUs.
            .compression_threads(0)
            .library(concat!("clmr-supervisor/", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(write_err)?;

        let mut channels = [0u16; TOPIC_TABLE.len()];
        for (channel, topic) in channels.iter_mut().zip(&TOPIC_TABLE) {
            let schema = serde_json::to_vec(&topic.json_schema()).unwrap_or_default();
            let schema_id = writer
                .add_schema(&topic.schema_name(), "jsonschema", &schema)
                .map_err(write_err)?;
            *channel = writer
                .add_channel(schema_id, topic.name, "json", &BTreeMap::new())
                .map_err(write_err)?;
        }
        writer
            .write_metadata(&Metadata {
                name: "config".into(),
                metadata: options.metadata.clone(),
            })
            .map_err(write_err)?;
        let recorder_meta = BTreeMap::from([
            ("clock_offset_ns".to_owned(), clock_offset_ns.to_string()),
            (
                "time_base".to_owned(),
                "log_time = publish_time = CLOCK_MONOTONIC publish_ns + clock_offset_ns".to_owned(),
            ),
            ("capacity".to_owned(), options.capacity.to_string()),
            (
                "flush_interval_ms".to_owned(),
                options.flush_interval.as_millis().to_string(),
            ),
        ]);
        writer
            .write_metadata(&Metadata {
                name: "recorder".into(),
                metadata: recorder_meta,
            })
            .map_err(write_err)?;
        writer.flush().map_err(write_err)?;
        Ok(Self {
            writer,
            path: path.to_owned(),
            channels,
            clock_offset_ns,
            buf: Vec::with_capacity(1024),
            nulls: NullCount::default(),
            recorded: [0; TOPIC_TABLE.len()],
            oldest_unflushed: None,
            failed: None,
            histograms: TimingHistograms::default(),
            last_snapshot: Instant::now(),
            live,
        })
    }

    /// `CLOCK_REALTIME − CLOCK_MONOTONIC` (ns) as measured at start; message time minus this is
    /// the monotonic stamp.
    pub fn clock_offset_ns(&self) -> i64 {
        self.clock_offset_ns
    }

    /// The writer thread: drains `shared` until told to stop, then writes the summary.
    pub(super) fn run(
        mut self,
        shared: &Shared,
        flush_interval: Duration,
    ) -> Result<RecorderStats, RecorderError> {
        leave_realtime_scheduling();
        loop {
            // Read the flag before draining: every record pushed before finish() set it is then
            // in the queue and gets written.
            let stopping = shared.stop.load(Ordering::Acquire);
            while let Some(entry) = shared.queue.pop() {
                self.write(&entry);
                self.flush_if_due(flush_interval);
            }
            if self.last_snapshot.elapsed() >= SNAPSHOT_INTERVAL {
                self.last_snapshot = Instant::now();
                self.write_histograms();
            }
            self.flush_if_due(flush_interval);
            if let Some(live) = &mut self.live {
                live.flush();
            }
            if stopping {
                break;
            }
            thread::park_timeout(IDLE_SLEEP);
        }
        self.finish()
    }

    fn write(&mut self, entry: &Entry) {
        if self.failed.is_some() {
            return;
        }
        let record = &entry.record;
        self.histograms.observe(record);
        encode(record, &mut self.nulls, &mut self.buf);
        // An unstamped sample (publish_ns 0) would otherwise be dated at boot time and stretch
        // Foxglove's timeline over hours; the push time is the best estimate.
        let stamp_ns = match record.publish_ns() {
            0 => entry.pushed_ns,
            stamp => stamp,
        };
        self.write_buf(record.topic_index(), record.seq(), stamp_ns);
    }

    /// A `/timing/histogram` snapshot, if samples arrived since the last one.
    fn write_histograms(&mut self) {
        if self.failed.is_some() || !self.histograms.changed() {
            return;
        }
        let seq = self.histograms.snapshot(&mut self.nulls, &mut self.buf);
        self.write_buf(HISTOGRAM_TOPIC, seq, monotonic_ns());
    }

    /// Writes the message in `buf` to `topic`'s channel, and offers it to the live server.
    fn write_buf(&mut self, topic: usize, seq: u64, stamp_ns: u64) {
        let time = wall_ns(stamp_ns, self.clock_offset_ns);
        let header = MessageHeader {
            channel_id: self.channels[topic],
            // MCAP sequences are u32; the full u64 seq is in the message.
            sequence: seq as u32,
            log_time: time,
            publish_time: time,
        };
        match self.writer.write_to_known_channel(&header, &self.buf) {
            Ok(()) => {
                self.recorded[topic] += 1;
                self.oldest_unflushed.get_or_insert_with(Instant::now);
            }
            Err(e) => self.fail(e),
        }
        // After the file: the recording never waits on a viewer (and the feed never blocks).
        if let Some(live) = &mut self.live {
            live.offer(topic, &self.buf, time);
        }
    }

    /// Ends the open chunk once its oldest record is `interval` old, so a kill loses at most
    /// that much.
    fn flush_if_due(&mut self, interval: Duration) {
        if self.failed.is_some() {
            return;
        }
        if let Some(oldest) = self.oldest_unflushed {
            if oldest.elapsed() >= interval {
                self.oldest_unflushed = None;
                if let Err(e) = self.writer.flush() {
                    self.fail(e);
                }
            }
        }
    }

    fn fail(&mut self, e: McapError) {
        tracing::error!(
            "recording to {} failed, the rest of the run is not recorded: {e}",
            self.path.display()
        );
        self.failed = Some(e);
    }

    fn finish(mut self) -> Result<RecorderStats, RecorderError> {
        // The final distribution, whenever the last periodic snapshot was.
        self.write_histograms();
        if let Some(live) = &mut self.live {
            live.flush();
        }
        let write_err = |source| RecorderError::Write {
            path: self.path.clone(),
            source,
        };
        if let Some(e) = self.failed.take() {
            return Err(write_err(e));
        }
        self.writer.finish().map_err(write_err)?;
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| RecorderError::Close {
                path: self.path.clone(),
                source: e.into_error(),
            })?;
        // No fsync: the goal is surviving a killed process, and the page cache already does;
        // a sync could stall for long on this VM's disk.
        let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        Ok(RecorderStats {
            recorded: self.recorded,
            dropped: 0,
            bytes,
            nulls: self.nulls.get(),
        })
    }
}

/// Drops SCHED_FIFO/RR inherited from a real-time spawning thread: compression must never
/// preempt the plant or the controller. Best effort; an error leaves the policy as it was.
fn leave_realtime_scheduling() {
    let _ = ipc::os::realtime::set_normal_scheduling();
}

/// `CLOCK_REALTIME − CLOCK_MONOTONIC` in ns, the realtime read bracketed by two monotonic reads
/// so the offset is accurate to half the bracket (well under a microsecond).
fn clock_offset_ns() -> i64 {
    let before = monotonic_ns();
    let realtime = ipc::os::clock::realtime_ns() as i64;
    let after = monotonic_ns();
    realtime - (before / 2 + after / 2) as i64
}

/// A monotonic stamp as wall-clock ns since the epoch.
fn wall_ns(monotonic_ns: u64, offset_ns: i64) -> u64 {
    (monotonic_ns as i128 + offset_ns as i128).clamp(0, u64::MAX as i128) as u64
}

#[cfg(test)]
mod tests {
    use std::io::{BufRead, BufReader, Write as _};
    use std::process::{Command, Stdio};

    use super::super::testing::{assert_gap_free, json, read_messages, state, temp_path, torque};
    use super::super::{Recorder, RecorderOptions};
    use super::*;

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

    #[test]
    fn wall_time_is_the_monotonic_stamp_shifted_and_clamped() {
        assert_eq!(wall_ns(1_000, 5), 1_005);
        assert_eq!(wall_ns(1_000, -5), 995);
        assert_eq!(wall_ns(1_000, -5_000), 0);
        assert_eq!(wall_ns(u64::MAX, 1), u64::MAX);
        // The offset is today's date: between 2020 and 2200 since the epoch.
        let offset_s = (clock_offset_ns() + monotonic_ns() as i64) / 1_000_000_000;
        assert!(
            (1_577_836_800..7_258_118_400).contains(&offset_s),
            "{offset_s}"
        );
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
                "recorder::writer::tests::crash_child",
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
}
