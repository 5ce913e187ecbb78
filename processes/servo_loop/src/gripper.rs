//! The vacuum gripper's Arduino, driven from its own thread so the 1 kHz loop never waits on
//! its port.
//!
//! Firmware contract (`docs/rexarm-cell.md`): `'1'` pump on, `'0'` off, `'?'` answers `'1'` or
//! `'0'` and `'\n'`, any other byte is ignored, and the board prints `READY\n` after a reset
//! (about 1.5 s of input is lost while it boots).
//!
//! An Uno resets when DTR rises: on the first open after power-up, and on every open after a
//! close that dropped DTR, which Linux does when the port's termios has HUPCL set (the default
//! of a USB serial port). The driver clears HUPCL on the port it opens, so closing it, or the
//! servo loop dying, leaves DTR up and a restarted servo loop finds the pump as it was.
//!
//! So on opening the port the driver does not wait for a `READY` that may never come: it asks
//! with `'?'` every `answer_timeout_ms` until the board either answers (it was running: the pump
//! is known at once, within one answer) or prints `READY` (it reset and booted), up to
//! `ready_timeout_ms`. A board that is booting drops the queries; an Uno's bootloader (optiboot)
//! takes a `'?'`, which is no STK500 command, as the signal to start the sketch.
//! That the pump is known at once matters: a restarted loop that waited out the READY timeout
//! held back the next switch of the pump as long, and a block meant to be released above the
//! tower was carried off on the cup (found by the mid-carry restart system test).
//!
//! The loop hands pump requests to [`Gripper::request`] (a bounded crossbeam channel,
//! `try_send`: it never blocks) and collects [`GripperEvent`]s with [`Gripper::try_event`]. The
//! driver thread opens the port, probes it as above, then writes the wanted state and confirms it with `'?'` after every request and every
//! [`GripperSettings::poll_interval`]. An answer that does not come within
//! `[gripper] answer_timeout_ms` is reported as [`GripperEvent::Silent`], never waited on; a
//! port that fails is reopened every [`GripperSettings::reopen_interval`].

use std::io::{self, Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam::channel::{self, Receiver, RecvTimeoutError, Sender, TrySendError};
use std::os::fd::AsRawFd as _;

use serialport::{SerialPort, TTYPort};

pub use crate::core::GripperEvent;

/// How the driver talks to the board.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GripperSettings {
    /// Serial device.
    pub port: String,
    /// Baud rate.
    pub baud: u32,
    /// How long to wait for `READY` after opening the port.
    pub ready_timeout: Duration,
    /// How long to wait for the answer to `'?'`.
    pub answer_timeout: Duration,
    /// How often the state is confirmed when nothing is requested.
    pub poll_interval: Duration,
    /// How often a failed port is reopened.
    pub reopen_interval: Duration,
}

impl GripperSettings {
    /// The settings of `[gripper]`, polling every 250 ms and reopening every 500 ms.
    pub fn from_config(config: &rt_config::GripperConfig) -> Self {
        Self {
            port: config.port.clone(),
            baud: config.baud,
            ready_timeout: Duration::from_millis(config.ready_timeout_ms.into()),
            answer_timeout: Duration::from_millis(config.answer_timeout_ms.into()),
            poll_interval: Duration::from_millis(250),
            reopen_interval: Duration::from_millis(500),
        }
    }
}

/// Requests and events the channels hold before the oldest is refused (requests) or dropped
/// (events).
const CHANNEL_CAPACITY: usize = 16;

/// The running driver. Dropping it stops and joins the thread.
#[derive(Debug)]
pub struct Gripper {
    requests: Sender<bool>,
    events: Receiver<GripperEvent>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Gripper {
    /// Starts the driver thread (named `gripper`).
    pub fn spawn(settings: GripperSettings) -> io::Result<Self> {
        let (requests, request_rx) = channel::bounded(CHANNEL_CAPACITY);
        let (event_tx, events) = channel::bounded(CHANNEL_CAPACITY);
        let stop = Arc::new(AtomicBool::new(false));
        let thread_stop = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("gripper".into())
            .spawn(move || {
                Driver {
                    settings,
                    requests: request_rx,
                    events: event_tx,
                    stop: thread_stop,
                    wanted: None,
                }
                .run();
            })?;
        Ok(Self {
            requests,
            events,
            stop,
            thread: Some(thread),
        })
    }

    /// Asks for the pump on or off; never blocks. `false` when the request could not be queued
    /// (the driver is far behind or gone): ask again later.
    pub fn request(&self, pump_on: bool) -> bool {
        match self.requests.try_send(pump_on) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        }
    }

