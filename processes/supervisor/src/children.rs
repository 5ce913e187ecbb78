//! The OS side of one child: spawn in its own process group with a parent-death signal, tee its
//! output into its log, signal its group, reap it.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::mpsc::Sender;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::core::{Exit, StopSignal};

/// A line a child wrote (stdout or stderr), ANSI colours removed.
#[derive(Debug)]
pub struct Line {
    /// Which process.
    pub proc: usize,
    /// Which start of it.
    pub generation: u64,
    /// The text, without the newline.
    pub text: String,
}

/// A running child.
#[derive(Debug)]
pub struct Running {
    child: Child,
    /// Its process group (= its pid).
    pub pgid: i32,
    /// Which start of it.
    pub generation: u64,
    /// When it was spawned.
    pub started: Instant,
    readers: Vec<JoinHandle<()>>,
}

/// Appends one line to a log with a single write, so lines of concurrent writers never mix.
pub fn log_line(log: &File, text: &str) {
    let mut s = String::with_capacity(text.len() + 1);
    s.push_str(text);
    s.push('\n');
    // A log that cannot be written must not stop the run; the line still reaches the channel.
    let _ = (&*log).write_all(s.as_bytes());
}

/// Opens `dir/NAME.log` for appending, truncating it first (a new run).
///
/// # Errors
///
/// The OS error.
pub fn open_log(dir: &Path, name: &str) -> std::io::Result<(PathBuf, Arc<File>)> {
    let path = dir.join(format!("{name}.log"));
    File::create(&path)?;
    let f = std::fs::OpenOptions::new().append(true).open(&path)?;
    Ok((path, Arc::new(f)))
}

/// Spawns `program args` in a new process group, stdin closed, stdout and stderr teed into `log`
/// and sent as [`Line`]s. The child gets SIGKILL if the supervisor dies (PR_SET_PDEATHSIG), so a
/// SIGKILLed supervisor leaves no process behind.
///
/// Call it from the main thread only: the parent-death signal fires when the *thread* that
/// forked the child ends.
///
/// # Errors
///
/// The spawn failed (no such file, not executable, ...).
pub fn spawn(
    program: &Path,
    args: &[String],
    proc: usize,
    generation: u64,
    log: &Arc<File>,
    lines: &Sender<Line>,
) -> std::io::Result<Running> {
    let mut cmd = Command::new(program);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // tracing-subscriber writes no ANSI colours with NO_COLOR set: plain logs.
        .env("NO_COLOR", "1")
        .process_group(0);
    let parent = std::process::id();
    // SAFETY: the closure runs in the forked child before exec and only makes async-signal-safe
    // calls (prctl, getppid, _exit); it allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The supervisor died between fork and prctl: the signal will never come.
            if u32::try_from(libc::getppid()).ok() != Some(parent) {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn()?;
    let pgid = i32::try_from(child.id()).unwrap_or(i32::MAX);
    let mut readers = Vec::new();
    if let Some(out) = child.stdout.take() {
        readers.push(reader(out, proc, generation, log.clone(), lines.clone()));
    }
    if let Some(err) = child.stderr.take() {
        readers.push(reader(err, proc, generation, log.clone(), lines.clone()));
    }
    Ok(Running {
        child,
        pgid,
        generation,
        started: Instant::now(),
        readers,
    })
}

fn reader(
    stream: impl Read + Send + 'static,
    proc: usize,
    generation: u64,
    log: Arc<File>,
    lines: Sender<Line>,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut r = BufReader::new(stream);
        let mut buf = Vec::new();
        loop {
            buf.clear();
            match r.read_until(b'\n', &mut buf) {
                Ok(0) | Err(_) => break,
                Ok(_) => {
                    let raw = String::from_utf8_lossy(&buf);
                    let text = strip_ansi(raw.trim_end_matches(['\n', '\r']));
                    log_line(&log, &text);
                    // The supervisor is ending: keep draining into the log only.
                    let _ = lines.send(Line {
                        proc,
                        generation,
                        text,
                    });
                }
            }
        }
    })
}

impl Running {
    /// The pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends the stop stage's signal to the child's process group.
    pub fn signal(&self, s: StopSignal) {
        let sig = match s {
            StopSignal::Interrupt => libc::SIGINT,
            StopSignal::Terminate => libc::SIGTERM,
            StopSignal::Kill => libc::SIGKILL,
        };
        // SAFETY: plain syscall; a group that is already gone gives ESRCH, which is fine.
        unsafe {
            libc::killpg(self.pgid, sig);
        }
    }

