//! The supervisor's pure core: launch in dependency order, restart with back-off, stop in reverse
//! order with escalation, and the run's result.
//!
//! [`Core::step`] takes the time and what happened since the last call ([`Event`]s) and returns
//! what to do ([`Action`]s). It reads no clock and does no I/O, so the tests drive it on a fake
//! clock and the process shell (`shell.rs`) only spawns, signals and reaps.

use std::fmt;

/// What a process is to the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Keeps running for the whole run (the cell, the loop, the camera, the detector); restarted
    /// when it exits.
    Service,
    /// The task planner: its exit with a task result (0 done, 3 failed, 1 bad input) ends the run.
    Task,
    /// An operator's aid (the operator panel): restarted like a service, but its failure (bad
    /// input, its address taken, restarts exhausted) leaves it down and the run goes on; the set
    /// does not wait for it once it is down.
    Optional,
}

/// One process of the set, in launch order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProcSpec {
    /// Its name (the binary's name, the log file's stem).
    pub name: String,
    /// How long it may take from spawn to its `ready:` line.
    pub ready_timeout_ns: u64,
    /// Service or task.
    pub role: Role,
}

/// The restart and stop policy.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Policy {
    /// Restarts allowed per process per run.
    pub max_restarts: u32,
    /// Back-off before restart n (1-based) is `backoff_ns[n - 1]`, the last entry repeating.
    pub backoff_ns: Vec<u64>,
    /// How long each stop stage (stop request, SIGTERM, SIGKILL) waits for the exit.
    pub grace_ns: u64,
    /// The heartbeat watch; `None`: off (a child that cannot beat, a test's fake).
    pub heartbeat: Option<HeartbeatPolicy>,
}

/// When a running child's silence makes it hung.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeartbeatPolicy {
    /// Silence, since the last beat, after which a ready child is hung.
    pub timeout_ns: u64,
    /// Silence allowed after `ready:` before the first beat (the main loop's start-up).
    pub grace_ns: u64,
}

impl HeartbeatPolicy {
    /// The default: 2 s of silence, 10 s after `ready:`.
    pub const DEFAULT: Self = Self {
        timeout_ns: 2_000_000_000,
        grace_ns: 10_000_000_000,
    };
}

impl Policy {
    /// The default back-off: 0.2 s, 0.5 s, 1 s, 2 s, then 4 s.
    pub const DEFAULT_BACKOFF_MS: [u64; 5] = [200, 500, 1000, 2000, 4000];

    /// The back-off before restart `n` (1-based).
    pub fn backoff_for(&self, n: u32) -> u64 {
        let i = (n.max(1) - 1) as usize;
        self.backoff_ns
            .get(i)
            .or(self.backoff_ns.last())
            .copied()
            .unwrap_or(0)
    }
}

impl Default for Policy {
    fn default() -> Self {
        Self {
            max_restarts: 5,
            backoff_ns: Self::DEFAULT_BACKOFF_MS
                .iter()
                .map(|ms| ms * 1_000_000)
                .collect(),
            grace_ns: 3_000_000_000,
            heartbeat: Some(HeartbeatPolicy::DEFAULT),
        }
    }
}

/// How a process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// It exited with this status.
    Code(i32),
    /// A signal killed it.
    Signal(i32),
}

impl fmt::Display for Exit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Exit::Code(c) => write!(f, "exit status {c}"),
            Exit::Signal(s) => write!(f, "signal {s}"),
        }
    }
}

/// What the shell saw since the last step. `proc` is an index into the specs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// The spawn asked for by [`Action::Spawn`] failed (no such binary, ...).
    SpawnFailed {
        /// Which process.
        proc: usize,
        /// Why, for the operator.
        reason: String,
    },
    /// The current instance logged its `ready:` line.
    Ready {
        /// Which process.
        proc: usize,
    },
    /// The current instance was reaped.
    Exited {
        /// Which process.
        proc: usize,
        /// How it ended.
        exit: Exit,
    },
    /// The current instance's main loop beat (a `HeartbeatV1` from its pid).
    Beat {
        /// Which process.
        proc: usize,
    },
    /// The supervisor got SIGINT or SIGTERM (the signal number).
    StopRequested {
        /// The signal.
        signal: i32,
    },
}

