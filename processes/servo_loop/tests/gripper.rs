//! The gripper driver against a pseudo-terminal where the test plays the Arduino (the firmware
//! contract of `docs/rexarm-cell.md`: `'1'`, `'0'`, `'?'` -> `"1\n"`/`"0\n"`, `READY\n` after a
//! reset).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};
use servo_loop::gripper::{Gripper, GripperEvent, GripperSettings};

/// The test's Arduino on the master side of a pty.
struct Board {
    path: String,
    stop: Arc<AtomicBool>,
    /// Set to make the board print READY and forget its state (a reset).
    reset: Arc<AtomicBool>,
    /// Bytes received.
    bytes: Arc<AtomicU32>,
    thread: Option<JoinHandle<()>>,
    /// The test's own slave descriptor: termios calls on it see the port the driver opened.
    slave: TTYPort,
}

impl Board {
    fn start(answers: bool, boot: Duration) -> Self {
        Self::spawn(answers, boot, true)
    }

    /// A board that was running before the port was opened (DTR stayed up): no reset, no
    /// READY, answers at once, pump on.
    fn already_running() -> Self {
        Self::spawn(true, Duration::ZERO, false)
    }

    fn spawn(answers: bool, boot: Duration, resets_on_open: bool) -> Self {
        let (mut master, slave) = TTYPort::pair().unwrap();
        let path = slave.name().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let reset = Arc::new(AtomicBool::new(false));
        let bytes = Arc::new(AtomicU32::new(0));
        let (s, r, b) = (stop.clone(), reset.clone(), bytes.clone());
        master.set_timeout(Duration::from_millis(5)).unwrap();
        let thread = std::thread::spawn(move || {
            let started = Instant::now();
            let mut booted = false;
            let mut pump = !resets_on_open;
            let mut buf = [0u8; 16];
            while !s.load(Ordering::Relaxed) {
                if !booted && started.elapsed() >= boot {
                    booted = true;
                    if answers && resets_on_open {
                        master.write_all(b"READY\n").unwrap();
                    }
                }
                if r.swap(false, Ordering::Relaxed) {
                    pump = false;
                    master.write_all(b"READY\n").unwrap();
                }
                let n = match master.read(&mut buf) {
                    Ok(n) => n,
                    Err(_) => continue,
                };
                b.fetch_add(n as u32, Ordering::Relaxed);
                if !booted || !answers {
                    continue; // input lost while booting, or a dead board
                }
                for &byte in &buf[..n] {
                    match byte {
                        b'1' => pump = true,
                        b'0' => pump = false,
                        b'?' => master
                            .write_all(if pump { b"1\n" } else { b"0\n" })
                            .unwrap(),
                        _ => {}
                    }
                }
            }
        });
        Self {
            path,
            stop,
            reset,
            bytes,
            thread: Some(thread),
            slave,
        }
    }
}

impl Drop for Board {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().unwrap();
        }
    }
}

fn settings(path: &str) -> GripperSettings {
    GripperSettings {
        port: path.to_owned(),
        baud: 115_200,
        ready_timeout: Duration::from_millis(600),
        answer_timeout: Duration::from_millis(50),
        poll_interval: Duration::from_millis(100),
        reopen_interval: Duration::from_millis(100),
    }
}

