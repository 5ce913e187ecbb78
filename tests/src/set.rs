//! The full process set under the supervisor, for the stacking system tests: the release
//! binaries, a machine-wide lock so two full sets never run at once, and the supervisor's run
//! directory (logs, `supervisor.json`, `summary.json`, the world's truth) with the tails of every
//! log printed when a test fails.

// Test support: every failure here is the failing test's panic, with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::{Proc, test_cell_file};

/// The binaries of the full set, as `scripts/rexarm-up` runs them.
pub const SET_BINARIES: [&str; 7] = [
    "supervisor",
    "rexarm",
    "virtual_cell",
    "servo_loop",
    "camera_ingest",
    "block_detector",
    "task_planner",
];

/// The release build's binary directory (`<target>/release`), checked to hold [`SET_BINARIES`].
///
/// The full set runs release binaries whatever profile the test is built in: debug ones miss
/// the servo loop's deadlines and stall the ptys on this two-core machine (a silent-servo fault
/// within seconds, seen in debug runs), and the demo runs release too.
///
/// # Panics
/// When one is missing: the message says how to build them (scripts/test does).
pub fn release_bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    // target/<profile>/deps/<test>-<hash>: the target dir is three levels up.
    let target = exe
        .parent()
        .and_then(Path::parent)
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let dir = target.join("release");
    for name in SET_BINARIES {
        assert!(
            dir.join(name).is_file(),
            "{} is not built: run `cargo build --release --locked -p supervisor -p rexarm \
             -p virtual_cell -p servo_loop -p camera_ingest -p block_detector -p task_planner` \
             first (scripts/test does)",
            dir.join(name).display()
        );
    }
    dir
}

/// Held while a full set runs: an exclusive `flock` on a file in the temp dir, so tests of
/// different test binaries (and parallel test threads) never run two sets at once.
#[derive(Debug)]
pub struct FullSetLock {
    file: File,
}

/// Waits for and takes the machine-wide full-set lock.
///
/// # Panics
/// When the lock file cannot be opened or locked.
pub fn full_set_lock() -> FullSetLock {
    let path = std::env::temp_dir().join("rexarm-system-tests-full-set.lock");
    let file = File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // SAFETY: flock on a descriptor we own; it blocks until the lock is ours.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) };
    assert_eq!(
        rc,
        0,
        "flock {}: {}",
        path.display(),
        std::io::Error::last_os_error()
    );
    FullSetLock { file }
}

impl Drop for FullSetLock {
    fn drop(&mut self) {
        // SAFETY: unlock the descriptor we locked (closing it would too).
        unsafe { libc::flock(self.file.as_raw_fd(), libc::LOCK_UN) };
    }
}

/// How long the planner may wait on a faulted arm before a test gives up on the run: nothing in
/// the set resumes a faulted arm, so such a run would only end at the test's timeout.
pub const STUCK_LIMIT: Duration = Duration::from_secs(30);

/// A supervised set: the supervisor process and its run directory. Dropped while the test
/// panics, it prints the last lines of the supervisor's and every child's log.
#[derive(Debug)]
pub struct SupervisedSet {
    /// The supervisor process.
    pub supervisor: Proc,
    /// Its `--run-dir`.
    pub run_dir: PathBuf,
    /// Its `--namespace`.
    pub namespace: String,
    started: Instant,
    faulted_since: Option<Instant>,
    // Declared last: released after the supervisor has been stopped.
    _lock: FullSetLock,
}

