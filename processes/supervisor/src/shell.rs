//! The process shell around [`Core`]: signals, children, logs, iceoryx2 housekeeping.

use std::fs::File;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::time::Duration;

use rt_config::timer::monotonic_ns;

use crate::children::{self, Line, Running};
use crate::cli::{Launch, SERVO_LOOP};
use crate::core::{Action, Core, EndReason, Event, Outcome, Policy, Role};
use crate::error::RunError;
use crate::iox;
use crate::report::{IoxReport, Report};

/// How often the loop looks at its children when no line arrives.
const POLL: Duration = Duration::from_millis(20);
/// Lines of a log quoted in a failure message.
const TAIL_LINES: usize = 12;

/// One process of the run: how to launch it, its log, the live child.
#[derive(Debug)]
struct Slot {
    launch: Launch,
    log_path: PathBuf,
    log: Arc<File>,
    running: Option<Running>,
    generation: u64,
    /// The pid of every start.
    pids: Vec<u32>,
}

/// Everything the loop needs.
#[derive(Debug)]
pub struct Shell {
    slots: Vec<Slot>,
    core: Core,
    namespace: String,
    verbose: bool,
    tx: Sender<Line>,
    rx: Receiver<Line>,
    signal: Arc<AtomicUsize>,
    start_ns: u64,
    /// Tokens (hashes, ids) of every service of the namespace seen while running.
    tokens: Vec<String>,
    dead_nodes_cleaned: u64,
    pending: Vec<Event>,
    /// The children's beats and their node (the reader drops first); `None` once the set is
    /// down, so the final check finds no service of ours.
    watch: Option<(
        proc_shell::HeartbeatReader,
        iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>,
    )>,
}