/// A stage of stopping one process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// The stop request (SIGINT): a clean shutdown.
    Interrupt,
    /// SIGTERM, after a grace period.
    Terminate,
    /// SIGKILL, after another.
    Kill,
}

/// What the shell must do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Start process `proc`; `restart` is 0 for the first start, n for the n-th restart. Clean up
    /// dead iceoryx2 nodes first.
    Spawn {
        /// Which process.
        proc: usize,
        /// Restart number.
        restart: u32,
    },
    /// A process exited and will be restarted after `delay_ns` (for the log).
    RestartScheduled {
        /// Which process.
        proc: usize,
        /// How it ended.
        exit: Exit,
        /// Restart number (1-based).
        restart: u32,
        /// Back-off.
        delay_ns: u64,
    },
    /// Every process is up (once per run).
    AllReady,
    /// A ready process fell silent for longer than the heartbeat allows: SIGKILL its process
    /// group; its exit is then restarted like any other.
    KillHung {
        /// Which process.
        proc: usize,
        /// How long it has been silent (since its last beat, or since `ready:`).
        silent_ns: u64,
    },
    /// The run is ending: stopping has begun (for the log).
    Stopping(EndReason),
    /// Send `signal` to process `proc`'s process group.
    Signal {
        /// Which process.
        proc: usize,
        /// Which stage.
        signal: StopSignal,
    },
    /// An optional process failed for good: it stays down, the run goes on.
    LeftDown {
        /// Which process.
        proc: usize,
        /// Its last exit.
        exit: Exit,
    },
    /// A process survived SIGKILL for a whole grace period; the stop goes on without it.
    GaveUp {
        /// Which process.
        proc: usize,
    },
    /// Everything is stopped: exit with this.
    Finish(Outcome),
}

/// Why the run ends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EndReason {
    /// The planner exited 0: the task is done.
    TaskDone,
    /// The planner exited 3: the task failed.
    TaskFailed,
    /// A process exited 1 (bad config or input); restarting cannot help.
    BadInput {
        /// Which process.
        proc: usize,
    },
    /// SIGINT or SIGTERM to the supervisor.
    Interrupted {
        /// The signal.
        signal: i32,
    },
    /// A process did not log `ready:` in time.
    NotReady {
        /// Which process.
        proc: usize,
    },
    /// A process died more often than the restart bound allows.
    RestartsExhausted {
        /// Which process.
        proc: usize,
        /// Its last exit.
        exit: Exit,
    },
    /// A process could not be spawned.
    SpawnFailed {
        /// Which process.
        proc: usize,
        /// Why.
        reason: String,
    },
}

/// The run's result.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outcome {
    /// The supervisor's exit status: 0 done (or stopped with no task), 1 bad input, 2 a process
    /// failed, 3 the task failed, 128 + signal when a task was interrupted.
    pub code: u8,
    /// Why.
    pub reason: EndReason,
}

/// One start of a process, for the report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attempt {
    /// When it was spawned.
    pub started_ns: u64,
    /// When it logged `ready:`.
    pub ready_ns: Option<u64>,
    /// When it was reaped.
    pub ended_ns: Option<u64>,
    /// How it ended.
    pub exit: Option<Exit>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Never started (or not yet).
    Idle,
    /// Spawned, waiting for `ready:` since the time.
    Starting { since_ns: u64 },
    /// Ready since the time; its last beat then.
    Running {
        since_ns: u64,
        last_beat_ns: Option<u64>,
    },
    /// Found hung and sent SIGKILL; waiting for its exit.
    Hung,
    /// Waiting to be restarted.
    Backoff { until_ns: u64 },
    /// Being stopped: the stage sent and when.
    Stopping { stage: StopSignal, since_ns: u64 },
    /// Not running and not coming back.
    Down,
}

