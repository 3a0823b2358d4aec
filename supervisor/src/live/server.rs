//! The Foxglove SDK's WebSocket server for one run: a context of its own (one server per run,
//! also under `supervisor soak`), one channel per recorded topic with the recorder's JSON
//! Schema, a listener counting clients and subscriptions, and the pump thread that hands the
//! feed's queue to the channels.
//!
//! A client that does not keep up: the SDK (foxglove 0.30) gives every client a bounded
//! outgoing queue of [`BACKLOG`] messages in front of its socket; when it is full the SDK drops
//! the oldest message to make room ("drop oldest", never blocking the caller), and disconnects
//! a client whose separate control queue (advertisements, status) overflows. It counts none of
//! this. So the server listens on a loopback port of its own, and viewers connect to
//! [`relay`](super::relay), which counts the message-data frames it hands to each viewer's
//! connection: dropped = handed to the SDK for a subscribed client − delivered, plus what the
//! feed's own queue refused.

use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::thread::{self, JoinHandle};
use std::time::Duration;

use contract::config::ConfigError;
use contract::report::LiveCounts;
use contract::COMMAND_LINE;
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};

use super::feed::{Intake, LiveFeed};
use super::relay;
use crate::recorder::TOPIC_TABLE;

/// Messages the SDK queues per client before it drops the oldest: about half a second of a
/// full-rate run, so a client on a link that hiccups catches up without losing any.
pub const BACKLOG: usize = 1024;

/// How long the pump sleeps when the queue is empty (it is also woken per batch).
const IDLE: Duration = Duration::from_millis(20);

/// How long the server keeps serving after the last message, so that clients that keep up get
/// the end of the run before the connection closes.
const LINGER: Duration = Duration::from_millis(300);

/// How long stopping may wait for clients to close; a client that stopped reading never does.
const STOP_TIMEOUT: Duration = Duration::from_secs(1);

/// Where the live server listens, and how it thins the stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveOptions {
    pub addr: SocketAddr,
    /// At most this many /state and /torque messages per second each; `None`: every one.
    pub rate_hz: Option<f64>,
}