/// Waits up to `timeout` for an event `want` accepts; returns it and when it came.
fn wait_for(
    gripper: &Gripper,
    timeout: Duration,
    want: impl Fn(GripperEvent) -> bool,
) -> Option<(GripperEvent, Duration)> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        while let Some(event) = gripper.try_event() {
            if want(event) {
                return Some((event, start.elapsed()));
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

#[test]
fn ready_then_each_request_is_confirmed_with_a_query() {
    let board = Board::start(true, Duration::from_millis(100));
    let gripper = Gripper::spawn(settings(&board.path)).unwrap();
    assert!(
        wait_for(&gripper, Duration::from_secs(2), |e| e
            == GripperEvent::Ready)
        .is_some()
    );
    assert!(gripper.request(true));
    let got = wait_for(&gripper, Duration::from_secs(2), |e| {
        e == GripperEvent::Confirmed(true)
    });
    assert!(got.is_some(), "pump on not confirmed");
    assert!(gripper.request(false));
    let got = wait_for(&gripper, Duration::from_secs(2), |e| {
        e == GripperEvent::Confirmed(false)
    });
    assert!(got.is_some(), "pump off not confirmed");
}

/// A restarted servo loop (the board ran on, DTR up): the pump's state is known within an
/// answer or two, not after the READY timeout.
#[test]
fn a_board_that_ran_on_is_known_at_once_without_a_ready() {
    let board = Board::already_running();
    let s = settings(&board.path);
    let ready_timeout = s.ready_timeout;
    let gripper = Gripper::spawn(s).unwrap();
    let got = wait_for(&gripper, Duration::from_secs(2), |e| {
        e == GripperEvent::Confirmed(true)
    });
    let (_, after) = got.expect("the running board's pump was never confirmed");
    assert!(
        after < ready_timeout / 2,
        "known after {after:?}, the READY timeout is {ready_timeout:?}"
    );
}

#[test]
fn after_a_board_reset_the_wanted_state_is_sent_again() {
    let board = Board::start(true, Duration::from_millis(50));
    let gripper = Gripper::spawn(settings(&board.path)).unwrap();
    gripper.request(true);
    assert!(
        wait_for(&gripper, Duration::from_secs(2), |e| e
            == GripperEvent::Confirmed(true))
        .is_some()
    );
    board.reset.store(true, Ordering::Relaxed);
    assert!(
        wait_for(&gripper, Duration::from_secs(2), |e| e
            == GripperEvent::Ready)
        .is_some()
    );
    // The board came back with the pump off; the driver turns it on again.
    assert!(
        wait_for(&gripper, Duration::from_secs(2), |e| e
            == GripperEvent::Confirmed(true))
        .is_some()
    );
}

#[test]
fn a_silent_board_is_a_reported_fault_within_the_timeouts_not_a_hang() {
    let board = Board::start(false, Duration::ZERO);
    let s = settings(&board.path);
    let bound = s.ready_timeout + s.answer_timeout + Duration::from_millis(500);
    let gripper = Gripper::spawn(s).unwrap();
    let start = Instant::now();
    assert!(gripper.request(true), "requests never block");
    assert!(start.elapsed() < Duration::from_millis(50));
    let got = wait_for(&gripper, bound, |e| e == GripperEvent::Silent);
    assert!(got.is_some(), "no Silent within {bound:?}");
    assert!(
        board.bytes.load(Ordering::Relaxed) > 0,
        "the driver did ask"
    );
    let start = Instant::now();
    drop(gripper);
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "the driver stops promptly"
    );
}

#[test]
fn a_missing_port_is_reported_and_retried() {
    let gripper = Gripper::spawn(settings("/nonexistent/gripper.tty")).unwrap();
    assert!(
        wait_for(&gripper, Duration::from_secs(1), |e| e
            == GripperEvent::Silent)
        .is_some()
    );
    assert!(
        wait_for(&gripper, Duration::from_secs(1), |e| e
            == GripperEvent::Silent)
        .is_some(),
        "reported again on each retry"
    );
}

fn hupcl(port: &TTYPort) -> bool {
    use std::os::fd::AsRawFd as _;
    let mut t = std::mem::MaybeUninit::<libc::termios>::uninit();
    // SAFETY: the port's descriptor is open; `t` has room for one termios.
    assert_eq!(
        unsafe { libc::tcgetattr(port.as_raw_fd(), t.as_mut_ptr()) },
        0
    );
    // SAFETY: tcgetattr succeeded.
    unsafe { t.assume_init() }.c_cflag & libc::HUPCL != 0
}

fn set_hupcl(port: &TTYPort) {
    use std::os::fd::AsRawFd as _;
    let mut t = std::mem::MaybeUninit::<libc::termios>::uninit();
    // SAFETY: as in `hupcl`.
    assert_eq!(
        unsafe { libc::tcgetattr(port.as_raw_fd(), t.as_mut_ptr()) },
        0
    );
    // SAFETY: tcgetattr succeeded.
    let mut t = unsafe { t.assume_init() };
    t.c_cflag |= libc::HUPCL;
    // SAFETY: the port's descriptor is open; `t` is its termios with one flag changed.
    assert_eq!(
        unsafe { libc::tcsetattr(port.as_raw_fd(), libc::TCSANOW, &t) },
        0
    );
}

#[test]
fn the_driver_clears_hupcl_so_its_close_keeps_dtr_up() {
    let board = Board::start(true, Duration::from_millis(20));
    // As a USB serial port starts (a pty starts without it).
    set_hupcl(&board.slave);
    assert!(hupcl(&board.slave));
    let gripper = Gripper::spawn(settings(&board.path)).unwrap();
    assert!(
        wait_for(&gripper, Duration::from_secs(2), |e| e
            == GripperEvent::Ready)
        .is_some()
    );
    assert!(!hupcl(&board.slave), "HUPCL still set on the open port");
    // The driver gone (as a killed servo loop), the flag stays cleared: no DTR drop.
    drop(gripper);
    assert!(!hupcl(&board.slave), "HUPCL set again on close");
}
