//! The live Foxglove server (`rexarm foxglove`, `rexarm record --foxglove`): the recording's
//! Foxglove JSON channels ([`crate::mcap::JsonChannel`]: the arm's state and frames, its status,
//! the planner's steps, the camera as JPEG, the detections on the image and in 3D, the world's
//! truth) served over the Foxglove WebSocket protocol by the Foxglove SDK's own server, so the
//! Foxglove app shows a cell while its arm moves.
//!
//! The messages are the MCAP's, byte for byte, made once per sample
//! ([`crate::mcap::JsonEncoder`]); their log time is the sample's CLOCK_MONOTONIC stamp, as in
//! the file, so a live view and a recording of the same run line up. The server has its own
//! context (two servers in one process never share channels) and runs on the SDK's tokio
//! runtime; a slow client loses its oldest messages (the SDK's per-client backlog), never
//! slowing the recorder or the cell.
//!
//! `/arm/state` goes out at most `state_hz` a second (default [`DEFAULT_STATE_HZ`]; the file
//! keeps every sample): the SDK's sockets keep Nagle's algorithm on, and a 1 kHz stream of
//! 500-byte messages then waits on the client's delayed ACKs (p50 21 ms, p99 45 ms on loopback,
//! against 2 ms at 50 Hz). A plot of joints at 100 Hz loses nothing a person sees.

use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};

use crate::mcap::{Decimator, JsonChannel, JsonMessage};

pub mod watch;

/// Where the live server listens by default: loopback, Foxglove's own default port.
pub const DEFAULT_BIND: &str = "127.0.0.1:8765";
/// Messages queued per client before the oldest are dropped (2 s of every channel at its
/// default rate).
pub const BACKLOG: usize = 2048;
/// `/arm/state` messages a second sent live by default.
pub const DEFAULT_STATE_HZ: f64 = 100.0;

/// The live server could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// A channel could not be made.
    #[error("foxglove channel {topic}: {why}")]
    Channel {
        /// The channel's topic.
        topic: &'static str,
        /// The SDK's reason.
        why: String,
    },
    /// The server could not bind or start.
    #[error("foxglove server on {bind}: {why}")]
    Start {
        /// The address asked for.
        bind: SocketAddr,
        /// The SDK's reason.
        why: String,
    },
}

/// What the live server sent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Messages logged while a client was subscribed to their channel.
    pub sent: u64,
    /// Messages made while no client wanted their channel (not sent).
    pub unwatched: u64,
    /// `/arm/state` messages left out by the live rate.
    pub decimated: u64,
}

/// A running Foxglove WebSocket server and its channels.
pub struct LiveServer {
    channels: Vec<Arc<RawChannel>>,
    handle: Option<foxglove::WebSocketServerHandle>,
    addr: SocketAddr,
    stats: LiveStats,
    state: Decimator,
    /// Keeps the channels' context alive as long as the server.
    _context: Arc<Context>,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("addr", &self.addr)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl LiveServer {
    /// Starts a server on `bind` (port 0: any free one) named `name`, with every JSON channel
    /// advertised, `/arm/state` sent at most `state_hz` a second (infinite: every one).
    ///
    /// Not from inside a tokio runtime: the SDK starts its own.
    pub fn start(bind: SocketAddr, name: &str, state_hz: f64) -> Result<Self, LiveError> {
        let context = Context::new();
        let mut channels = Vec::with_capacity(JsonChannel::ALL.len());
        for ch in JsonChannel::ALL {
            let (schema_name, text) = ch.schema();
            let channel = ChannelBuilder::new(ch.topic())
                .context(&context)
                .message_encoding("json")
                .schema(Schema::new(schema_name, "jsonschema", text.as_bytes()))
                .build_raw()
                .map_err(|e| LiveError::Channel {
                    topic: ch.topic(),
                    why: e.to_string(),
                })?;
            channels.push(channel);
        }
        let handle = WebSocketServer::new()
            .context(&context)
            .name(name)
            .bind(bind.ip().to_string(), bind.port())
            .message_backlog_size(BACKLOG)
            .start_blocking()
            .map_err(|e| LiveError::Start {
                bind,
                why: e.to_string(),
            })?;
        let addr = SocketAddr::new(bind.ip(), handle.port());
        Ok(Self {
            channels,
            handle: Some(handle),
            addr,
            stats: LiveStats::default(),
            state: Decimator::at_hz(state_hz),
            _context: context,
        })
    }

    /// The address it listens on (the port chosen when 0 was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL a Foxglove app opens.
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// Whether any client is subscribed to `channel` (so the costly ones, the JPEGs, are made
    /// only when watched).
    pub fn watched(&self, channel: JsonChannel) -> bool {
        self.channels[channel as usize].has_sinks()
    }

    /// Sends `messages` to the clients subscribed to their channels.
    pub fn log(&mut self, messages: &[JsonMessage]) {
        for m in messages {
            if m.channel == JsonChannel::ArmState && !self.state.take(m.stamp_ns) {
                self.stats.decimated += 1;
                continue;
            }
            let channel = &self.channels[m.channel as usize];
            if channel.has_sinks() {
                channel.log_with_meta(&m.data, PartialMetadata::with_log_time(m.stamp_ns));
                self.stats.sent += 1;
            } else {
                self.stats.unwatched += 1;
            }
        }
    }

    /// What it sent so far.
    pub fn stats(&self) -> LiveStats {
        self.stats
    }

    /// Closes every connection and stops listening.
    pub fn stop(mut self) -> LiveStats {
        if let Some(handle) = self.handle.take() {
            // Waits for the server's tasks to end on the SDK's runtime.
            handle.stop().wait_blocking();
        }
        self.stats
    }
}

#[cfg(test)]
mod tests;
