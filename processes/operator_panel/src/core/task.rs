//! Tasks from the page: a start request checked, the planner's command line built from it, the
//! planner's log kept for the browser, and what a pause, resume or cancel waits for. Pure: the
//! caller spawns the process, publishes on `task/command` and passes the newest `task/status`.

use std::collections::VecDeque;
use std::path::Path;

use serde::{Deserialize, Serialize};
use shared_types::{BlockColor, TaskCommandKind, TaskKind, TaskStatusV2, TaskStep};

use crate::core::command::RequestError;

/// A planner whose `task/status` is older than this is gone (it publishes every 0.5 s), ns.
pub const STATUS_FRESH_NS: u64 = 2_000_000_000;
/// How long a pause, resume or cancel waits for the planner to show it, ns.
pub const TASK_ANSWER_TIMEOUT_NS: u64 = 2_000_000_000;
/// Lines of the planner's log kept for the page.
pub const LOG_LINES: usize = 200;

/// `POST /api/task-start`: `{"task": "stack"|"line"|"pick-stack", "colors": [...]}`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskStartRequest {
    /// The task's name.
    pub task: String,
    /// pick-stack: three distinct colours, bottom first; place: one.
    #[serde(default)]
    pub colors: Vec<String>,
    /// place only: where the block goes, world x, y, mm.
    #[serde(default)]
    pub to_mm: Option<[f64; 2]>,
}

/// A task the panel may start, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskLaunch {
    /// Which.
    pub task: TaskKind,
    /// pick-stack's colours, bottom first; place's one (empty otherwise).
    pub colors: Vec<BlockColor>,
    /// place: where the block goes, world x, y, mm.
    pub to_mm: Option<[f64; 2]>,
}

impl TaskStartRequest {
    /// Checks the task and its colours.
    ///
    /// # Errors
    ///
    /// [`RequestError::OutOfRange`] naming `task_start.task` or `task_start.colors`.
    pub fn check(&self) -> Result<TaskLaunch, RequestError> {
        let bad = |field, value: String, reason: &str| RequestError::OutOfRange {
            field,
            value,
            reason: reason.to_owned(),
        };
        let task: TaskKind = self
            .task
            .parse()
            .ok()
            .filter(|t| *t != TaskKind::CalibrateArm)
            .ok_or_else(|| {
                bad(
                    "task_start.task",
                    format!("{:?}", self.task),
                    "not a task (stack, line, pick-stack, place, sky, sort)",
                )
            })?;
        let mut colors = Vec::new();
        for c in &self.colors {
            let color: BlockColor = c.parse().map_err(|e: shared_types::ParseNameError| {
                bad("task_start.colors", format!("{c:?}"), &e.to_string())
            })?;
            if colors.contains(&color) {
                return Err(bad("task_start.colors", format!("{c:?}"), "given twice"));
            }
            colors.push(color);
        }
        match (task, colors.len()) {
            (TaskKind::PickStack, 3) | (TaskKind::Place, 1) => {}
            (TaskKind::Place, n) => {
                return Err(bad(
                    "task_start.colors",
                    n.to_string(),
                    "place takes one colour (the block to move)",
                ));
            }
            (TaskKind::PickStack, n) => {
                return Err(bad(
                    "task_start.colors",
                    n.to_string(),
                    "pick-stack takes three colours, bottom first",
                ));
            }
            (_, 0) => {}
            (_, n) => {
                return Err(bad(
                    "task_start.colors",
                    n.to_string(),
                    "only pick-stack and place take colours",
                ));
            }
        }
        let to_mm = match (task, self.to_mm) {
            (TaskKind::Place, Some(xy)) if xy.iter().all(|v| v.is_finite()) => Some(xy),
            (TaskKind::Place, given) => {
                return Err(bad(
                    "task_start.to_mm",
                    format!("{given:?}"),
                    "place needs [x, y], world mm",
                ));
            }
            (_, None) => None,
            (_, Some(xy)) => {
                return Err(bad(
                    "task_start.to_mm",
                    format!("{xy:?}"),
                    "only place takes a destination",
                ));
            }
        };
        Ok(TaskLaunch {
            task,
            colors,
            to_mm,
        })
    }
}

impl TaskLaunch {
    /// The planner's arguments: the panel's own cell, namespace and arm calibration, the task,
    /// its colours and where its summary goes.
    pub fn planner_args(
        &self,
        config: &Path,
        namespace: &str,
        arm_calib: Option<&Path>,
        summary: &Path,
    ) -> Vec<String> {
        let mut a = vec![
            "--config".to_owned(),
            config.display().to_string(),
            "--namespace".to_owned(),
            namespace.to_owned(),
            "--task".to_owned(),
            self.task.name().to_owned(),
            "--summary".to_owned(),
            summary.display().to_string(),
        ];
        if !self.colors.is_empty() {
            let names: Vec<&str> = self.colors.iter().map(|c| c.name()).collect();
            a.extend(["--colors".to_owned(), names.join(",")]);
        }
        if let Some([x, y]) = self.to_mm {
            // One argument with `=`: a negative x must not read as a flag.
            a.push(format!("--place-at={x:.1},{y:.1}"));
        }
        if let Some(f) = arm_calib {
            a.extend(["--arm-calib".to_owned(), f.display().to_string()]);
        }
        a
    }
}