impl State {
    /// Whether an OS process of it may exist.
    fn alive(self) -> bool {
        matches!(
            self,
            State::Starting { .. } | State::Running { .. } | State::Hung | State::Stopping { .. }
        )
    }
}

#[derive(Debug, Clone)]
struct Proc {
    spec: ProcSpec,
    state: State,
    restarts: u32,
    attempts: Vec<Attempt>,
}

impl Proc {
    /// Ready, or an optional process left down: the launch goes on past it.
    fn up_or_left_down(&self) -> bool {
        matches!(self.state, State::Running { .. })
            || (self.spec.role == Role::Optional && self.state == State::Down)
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Phase {
    /// Starting the set; nothing has ended yet.
    Launching,
    /// Every process has been ready once.
    Running,
    /// Stopping in reverse order; the outcome is fixed.
    Stopping(Outcome),
    /// Finished.
    Done,
}

/// The state machine. See the module docs.
#[derive(Debug, Clone)]
pub struct Core {
    procs: Vec<Proc>,
    policy: Policy,
    phase: Phase,
    /// A second stop request: escalate without waiting.
    hurry: bool,
}

/// A process's record for the report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProcRecord {
    /// The spec it was started from.
    pub spec: ProcSpec,
    /// Restarts done.
    pub restarts: u32,
    /// Every start, in order.
    pub attempts: Vec<Attempt>,
}

impl Core {
    /// A core for `specs` in launch order (dependencies first).
    pub fn new(specs: Vec<ProcSpec>, policy: Policy) -> Self {
        Self {
            procs: specs
                .into_iter()
                .map(|spec| Proc {
                    spec,
                    state: State::Idle,
                    restarts: 0,
                    attempts: Vec::new(),
                })
                .collect(),
            policy,
            phase: Phase::Launching,
            hurry: false,
        }
    }

    /// One step at `now_ns` with what happened since the last step.
    pub fn step(&mut self, now_ns: u64, events: &[Event]) -> Vec<Action> {
        let mut out = Vec::new();
        if self.phase == Phase::Done {
            return out;
        }
        for e in events {
            self.on_event(now_ns, e, &mut out);
        }
        match self.phase.clone() {
            Phase::Launching | Phase::Running => self.advance_running(now_ns, &mut out),
            Phase::Stopping(outcome) => self.advance_stop(now_ns, outcome, &mut out),
            Phase::Done => {}
        }
        out
    }

    /// The records of every process, for the report.
    pub fn records(&self) -> Vec<ProcRecord> {
        self.procs
            .iter()
            .map(|p| ProcRecord {
                spec: p.spec.clone(),
                restarts: p.restarts,
                attempts: p.attempts.clone(),
            })
            .collect()
    }

    /// Whether the run has finished ([`Action::Finish`] was returned).
    pub fn finished(&self) -> bool {
        self.phase == Phase::Done
    }

    /// Whether process `proc` may have a live OS process.
    pub fn alive(&self, proc: usize) -> bool {
        self.procs.get(proc).is_some_and(|p| p.state.alive())
    }

    /// Whether a task (planner) is part of the set.
    fn has_task(&self) -> bool {
        self.procs.iter().any(|p| p.spec.role == Role::Task)
    }

    fn stopping(&self) -> bool {
        matches!(self.phase, Phase::Stopping(_) | Phase::Done)
    }

    fn begin_stop(&mut self, reason: EndReason, out: &mut Vec<Action>) {
        if self.stopping() {
            return;
        }
        let code = match &reason {
            EndReason::TaskDone => 0,
            EndReason::BadInput { .. } => 1,
            EndReason::NotReady { .. }
            | EndReason::RestartsExhausted { .. }
            | EndReason::SpawnFailed { .. } => 2,
            EndReason::TaskFailed => 3,
            EndReason::Interrupted { signal } => {
                if self.has_task() {
                    u8::try_from(128 + signal).unwrap_or(u8::MAX)
                } else {
                    0
                }
            }
        };
        // Nothing waiting for a restart comes back.
        for p in &mut self.procs {
            if matches!(p.state, State::Backoff { .. } | State::Idle) {
                p.state = State::Down;
            }
        }
        out.push(Action::Stopping(reason.clone()));
        self.phase = Phase::Stopping(Outcome { code, reason });
    }

