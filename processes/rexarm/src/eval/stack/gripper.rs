//! The servo loop's gripper driver thread (`servo_loop::gripper`), replayed on the virtual clock
//! against the virtual Arduino's byte contract.
//!
//! The thread's protocol, step for step: open the port (the board resets), wait for `READY` up
//! to `[gripper] ready_timeout_ms`; then forever: write the wanted state (`'1'`/`'0'`) if there
//! is one, write `'?'` and read lines until `1`/`0` (reported `Confirmed`), `READY` (the board
//! rebooted: reported `Ready`, start over at once) or `[gripper] answer_timeout_ms` (`Silent`);
//! then wait for requests up to the poll interval (250 ms), taking the newest queued. Every byte
//! takes its wire time at the gripper's baud each way; requests go through a channel of 16.

use std::collections::VecDeque;

use dynamixel::model::wire_time_ns;
use servo_loop::core::GripperEvent;
use virtual_cell::arduino::VirtualArduino;

/// The driver's poll interval (`GripperSettings::from_config`), ns.
pub const POLL_NS: u64 = 250_000_000;
/// Requests the driver's channel holds (`servo_loop::gripper`).
const CHANNEL_CAPACITY: usize = 16;
/// Lines longer than this are garbage (`servo_loop::gripper`).
const MAX_LINE: usize = 64;

/// Where the driver thread is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Waiting for `READY` after opening the port, until the deadline.
    WaitReady { deadline_ns: u64 },
    /// About to write the wanted state and `'?'`.
    Serve,
    /// Waiting for the answer to `'?'`, until the deadline.
    Query { deadline_ns: u64 },
    /// Waiting for requests until the poll is due.
    Wait { until_ns: u64 },
}

/// The gripper driver and the board, on one virtual clock.
#[derive(Debug)]
pub struct GripperLink {
    arduino: VirtualArduino,
    byte_ns: u64,
    ready_timeout_ns: u64,
    answer_timeout_ns: u64,
    state: State,
    wanted: Option<bool>,
    requests: VecDeque<bool>,
    /// Bytes from the board and when each reaches the driver.
    inbox: VecDeque<(u64, u8)>,
    line: Vec<u8>,
    scratch: Vec<u8>,
    events: Vec<GripperEvent>,
}

impl GripperLink {
    /// The driver opens the port at `now_ns` (resetting `arduino`, which boots).
    pub fn open(
        mut arduino: VirtualArduino,
        gripper: &rt_config::GripperConfig,
        now_ns: u64,
    ) -> Self {
        arduino.port_opened(now_ns);
        let ms = |v: u32| u64::from(v) * 1_000_000;
        Self {
            arduino,
            byte_ns: wire_time_ns(1, gripper.baud),
            ready_timeout_ns: ms(gripper.ready_timeout_ms),
            answer_timeout_ns: ms(gripper.answer_timeout_ms),
            state: State::WaitReady {
                deadline_ns: now_ns + ms(gripper.ready_timeout_ms),
            },
            wanted: None,
            requests: VecDeque::with_capacity(CHANNEL_CAPACITY),
            inbox: VecDeque::new(),
            line: Vec::with_capacity(MAX_LINE),
            scratch: Vec::with_capacity(16),
            events: Vec::with_capacity(8),
        }
    }

    /// The servo loop asks for the pump (`Gripper::request`): `false` when the channel is full.
    pub fn request(&mut self, on: bool) -> bool {
        if self.requests.len() >= CHANNEL_CAPACITY {
            return false;
        }
        self.requests.push_back(on);
        true
    }

    /// The board.
    pub fn arduino(&self) -> &VirtualArduino {
        &self.arduino
    }

    /// Takes the events reported since the last call (`Gripper::try_event`), oldest first.
    pub fn take_events(&mut self, out: &mut Vec<GripperEvent>) {
        out.clear();
        out.append(&mut self.events);
    }

    /// How long the board's reset waits for `READY` (for the docs and the tests), ns.
    pub fn ready_timeout_ns(&self) -> u64 {
        self.ready_timeout_ns
    }

    /// Runs the driver and the board up to `now_ns`.
    pub fn advance(&mut self, now_ns: u64) {
        self.scratch.clear();
        self.arduino.poll(now_ns, &mut self.scratch);
        self.queue_from_board(now_ns);
        // A handful of transitions at most per call (serve -> query -> wait -> serve ...).
        for _ in 0..8 {
            if !self.transition(now_ns) {
                break;
            }
        }
    }

    /// Queues the board's output (in `scratch`), each byte after the one before on the wire.
    fn queue_from_board(&mut self, at_ns: u64) {
        let start = self.inbox.back().map_or(at_ns, |(t, _)| (*t).max(at_ns));
        for (k, &b) in self.scratch.iter().enumerate() {
            self.inbox
                .push_back((start + (k as u64 + 1) * self.byte_ns, b));
        }
        self.scratch.clear();
    }

