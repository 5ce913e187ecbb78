//! `rexarm watch [URL]`: a Foxglove WebSocket client for a terminal, as `ros2 topic hz` is for
//! ROS: it subscribes to the channels a server advertises (all, or `--topics`), counts what
//! arrives for `--seconds`, and reports per channel the messages, their rate and bandwidth, and
//! how late they arrive (the message's log time, a CLOCK_MONOTONIC stamp of the sample, against
//! this host's CLOCK_MONOTONIC on receipt: meaningful on the cell's own host only).
//!
//! It speaks the protocol (subprotocol `foxglove.sdk.v1`) with tungstenite, so it checks a
//! server from outside, and it is the benchmark's load of a subscribed client.

use std::collections::BTreeMap;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use anyhow::anyhow;
use clap::Args;
use latency_probe::stats::Summary;
use serde::Serialize;
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::protocol::WebSocket;
use tungstenite::{Error as WsError, Message};

use crate::CliError;
use crate::arm_link::now_ns;

/// The subprotocol asked for.
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// Opcode of a binary message-data frame.
const MESSAGE_DATA: u8 = 0x01;

/// Arguments of `rexarm watch`.
#[derive(Debug, Args)]
pub struct WatchArgs {
    /// The server's URL.
    #[arg(default_value = "ws://127.0.0.1:8765")]
    pub url: String,
    /// How long to count, s.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Only these channels (comma-separated topics, e.g. /arm/state,/camera/rgb).
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// What arrived on one channel.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    /// Messages.
    pub messages: u64,
    /// Their payload bytes.
    pub bytes: u64,
    /// Receipt minus log time, ns, per message (0 for a log time in the future).
    pub delays_ns: Vec<u64>,
}

impl Tally {
    /// Counts one message of `bytes` logged at `log_ns`, received at `now_ns`.
    pub fn add(&mut self, bytes: usize, log_ns: u64, now_ns: u64) {
        self.messages += 1;
        self.bytes += bytes as u64;
        self.delays_ns.push(now_ns.saturating_sub(log_ns));
    }
}

/// One channel's line of the report.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelReport {
    /// Its topic.
    pub topic: String,
    /// Messages received.
    pub messages: u64,
    /// Messages a second.
    pub rate_hz: f64,
    /// Payload kilobytes a second.
    pub kb_per_s: f64,
    /// Receipt minus log time, ns.
    pub delay: Option<Summary>,
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct WatchReport {
    /// The server.
    pub url: String,
    /// The name it advertised.
    pub server: String,
    /// How long it counted, s.
    pub seconds: f64,
    /// Per subscribed channel, by topic.
    pub channels: Vec<ChannelReport>,
}

impl WatchReport {
    /// The report of `tallies` over `seconds`.
    pub fn of(url: &str, server: &str, seconds: f64, tallies: BTreeMap<String, Tally>) -> Self {
        let channels = tallies
            .into_iter()
            .map(|(topic, mut t)| ChannelReport {
                topic,
                messages: t.messages,
                rate_hz: t.messages as f64 / seconds,
                kb_per_s: t.bytes as f64 / 1e3 / seconds,
                delay: Summary::of(&mut t.delays_ns),
            })
            .collect();
        Self {
            url: url.to_owned(),
            server: server.to_owned(),
            seconds,
            channels,
        }
    }

    /// One line per channel.
    pub fn text(&self) -> String {
        let mut lines = vec![format!(
            "{} ({}): {:.1} s",
            self.url, self.server, self.seconds
        )];
        for c in &self.channels {
            let delay = c.delay.map_or_else(String::new, |d| {
                format!(
                    ", delay p50 {:.2} ms, p99 {:.2} ms",
                    d.p50_ns as f64 / 1e6,
                    d.p99_ns as f64 / 1e6
                )
            });
            lines.push(format!(
                "{:<22} {:>7} messages {:>8.1} Hz {:>9.1} kB/s{delay}",
                c.topic, c.messages, c.rate_hz, c.kb_per_s
            ));
        }
        lines.join("\n")
    }
}

fn address(url: &str) -> anyhow::Result<SocketAddr> {
    let rest = url
        .strip_prefix("ws://")
        .ok_or_else(|| anyhow!("{url}: not a ws:// URL"))?;
    let host_port = rest.split('/').next().unwrap_or(rest);
    host_port
        .to_socket_addrs()
        .map_err(|e| anyhow!("{url}: {e}"))?
        .next()
        .ok_or_else(|| anyhow!("{url}: no address"))
}

fn connect(url: &str) -> Result<WebSocket<TcpStream>, CliError> {
    let addr = address(url)?;
    let mut request = url
        .into_client_request()
        .map_err(|e| anyhow!("{url}: {e}"))?;
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(3)).map_err(|e| {
        CliError::Unreachable(format!("{url}: {e} (is `rexarm foxglove` running?)"))
    })?;
    stream
        .set_read_timeout(Some(Duration::from_millis(200)))
        .map_err(|e| anyhow!("{url}: {e}"))?;
    let (ws, _) = tungstenite::client(request, stream)
        .map_err(|e| CliError::Unreachable(format!("{url}: WebSocket handshake: {e}")))?;
    Ok(ws)
}

