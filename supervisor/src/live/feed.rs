//! The live server's intake, on the recorder's writer thread: each message the writer wrote is
//! offered here; /state and /torque are thinned to `--live-rate`, topics no client subscribed to
//! are skipped, and the rest is copied into a bounded queue for the pump thread. A full queue
//! drops the message and counts it, once per subscribed client: the writer never waits.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::Thread;

use crossbeam::queue::ArrayQueue;

use crate::recorder::{MessageSink, TOPICS};

/// Messages the queue holds: 2 s of a full-rate run (states and torques at 1 kHz each), so a
/// pump starved of CPU for that long loses nothing.
pub(super) const QUEUE_CAPACITY: usize = 4096;

/// Topic indices that `--live-rate` thins (`/state`, `/torque`).
const THINNED: [usize; 2] = [0, 1];

/// A message on its way to the SDK.
pub(super) struct LiveMessage {
    pub topic: usize,
    /// Wall-clock ns, the MCAP log time of the same message.
    pub log_time: u64,
    pub bytes: Vec<u8>,
}

/// What the feed, the pump and the server's listener share.
pub(super) struct Intake {
    pub queue: ArrayQueue<LiveMessage>,
    pub counters: Counters,
    /// Set once the last message was offered: the pump empties the queue and ends.
    pub closed: AtomicBool,
    /// Message-data frames written to the viewers' connections (by the relay).
    pub delivered: Arc<AtomicU64>,
}

impl Intake {
    pub fn new() -> Self {
        Self {
            queue: ArrayQueue::new(QUEUE_CAPACITY),
            counters: Counters::default(),
            closed: AtomicBool::new(false),
            delivered: Arc::new(AtomicU64::new(0)),
        }
    }
}

/// The live server's counts, each per client and message (a message for two subscribed clients
/// counts twice).
#[derive(Debug, Default)]
pub(super) struct Counters {
    /// Clients that connected during the run.
    pub clients: AtomicU64,
    /// Clients subscribed to each topic now.
    pub subscribers: [AtomicU32; TOPICS.len()],
    /// Handed to the SDK for a subscribed client.
    pub sent: AtomicU64,
    /// Dropped before the SDK: the feed's queue was full.
    pub queue_dropped: AtomicU64,
    /// States and torques left out by `--live-rate` (by request, not for a slow client).
    pub thinned: AtomicU64,
}

impl Counters {
    pub fn subscribers(&self, topic: usize) -> u64 {
        self.subscribers[topic].load(Ordering::Relaxed).into()
    }
}

/// Keeps at most one message per period on each thinned topic, by message time.
#[derive(Debug, Clone, Copy)]
struct Thinner {
    period_ns: u64,
    next_ns: [u64; THINNED.len()],
}

impl Thinner {
    fn new(rate_hz: f64) -> Self {
        Self {
            period_ns: (1e9 / rate_hz).round().max(1.0) as u64,
            next_ns: [0; THINNED.len()],
        }
    }

    /// Whether the message at `time_ns` on `topic` goes out.
    fn keep(&mut self, topic: usize, time_ns: u64) -> bool {
        let Some(i) = THINNED.iter().position(|&t| t == topic) else {
            return true;
        };
        let next = &mut self.next_ns[i];
        if time_ns < *next {
            return false;
        }
        // On the period's grid while messages keep up; after a pause, from this one.
        *next = if *next > 0 && time_ns < *next + self.period_ns {
            *next + self.period_ns
        } else {
            time_ns + self.period_ns
        };
        true
    }
}

/// The writer thread's handle on the live server. See the module docs.
pub struct LiveFeed {
    intake: Arc<Intake>,
    thinner: Option<Thinner>,
    pump: Thread,
    /// Queued since the pump was last woken.
    pending: bool,
}

impl std::fmt::Debug for LiveFeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveFeed")
            .field("queued", &self.intake.queue.len())
            .field("thinner", &self.thinner)
            .finish()
    }
}

impl LiveFeed {
    pub(super) fn new(intake: Arc<Intake>, rate_hz: Option<f64>, pump: Thread) -> Self {
        Self {
            intake,
            thinner: rate_hz.map(Thinner::new),
            pump,
            pending: false,
        }
    }
}

/// The recorder's writer thread offers it every message it wrote.
impl MessageSink for LiveFeed {
    fn offer(&mut self, topic: usize, bytes: &[u8], log_time: u64) {
        let counters = &self.intake.counters;
        let clients = counters.subscribers(topic);
        if clients == 0 {
            return;
        }
        if let Some(thinner) = &mut self.thinner {
            if !thinner.keep(topic, log_time) {
                counters.thinned.fetch_add(clients, Ordering::Relaxed);
                return;
            }
        }
        let message = LiveMessage {
            topic,
            log_time,
            bytes: bytes.to_vec(),
        };
        if self.intake.queue.push(message).is_err() {
            counters.queue_dropped.fetch_add(clients, Ordering::Relaxed);
        }
        self.pending = true;
    }

    /// Wakes the pump for what was offered since the last call (once per batch, not per message).
    fn flush(&mut self) {
        if std::mem::take(&mut self.pending) {
            self.pump.unpark();
        }
    }
}

impl Drop for LiveFeed {
    /// The recording is over: the pump sends what is queued and ends.
    fn drop(&mut self) {
        self.intake.closed.store(true, Ordering::Release);
        self.pump.unpark();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_one_message_per_period_on_state_and_torque_only() {
        let mut t = Thinner::new(100.0); // 10 ms
        let ms = 1_000_000u64;
        let start = 1_700_000_000_000 * ms;
        let kept: Vec<u64> = (0..100)
            .map(|i| start + i * ms)
            .filter(|&at| t.keep(0, at))
            .map(|at| (at - start) / ms)
            .collect();
        assert_eq!(kept, [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]);
        // Each thinned topic on its own grid; the others untouched.
        assert!(t.keep(1, start + 5 * ms));
        assert!(!t.keep(1, start + 6 * ms));
        assert!((0..50).all(|i| t.keep(3, start + i * ms)));
        // After a pause the grid starts again at the next message.
        assert!(t.keep(0, start + 1000 * ms + 3));
        assert!(!t.keep(0, start + 1009 * ms));
        assert!(t.keep(0, start + 1010 * ms + 3));
    }

    #[test]
    fn the_feed_skips_unsubscribed_topics_and_counts_what_its_full_queue_drops() {
        let intake = Arc::new(Intake::new());
        let mut feed = LiveFeed::new(Arc::clone(&intake), None, std::thread::current());
        feed.offer(0, b"{}", 1);
        assert_eq!(intake.queue.len(), 0, "nobody subscribed");
        intake.counters.subscribers[0].store(2, Ordering::Relaxed);
        for i in 0..QUEUE_CAPACITY as u64 + 3 {
            feed.offer(0, b"{\"seq\":0}", i);
        }
        assert_eq!(intake.queue.len(), QUEUE_CAPACITY);
        let c = &intake.counters;
        assert_eq!(
            c.queue_dropped.load(Ordering::Relaxed),
            6,
            "3 messages × 2 clients"
        );
        assert_eq!(c.thinned.load(Ordering::Relaxed), 0);
        let first = intake.queue.pop().unwrap();
        assert_eq!(
            (first.topic, first.log_time, &first.bytes[..]),
            (0, 0, &b"{\"seq\":0}"[..])
        );
        drop(feed);
        assert!(intake.closed.load(Ordering::Acquire));
    }
}