/// Why the live server did not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("cannot start the live server's runtime: {0}")]
    Runtime(#[source] std::io::Error),
    #[error("cannot create the live channel {topic}: {source}")]
    Channel {
        topic: &'static str,
        #[source]
        source: foxglove::FoxgloveError,
    },
    #[error("cannot start the live pump thread: {0}")]
    Spawn(#[source] std::io::Error),
    #[error("cannot start the Foxglove WebSocket server: {0}")]
    Server(#[source] foxglove::FoxgloveError),
}

/// A running live server. See the module docs.
pub struct LiveServer {
    runtime: Option<tokio::runtime::Runtime>,
    handle: Option<WebSocketServerHandle>,
    intake: Arc<Intake>,
    pump: Option<JoinHandle<()>>,
    addr: SocketAddr,
    /// Keeps the channels (and their context) alive while the server runs.
    _context: Arc<Context>,
}

/// Counts clients and subscriptions as the SDK reports them.
struct Listener {
    intake: Arc<Intake>,
    /// The SDK's channel id of each topic, by topic index.
    channel_ids: Vec<u64>,
}

impl Listener {
    fn topic_of(&self, channel: &ChannelView) -> Option<usize> {
        let id = u64::from(channel.id());
        self.channel_ids.iter().position(|&c| c == id)
    }
}

impl ServerListener for Listener {
    fn on_client_connect(&self) {
        self.intake.counters.clients.fetch_add(1, Ordering::Relaxed);
    }

    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if let Some(topic) = self.topic_of(&channel) {
            self.intake.counters.subscribers[topic].fetch_add(1, Ordering::Relaxed);
        }
    }

    fn on_unsubscribe(&self, _client: Client, channel: ChannelView) {
        if let Some(topic) = self.topic_of(&channel) {
            // The SDK unsubscribes a disconnecting client from all it had: never below 0.
            let _ = self.intake.counters.subscribers[topic].fetch_update(
                Ordering::Relaxed,
                Ordering::Relaxed,
                |n| n.checked_sub(1),
            );
        }
    }
}

impl LiveServer {
    /// Listens on `options.addr` (a port taken or an address not ours is a [`ConfigError`]
    /// naming `--live`) and returns the server and the writer thread's feed.
    pub fn start(options: &LiveOptions) -> anyhow::Result<(Self, LiveFeed)> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("live-server")
            // Never SCHED_FIFO inherited from a `--rt` supervisor: a viewer must not preempt
            // the plant or the controller.
            .on_thread_start(|| {
                let _ = ipc::os::realtime::set_normal_scheduling();
            })
            .enable_all()
            .build()
            .map_err(LiveError::Runtime)?;
        let context = Context::new();
        let channels = TOPIC_TABLE
            .iter()
            .map(|topic| {
                let schema = serde_json::to_vec(&topic.json_schema()).unwrap_or_default();
                context
                    .channel_builder(topic.name)
                    .message_encoding("json")
                    .schema(Schema::new(topic.schema_name(), "jsonschema", schema))
                    .build_raw()
                    .map_err(|source| LiveError::Channel {
                        topic: topic.name,
                        source,
                    })
            })
            .collect::<Result<Vec<Arc<RawChannel>>, LiveError>>()?;
        let intake = Arc::new(Intake::new());
        let listener = Arc::new(Listener {
            intake: Arc::clone(&intake),
            channel_ids: channels.iter().map(|c| u64::from(c.id())).collect(),
        });
        // The viewers' address first: taken or not ours is bad input, named by its flag.
        let front = runtime
            .block_on(async { relay::listen(options.addr) })
            .map_err(|e| {
                ConfigError::new(
                    COMMAND_LINE,
                    "--live",
                    format!("cannot listen on {}: {e}", options.addr),
                )
            })?;
        let addr = front.local_addr().map_err(LiveError::Runtime)?;
        let handle = context
            .websocket_server()
            .name(concat!("clmr-supervisor ", env!("CARGO_PKG_VERSION")))
            .bind("127.0.0.1", 0)
            .listener(listener)
            .message_backlog_size(BACKLOG)
            .tokio_runtime(runtime.handle())
            .start_blocking()
            .map_err(LiveError::Server)?;
        let sdk = SocketAddr::from(([127, 0, 0, 1], handle.port()));
        runtime.spawn(relay::serve(front, sdk, Arc::clone(&intake.delivered)));
        let pump_intake = Arc::clone(&intake);
        let pump = thread::Builder::new()
            .name("live-pump".into())
            .spawn(move || run_pump(&pump_intake, &channels))
            .map_err(LiveError::Spawn)?;
        let feed = LiveFeed::new(Arc::clone(&intake), options.rate_hz, pump.thread().clone());
        tracing::info!("live: Foxglove can connect to ws://{addr}");
        Ok((
            Self {
                runtime: Some(runtime),
                handle: Some(handle),
                intake,
                pump: Some(pump),
                addr,
                _context: context,
            },
            feed,
        ))
    }

    /// The address it listens on (the port chosen by the OS for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Sends what the feed still holds (the feed must have been dropped: the recorder
    /// finished), lingers so that clients get the end, stops, and returns the counts.
    pub fn finish(mut self) -> LiveCounts {
        self.intake.closed.store(true, Ordering::Release);
        if let Some(pump) = self.pump.take() {
            pump.thread().unpark();
            if pump.join().is_err() {
                tracing::warn!("live: the pump thread panicked");
            }
        }
        if self.intake.counters.clients.load(Ordering::Relaxed) > 0 {
            thread::sleep(LINGER);
        }
        self.stop();
        let c = &self.intake.counters;
        let sent = c.sent.load(Ordering::Relaxed);
        let delivered = self.intake.delivered.load(Ordering::Relaxed);
        // What the SDK dropped, and what it still held when it stopped: never delivered.
        // Saturating: a message logged while a client was subscribing may reach it uncounted.
        let backlog_dropped = sent.saturating_sub(delivered);
        LiveCounts {
            clients: c.clients.load(Ordering::Relaxed),
            sent,
            dropped: c.queue_dropped.load(Ordering::Relaxed) + backlog_dropped,
        }
    }

    fn stop(&mut self) {
        let (Some(handle), Some(runtime)) = (self.handle.take(), self.runtime.take()) else {
            return;
        };
        let shutdown = handle.stop();
        // Dropping the shutdown handle on timeout aborts the client tasks still closing.
        runtime.block_on(async {
            if tokio::time::timeout(STOP_TIMEOUT, shutdown.wait())
                .await
                .is_err()
            {
                tracing::debug!("live: a client did not close in {STOP_TIMEOUT:?}; dropped");
            }
        });
        runtime.shutdown_timeout(STOP_TIMEOUT);
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.intake.closed.store(true, Ordering::Release);
        if let Some(pump) = self.pump.take() {
            pump.thread().unpark();
            let _ = pump.join();
        }
        self.stop();
    }
}

/// The pump thread: hands queued messages to their channels until the feed is closed and the
/// queue empty.
fn run_pump(intake: &Intake, channels: &[Arc<RawChannel>]) {
    let _ = ipc::os::realtime::set_normal_scheduling();
    let counters = &intake.counters;
    loop {
        // Read before draining: everything offered before the close is then in the queue.
        let closed = intake.closed.load(Ordering::Acquire);
        while let Some(m) = intake.queue.pop() {
            let clients = counters.subscribers(m.topic);
            channels[m.topic].log_with_meta(
                &m.bytes,
                PartialMetadata {
                    log_time: Some(m.log_time),
                },
            );
            counters.sent.fetch_add(clients, Ordering::Relaxed);
        }
        if closed {
            return;
        }
        thread::park_timeout(IDLE);
    }
}