/// The task the planner on `task/status` is running (fresh, and neither done, failed nor
/// cancelled), as `stack, placing`.
pub fn running(status: Option<&TaskStatusV2>, now_ns: u64) -> Option<String> {
    let s = status?;
    if now_ns.saturating_sub(s.stamp_ns) > STATUS_FRESH_NS {
        return None;
    }
    let step = s.step().ok()?;
    if matches!(
        step,
        TaskStep::Done | TaskStep::Failed | TaskStep::Cancelled
    ) {
        return None;
    }
    // A planner reports `idle` until its first pick: running, if it names its task.
    let task = s.task().ok().flatten()?;
    Some(format!("{task}, {step}"))
}

/// What a pause, resume or cancel sent at `sent_ns` has come to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TaskVerdict {
    /// Not shown yet.
    Wait,
    /// Shown: the message for the operator.
    Done(String),
    /// Not shown in time.
    Failed(String),
}

/// Judges `command` (sent at `sent_ns`) against the newest status.
pub fn judge(
    command: TaskCommandKind,
    sent_ns: u64,
    status: Option<&TaskStatusV2>,
    now_ns: u64,
) -> TaskVerdict {
    match cell_gateway::core::command::task_shown(command, sent_ns, status) {
        Some(m) => TaskVerdict::Done(m.to_owned()),
        None if now_ns.saturating_sub(sent_ns) > TASK_ANSWER_TIMEOUT_NS => {
            TaskVerdict::Failed(format!(
                "{command}: the planner did not show it within {} s",
                TASK_ANSWER_TIMEOUT_NS / 1_000_000_000
            ))
        }
        None => TaskVerdict::Wait,
    }
}

/// How the last planner ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ended {
    /// Its task.
    pub task: String,
    /// Its exit status (None: a signal).
    pub exit_code: Option<i32>,
    /// `done`, `failed or cancelled`, `bad input`, ...
    pub outcome: String,
    /// Its summary (`--summary`), as it wrote it.
    pub summary: Option<serde_json::Value>,
}

/// The planner's part of the telemetry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunView {
    /// The task of the planner running now, started by the panel.
    pub running: Option<String>,
    /// Its pid.
    pub pid: Option<u32>,
    /// How the last one ended.
    pub last: Option<Ended>,
    /// The newest lines of the log.
    pub log: Vec<LogLine>,
}

/// One line of the planner's log.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LogLine {
    /// Its number, from 1 over the panel's life.
    pub seq: u64,
    /// The text, escape codes removed.
    pub text: String,
}

/// The newest [`LOG_LINES`] lines of the planners the panel started.
#[derive(Debug, Clone, Default)]
pub struct LogRing {
    lines: VecDeque<LogLine>,
    seq: u64,
}

impl LogRing {
    /// Adds a line (ANSI escape sequences removed).
    pub fn push(&mut self, raw: &str) {
        self.seq += 1;
        if self.lines.len() == LOG_LINES {
            self.lines.pop_front();
        }
        self.lines.push_back(LogLine {
            seq: self.seq,
            text: strip_ansi(raw.trim_end()),
        });
    }

    /// The number of the newest line (0 before any).
    pub const fn seq(&self) -> u64 {
        self.seq
    }

    /// The newest `n` lines, oldest first.
    pub fn tail(&self, n: usize) -> Vec<LogLine> {
        let skip = self.lines.len().saturating_sub(n);
        self.lines.iter().skip(skip).cloned().collect()
    }
}

