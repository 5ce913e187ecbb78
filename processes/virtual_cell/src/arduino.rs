//! The gripper's Arduino: the firmware contract of `rexarm-cell.md`, pure (times come in).
//!
//! - Opening the port resets the board when DTR rises (an Uno's auto-reset): the pump stops,
//!   input is lost while it boots, then it prints `READY\n`. DTR rises on the first open after
//!   power-up, and on an open after a close that dropped it, which Linux does when the port's
//!   termios has HUPCL set (the default of a USB serial port). A driver that clears HUPCL
//!   leaves DTR up when it closes (or dies), so its next open finds the board running, pump and
//!   all.
//! - `'1'` turns the pump on, `'0'` off (the state changes only when the command differs from it);
//!   `'?'` answers `'1'` or `'0'` and `'\n'`; any other byte is ignored.
//! - Releasing is slow: the cup holds a block for the release delay after the pump stops.
//! - The sketch can stall (a fault injected for tests: a blocking call, a wedged USB-serial
//!   chip): for a while the board answers nothing and drops what it is sent, and the pump's pin
//!   keeps its level, so a block on the cup stays there. It then runs on, with no reset and no
//!   `READY`.

/// Where the board is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Reset (port opened) and booting until the given time, ns.
    Booting {
        /// When `READY` is printed.
        ready_at_ns: u64,
    },
    /// Running the sketch.
    Running,
    /// The sketch stalls until the given time, ns: silent, input lost, the pump as it was.
    Hung {
        /// When it runs again.
        until_ns: u64,
    },
}

/// The virtual Arduino.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VirtualArduino {
    boot_ns: u64,
    release_delay_ns: u64,
    phase: Phase,
    pump_on: bool,
    /// When the pump last stopped, ns.
    pump_off_since_ns: Option<u64>,
    lost_bytes: u64,
    /// A stall asked for while booting, ns: it starts when the boot ends.
    hang_after_boot_ns: Option<u64>,
    /// DTR is down, so the next open raises it and resets the board: never opened since
    /// power-up, or the last close had HUPCL set.
    reset_on_open: bool,
}

/// The board's reply text.
pub const READY: &[u8] = b"READY\n";

impl VirtualArduino {
    /// A powered board that has finished booting long ago, pump off.
    pub fn new(boot_ms: u32, release_delay_ms: u32) -> Self {
        Self {
            boot_ns: u64::from(boot_ms) * 1_000_000,
            release_delay_ns: u64::from(release_delay_ms) * 1_000_000,
            phase: Phase::Running,
            pump_on: false,
            pump_off_since_ns: None,
            lost_bytes: 0,
            hang_after_boot_ns: None,
            reset_on_open: true,
        }
    }

    /// The port was opened at `now_ns` (by a first opener). If DTR was down (the first open, or
    /// the last close had HUPCL set) the board resets (pump off) and boots, and this returns
    /// `true`; otherwise it keeps running as it was.
    pub fn port_opened(&mut self, now_ns: u64) -> bool {
        if !self.reset_on_open {
            return false;
        }
        self.reset_on_open = false;
        if self.pump_on {
            self.pump_off_since_ns = Some(now_ns);
        }
        self.pump_on = false;
        self.hang_after_boot_ns = None;
        self.phase = Phase::Booting {
            ready_at_ns: now_ns.saturating_add(self.boot_ns),
        };
        true
    }

    /// The last opener closed the port, with the port's termios flag HUPCL as `hupcl`: set, the
    /// close drops DTR and the next open resets the board; clear, DTR stays up and it does not.
    /// The board itself runs on either way.
    pub fn port_closed(&mut self, hupcl: bool) {
        self.reset_on_open = hupcl;
    }

    /// The sketch stalls from `now_ns` for `for_ns` (a board booting finishes its boot first:
    /// the stall starts then). A stall while stalled extends it.
    pub fn hang(&mut self, now_ns: u64, for_ns: u64) {
        match self.phase {
            Phase::Booting { .. } => {
                self.hang_after_boot_ns = Some(self.hang_after_boot_ns.unwrap_or(0).max(for_ns));
            }
            Phase::Running => {
                self.phase = Phase::Hung {
                    until_ns: now_ns.saturating_add(for_ns),
                };
            }
            Phase::Hung { until_ns } => {
                self.phase = Phase::Hung {
                    until_ns: until_ns.max(now_ns.saturating_add(for_ns)),
                };
            }
        }
    }

