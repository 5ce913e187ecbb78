//! The task planners the panel starts: one child process at a time, its output read line by line
//! into the page's log, its exit and summary kept for the page.
//!
//! The planner is the same binary the supervisor runs (`task_planner`, beside the panel's own),
//! with the panel's cell, namespace and arm calibration. It gets SIGTERM if the panel's bridge
//! thread dies (PR_SET_PDEATHSIG) and on the panel's way out: a planner stops cleanly on it.

use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, PoisonError};

use crate::core::task::{Ended, LogRing, RunView, TaskLaunch};

/// Log lines the telemetry carries.
const LOG_TAIL: usize = 40;

/// Where the planners come from and what they are given.
#[derive(Debug, Clone)]
pub struct RunnerConfig {
    /// The `task_planner` binary.
    pub planner: PathBuf,
    /// The cell file.
    pub config: PathBuf,
    /// The namespace.
    pub namespace: String,
    /// The arm calibration, if the panel has one.
    pub arm_calib: Option<PathBuf>,
}

impl RunnerConfig {
    /// `task_planner` in the directory of the running binary.
    pub fn beside_this_binary(
        config: PathBuf,
        namespace: String,
        arm_calib: Option<PathBuf>,
    ) -> Self {
        let planner = std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(|d| d.join("task_planner")))
            .unwrap_or_else(|| PathBuf::from("task_planner"));
        Self {
            planner,
            config,
            namespace,
            arm_calib,
        }
    }
}

struct Running {
    child: Child,
    task: String,
    summary: PathBuf,
}

/// The planners started from the page.
pub struct Runner {
    cfg: RunnerConfig,
    running: Option<Running>,
    last: Option<Ended>,
    log: Arc<Mutex<LogRing>>,
    started: u32,
}

impl core::fmt::Debug for Runner {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Runner")
            .field("running", &self.running.as_ref().map(|r| &r.task))
            .finish_non_exhaustive()
    }
}

impl Runner {
    /// No planner yet.
    pub fn new(cfg: RunnerConfig) -> Self {
        Self {
            cfg,
            running: None,
            last: None,
            log: Arc::default(),
            started: 0,
        }
    }

    /// Whether a planner the panel started still runs (reaped here when it has ended).
    pub fn busy(&mut self) -> bool {
        self.poll();
        self.running.is_some()
    }

    /// Starts the planner for `launch`.
    ///
    /// # Errors
    ///
    /// The planner could not be spawned (no binary, no permission), naming it.
    pub fn start(&mut self, launch: &TaskLaunch) -> Result<u32, String> {
        self.started += 1;
        let summary = std::env::temp_dir().join(format!(
            "rexarm-panel-{}-task-{}.json",
            std::process::id(),
            self.started
        ));
        let _ = std::fs::remove_file(&summary);
        let args = launch.planner_args(
            &self.cfg.config,
            &self.cfg.namespace,
            self.cfg.arm_calib.as_deref(),
            &summary,
        );
        let mut cmd = Command::new(&self.cfg.planner);
        cmd.args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .env("NO_COLOR", "1");
        // The panel is pinned off the servo loop's core; its planner must not inherit that (the
        // supervisor's runs on every core). The mask is built here: the child allocates nothing.
        // SAFETY: cpu_set_t is plain data; zeroed is the empty set.
        let mut every_core: libc::cpu_set_t = unsafe { core::mem::zeroed() };
        let cores = std::thread::available_parallelism().map_or(1, usize::from);
        let online = usize::try_from(unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) })
            .unwrap_or(cores)
            .max(cores);
        for core in 0..online {
            // SAFETY: CPU_SET writes one bit of the set, `core` below CPU_SETSIZE.
            unsafe { libc::CPU_SET(core, &mut every_core) };
        }
        // SAFETY: the closure runs in the forked child before exec and makes async-signal-safe
        // calls only (prctl, sched_setaffinity on a mask built before the fork).
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // Best effort: a mask the kernel refuses leaves the panel's.
                libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &every_core);
                Ok(())
            });
        }
        let mut child = cmd
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", self.cfg.planner.display()))?;
        let pid = child.id();
        let task = launch.task.name().to_owned();
        self.push(&format!(
            "panel: started {task} (pid {pid}): {}",
            args.join(" ")
        ));
        if let Some(out) = child.stdout.take() {
            self.read_lines(out);
        }
        if let Some(err) = child.stderr.take() {
            self.read_lines(err);
        }
        self.running = Some(Running {
            child,
            task,
            summary,
        });
        Ok(pid)
    }

    /// Asks the running planner to stop (SIGTERM: it stops cleanly) and waits for it.
    pub fn stop(&mut self) {
        if let Some(r) = &mut self.running {
            if let Ok(pid) = i32::try_from(r.child.id()) {
                // SAFETY: kill(2) with a pid this panel spawned and has not reaped yet.
                unsafe {
                    libc::kill(pid, libc::SIGTERM);
                }
            }
            let _ = r.child.wait();
        }
        self.poll();
    }

    /// Reaps an ended planner: its exit and summary.
    pub fn poll(&mut self) {
        let Some(r) = &mut self.running else {
            return;
        };
        let status = match r.child.try_wait() {
            Ok(None) => return,
            Ok(Some(s)) => Some(s),
            Err(_) => None,
        };
        let code = status.and_then(|s| s.code());
        let outcome = match code {
            Some(0) => "done",
            Some(3) => "failed or cancelled",
            Some(1) => "bad input",
            Some(2) => "iceoryx2 or its command line failed",
            Some(_) => "ended",
            None => "killed by a signal",
        };
        let summary = std::fs::read_to_string(&r.summary)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let _ = std::fs::remove_file(&r.summary);
        let ended = Ended {
            task: r.task.clone(),
            exit_code: code,
            outcome: outcome.to_owned(),
            summary,
        };
        self.running = None;
        self.push(&format!(
            "panel: {} ended: {} (exit {})",
            ended.task,
            ended.outcome,
            code.map_or_else(|| "by signal".to_owned(), |c| c.to_string())
        ));
        self.last = Some(ended);
    }

    /// The planner's part of the telemetry.
    pub fn view(&self) -> RunView {
        let log = self.log.lock().unwrap_or_else(PoisonError::into_inner);
        RunView {
            running: self.running.as_ref().map(|r| r.task.clone()),
            pid: self.running.as_ref().map(|r| r.child.id()),
            last: self.last.clone(),
            log: log.tail(LOG_TAIL),
        }
    }

    fn push(&self, line: &str) {
        self.log
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(line);
    }

    fn read_lines(&self, pipe: impl Read + Send + 'static) {
        let log = Arc::clone(&self.log);
        let spawned = std::thread::Builder::new()
            .name("planner-log".into())
            .spawn(move || {
                for line in BufReader::new(pipe).lines() {
                    let Ok(line) = line else { break };
                    log.lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .push(&line);
                }
            });
        if let Err(e) = spawned {
            tracing::warn!("the planner's log is not read: {e}");
        }
    }
}

impl Drop for Runner {
    fn drop(&mut self) {
        self.stop();
    }
}
