//! The bus thread: reads the servo bus pty, feeds the [`VirtualBus`] core, writes each reply at
//! its due time (sleeping, then spinning the last [`SPIN_NS`]), advances the joints at least
//! every millisecond, and plays the bus outages.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context as _;
use rt_config::{RealtimeConfig, SchedPolicy, realtime};

use super::Shared;
use super::pty::{Pty, Readiness, point_symlink};
use super::time::{SPIN_NS, monotonic_ns};
use crate::bus::{Reply, VirtualBus};

/// Longest wait between two motion updates, ns.
const IDLE_NS: u64 = 1_000_000;

/// What the bus thread needs.
#[derive(Debug)]
pub struct BusThread {
    /// The set's services (the heartbeat's).
    pub names: shared_types::services::ServiceNames,
    /// The core.
    pub bus: VirtualBus,
    /// The current pty (None during an outage).
    pub pty: Option<Pty>,
    /// `DIR/servo_bus.tty`.
    pub link: PathBuf,
    /// How long an outage lasts, ns.
    pub outage_ns: u64,
    /// A scheduled outage, CLOCK_MONOTONIC ns.
    pub outage_at_ns: Option<u64>,
    /// Set by SIGUSR1.
    pub outage_request: Arc<AtomicBool>,
    /// Set by SIGINT / SIGTERM.
    pub shutdown: Arc<AtomicBool>,
    /// Where the joints are published.
    pub shared: Shared,
    /// Realtime settings for this thread (None: leave it alone).
    pub realtime: Option<RealtimeConfig>,
}

/// The realtime settings of the bus thread: SCHED_FIFO at `priority` on a core other than the
/// servo loop's (`servo_core`); no mlockall (that is per process, and the servo loop's job).
pub fn bus_realtime(servo_core: usize, priority: i64, period_us: u32) -> Option<RealtimeConfig> {
    if priority <= 0 {
        return None;
    }
    let core = realtime::allowed_cores()
        .into_iter()
        .find(|c| *c != servo_core)
        .unwrap_or(servo_core);
    Some(RealtimeConfig {
        core,
        policy: SchedPolicy::Fifo,
        priority,
        mlockall: false,
        period_us,
    })
}

