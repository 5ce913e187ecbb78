//! Child processes of the system tests: the real binaries, with their logs, stopped when dropped.

// Test support: every failure here is the failing test's panic, with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::{binary, repo_root};

/// A child process that is stopped (SIGTERM, then SIGKILL) when dropped.
#[derive(Debug)]
pub struct Proc {
    name: &'static str,
    child: Child,
    log: PathBuf,
}

impl Proc {
    /// Starts binary `name` from the repository root with `args`, stderr into `log`.
    ///
    /// # Panics
    /// When the binary is missing or cannot start.
    pub fn spawn(name: &'static str, args: &[&str], log: PathBuf) -> Self {
        Self::spawn_program(name, &binary(name), args, log)
    }

    /// Starts the executable `program` (called `name` in messages) from the repository root
    /// with `args`, stderr into `log`.
    ///
    /// # Panics
    /// When it cannot start.
    pub fn spawn_program(name: &'static str, program: &Path, args: &[&str], log: PathBuf) -> Self {
        let out = File::create(&log).unwrap();
        let child = Command::new(program)
            .current_dir(repo_root())
            .args(args)
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(out)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        Self { name, child, log }
    }

    /// Its process id.
    ///
    /// # Panics
    /// Never on Linux (pids fit `pid_t`).
    pub fn pid(&self) -> libc::pid_t {
        libc::pid_t::try_from(self.child.id()).unwrap()
    }

    /// What it has logged so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits until a log line contains `prefix`.
    ///
    /// # Panics
    /// When the process exits first or `timeout` passes; the message holds its log.
    pub fn wait_for_line(&mut self, prefix: &str, timeout: Duration) {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if self.log_text().lines().any(|l| l.contains(prefix)) {
                return;
            }
            if let Ok(Some(status)) = self.child.try_wait() {
                panic!("{} exited with {status}:\n{}", self.name, self.log_text());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!(
            "{} logged no `{prefix}` in {timeout:?}:\n{}",
            self.name,
            self.log_text()
        );
    }

    /// Sends `signal` (e.g. `libc::SIGUSR1`).
    pub fn signal(&self, signal: libc::c_int) {
        // SAFETY: kill with a pid we spawned and a valid signal number.
        unsafe { libc::kill(self.pid(), signal) };
    }

    /// Whether it is still running; its exit code if it has exited.
    pub fn try_exit(&mut self) -> Option<Option<i32>> {
        match self.child.try_wait() {
            Ok(Some(status)) => Some(status.code()),
            _ => None,
        }
    }

    /// SIGTERM and wait up to 5 s (then SIGKILL); the exit status code.
    pub fn stop(&mut self) -> Option<i32> {
        // SAFETY: kill with a pid we spawned and a valid signal.
        unsafe { libc::kill(self.pid(), libc::SIGTERM) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(status)) = self.child.try_wait() {
                return status.code();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        None
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.stop();
        }
    }
}

/// Writes into `dir` the shipped cell file with `bus.silent_turns_to_fault` raised from 8 to 25
/// (150 ms).
///
/// Why: on this shared two-core machine the pseudo-terminals' bytes are delivered by a kernel
/// worker at normal priority, which the test suite's parallel builds and processes can hold off
/// for longer than the shipped 48 ms; a silent-servo fault then stops a healthy arm mid-test. The
/// unit tests of the servo loop check the fault rule itself exactly.
pub fn test_cell_file(dir: &Path) -> String {
    let shipped = std::fs::read_to_string(repo_root().join("config/cell.toml")).unwrap();
    let text = shipped.replace("silent_turns_to_fault = 8", "silent_turns_to_fault = 25");
    assert_ne!(
        text, shipped,
        "config/cell.toml no longer says silent_turns_to_fault = 8"
    );
    let path = dir.join("cell.toml");
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_owned()
}