    /// The next event, if any; never blocks.
    pub fn try_event(&self) -> Option<GripperEvent> {
        self.events.try_recv().ok()
    }
}

impl Drop for Gripper {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            // A panicked driver has nothing left to clean up.
            let _ = thread.join();
        }
    }
}

/// Why a board exchange ended.
enum Trouble {
    /// The port failed: reopen it.
    Port,
    /// Asked to stop.
    Stop,
}

struct Driver {
    settings: GripperSettings,
    requests: Receiver<bool>,
    events: Sender<GripperEvent>,
    stop: Arc<AtomicBool>,
    wanted: Option<bool>,
}

impl Driver {
    fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    fn report(&self, event: GripperEvent) {
        // A full channel means the loop is not reading; the newest state comes again next poll.
        let _ = self.events.try_send(event);
    }

    fn run(mut self) {
        while !self.stopping() {
            match self.open() {
                Ok(port) => {
                    if let Err(Trouble::Stop) = self.serve(port) {
                        return;
                    }
                    self.report(GripperEvent::Silent);
                }
                Err(_) => self.report(GripperEvent::Silent),
            }
            if let Err(Trouble::Stop) = self.wait_requests(self.settings.reopen_interval) {
                return;
            }
        }
    }

    fn open(&self) -> io::Result<TTYPort> {
        let port = serialport::new(&self.settings.port, self.settings.baud)
            .timeout(self.settings.answer_timeout)
            .open_native()?;
        keep_dtr_on_close(&port)?;
        Ok(port)
    }

    /// Talks to an open port until it fails or the driver stops.
    fn serve(&mut self, port: TTYPort) -> Result<(), Trouble> {
        let mut link = Link::new(port);
        let deadline = Instant::now() + self.settings.ready_timeout;
        // Running (an answer) or reset (READY), whichever it says first.
        while Instant::now() < deadline && !self.stopping() {
            match link.query(self.settings.answer_timeout, &self.stop) {
                Ok(Answer::State(on)) => {
                    self.report(GripperEvent::Confirmed(on));
                    break;
                }
                Ok(Answer::Reset) => {
                    self.report(GripperEvent::Ready);
                    break;
                }
                Ok(Answer::Nothing) => {}
                Err(_) => return Err(Trouble::Port),
            }
        }
        loop {
            if self.stopping() {
                return Err(Trouble::Stop);
            }
            if let Some(on) = self.wanted {
                link.send(if on { b'1' } else { b'0' })
                    .map_err(|_| Trouble::Port)?;
            }
            match link.query(self.settings.answer_timeout, &self.stop) {
                Ok(Answer::State(on)) => self.report(GripperEvent::Confirmed(on)),
                Ok(Answer::Reset) => {
                    // The board rebooted: its pump is off; the loop above sends the wanted
                    // state again at once.
                    self.report(GripperEvent::Ready);
                    continue;
                }
                Ok(Answer::Nothing) => self.report(GripperEvent::Silent),
                Err(_) => return Err(Trouble::Port),
            }
            self.wait_requests(self.settings.poll_interval)?;
        }
    }

    /// Waits up to `timeout` for requests (taking the newest of those queued).
    fn wait_requests(&mut self, timeout: Duration) -> Result<(), Trouble> {
        match self.requests.recv_timeout(timeout) {
            Ok(on) => {
                self.wanted = Some(on);
                while let Ok(on) = self.requests.try_recv() {
                    self.wanted = Some(on);
                }
                Ok(())
            }
            Err(RecvTimeoutError::Timeout) => Ok(()),
            Err(RecvTimeoutError::Disconnected) => Err(Trouble::Stop),
        }
    }
}