impl Shell {
    /// Opens the logs in `logs_dir` (truncating them: a new run) and installs the signal flags.
    ///
    /// # Errors
    ///
    /// A log could not be created, or the signal handlers could not be installed.
    pub fn new(
        launches: Vec<Launch>,
        policy: Policy,
        logs_dir: &std::path::Path,
        namespace: &str,
        verbose: bool,
    ) -> Result<Self, RunError> {
        let signal = Arc::new(AtomicUsize::new(0));
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            signal_hook::flag::register_usize(s, signal.clone(), s as usize)
                .map_err(RunError::Signals)?;
        }
        let mut slots = Vec::new();
        for l in launches {
            let (log_path, log) =
                children::open_log(logs_dir, &l.spec.name).map_err(|source| RunError::Io {
                    path: logs_dir.join(format!("{}.log", l.spec.name)),
                    source,
                })?;
            slots.push(Slot {
                launch: l,
                log_path,
                log,
                running: None,
                generation: 0,
                pids: Vec::new(),
            });
        }
        let core = Core::new(
            slots.iter().map(|s| s.launch.spec.clone()).collect(),
            policy,
        );
        let (tx, rx) = mpsc::channel();
        let names = shared_types::services::ServiceNames::new(namespace)
            .map_err(|e| RunError::Heartbeat(e.to_string()))?;
        // The supervisor owns SIGINT/SIGTERM (signal-hook); iceoryx2 must not replace that.
        let node = proc_shell::node_with_signals(iceoryx2::prelude::SignalHandlingMode::Disabled)
            .map_err(|e| RunError::Heartbeat(e.to_string()))?;
        let beats = proc_shell::HeartbeatReader::open(&node, &names)
            .map_err(|e| RunError::Heartbeat(e.to_string()))?;
        Ok(Self {
            watch: Some((beats, node)),
            slots,
            core,
            namespace: namespace.to_owned(),
            verbose,
            tx,
            rx,
            signal,
            start_ns: monotonic_ns(),
            tokens: Vec::new(),
            dead_nodes_cleaned: 0,
            pending: Vec::new(),
        })
    }

    fn now_ns(&self) -> u64 {
        monotonic_ns().saturating_sub(self.start_ns)
    }

    /// Runs until every process is stopped; returns the outcome and the report.
    pub fn run(mut self) -> (Outcome, Report) {
        let outcome = loop {
            let events = self.collect();
            let now = self.now_ns();
            let actions = self.core.step(now, &events);
            if let Some(o) = self.perform(actions) {
                break o;
            }
        };
        self.watch = None;
        let iox = self.final_iceoryx_check();
        let report = Report::new(
            &outcome,
            &self.namespace,
            self.core.records(),
            self.slots
                .iter()
                .map(|s| (s.launch.clone(), s.log_path.clone(), s.pids.clone()))
                .collect(),
            self.now_ns(),
            iox,
        );
        (outcome, report)
    }

    /// Lines (readiness, echo), exits and signals since the last call.
    fn collect(&mut self) -> Vec<Event> {
        let mut events = std::mem::take(&mut self.pending);
        // A timeout is the poll period; the channel never disconnects (we hold a sender).
        let first = self.rx.recv_timeout(POLL).ok();
        let mut lines: Vec<Line> = first.into_iter().collect();
        lines.extend(self.rx.try_iter());
        for l in lines {
            self.on_line(&l, &mut events);
        }
        // Beats are matched to the current instance by pid: an old instance's last beats, or
        // another process's on the namespace, count for nothing.
        let mut beat = vec![false; self.slots.len()];
        while let Some(b) = self.watch.as_mut().and_then(|(r, _)| r.next_beat()) {
            if let Some(i) = self
                .slots
                .iter()
                .position(|s| s.running.as_ref().is_some_and(|r| r.pid() == b.pid))
            {
                beat[i] = true;
            }
        }
        events.extend(
            beat.iter()
                .enumerate()
                .filter(|(_, b)| **b)
                .map(|(proc, _)| Event::Beat { proc }),
        );
        for (i, s) in self.slots.iter_mut().enumerate() {
            let Some(r) = s.running.as_mut() else {
                continue;
            };
            if let Some(exit) = r.try_reap() {
                let secs = r.started.elapsed().as_secs_f64();
                children::log_line(
                    &s.log,
                    &format!(
                        "==== supervisor: {} (pid {}) ended with {exit} after {secs:.1} s ====",
                        s.launch.spec.name,
                        r.pid()
                    ),
                );
                s.running = None;
                events.push(Event::Exited { proc: i, exit });
            }
        }
        let sig = self.signal.swap(0, Ordering::SeqCst);
        if sig != 0 {
            tracing::info!("got signal {sig}: stopping");
            events.push(Event::StopRequested {
                signal: i32::try_from(sig).unwrap_or(libc::SIGTERM),
            });
        }
        events
    }

    fn on_line(&mut self, l: &Line, events: &mut Vec<Event>) {
        let Some(s) = self.slots.get(l.proc) else {
            return;
        };
        let current = s.generation == l.generation && s.running.is_some();
        let ready = children::is_ready_line(&l.text);
        if ready && current {
            events.push(Event::Ready { proc: l.proc });
            if s.launch.spec.name == crate::cli::OPERATOR_PANEL
                && let Some(url) = children::url_in(&l.text)
            {
                tracing::info!("operator panel: {url}");
            }
            if s.launch.spec.name == crate::cli::FOXGLOVE
                && let Some(url) = children::ws_url_in(&l.text)
            {
                tracing::info!(
                    "foxglove: {url} (Foxglove app: Open connection, Foxglove WebSocket)"
                );
            }
        }
        let echo = self.verbose
            || s.launch.spec.role == Role::Task
            || ready
            || l.text.contains(" ERROR ")
            || l.text.contains(" WARN ");
        if echo {
            let mut out = std::io::stdout().lock();
            // A closed terminal must not stop the supervisor.
            let _ = writeln!(out, "[{}] {}", s.launch.spec.name, l.text);
        }
    }

    /// Does the actions; returns the outcome once the core finishes.
    fn perform(&mut self, actions: Vec<Action>) -> Option<Outcome> {
        for a in actions {
            match a {
                Action::Spawn { proc, restart } => self.spawn(proc, restart),
                Action::RestartScheduled {
                    proc,
                    exit,
                    restart,
                    delay_ns,
                } => tracing::warn!(
                    "{} ended with {exit}: restart {restart} in {:.1} s",
                    self.name(proc),
                    delay_ns as f64 / 1e9
                ),
                Action::AllReady => self.all_ready(),
                Action::KillHung { proc, silent_ns } => self.kill_hung(proc, silent_ns),
                Action::Stopping(reason) => {
                    self.note_tokens();
                    self.explain(&reason);
                }
                Action::Signal { proc, signal } => {
                    if let Some(r) = self.slots.get(proc).and_then(|s| s.running.as_ref()) {
                        tracing::info!(
                            "stopping {}: {signal:?} (pid {})",
                            self.name(proc),
                            r.pid()
                        );
                        r.signal(signal);
                    }
                }
                Action::LeftDown { proc, exit } => tracing::warn!(
                    "{} ended with {exit} and stays down (optional: the set goes on without it; \
                     see its log)",
                    self.name(proc)
                ),
                Action::GaveUp { proc } => tracing::error!(
                    "{} survived SIGKILL for a whole grace period (uninterruptible?); going on",
                    self.name(proc)
                ),
                Action::Finish(o) => return Some(o),
            }
        }
        None
    }

    fn kill_hung(&self, proc: usize, silent_ns: u64) {
        let Some(s) = self.slots.get(proc) else {
            return;
        };
        let Some(r) = &s.running else {
            return;
        };
        let text = format!(
            "{} (pid {}) is hung: no heartbeat for {:.1} s; killing it (SIGKILL) to restart it",
            s.launch.spec.name,
            r.pid(),
            silent_ns as f64 / 1e9
        );
        tracing::error!("{text}");
        children::log_line(&s.log, &format!("==== supervisor: {text} ===="));
        r.signal(crate::core::StopSignal::Kill);
    }

    fn name(&self, proc: usize) -> &str {
        self.slots
            .get(proc)
            .map_or("?", |s| s.launch.spec.name.as_str())
    }

    fn spawn(&mut self, proc: usize, restart: u32) {
        // A crashed process's shared memory must not stop the restart: clean dead nodes first.
        match iox::cleanup_dead_nodes() {
            Ok((cleaned, failed)) => {
                self.dead_nodes_cleaned += cleaned;
                if cleaned > 0 || failed > 0 {
                    tracing::info!(
                        "iceoryx2: removed {cleaned} dead node(s) ({failed} could not be removed)"
                    );
                }
            }
            Err(e) => tracing::warn!("iceoryx2 cleanup before starting {}: {e}", self.name(proc)),
        }
        let at = self.start_ns_offset();
        let Some(s) = self.slots.get_mut(proc) else {
            return;
        };
        s.generation += 1;
        let l = &s.launch;
        children::log_line(
            &s.log,
            &format!(
                "==== supervisor: {} {} at {at} s: {} {} ====",
                if restart == 0 { "start" } else { "restart" },
                restart,
                l.program.display(),
                l.args.join(" ")
            ),
        );
        match children::spawn(&l.program, &l.args, proc, s.generation, &s.log, &self.tx) {
            Ok(r) => {
                tracing::info!(
                    "{} {} (pid {})",
                    if restart == 0 {
                        "starting"
                    } else {
                        "restarting"
                    },
                    l.spec.name,
                    r.pid()
                );
                s.pids.push(r.pid());
                s.running = Some(r);
            }
            Err(e) => {
                let reason = format!("{}: {e}", l.program.display());
                children::log_line(&s.log, &format!("==== supervisor: spawn failed: {reason}"));
                self.pending.push(Event::SpawnFailed { proc, reason });
            }
        }
    }

    fn start_ns_offset(&self) -> String {
        format!("{:.3}", self.now_ns() as f64 / 1e9)
    }

    fn all_ready(&mut self) {
        self.note_tokens();
        if let Some(i) = self
            .slots
            .iter()
            .position(|s| s.launch.spec.name == SERVO_LOOP)
            && let Some(r) = &self.slots[i].running
        {
            let rt = children::realtime_threads(r.pid());
            if rt.is_empty() {
                tracing::warn!(
                    "servo_loop runs no SCHED_FIFO thread (the OS refused; see its log)"
                );
            } else {
                tracing::info!("servo_loop realtime: {}", rt.join("; "));
            }
        }
        tracing::info!(
            "ready: supervisor: {} processes up on namespace `{}` after {} s",
            self.slots.len(),
            self.namespace,
            self.start_ns_offset()
        );
    }

    /// Notes the files' tokens of the namespace's services, to check at the end that none is left.
    fn note_tokens(&mut self) {
        if let Ok(services) = iox::services_of(&self.namespace) {
            for s in services {
                for t in s.tokens {
                    if !self.tokens.contains(&t) {
                        self.tokens.push(t);
                    }
                }
            }
        }
    }

    fn explain(&self, reason: &EndReason) {
        let tail = |proc: usize| {
            let Some(s) = self.slots.get(proc) else {
                return String::new();
            };
            let lines = children::tail(&s.log_path, TAIL_LINES);
            format!(
                "; last lines of {}:\n    {}",
                s.log_path.display(),
                lines.join("\n    ")
            )
        };
        match reason {
            EndReason::TaskDone => tracing::info!("task done: stopping the set"),
            EndReason::TaskFailed => tracing::error!("task failed (planner exit 3): stopping"),
            EndReason::Interrupted { signal } => {
                tracing::info!("signal {signal}: stopping in reverse order")
            }
            EndReason::BadInput { proc } => tracing::error!(
                "{} exited 1 (bad config or input): not restarted, stopping{}",
                self.name(*proc),
                tail(*proc)
            ),
            EndReason::NotReady { proc } => tracing::error!(
                "{} did not log `ready:` within {:.1} s: stopping{}",
                self.name(*proc),
                self.slots
                    .get(*proc)
                    .map_or(0.0, |s| s.launch.spec.ready_timeout_ns as f64 / 1e9),
                tail(*proc)
            ),
            EndReason::RestartsExhausted { proc, exit } => tracing::error!(
                "{} ended with {exit} and has no restart left: stopping{}",
                self.name(*proc),
                tail(*proc)
            ),
            EndReason::SpawnFailed { proc, reason } => {
                tracing::error!("cannot start {}: {reason}", self.name(*proc))
            }
        }
    }

    /// After every child is gone: clean dead nodes, remove orphaned services of the namespace,
    /// and look for files of its services.
    fn final_iceoryx_check(&mut self) -> IoxReport {
        let mut r = IoxReport {
            dead_nodes_cleaned: self.dead_nodes_cleaned,
            ..IoxReport::default()
        };
        match iox::cleanup_dead_nodes() {
            Ok((c, _)) => r.dead_nodes_cleaned += c,
            Err(e) => r.errors.push(e),
        }
        match iox::remove_orphans(&self.namespace) {
            Ok(removed) => {
                if !removed.is_empty() {
                    tracing::warn!(
                        "iceoryx2: removed services a crashed process left: {}",
                        removed.join(", ")
                    );
                }
                r.orphans_removed = removed;
            }
            Err(e) => r.errors.push(e),
        }
        match iox::services_of(&self.namespace) {
            Ok(left) => r.services_left = left.into_iter().map(|s| s.name).collect(),
            Err(e) => r.errors.push(e),
        }
        r.files_left = iox::files_with(&self.tokens)
            .into_iter()
            .map(|p| p.display().to_string())
            .collect();
        r.tokens_checked = self.tokens.len();
        if r.services_left.is_empty() && r.files_left.is_empty() {
            tracing::info!(
                "iceoryx2: no service or file of `{}` left ({} file tokens checked in {})",
                self.namespace,
                r.tokens_checked,
                iox::roots()
                    .iter()
                    .map(|r| r.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        } else {
            tracing::warn!(
                "iceoryx2: left behind: services {:?}, files {:?} (a live process outside the \
                 set may be using the namespace)",
                r.services_left,
                r.files_left
            );
        }
        r
    }
}