impl SupervisedSet {
    /// Takes the full-set lock and starts `supervisor` from the release binaries on the virtual
    /// cell, namespace `namespace`, run directory `dir/run`, with the test cell file
    /// ([`test_cell_file`]) and `args` (e.g. `--task stack --scene-seed 4`).
    pub fn start(dir: &Path, namespace: &str, args: &[&str]) -> Self {
        let lock = full_set_lock();
        let bin_dir = release_bin_dir();
        let config = test_cell_file(dir);
        // The processes find the colour model (and other files) beside the cell file.
        for entry in std::fs::read_dir(crate::repo_root().join("config")).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap();
            if path.is_file() && name != "cell.toml" {
                std::fs::copy(&path, dir.join(name)).unwrap();
            }
        }
        let run_dir = dir.join("run");
        std::fs::create_dir_all(&run_dir).unwrap();
        let mut all = vec![
            "--bin-dir",
            bin_dir.to_str().unwrap(),
            "--config",
            &config,
            "--run-dir",
            run_dir.to_str().unwrap(),
            "--namespace",
            namespace,
        ];
        all.extend_from_slice(args);
        let supervisor = Proc::spawn_program(
            "supervisor",
            &bin_dir.join("supervisor"),
            &all,
            dir.join("supervisor.log"),
        );
        Self {
            supervisor,
            run_dir,
            namespace: namespace.to_owned(),
            started: Instant::now(),
            faulted_since: None,
            _lock: lock,
        }
    }

    /// Seconds since the start.
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// What the supervisor logged on stderr (its own lines; it echoes the children's on stdout,
    /// which the tests leave: each child's log is in `RUN/logs`).
    pub fn log(&self) -> String {
        self.supervisor.log_text()
    }

    /// How many lines of the supervisor's log contain `text`.
    pub fn count_lines(&self, text: &str) -> usize {
        self.log().lines().filter(|l| l.contains(text)).count()
    }

    /// Fails the test when the planner has been waiting on a faulted arm for [`STUCK_LIMIT`]
    /// (its newest line is `waiting: the arm is faulted`).
    ///
    /// # Panics
    /// Then, naming it.
    pub fn check_not_stuck(&mut self) {
        let log = self.child_log("task_planner");
        let stuck = log
            .lines()
            .rev()
            .find(|l| l.contains("task_planner::shell:"))
            .is_some_and(|l| l.contains("waiting: the arm is faulted"));
        if !stuck {
            self.faulted_since = None;
            return;
        }
        let since = *self.faulted_since.get_or_insert_with(Instant::now);
        assert!(
            since.elapsed() < STUCK_LIMIT,
            "the arm has been faulted for {STUCK_LIMIT:?} and the planner waits on it: the run \
             cannot finish (see servo_loop's log for the fault)"
        );
    }

    /// What child `name` logged so far (`RUN/logs/NAME.log`, every start of it).
    pub fn child_log(&self, name: &str) -> String {
        std::fs::read_to_string(self.run_dir.join("logs").join(format!("{name}.log")))
            .unwrap_or_default()
    }

    /// How many lines of child `name`'s log contain `text`.
    pub fn count_child_lines(&self, name: &str, text: &str) -> usize {
        self.child_log(name)
            .lines()
            .filter(|l| l.contains(text))
            .count()
    }

    /// Waits until at least `n` lines of child `name`'s log contain `text`.
    ///
    /// # Panics
    /// When the supervisor exits first or `timeout` passes.
    pub fn wait_for_child_lines(&mut self, name: &str, text: &str, n: usize, timeout: Duration) {
        let start = Instant::now();
        while self.count_child_lines(name, text) < n {
            self.check_not_stuck();
            if let Some(code) = self.supervisor.try_exit() {
                panic!(
                    "the supervisor exited ({code:?}) after {} of {n} `{text}` lines of {name}",
                    self.count_child_lines(name, text)
                );
            }
            assert!(
                start.elapsed() < timeout,
                "{} of {n} `{text}` lines of {name} in {timeout:?}",
                self.count_child_lines(name, text)
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Waits until at least `n` lines of the supervisor's log contain `text`.
    ///
    /// # Panics
    /// When the supervisor exits first or `timeout` passes.
    pub fn wait_for_lines(&mut self, text: &str, n: usize, timeout: Duration) {
        let start = Instant::now();
        while self.count_lines(text) < n {
            if let Some(code) = self.supervisor.try_exit() {
                panic!(
                    "the supervisor exited ({code:?}) after {} of {n} `{text}` lines",
                    self.count_lines(text)
                );
            }
            assert!(
                start.elapsed() < timeout,
                "{} of {n} `{text}` lines in {timeout:?}",
                self.count_lines(text)
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// The pid of the newest start of `name`, from the supervisor's `starting NAME (pid N)` /
    /// `restarting NAME (pid N)` lines.
    pub fn pid_of(&self, name: &str) -> Option<libc::pid_t> {
        self.log()
            .lines()
            .filter_map(|l| {
                let rest = l
                    .split_once(&format!("starting {name} (pid "))
                    .map(|(_, r)| r)?;
                rest.split(')').next()?.parse().ok()
            })
            .next_back()
    }

    /// Every pid the supervisor started, in order.
    pub fn all_pids(&self) -> Vec<libc::pid_t> {
        self.log()
            .lines()
            .filter(|l| l.contains("starting ") && l.contains(" (pid "))
            .filter(|l| !l.starts_with('['))
            .filter_map(|l| {
                let rest = l.rsplit_once(" (pid ")?.1;
                rest.split(')').next()?.parse().ok()
            })
            .collect()
    }

    /// Waits for the supervisor to exit; its exit code.
    ///
    /// # Panics
    /// When it is still running after `timeout`.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<i32> {
        let start = Instant::now();
        loop {
            if let Some(code) = self.supervisor.try_exit() {
                return code;
            }
            self.check_not_stuck();
            assert!(
                start.elapsed() < timeout,
                "the supervisor still runs after {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A JSON file of the run directory (`summary.json`, `supervisor.json`,
    /// `sim/world_summary.json`).
    ///
    /// # Panics
    /// When it is missing or not JSON.
    pub fn json(&self, relative: &str) -> serde_json::Value {
        let path = self.run_dir.join(relative);
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    /// The last `n` lines of the supervisor's log and of every `logs/*.log`.
    pub fn tails(&self, n: usize) -> String {
        let mut out = String::new();
        let mut logs = vec![("supervisor (stderr)".to_owned(), self.log())];
        if let Ok(entries) = std::fs::read_dir(self.run_dir.join("logs")) {
            let mut paths: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
            paths.sort();
            for p in paths {
                logs.push((
                    p.display().to_string(),
                    std::fs::read_to_string(&p).unwrap_or_default(),
                ));
            }
        }
        for (name, text) in logs {
            let lines: Vec<&str> = text.lines().collect();
            let warnings: Vec<&&str> = lines
                .iter()
                .filter(|l| l.contains(" WARN ") || l.contains(" ERROR "))
                .take(8)
                .collect();
            if !warnings.is_empty() {
                out.push_str(&format!("---- {name}: first warnings and errors ----\n"));
                for l in warnings {
                    out.push_str(l);
                    out.push('\n');
                }
            }
            out.push_str(&format!(
                "---- {name}: last {} of {} lines ----\n",
                n.min(lines.len()),
                lines.len()
            ));
            for l in &lines[lines.len().saturating_sub(n)..] {
                out.push_str(l);
                out.push('\n');
            }
        }
        out
    }
}

impl Drop for SupervisedSet {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!(
                "==== the set failed after {:.1} s; namespace {}, run dir {} ====\n{}",
                self.elapsed_s(),
                self.namespace,
                self.run_dir.display(),
                self.tails(40)
            );
        }
        // Proc's drop stops the supervisor (SIGTERM, then SIGKILL); the lock goes after.
    }
}

/// Whether process `pid` exists (a zombie counts: it has not been reaped).
pub fn pid_alive(pid: libc::pid_t) -> bool {
    // SAFETY: signal 0 only checks for existence and permission.
    unsafe { libc::kill(pid, 0) == 0 }
}