    fn on_event(&mut self, now_ns: u64, e: &Event, out: &mut Vec<Action>) {
        match e {
            Event::StopRequested { signal } => {
                if self.stopping() {
                    self.hurry = true;
                } else {
                    self.begin_stop(EndReason::Interrupted { signal: *signal }, out);
                }
            }
            Event::SpawnFailed { proc, reason } => {
                let Some(p) = self.procs.get_mut(*proc) else {
                    return;
                };
                p.state = State::Down;
                if let Some(a) = p.attempts.last_mut() {
                    a.ended_ns = Some(now_ns);
                }
                self.begin_stop(
                    EndReason::SpawnFailed {
                        proc: *proc,
                        reason: reason.clone(),
                    },
                    out,
                );
            }
            Event::Ready { proc } => {
                let Some(p) = self.procs.get_mut(*proc) else {
                    return;
                };
                if let State::Starting { .. } = p.state {
                    p.state = State::Running {
                        since_ns: now_ns,
                        last_beat_ns: None,
                    };
                }
                if let Some(a) = p.attempts.last_mut()
                    && a.ready_ns.is_none()
                {
                    a.ready_ns = Some(now_ns);
                }
            }
            Event::Beat { proc } => {
                if let Some(Proc {
                    state: State::Running { last_beat_ns, .. },
                    ..
                }) = self.procs.get_mut(*proc)
                {
                    *last_beat_ns = Some(now_ns);
                }
            }
            Event::Exited { proc, exit } => self.on_exit(now_ns, *proc, *exit, out),
        }
    }

    fn on_exit(&mut self, now_ns: u64, proc: usize, exit: Exit, out: &mut Vec<Action>) {
        let stopping = self.stopping();
        let policy_max = self.policy.max_restarts;
        let Some(p) = self.procs.get_mut(proc) else {
            return;
        };
        if let Some(a) = p.attempts.last_mut() {
            a.ended_ns = Some(now_ns);
            a.exit = Some(exit);
        }
        if stopping {
            p.state = State::Down;
            return;
        }
        p.state = State::Down;
        let role = p.spec.role;
        if role == Role::Optional && (exit == Exit::Code(1) || p.restarts >= policy_max) {
            out.push(Action::LeftDown { proc, exit });
            return;
        }
        let end = match (role, exit) {
            (Role::Task, Exit::Code(0)) => Some(EndReason::TaskDone),
            (Role::Task, Exit::Code(3)) => Some(EndReason::TaskFailed),
            (_, Exit::Code(1)) => Some(EndReason::BadInput { proc }),
            _ if p.restarts >= policy_max => Some(EndReason::RestartsExhausted { proc, exit }),
            _ => None,
        };
        if let Some(reason) = end {
            self.begin_stop(reason, out);
            return;
        }
        p.restarts += 1;
        let restart = p.restarts;
        let delay_ns = self.policy.backoff_for(restart);
        p.state = State::Backoff {
            until_ns: now_ns.saturating_add(delay_ns),
        };
        out.push(Action::RestartScheduled {
            proc,
            exit,
            restart,
            delay_ns,
        });
    }