    /// Bytes from the host at `now_ns`; the board's answers are appended to `out`. Bytes that
    /// arrive while it boots or stalls are lost.
    pub fn receive(&mut self, now_ns: u64, bytes: &[u8], out: &mut Vec<u8>) {
        self.poll(now_ns, out);
        if let Phase::Booting { .. } | Phase::Hung { .. } = self.phase {
            self.lost_bytes += bytes.len() as u64;
            return;
        }
        for &b in bytes {
            match b {
                b'1' if !self.pump_on => {
                    self.pump_on = true;
                    self.pump_off_since_ns = None;
                }
                b'0' if self.pump_on => {
                    self.pump_on = false;
                    self.pump_off_since_ns = Some(now_ns);
                }
                b'?' => out.extend_from_slice(if self.pump_on { b"1\n" } else { b"0\n" }),
                _ => {}
            }
        }
    }

    /// Lets time pass: prints `READY\n` into `out` when the boot ends by `now_ns`, and ends a
    /// stall that is over (silently).
    pub fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        if let Phase::Booting { ready_at_ns } = self.phase
            && now_ns >= ready_at_ns
        {
            self.phase = Phase::Running;
            out.extend_from_slice(READY);
            if let Some(for_ns) = self.hang_after_boot_ns.take() {
                self.phase = Phase::Hung {
                    until_ns: ready_at_ns.saturating_add(for_ns),
                };
            }
        }
        if let Phase::Hung { until_ns } = self.phase
            && now_ns >= until_ns
        {
            self.phase = Phase::Running;
        }
    }

    /// When [`poll`](Self::poll) next has something to do, ns.
    pub fn next_event_ns(&self) -> Option<u64> {
        match self.phase {
            Phase::Booting { ready_at_ns } => Some(ready_at_ns),
            Phase::Hung { until_ns } => Some(until_ns),
            Phase::Running => None,
        }
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The pump's state.
    pub fn pump_on(&self) -> bool {
        self.pump_on
    }

    /// Whether the cup holds a block at `now_ns`: the pump runs, or it stopped less than the
    /// release delay ago.
    pub fn cup_holds(&self, now_ns: u64) -> bool {
        self.pump_on
            || self
                .pump_off_since_ns
                .is_some_and(|t| now_ns < t.saturating_add(self.release_delay_ns))
    }

    /// When the cup lets go after the pump stopped (the stop plus the release delay), ns;
    /// `None` while the pump runs or if it never ran. With [`pump_on`](Self::pump_on) it gives
    /// [`cup_holds`](Self::cup_holds) at any later moment, which the world needs at its own
    /// (slightly earlier) time.
    pub fn cup_release_ns(&self) -> Option<u64> {
        if self.pump_on {
            return None;
        }
        self.pump_off_since_ns
            .map(|t| t.saturating_add(self.release_delay_ns))
    }

    /// When the pump last stopped, ns; `None` while it runs or if it never ran.
    pub fn pump_off_since_ns(&self) -> Option<u64> {
        if self.pump_on {
            None
        } else {
            self.pump_off_since_ns
        }
    }

    /// Bytes lost while booting or stalled.
    pub fn lost_bytes(&self) -> u64 {
        self.lost_bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn boots_loses_input_then_says_ready() {
        let mut a = VirtualArduino::new(1500, 350);
        let mut out = Vec::new();
        a.port_opened(10 * MS);
        assert_eq!(a.next_event_ns(), Some(1510 * MS));
        a.receive(100 * MS, b"1?", &mut out);
        assert!(out.is_empty() && !a.pump_on());
        assert_eq!(a.lost_bytes(), 2);
        a.poll(1509 * MS, &mut out);
        assert!(out.is_empty());
        a.poll(1510 * MS, &mut out);
        assert_eq!(out, READY);
        assert_eq!(a.phase(), Phase::Running);
        out.clear();
        a.receive(1600 * MS, b"?1?x0?", &mut out);
        assert_eq!(out, b"0\n1\n0\n");
    }

    #[test]
    fn release_delay_holds_the_block_after_the_pump_stops() {
        let mut a = VirtualArduino::new(0, 350);
        let mut out = Vec::new();
        assert_eq!(a.cup_release_ns(), None);
        a.receive(0, b"1", &mut out);
        assert!(a.cup_holds(5 * MS));
        assert_eq!(a.cup_release_ns(), None);
        // A repeated '1' changes nothing; '0' starts the release.
        a.receive(100 * MS, b"1", &mut out);
        a.receive(200 * MS, b"0", &mut out);
        assert!(!a.pump_on());
        assert!(a.cup_holds(549 * MS));
        assert!(!a.cup_holds(550 * MS));
        assert_eq!(a.cup_release_ns(), Some(550 * MS));
        // A repeated '0' does not restart the delay.
        a.receive(300 * MS, b"0", &mut out);
        assert!(!a.cup_holds(550 * MS));
        assert!(out.is_empty());
        // The first open resets the board, which stops the pump.
        a.receive(600 * MS, b"1", &mut out);
        assert!(a.port_opened(700 * MS));
        assert!(!a.pump_on() && a.cup_holds(1049 * MS) && !a.cup_holds(1050 * MS));
    }

    /// A board opened once, booted, pump on.
    fn running_with_the_pump_on() -> VirtualArduino {
        let mut a = VirtualArduino::new(1500, 350);
        let mut out = Vec::new();
        assert!(a.port_opened(0));
        a.poll(1500 * MS, &mut out);
        a.receive(1600 * MS, b"1?", &mut out);
        assert_eq!(out, b"READY\n1\n");
        a
    }

    #[test]
    fn an_open_after_a_close_with_hupcl_resets_the_board() {
        let mut a = running_with_the_pump_on();
        a.port_closed(true);
        // Closing alone changes nothing: DTR falling does not reset an Uno, rising does.
        assert!(a.pump_on() && a.phase() == Phase::Running);
        assert!(a.port_opened(2000 * MS));
        assert!(!a.pump_on());
        assert_eq!(
            a.phase(),
            Phase::Booting {
                ready_at_ns: 3500 * MS
            }
        );
        assert_eq!(a.cup_release_ns(), Some(2350 * MS));
    }

    #[test]
    fn an_open_after_a_close_without_hupcl_finds_the_pump_as_it_was() {
        let mut a = running_with_the_pump_on();
        a.port_closed(false);
        assert!(!a.port_opened(2000 * MS), "DTR stayed up: no reset");
        assert!(a.pump_on() && a.phase() == Phase::Running);
        let mut out = Vec::new();
        a.receive(2001 * MS, b"?", &mut out);
        assert_eq!(out, b"1\n", "answers at once: nothing is lost to a boot");
        // Again and again (a servo loop killed and restarted), then one close with HUPCL.
        for i in 0..3 {
            a.port_closed(false);
            assert!(!a.port_opened((3000 + i) * MS));
        }
        a.port_closed(true);
        assert!(a.port_opened(4000 * MS) && !a.pump_on());
    }

    #[test]
    fn a_stalled_sketch_is_silent_keeps_its_pump_and_runs_on_without_a_reset() {
        let mut a = running_with_the_pump_on();
        let mut out = Vec::new();
        a.hang(2000 * MS, 3000 * MS);
        assert_eq!(a.next_event_ns(), Some(5000 * MS));
        a.receive(2500 * MS, b"?0?", &mut out);
        assert!(out.is_empty(), "stalled, it said {out:?}");
        assert!(
            a.pump_on() && a.cup_holds(4999 * MS),
            "the pin keeps its level"
        );
        assert_eq!(a.lost_bytes(), 3);
        // A second stall while stalled extends it.
        a.hang(3000 * MS, 2500 * MS);
        a.poll(5000 * MS, &mut out);
        assert!(matches!(a.phase(), Phase::Hung { .. }));
        a.poll(5500 * MS, &mut out);
        assert_eq!(a.phase(), Phase::Running);
        assert!(out.is_empty(), "no READY: the board did not reset");
        a.receive(5501 * MS, b"?", &mut out);
        assert_eq!(out, b"1\n");
    }

    #[test]
    fn a_stall_asked_for_while_booting_starts_after_the_boot() {
        let mut a = VirtualArduino::new(1500, 350);
        let mut out = Vec::new();
        assert!(a.port_opened(0));
        a.hang(100 * MS, 1000 * MS);
        a.poll(1500 * MS, &mut out);
        assert_eq!(out, READY);
        assert_eq!(
            a.phase(),
            Phase::Hung {
                until_ns: 2500 * MS
            }
        );
        out.clear();
        a.receive(2000 * MS, b"?", &mut out);
        assert!(out.is_empty());
        a.receive(2500 * MS, b"?", &mut out);
        assert_eq!(out, b"0\n");
    }

    /// One thing that can happen to the board.
    #[derive(Debug, Clone)]
    enum Event {
        Bytes(u64, Vec<u8>),
        Poll(u64),
        Open(u64),
        Close(bool),
        Hang(u64, u64),
    }

    fn time() -> impl proptest::strategy::Strategy<Value = u64> {
        use proptest::prelude::*;
        prop_oneof![0..5_000 * MS, Just(u64::MAX), any::<u64>()]
    }

    fn event() -> impl proptest::strategy::Strategy<Value = Event> {
        use proptest::prelude::*;
        let byte = prop_oneof![
            4 => proptest::sample::select(&b"01?\n\r"[..]),
            1 => any::<u8>()
        ];
        prop_oneof![
            4 => (time(), proptest::collection::vec(byte, 0..40))
                .prop_map(|(t, b)| Event::Bytes(t, b)),
            1 => time().prop_map(Event::Poll),
            1 => time().prop_map(Event::Open),
            1 => proptest::bool::ANY.prop_map(Event::Close),
            1 => (time(), time()).prop_map(|(t, d)| Event::Hang(t, d)),
        ]
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config {
            cases: 2_000,
            failure_persistence: None,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x4057_11E5),
            ..proptest::test_runner::Config::default()
        })]

        /// The command parser on hostile input (any bytes, at any time, with opens and closes
        /// in between, times up to `u64::MAX`): no panic; booting, it says nothing and its pump
        /// stays off; running, it does what the contract says byte by byte, `READY` aside.
        #[test]
        fn any_bytes_at_any_time_are_obeyed_or_ignored(
            events in proptest::collection::vec(event(), 0..60),
        ) {
            let mut a = VirtualArduino::new(1500, 350);
            let mut out = Vec::new();
            for event in events {
                out.clear();
                match event {
                    Event::Bytes(t, bytes) => {
                        let mut pump = a.pump_on();
                        a.receive(t, &bytes, &mut out);
                        let said = out.strip_prefix(READY).unwrap_or(&out);
                        if a.phase() == Phase::Running {
                            // The firmware contract, byte by byte, as the reference.
                            let mut want = Vec::new();
                            for &b in &bytes {
                                match b {
                                    b'1' => pump = true,
                                    b'0' => pump = false,
                                    b'?' => want.extend_from_slice(if pump { b"1\n" } else { b"0\n" }),
                                    _ => {}
                                }
                            }
                            proptest::prop_assert_eq!(said, &want[..]);
                        } else {
                            proptest::prop_assert!(said.is_empty(), "not running, said {out:?}");
                        }
                        proptest::prop_assert_eq!(a.pump_on(), pump);
                    }
                    Event::Poll(t) => {
                        a.poll(t, &mut out);
                        proptest::prop_assert!(out.is_empty() || out == READY);
                    }
                    Event::Open(t) => {
                        let _ = a.port_opened(t);
                    }
                    Event::Close(hupcl) => a.port_closed(hupcl),
                    Event::Hang(t, d) => {
                        let pump = a.pump_on();
                        a.hang(t, d);
                        proptest::prop_assert_eq!(a.pump_on(), pump);
                    }
                }
                if a.pump_on() {
                    proptest::prop_assert_eq!(a.cup_release_ns(), None);
                }
            }
        }
    }
}