    /// Reaps the child if it has exited: then kills whatever is left of its process group (a
    /// shell's children) and waits up to 1 s for its output to end, so its last lines are in the
    /// log before the caller writes the exit marker.
    pub fn try_reap(&mut self) -> Option<Exit> {
        let status = match self.child.try_wait() {
            Ok(Some(s)) => s,
            Ok(None) => return None,
            // ECHILD: someone else reaped it; treat as gone.
            Err(_) => return Some(Exit::Code(-1)),
        };
        // SAFETY: plain syscall; the group id cannot be reused while any member is alive.
        unsafe {
            libc::killpg(self.pgid, libc::SIGKILL);
        }
        let deadline = Instant::now() + Duration::from_secs(1);
        while self.readers.iter().any(|r| !r.is_finished()) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        for r in self.readers.drain(..) {
            if r.is_finished() {
                let _ = r.join();
            }
        }
        Some(match (status.code(), status.signal()) {
            (Some(c), _) => Exit::Code(c),
            (None, Some(s)) => Exit::Signal(s),
            (None, None) => Exit::Code(-1),
        })
    }
}

/// Removes ANSI escape sequences (CSI `ESC [ ... final`), in case a child colours its output
/// despite `NO_COLOR`.
pub fn strip_ansi(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            if chars.peek() == Some(&'[') {
                chars.next();
                for d in chars.by_ref() {
                    if ('@'..='~').contains(&d) {
                        break;
                    }
                }
            }
            continue;
        }
        out.push(c);
    }
    out
}

/// Whether a log line is a process's readiness line: a message that starts with `ready:`, either
/// at the start of the line or after tracing's `LEVEL target:` prefix (never `not ready:`).
pub fn is_ready_line(text: &str) -> bool {
    text.match_indices("ready:").any(|(i, _)| {
        let before = text[..i].trim_end();
        before.is_empty() || before.ends_with(':') || before.ends_with("INFO")
    })
}

/// The first `http://` URL in a log line (the operator panel's `ready:` line names its own).
pub fn url_in(text: &str) -> Option<&str> {
    let at = text.find("http://")?;
    text[at..].split_whitespace().next()
}

/// The first `ws://` URL in a log line (`rexarm foxglove`'s `ready:` line names its own).
pub fn ws_url_in(text: &str) -> Option<&str> {
    let at = text.find("ws://")?;
    text[at..].split_whitespace().next()
}

/// The last `n` lines of a file (for a failure message).
pub fn tail(path: &Path, n: usize) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..]
        .iter()
        .map(|s| (*s).to_owned())
        .collect()
}

/// What the OS says about a process's realtime placement: for every thread with a realtime
/// policy, its tid, policy, priority and allowed CPUs.
pub fn realtime_threads(pid: u32) -> Vec<String> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for t in tasks.flatten() {
        let Some(tid) = t.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else {
            continue;
        };
        // SAFETY: plain syscalls on a thread id; a thread that is gone gives -1.
        let (policy, prio) = unsafe {
            let policy = libc::sched_getscheduler(tid);
            let mut p = libc::sched_param { sched_priority: 0 };
            libc::sched_getparam(tid, &mut p);
            (policy, p.sched_priority)
        };
        let name = match policy {
            libc::SCHED_FIFO => "SCHED_FIFO",
            libc::SCHED_RR => "SCHED_RR",
            _ => continue,
        };
        let cpus = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/status"))
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("Cpus_allowed_list:"))
                    .map(|l| l.trim_start_matches("Cpus_allowed_list:").trim().to_owned())
            })
            .unwrap_or_default();
        out.push(format!("thread {tid} {name} {prio} on cpus {cpus}"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ready_lines() {
        assert!(is_ready_line("ready: fake"));
        assert!(is_ready_line(
            "2026-12-14T18:40:00.1Z  INFO servo_loop::shell: ready: every servo read"
        ));
        assert!(is_ready_line("2026-12-14T18:40:00.1Z  INFO ready: x"));
        assert!(!is_ready_line("INFO camera: not ready: no frame yet"));
        assert!(!is_ready_line("already:"));
        assert!(!is_ready_line("steady"));
    }

    #[test]
    fn the_panels_url_is_found_in_its_ready_line() {
        assert_eq!(
            url_in(
                "2026 INFO operator_panel: ready: operator_panel on http://127.0.0.1:8550/ (loopback)"
            ),
            Some("http://127.0.0.1:8550/")
        );
        assert_eq!(url_in("ready: x"), None);
    }

    #[test]
    fn ansi_is_stripped() {
        assert_eq!(
            strip_ansi("\u{1b}[2m2026\u{1b}[0m \u{1b}[32m INFO\u{1b}[0m ready: x"),
            "2026  INFO ready: x"
        );
        assert_eq!(strip_ansi("plain"), "plain");
    }

    #[test]
    fn tail_of_a_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.log");
        std::fs::write(&p, "a\nb\nc\n").unwrap();
        assert_eq!(tail(&p, 2), ["b", "c"]);
        assert_eq!(tail(&p, 9), ["a", "b", "c"]);
        assert!(tail(&d.path().join("none"), 3).is_empty());
    }
}