/// Clears HUPCL in the port's termios, so that closing it (or the process dying) leaves DTR
/// up and the next open does not reset the Arduino.
pub fn keep_dtr_on_close(port: &TTYPort) -> io::Result<()> {
    let fd = port.as_raw_fd();
    let mut termios = std::mem::MaybeUninit::<libc::termios>::uninit();
    // SAFETY: `fd` is the open port's descriptor for the call; `termios` has room for one.
    if unsafe { libc::tcgetattr(fd, termios.as_mut_ptr()) } < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: tcgetattr succeeded, so it filled the struct.
    let mut termios = unsafe { termios.assume_init() };
    if termios.c_cflag & libc::HUPCL == 0 {
        return Ok(());
    }
    termios.c_cflag &= !libc::HUPCL;
    // SAFETY: as above; `termios` is the port's own termios with one flag changed.
    if unsafe { libc::tcsetattr(fd, libc::TCSANOW, &termios) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// What the board said to `'?'`.
enum Answer {
    State(bool),
    Reset,
    Nothing,
}

/// The port and the board's lines.
struct Link {
    port: TTYPort,
    lines: LineReader,
}

/// Lines longer than this are garbage and dropped.
pub const MAX_LINE: usize = 64;

/// Cuts the board's bytes into lines: `'\n'` ends one, a `'\r'` before it is dropped, and a line
/// longer than [`MAX_LINE`] is garbage, dropped whole up to its `'\n'` (its tail is never taken
/// for a line of its own). Holds at most [`MAX_LINE`] bytes and allocates only in [`new`](Self::new).
#[derive(Debug, Clone)]
pub struct LineReader {
    line: Vec<u8>,
    /// The line being read ran over [`MAX_LINE`]: drop bytes until its end.
    overflowed: bool,
    /// The last byte ended a line, handed out by [`push`](Self::push): start afresh.
    complete: bool,
}

impl Default for LineReader {
    fn default() -> Self {
        Self::new()
    }
}

impl LineReader {
    /// An empty reader.
    pub fn new() -> Self {
        Self {
            line: Vec::with_capacity(MAX_LINE),
            overflowed: false,
            complete: false,
        }
    }

    /// Takes one byte; when it ends a line, that line (without `"\n"` or a `'\r'` before it).
    pub fn push(&mut self, byte: u8) -> Option<&[u8]> {
        if self.complete {
            self.line.clear();
            self.complete = false;
        }
        match byte {
            b'\n' if self.overflowed => {
                self.overflowed = false;
                self.line.clear();
                None
            }
            b'\n' => {
                self.complete = true;
                Some(self.line.strip_suffix(b"\r").unwrap_or(&self.line))
            }
            _ if self.overflowed => None,
            b if self.line.len() < MAX_LINE => {
                self.line.push(b);
                None
            }
            _ => {
                self.overflowed = true;
                self.line.clear();
                None
            }
        }
    }

    /// Forgets a partly read line.
    pub fn clear(&mut self) {
        self.line.clear();
        self.overflowed = false;
        self.complete = false;
    }
}

impl Link {
    fn new(port: TTYPort) -> Self {
        Self {
            port,
            lines: LineReader::new(),
        }
    }

    fn send(&mut self, byte: u8) -> io::Result<()> {
        self.port.write_all(&[byte])?;
        self.port.flush()
    }

    fn query(&mut self, timeout: Duration, stop: &AtomicBool) -> io::Result<Answer> {
        self.lines.clear();
        self.send(b'?')?;
        let mut answer = Answer::Nothing;
        self.wait_for(Instant::now() + timeout, stop, |line| match line {
            b"1" | b"0" => {
                answer = Answer::State(line == b"1");
                true
            }
            b"READY" => {
                answer = Answer::Reset;
                true
            }
            _ => false,
        })?;
        Ok(answer)
    }

    /// Reads lines until `accept` takes one (`Ok(true)`), the deadline passes or the driver
    /// stops (`Ok(false)`). A read timeout is not an error; any other failure is.
    fn wait_for(
        &mut self,
        deadline: Instant,
        stop: &AtomicBool,
        mut accept: impl FnMut(&[u8]) -> bool,
    ) -> io::Result<bool> {
        let mut byte = [0u8; 1];
        loop {
            let now = Instant::now();
            if now >= deadline || stop.load(Ordering::Relaxed) {
                return Ok(false);
            }
            // Short slices so that a stop request is seen promptly.
            let slice = (deadline - now).min(Duration::from_millis(50));
            self.port.set_timeout(slice)?;
            match self.port.read(&mut byte) {
                Ok(0) => return Err(io::Error::from(io::ErrorKind::UnexpectedEof)),
                Ok(_) => {}
                Err(e) if e.kind() == io::ErrorKind::TimedOut => continue,
                Err(e) => return Err(e),
            }
            if let Some(line) = self.lines.push(byte[0])
                && accept(line)
            {
                return Ok(true);
            }
        }
    }
}
