//! `RUN/supervisor.json`: processes, restarts, exit codes, durations, what iceoryx2 left.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::cli::Launch;
use crate::core::{EndReason, Exit, Outcome, ProcRecord};

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The supervisor's exit status.
    pub exit_code: u8,
    /// Why the run ended, in words.
    pub reason: String,
    /// The namespace.
    pub namespace: String,
    /// From the supervisor's start to the last process stopped, s.
    pub duration_s: f64,
    /// Every process, in launch order.
    pub processes: Vec<ProcReport>,
    /// What iceoryx2 left.
    pub iceoryx2: IoxReport,
}

/// One process.
#[derive(Debug, Clone, Serialize)]
pub struct ProcReport {
    /// Its name.
    pub name: String,
    /// The program.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<String>,
    /// Its log.
    pub log: PathBuf,
    /// Restarts done.
    pub restarts: u32,
    /// Every start.
    pub runs: Vec<RunReport>,
}

/// One start of a process; times in s from the supervisor's start.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// Its pid.
    pub pid: Option<u32>,
    /// When it was spawned.
    pub started_s: f64,
    /// When it logged `ready:`.
    pub ready_s: Option<f64>,
    /// When it was reaped.
    pub ended_s: Option<f64>,
    /// How long it ran, s.
    pub duration_s: Option<f64>,
    /// Its exit status, if it exited.
    pub exit_code: Option<i32>,
    /// The signal that killed it, if one did.
    pub signal: Option<i32>,
}

/// What iceoryx2 left after the run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct IoxReport {
    /// Dead nodes removed before starts and at the end.
    pub dead_nodes_cleaned: u64,
    /// Services of the namespace removed at the end because no live node used them.
    pub orphans_removed: Vec<String>,
    /// Services of the namespace still listed at the end.
    pub services_left: Vec<String>,
    /// Files under /dev/shm and /tmp/rexarm/iceoryx2 of the namespace's services still there at the end.
    pub files_left: Vec<String>,
    /// How many service tokens (hashes, ids) were looked for in file names.
    pub tokens_checked: usize,
    /// iceoryx2 errors met while checking.
    pub errors: Vec<String>,
}

fn s(ns: u64) -> f64 {
    ns as f64 / 1e9
}

/// Words for an end reason.
pub fn describe(reason: &EndReason, names: &[String]) -> String {
    let n = |i: &usize| names.get(*i).map_or("?", String::as_str).to_owned();
    match reason {
        EndReason::TaskDone => "task done".into(),
        EndReason::TaskFailed => "task failed".into(),
        EndReason::BadInput { proc } => format!("{} exited 1 (bad config or input)", n(proc)),
        EndReason::Interrupted { signal } => format!("stopped by signal {signal}"),
        EndReason::NotReady { proc } => format!("{} did not log ready: in time", n(proc)),
        EndReason::RestartsExhausted { proc, exit } => {
            format!("{} ended with {exit} with no restart left", n(proc))
        }
        EndReason::SpawnFailed { proc, reason } => format!("cannot start {}: {reason}", n(proc)),
    }
}

impl Report {
    /// Builds the report from the core's records and the shell's pids.
    pub fn new(
        outcome: &Outcome,
        namespace: &str,
        records: Vec<ProcRecord>,
        slots: Vec<(Launch, PathBuf, Vec<u32>)>,
        duration_ns: u64,
        iceoryx2: IoxReport,
    ) -> Self {
        let names: Vec<String> = records.iter().map(|r| r.spec.name.clone()).collect();
        let processes = records
            .into_iter()
            .zip(slots)
            .map(|(r, (launch, log, pids))| ProcReport {
                name: r.spec.name,
                program: launch.program,
                args: launch.args,
                log,
                restarts: r.restarts,
                runs: r
                    .attempts
                    .iter()
                    .enumerate()
                    .map(|(i, a)| RunReport {
                        pid: pids.get(i).copied(),
                        started_s: s(a.started_ns),
                        ready_s: a.ready_ns.map(s),
                        ended_s: a.ended_ns.map(s),
                        duration_s: a.ended_ns.map(|e| s(e.saturating_sub(a.started_ns))),
                        exit_code: match a.exit {
                            Some(Exit::Code(c)) => Some(c),
                            _ => None,
                        },
                        signal: match a.exit {
                            Some(Exit::Signal(g)) => Some(g),
                            _ => None,
                        },
                    })
                    .collect(),
            })
            .collect();
        Self {
            exit_code: outcome.code,
            reason: describe(&outcome.reason, &names),
            namespace: namespace.to_owned(),
            duration_s: s(duration_ns),
            processes,
            iceoryx2,
        }
    }

    /// Writes it as pretty JSON to `path`, atomically (a temp file renamed).
    ///
    /// # Errors
    ///
    /// The OS error.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text + "\n")?;
        std::fs::rename(&tmp, path)
    }
}