    fn advance_running(&mut self, now_ns: u64, out: &mut Vec<Action>) {
        // Readiness timeouts.
        let late = self.procs.iter().position(|p| match p.state {
            State::Starting { since_ns } => {
                now_ns.saturating_sub(since_ns) > p.spec.ready_timeout_ns
            }
            _ => false,
        });
        if let Some(proc) = late {
            self.begin_stop(EndReason::NotReady { proc }, out);
            return self.advance_stop_current(now_ns, out);
        }
        self.watch_heartbeats(now_ns, out);
        // Restarts whose back-off is over.
        for (i, p) in self.procs.iter_mut().enumerate() {
            if let State::Backoff { until_ns } = p.state
                && now_ns >= until_ns
            {
                p.state = State::Starting { since_ns: now_ns };
                p.attempts.push(Attempt {
                    started_ns: now_ns,
                    ready_ns: None,
                    ended_ns: None,
                    exit: None,
                });
                out.push(Action::Spawn {
                    proc: i,
                    restart: p.restarts,
                });
            }
        }
        // Launch: the first idle process once every one before it is up.
        if self.phase == Phase::Launching {
            if let Some(i) = self.procs.iter().position(|p| p.state == State::Idle)
                && self.procs[..i].iter().all(Proc::up_or_left_down)
            {
                let p = &mut self.procs[i];
                p.state = State::Starting { since_ns: now_ns };
                p.attempts.push(Attempt {
                    started_ns: now_ns,
                    ready_ns: None,
                    ended_ns: None,
                    exit: None,
                });
                out.push(Action::Spawn {
                    proc: i,
                    restart: 0,
                });
            }
            if self.procs.iter().all(Proc::up_or_left_down) {
                self.phase = Phase::Running;
                out.push(Action::AllReady);
            }
        }
    }

    /// Ready processes silent past the heartbeat policy are killed (their exit restarts them).
    fn watch_heartbeats(&mut self, now_ns: u64, out: &mut Vec<Action>) {
        let Some(hb) = self.policy.heartbeat else {
            return;
        };
        for (i, p) in self.procs.iter_mut().enumerate() {
            let State::Running {
                since_ns,
                last_beat_ns,
            } = p.state
            else {
                continue;
            };
            let deadline = match last_beat_ns {
                Some(t) => t
                    .saturating_add(hb.timeout_ns)
                    .max(since_ns.saturating_add(hb.grace_ns)),
                None => since_ns.saturating_add(hb.grace_ns),
            };
            if now_ns > deadline {
                p.state = State::Hung;
                out.push(Action::KillHung {
                    proc: i,
                    silent_ns: now_ns.saturating_sub(last_beat_ns.unwrap_or(since_ns)),
                });
            }
        }
    }

    fn advance_stop_current(&mut self, now_ns: u64, out: &mut Vec<Action>) {
        if let Phase::Stopping(outcome) = self.phase.clone() {
            self.advance_stop(now_ns, outcome, out);
        }
    }

    /// Stops the last live process, one stage per grace period; finishes when none is alive.
    fn advance_stop(&mut self, now_ns: u64, outcome: Outcome, out: &mut Vec<Action>) {
        let grace = if self.hurry { 0 } else { self.policy.grace_ns };
        loop {
            let Some(i) = self.procs.iter().rposition(|p| p.state.alive()) else {
                self.phase = Phase::Done;
                out.push(Action::Finish(outcome));
                return;
            };
            let p = &mut self.procs[i];
            let next = match p.state {
                State::Stopping { stage, since_ns } if now_ns.saturating_sub(since_ns) >= grace => {
                    match stage {
                        StopSignal::Interrupt => Some(StopSignal::Terminate),
                        StopSignal::Terminate => Some(StopSignal::Kill),
                        StopSignal::Kill => None,
                    }
                }
                State::Stopping { .. } => return,
                _ => Some(StopSignal::Interrupt),
            };
            match next {
                Some(signal) => {
                    p.state = State::Stopping {
                        stage: signal,
                        since_ns: now_ns,
                    };
                    out.push(Action::Signal { proc: i, signal });
                    return;
                }
                None => {
                    // Survived SIGKILL for a grace period (uninterruptible sleep): go on.
                    p.state = State::Down;
                    out.push(Action::GaveUp { proc: i });
                }
            }
        }
    }
}

#[cfg(test)]
#[path = "tests/core_tests.rs"]
mod tests;