    /// Writes one byte at `now_ns`: it reaches the board a byte's wire time later.
    fn send(&mut self, now_ns: u64, at_offset: u64, byte: u8) {
        let at = now_ns + at_offset * self.byte_ns;
        self.scratch.clear();
        self.arduino.receive(at, &[byte], &mut self.scratch);
        self.queue_from_board(at);
    }

    /// The next complete line that has arrived by `now_ns`, if any (bytes read as the driver's
    /// `wait_for` reads them: `\r\n` trimmed, over-long lines dropped).
    fn next_line(&mut self, now_ns: u64) -> Option<Vec<u8>> {
        while let Some(&(t, b)) = self.inbox.front() {
            if t > now_ns {
                return None;
            }
            self.inbox.pop_front();
            match b {
                b'\n' => {
                    let line = self.line.strip_suffix(b"\r").unwrap_or(&self.line).to_vec();
                    self.line.clear();
                    return Some(line);
                }
                b if self.line.len() < MAX_LINE => self.line.push(b),
                _ => self.line.clear(),
            }
        }
        None
    }

    /// One transition of the driver at `now_ns`; `false` when it waits.
    fn transition(&mut self, now_ns: u64) -> bool {
        match self.state {
            State::WaitReady { deadline_ns } => {
                while let Some(line) = self.next_line(now_ns) {
                    if line == b"READY" {
                        self.events.push(GripperEvent::Ready);
                        self.state = State::Serve;
                        return true;
                    }
                }
                if now_ns >= deadline_ns {
                    self.state = State::Serve;
                    return true;
                }
                false
            }
            State::Serve => {
                let mut offset = 1;
                if let Some(on) = self.wanted {
                    self.send(now_ns, offset, if on { b'1' } else { b'0' });
                    offset += 1;
                }
                self.line.clear();
                self.send(now_ns, offset, b'?');
                self.state = State::Query {
                    deadline_ns: now_ns + self.answer_timeout_ns,
                };
                true
            }
            State::Query { deadline_ns } => {
                while let Some(line) = self.next_line(now_ns) {
                    match line.as_slice() {
                        b"1" | b"0" => {
                            self.events.push(GripperEvent::Confirmed(line == b"1"));
                            self.state = State::Wait {
                                until_ns: now_ns + POLL_NS,
                            };
                            return true;
                        }
                        b"READY" => {
                            self.events.push(GripperEvent::Ready);
                            self.state = State::Serve;
                            return true;
                        }
                        _ => {}
                    }
                }
                if now_ns >= deadline_ns {
                    self.events.push(GripperEvent::Silent);
                    self.state = State::Wait {
                        until_ns: now_ns + POLL_NS,
                    };
                    return true;
                }
                false
            }
            State::Wait { until_ns } => {
                if let Some(&newest) = self.requests.back() {
                    self.requests.clear();
                    self.wanted = Some(newest);
                    self.state = State::Serve;
                    return true;
                }
                if now_ns >= until_ns {
                    self.state = State::Serve;
                    return true;
                }
                false
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gripper() -> rt_config::GripperConfig {
        let cell = rt_config::CellConfig::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/cell.toml"
        ))
        .unwrap();
        cell.gripper().clone()
    }

    #[test]
    fn the_driver_waits_for_ready_then_switches_and_confirms() {
        let g = gripper();
        let mut link = GripperLink::open(VirtualArduino::new(1500, g.release_delay_ms), &g, 0);
        let mut events = Vec::new();
        let mut t = 0;
        // A request while the board boots is queued, not lost.
        assert!(link.request(true));
        let mut seen = Vec::new();
        while t < 2_000_000_000 {
            t += 1_000_000;
            link.advance(t);
            link.take_events(&mut events);
            seen.extend(events.iter().map(|e| (t, *e)));
        }
        assert_eq!(seen[0], (1_500_000_000 + 1_000_000, GripperEvent::Ready));
        // After READY: '?' (no wanted state yet) answers 0, then the queued request is taken.
        assert_eq!(seen[1].1, GripperEvent::Confirmed(false));
        assert_eq!(seen[2].1, GripperEvent::Confirmed(true));
        assert!(link.arduino().pump_on());
        assert!(seen[2].0 - seen[0].0 <= 3_000_000, "{seen:?}");
        // Then a poll every 250 ms.
        assert_eq!(seen[3].1, GripperEvent::Confirmed(true));
        assert!(seen[3].0 - seen[2].0 >= POLL_NS);
        link.request(false);
        link.advance(t + 1_000_000);
        link.advance(t + 2_000_000);
        assert!(!link.arduino().pump_on());
        assert!(link.arduino().cup_holds(t + 2_000_000), "the release delay");
    }
}
