//! The queue between the receive loop and the writer thread, and the writer thread: it drains
//! the queue into `run.mcap`, closes a chunk at least every flush interval, offers every message
//! it wrote to a [`MessageSink`] if it was given one, and writes the summary when told to stop.
//! What it is told ([`RecorderOptions`]), what it counted ([`RecorderStats`]) and how it fails
//! ([`RecorderError`]) are defined here too.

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
use serde::Serialize;

use super::fields::NullCount;
use super::histogram::{TimingHistograms, SNAPSHOT_INTERVAL};
use super::topics::{encode, Record, HISTOGRAM_TOPIC, TOPICS, TOPIC_TABLE};

/// Target uncompressed chunk size. Nominal traffic (2 kHz of ~400-byte messages) fills about
/// 200 kB per 250 ms, so chunks are closed by the flush timer; size only closes them while the
/// writer catches up on a backlog.
const CHUNK_SIZE: u64 = 4 << 20;

/// How long the writer thread sleeps when the queue is empty: short enough that the queue
/// never fills at 2 kHz, long enough that an idle recorder costs nothing.
const IDLE_SLEEP: Duration = Duration::from_millis(5);

/// Where the writer thread also hands every message it wrote, bytes as written (the live
/// server's feed, with `--live`). Called on the writer thread, after the file: an
/// implementation must never block it.
pub trait MessageSink: Send + std::fmt::Debug {
    /// The message `bytes` of topic index `topic` (in the order of [`TOPICS`]), logged at
    /// `log_time` (wall-clock ns).
    fn offer(&mut self, topic: usize, bytes: &[u8], log_time: u64);

    /// The writer thread has drained its queue for now: a batch of offers is complete.
    fn flush(&mut self);
}

/// How to record.
#[derive(Debug)]
pub struct RecorderOptions {
    /// Queue capacity in records; 65536 is about 30 s of nominal traffic, enough to ride out a
    /// stalled disk.
    pub capacity: usize,
    /// Longest time a written record stays in an open chunk, i.e. the most a SIGKILL loses.
    pub flush_interval: Duration,
    /// Run configuration, written as the MCAP metadata record `config`.
    pub metadata: BTreeMap<String, String>,
    /// Where the writer thread also hands every message it writes.
    pub sink: Option<Box<dyn MessageSink>>,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            capacity: 65_536,
            flush_interval: Duration::from_millis(250),
            metadata: BTreeMap::new(),
            sink: None,
        }
    }
}

/// What a finished recording holds.
#[derive(Serialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecorderStats {
    /// Messages written per topic, in the order of [`TOPICS`].
    pub recorded: [u64; TOPICS.len()],
    /// Records refused by the recorder's `push` because the queue was full.
    pub dropped: u64,
    /// Size of the finished file.
    pub bytes: u64,
    /// Non-finite floats written as `null` (JSON has no NaN); expected to be 0.
    pub nulls: u64,
}

impl RecorderStats {
    /// Messages written on all topics.
    pub fn recorded_total(&self) -> u64 {
        self.recorded.iter().sum()
    }
}

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// A zero-capacity queue could never accept a record.
    #[error("recorder queue capacity must be at least 1")]
    ZeroCapacity,
    /// The file could not be created.
    #[error("cannot create {}: {source}", .path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Writing the MCAP failed (disk full, I/O error); records after the failure are lost.
    #[error("cannot write MCAP {}: {source}", .path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: McapError,
    },
    /// The last buffered bytes could not be written when closing.
    #[error("cannot close {}: {source}", .path.display())]
    Close {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The OS refused a thread.
    #[error("cannot start the MCAP writer thread: {0}")]
    Spawn(#[source] std::io::Error),
    /// A bug in the writer thread; the file has no summary.
    #[error("the MCAP writer thread panicked")]
    WriterPanicked,
}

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
pub(super) struct McapWriter {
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
    /// Every message written is offered to it too.
    sink: Option<Box<dyn MessageSink>>,
}

impl McapWriter {
    /// Creates `path` and writes the header, schemas, channels and metadata, flushed at once so
    /// that even a run killed immediately leaves a readable file.
    pub(super) fn create(
        path: &Path,
        options: &RecorderOptions,
        sink: Option<Box<dyn MessageSink>>,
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
            sink,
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
            if let Some(sink) = &mut self.sink {
                sink.flush();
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

    /// Writes the message in `buf` to `topic`'s channel, and offers it to the sink.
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
        // After the file: the recording never waits on the sink (which never blocks).
        if let Some(sink) = &mut self.sink {
            sink.offer(topic, &self.buf, time);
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
        if let Some(sink) = &mut self.sink {
            sink.flush();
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
    use super::*;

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
}