impl BusThread {
    /// Runs until shutdown.
    pub fn run(mut self) -> anyhow::Result<()> {
        if let Some(rt) = &self.realtime {
            let report = realtime::apply(rt);
            for w in report.warnings() {
                tracing::warn!("bus thread: {w}");
            }
            tracing::info!("bus thread: {report}");
        }
        let mut replies: Vec<Reply> = Vec::with_capacity(64);
        let mut pending: Vec<Reply> = Vec::with_capacity(64);
        let mut buf = [0u8; 1024];
        let mut outage_until: Option<u64> = None;
        let mut peer = false;
        let mut last_idle = 0u64;
        // The bus is the cell's main loop (the servos the servo loop talks to): it beats, so a
        // hung bus falls silent even while the other threads run.
        let node = proc_shell::node_with_signals(iceoryx2::prelude::SignalHandlingMode::Disabled)
            .context("bus thread")?;
        let heartbeat =
            proc_shell::Heartbeat::open(&node, &self.names, shared_types::ProcessKind::VirtualCell)
                .context("bus thread")?;
        let mut loops = 0u64;
        while !self.shutdown.load(Ordering::Relaxed) {
            loops += 1;
            heartbeat.tick(loops);
            if self.outages(monotonic_ns(), &mut outage_until)? {
                pending.clear();
                peer = false;
            }
            let Some(pty) = self.pty.as_mut() else {
                std::thread::sleep(std::time::Duration::from_millis(1));
                self.idle(monotonic_ns());
                continue;
            };
            write_due(pty, &mut pending);
            let now = monotonic_ns();
            let timeout = match pending.first() {
                Some(r) if r.due_ns.saturating_sub(now) <= SPIN_NS => {
                    // Close: spin to it and write it at the top of the loop.
                    while monotonic_ns() < r.due_ns {
                        std::hint::spin_loop();
                    }
                    continue;
                }
                Some(r) => r.due_ns - now - SPIN_NS,
                None => IDLE_NS.saturating_sub(now.saturating_sub(last_idle)),
            };
            match pty.wait(timeout).context("waiting on the servo bus")? {
                Readiness::Readable => {
                    let n = pty.read(&mut buf).context("reading the servo bus")?;
                    let at = monotonic_ns();
                    if n == 0 {
                        tracing::trace!(dropped = pending.len(), "read EOF");
                        pending.clear();
                        continue;
                    }
                    if !peer {
                        peer = true;
                        tracing::debug!("servo bus: a driver is talking");
                    }
                    replies.clear();
                    self.bus
                        .receive(at, buf.get(..n).unwrap_or_default(), &mut replies);
                    tracing::trace!(
                        n,
                        took_us = (monotonic_ns() - at) / 1000,
                        replies = replies.len(),
                        "received"
                    );
                    for r in replies.drain(..) {
                        let at = pending.partition_point(|p| p.due_ns <= r.due_ns);
                        pending.insert(at, r);
                    }
                    continue;
                }
                Readiness::NoPeer => {
                    tracing::trace!(dropped = pending.len(), "no peer");
                    if peer {
                        peer = false;
                        tracing::debug!("servo bus: the driver closed the port");
                    }
                    pending.clear();
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                Readiness::Timeout => {}
            }
            // Motion and the snapshot, when no reply is about to fall due.
            let now = monotonic_ns();
            if now.saturating_sub(last_idle) >= IDLE_NS
                && pending.first().is_none_or(|r| r.due_ns > now + 2 * SPIN_NS)
            {
                self.idle(now);
                last_idle = now;
            }
        }
        Ok(())
    }

    /// Cuts the bus on request (SIGUSR1 or the schedule) and reopens it when the outage is over.
    /// Returns whether the port changed (replies in flight are then lost).
    fn outages(&mut self, now: u64, outage_until: &mut Option<u64>) -> anyhow::Result<bool> {
        let scheduled = self.outage_at_ns.is_some_and(|t| now >= t);
        if self.outage_request.swap(false, Ordering::Relaxed) || scheduled {
            self.outage_at_ns = None;
            if self.pty.take().is_some() {
                self.bus.link_lost();
                *outage_until = Some(now + self.outage_ns);
                tracing::warn!(
                    outage_ms = self.outage_ns / 1_000_000,
                    "bus outage: port closed"
                );
                return Ok(true);
            }
        }
        if let Some(until) = *outage_until
            && now >= until
        {
            let pty = Pty::open().context("reopening the servo bus pseudo-terminal")?;
            point_symlink(&self.link, pty.slave_path())
                .with_context(|| format!("re-pointing {}", self.link.display()))?;
            tracing::info!(port = %pty.slave_path().display(), "bus outage over: port reopened");
            self.pty = Some(pty);
            *outage_until = None;
            return Ok(true);
        }
        Ok(false)
    }

    /// Advances the joints to `now` and publishes them (never blocking on the lock).
    fn idle(&mut self, now: u64) {
        self.bus.advance(now);
        if let Ok(mut s) = self.shared.try_lock() {
            self.bus.set_payload(s.payload);
            self.bus.set_support(s.support);
            // The pump and cup fields are the Arduino thread's: left as they are.
            let bus = &self.bus;
            s.stamp_ns = bus.now_ns();
            s.joint_rad = bus.joint_positions_rad();
            s.servo_rad = bus.servo_positions_rad();
            s.torque_enabled = bus.torque_enabled();
            s.hand_active = bus.hand_active();
        }
    }
}

/// Writes the replies whose time has come, in order.
fn write_due(pty: &mut Pty, pending: &mut Vec<Reply>) {
    while let Some(first) = pending.first() {
        if first.due_ns > monotonic_ns() {
            break;
        }
        let reply = pending.remove(0);
        let late_ns = monotonic_ns().saturating_sub(reply.due_ns);
        tracing::trace!(late_us = late_ns / 1000, id = reply.id, "reply written");
        if let Err(e) = pty.write_all(reply.as_bytes()) {
            tracing::debug!("bus write failed: {e}");
        }
    }
}
