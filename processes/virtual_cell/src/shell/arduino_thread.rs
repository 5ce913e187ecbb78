//! The Arduino thread: watches the gripper pty for a driver opening and closing it, feeds the
//! [`VirtualArduino`] core, writes its answers.
//!
//! An open resets the board only when DTR rises: the first open, or one after a close with HUPCL
//! set in the port's termios (which drops DTR on a real port). The thread reads HUPCL off the
//! master side after a close: what the closer left, which the pty keeps. When a close and the
//! next open come in one batch of events (a reopen within microseconds), the new opener may
//! have changed the flag already, so the close counts as HUPCL set if either the flag now or
//! the last value seen while the closer had the port (sampled every pass, at most [`POLL_NS`]
//! apart) says so. Only a closer that sets the flag within that last pass and a new opener
//! that clears it before the thread looks can fool this; a restart takes milliseconds.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context as _;

use super::Shared;
use super::pty::{OpenEvents, OpenWatch, Pty, Readiness, poll_fds};
use super::time::monotonic_ns;
use crate::arduino::VirtualArduino;

/// How often a closed port is checked for an opener, and the longest wait, ns.
const POLL_NS: u64 = 2_000_000;

/// What the Arduino thread needs.
#[derive(Debug)]
pub struct ArduinoThread {
    /// The core.
    pub arduino: VirtualArduino,
    /// The gripper pty.
    pub pty: Pty,
    /// Opens of the pty's slave, watched from before `ports.toml` names it, so a driver that
    /// opens the port the moment the file appears still resets the board.
    pub watch: OpenWatch,
    /// Set by SIGUSR2: stall the sketch for `hang_ns`.
    pub hang_request: Arc<AtomicBool>,
    /// How long a stall lasts, ns.
    pub hang_ns: u64,
    /// Set by SIGINT / SIGTERM.
    pub shutdown: Arc<AtomicBool>,
    /// Where the pump state is published.
    pub shared: Shared,
}

/// Opens and closes, told to the core in the order they happened.
fn take_open_events(
    arduino: &mut VirtualArduino,
    pty: &Pty,
    events: OpenEvents,
    hupcl_while_open: bool,
    now: u64,
) -> anyhow::Result<()> {
    let hupcl_now = || pty.hupcl().context("reading the gripper port's termios");
    if events.closed_before_open {
        // Reopened already: the closer's flag is the last one seen while it had the port, or
        // what it left if it set the flag after that sample (the new opener keeps it until it
        // changes it).
        let hupcl = if events.fresh_open {
            hupcl_while_open || hupcl_now()?
        } else {
            hupcl_now()?
        };
        arduino.port_closed(hupcl);
        tracing::debug!(hupcl, "gripper port closed");
    }
    let opened = |arduino: &mut VirtualArduino| {
        if arduino.port_opened(now) {
            tracing::info!("gripper port opened: DTR rose, the Arduino resets");
        } else {
            tracing::info!("gripper port opened: DTR stayed up, the Arduino runs on");
        }
    };
    if events.fresh_open {
        opened(arduino);
    }
    if events.closed_after_open {
        arduino.port_closed(hupcl_now()?);
        if events.open_now {
            opened(arduino);
        }
    }
    Ok(())
}

impl ArduinoThread {
    /// Runs until shutdown.
    pub fn run(mut self) -> anyhow::Result<()> {
        let mut open = false;
        let mut hupcl_while_open = true;
        let mut buf = [0u8; 256];
        let mut out: Vec<u8> = Vec::with_capacity(64);
        while !self.shutdown.load(Ordering::Relaxed) {
            let timeout = self
                .arduino
                .next_event_ns()
                .map_or(POLL_NS, |t| t.saturating_sub(monotonic_ns()).min(POLL_NS));
            // With no opener the master reports a hang-up all the time: wait on the watch only.
            let readable = if open {
                let [_, master] = poll_fds([self.watch.raw_fd(), self.pty.raw_fd()], timeout)
                    .context("waiting on the gripper port")?;
                master & libc::POLLIN != 0
            } else {
                poll_fds([self.watch.raw_fd()], timeout).context("waiting on the gripper port")?;
                false
            };
            let now = monotonic_ns();
            if self.hang_request.swap(false, Ordering::Relaxed) {
                tracing::warn!(
                    hang_ms = self.hang_ns / 1_000_000,
                    pump_on = self.arduino.pump_on(),
                    "SIGUSR2: the Arduino's sketch stalls"
                );
                self.arduino.hang(now, self.hang_ns);
            }
            let events = self
                .watch
                .drain()
                .context("reading the gripper port's open events")?;
            take_open_events(&mut self.arduino, &self.pty, events, hupcl_while_open, now)?;
            open = events.open_now;
            if open {
                hupcl_while_open = self
                    .pty
                    .hupcl()
                    .context("reading the gripper port's termios")?;
            }
            out.clear();
            if readable || (open && self.pty.wait(0)? == Readiness::Readable) {
                let n = self
                    .pty
                    .read(&mut buf)
                    .context("reading the gripper port")?;
                self.arduino
                    .receive(now, buf.get(..n).unwrap_or_default(), &mut out);
            }
            self.arduino.poll(now, &mut out);
            if open
                && !out.is_empty()
                && let Err(e) = self.pty.write_all(&out)
            {
                tracing::debug!("gripper write failed: {e}");
            }
            self.publish(now);
        }
        Ok(())
    }

    fn publish(&self, now: u64) {
        if let Ok(mut s) = self.shared.lock() {
            s.pump_on = self.arduino.pump_on();
            s.cup_holds = self.arduino.cup_holds(now);
            s.cup_release_ns = self.arduino.cup_release_ns();
            s.pump_off_ns = self.arduino.pump_off_since_ns();
        }
    }
}