fn timed_out(e: &WsError) -> bool {
    matches!(e, WsError::Io(io) if matches!(io.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut))
}

/// `rexarm watch`.
pub fn watch(args: &WatchArgs) -> Result<String, CliError> {
    if !(args.seconds > 0.0 && args.seconds <= 86_400.0) {
        return Err(anyhow!("--seconds {}: outside (0, 86400]", args.seconds).into());
    }
    let url = &args.url;
    let mut ws = connect(url)?;
    let mut server = String::new();
    let mut topics: BTreeMap<u64, String> = BTreeMap::new();
    let deadline = Instant::now() + Duration::from_secs(5);
    while topics.is_empty() {
        if Instant::now() > deadline {
            return Err(CliError::Unreachable(format!(
                "{url}: no channel advertised within 5 s"
            )));
        }
        let text = match ws.read() {
            Ok(Message::Text(t)) => t,
            Ok(_) => continue,
            Err(e) if timed_out(&e) => continue,
            Err(e) => return Err(CliError::Unreachable(format!("{url}: {e}"))),
        };
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| anyhow!("{url}: a bad message: {e}"))?;
        match v["op"].as_str() {
            Some("serverInfo") => server = v["name"].as_str().unwrap_or("").to_owned(),
            Some("advertise") => {
                for c in v["channels"].as_array().into_iter().flatten() {
                    if let (Some(id), Some(topic)) = (c["id"].as_u64(), c["topic"].as_str())
                        && (args.topics.is_empty() || args.topics.iter().any(|t| t == topic))
                    {
                        topics.insert(id, topic.to_owned());
                    }
                }
            }
            _ => {}
        }
    }
    for want in &args.topics {
        if !topics.values().any(|t| t == want) {
            return Err(anyhow!("--topics {want}: not advertised by {url}").into());
        }
    }
    let subscriptions: Vec<serde_json::Value> = topics
        .keys()
        .map(|id| serde_json::json!({"id": id, "channelId": id}))
        .collect();
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::Text(subscribe.to_string().into()))
        .map_err(|e| CliError::Unreachable(format!("{url}: subscribing: {e}")))?;
    let mut tallies: BTreeMap<String, Tally> = topics
        .values()
        .map(|t| (t.clone(), Tally::default()))
        .collect();
    let start = Instant::now();
    let length = Duration::from_secs_f64(args.seconds);
    while start.elapsed() < length {
        match ws.read() {
            Ok(Message::Binary(b)) if b.len() >= 13 && b[0] == MESSAGE_DATA => {
                let received = now_ns();
                let id = u32::from_le_bytes([b[1], b[2], b[3], b[4]]);
                let mut log = [0u8; 8];
                log.copy_from_slice(&b[5..13]);
                if let Some(topic) = topics.get(&u64::from(id))
                    && let Some(t) = tallies.get_mut(topic)
                {
                    t.add(b.len() - 13, u64::from_le_bytes(log), received);
                }
            }
            Ok(Message::Close(_)) => {
                return Err(CliError::Unreachable(format!(
                    "{url}: the server closed the connection after {:.1} s",
                    start.elapsed().as_secs_f64()
                )));
            }
            Ok(_) => {}
            Err(e) if timed_out(&e) => {}
            Err(e) => return Err(CliError::Unreachable(format!("{url}: {e}"))),
        }
    }
    let _ = ws.close(None);
    let report = WatchReport::of(url, &server, start.elapsed().as_secs_f64(), tallies);
    if args.json {
        serde_json::to_string_pretty(&report)
            .map_err(|e| CliError::Input(anyhow!("the report as JSON: {e}")))
    } else {
        Ok(report.text())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn a_report_gives_rates_bandwidth_and_delays() {
        let mut t = Tally::default();
        for i in 0..100u64 {
            t.add(1000, 1_000_000 * i, 1_000_000 * i + 200_000 + i * 1_000);
        }
        let r = WatchReport::of("ws://x", "s", 2.0, BTreeMap::from([("/a".to_owned(), t)]));
        let c = &r.channels[0];
        assert_eq!(c.messages, 100);
        assert!((c.rate_hz - 50.0).abs() < 1e-9);
        assert!((c.kb_per_s - 50.0).abs() < 1e-9);
        let d = c.delay.unwrap();
        assert_eq!((d.min_ns, d.p50_ns, d.max_ns), (200_000, 249_000, 299_000));
        assert!(r.text().contains("/a"), "{}", r.text());
    }

    #[test]
    fn a_log_time_ahead_of_the_clock_counts_as_no_delay() {
        let mut t = Tally::default();
        t.add(1, 2_000, 1_000);
        assert_eq!(t.delays_ns, vec![0]);
    }

    #[test]
    fn only_ws_urls_are_taken() {
        assert!(address("http://127.0.0.1:1").is_err());
        assert_eq!(
            address("ws://127.0.0.1:8765/").unwrap(),
            "127.0.0.1:8765".parse().unwrap()
        );
    }
}
