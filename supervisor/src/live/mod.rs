//! `--live`: the run served to Foxglove while it runs, over the Foxglove WebSocket protocol
//! (subprotocol `foxglove.sdk.v1`), with the Foxglove SDK's server.
//!
//! The topics are run.mcap's, message for message: the recorder's writer thread, which already
//! serialises every message for the file, offers the same bytes to a [`LiveFeed`], the
//! recorder's [`MessageSink`](crate::recorder::MessageSink) (one definition of each topic and
//! its schema, [`crate::recorder::TOPIC_TABLE`], for both). The feed never blocks the writer: it copies the message into a bounded queue, or counts it
//! dropped when the queue is full. A pump thread of its own hands the queue to the SDK, whose
//! server runs on a tokio runtime of its own (one worker, normal scheduling), so neither the
//! watch loop nor the plant's and controller's loops ever wait on a viewer.
//!
//! What a slow client costs is counted per client and message
//! ([`LiveCounts`](contract::report::LiveCounts)); see the `server` module for what the SDK
//! does with a client that does not keep up, and what of it is seen.

mod feed;
mod relay;
mod server;

pub use feed::LiveFeed;
pub use server::{LiveOptions, LiveServer, BACKLOG};