/// `text` without its ANSI escape sequences (`ESC [ ... letter`).
pub fn strip_ansi(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            if chars.next() == Some('[') {
                for d in chars.by_ref() {
                    if d.is_ascii_alphabetic() {
                        break;
                    }
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::WireText;

    fn req(task: &str, colors: &[&str]) -> TaskStartRequest {
        TaskStartRequest {
            task: task.to_owned(),
            colors: colors.iter().map(|&c| c.to_owned()).collect(),
            to_mm: None,
        }
    }

    #[test]
    fn a_start_is_checked_and_becomes_the_planners_command_line() {
        let l = req("pick-stack", &["red", "Green", "blue"])
            .check()
            .unwrap();
        assert_eq!(
            l.colors,
            [BlockColor::Red, BlockColor::Green, BlockColor::Blue]
        );
        let a = l.planner_args(
            Path::new("config/cell.toml"),
            "ns",
            Some(Path::new("arm.toml")),
            Path::new("/tmp/s.json"),
        );
        assert_eq!(
            a.join(" "),
            "--config config/cell.toml --namespace ns --task pick-stack --summary /tmp/s.json \
             --colors red,green,blue --arm-calib arm.toml"
        );
        let stack = req("stack", &[]).check().unwrap();
        assert_eq!(stack.task, TaskKind::Stack);
        let sky = req("sky", &[]).check().unwrap();
        let a = sky.planner_args(Path::new("c.toml"), "ns", None, Path::new("s.json"));
        assert_eq!(
            a.join(" "),
            "--config c.toml --namespace ns --task sky --summary s.json"
        );
        let e = req("sky", &["red"]).check().unwrap_err().to_string();
        assert!(e.contains("only pick-stack and place take colours"), "{e}");
        let e = req("dance", &[]).check().unwrap_err().to_string();
        assert!(
            e.starts_with("task_start.task = \"dance\": not a task"),
            "{e}"
        );
        let e = req("calibrate-arm", &[]).check().unwrap_err().to_string();
        assert!(e.contains("not a task"), "{e}");
        let e = req("pick-stack", &["red"]).check().unwrap_err().to_string();
        assert!(
            e.contains("task_start.colors = 1: pick-stack takes three"),
            "{e}"
        );
        let e = req("pick-stack", &["red", "red", "blue"])
            .check()
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"red\": given twice"), "{e}");
        let e = req("line", &["mauve"]).check().unwrap_err().to_string();
        assert!(e.contains("\"mauve\"") && e.contains("BlockColor"), "{e}");
        let e = req("line", &["red"]).check().unwrap_err().to_string();
        assert!(e.contains("only pick-stack and place take colours"), "{e}");
        let place = TaskStartRequest {
            to_mm: Some([-100.0, -50.0]),
            ..req("place", &["yellow"])
        };
        let l = place.check().unwrap();
        let a = l.planner_args(Path::new("c.toml"), "ns", None, Path::new("s.json"));
        assert!(
            a.join(" ")
                .ends_with("--colors yellow --place-at=-100.0,-50.0"),
            "{a:?}"
        );
        let e = req("place", &["yellow"]).check().unwrap_err().to_string();
        assert!(e.contains("task_start.to_mm = None: place needs"), "{e}");
        let e = TaskStartRequest {
            to_mm: Some([1.0, 2.0]),
            ..req("stack", &[])
        }
        .check()
        .unwrap_err()
        .to_string();
        assert!(e.contains("only place takes a destination"), "{e}");
    }

    fn status(step: TaskStep, stamp_ns: u64) -> TaskStatusV2 {
        TaskStatusV2 {
            stamp_ns,
            task: TaskKind::Stack.code(),
            step: step.code(),
            message: WireText::new("x"),
            ..TaskStatusV2::default()
        }
    }

    #[test]
    fn a_task_runs_while_its_status_is_fresh_and_unfinished() {
        let s = status(TaskStep::Placing, 1_000);
        assert_eq!(
            running(Some(&s), 1_000 + STATUS_FRESH_NS).as_deref(),
            Some("stack, placing")
        );
        assert_eq!(running(Some(&s), 2_000 + STATUS_FRESH_NS), None);
        assert_eq!(running(Some(&status(TaskStep::Done, 1_000)), 1_000), None);
        assert_eq!(
            running(Some(&status(TaskStep::Cancelled, 1_000)), 1_000),
            None
        );
        assert_eq!(running(None, 0), None);
        let starting = status(TaskStep::Idle, 1_000);
        assert_eq!(
            running(Some(&starting), 1_000).as_deref(),
            Some("stack, idle")
        );
        let none = TaskStatusV2 {
            task: shared_types::NO_TASK,
            ..starting
        };
        assert_eq!(running(Some(&none), 1_000), None);
    }

    #[test]
    fn a_command_is_done_when_a_later_status_shows_it() {
        let paused_old = status(TaskStep::Paused, 5);
        let paused = status(TaskStep::Paused, 20);
        let placing = status(TaskStep::Placing, 30);
        let p = TaskCommandKind::Pause;
        assert_eq!(judge(p, 10, Some(&paused_old), 15), TaskVerdict::Wait);
        assert!(matches!(
            judge(p, 10, Some(&paused), 25),
            TaskVerdict::Done(_)
        ));
        let r = TaskCommandKind::Resume;
        assert_eq!(judge(r, 10, Some(&paused), 25), TaskVerdict::Wait);
        assert!(matches!(
            judge(r, 10, Some(&placing), 35),
            TaskVerdict::Done(_)
        ));
        let c = TaskCommandKind::Cancel;
        let late = 11 + TASK_ANSWER_TIMEOUT_NS;
        match judge(c, 10, Some(&placing), late) {
            TaskVerdict::Failed(m) => assert!(m.contains("cancel: the planner did not"), "{m}"),
            v => panic!("{v:?}"),
        }
    }

    #[test]
    fn the_log_keeps_the_newest_lines_without_escape_codes() {
        let mut log = LogRing::default();
        for i in 0..LOG_LINES + 5 {
            log.push(&format!("\u{1b}[32m INFO\u{1b}[0m line {i}\n"));
        }
        assert_eq!(log.seq(), (LOG_LINES + 5) as u64);
        let t = log.tail(2);
        assert_eq!(t[1].text, " INFO line 204");
        assert_eq!(t[1].seq, 205);
        assert_eq!(t[0].seq, 204);
        assert_eq!(log.tail(1000).len(), LOG_LINES);
    }
}
