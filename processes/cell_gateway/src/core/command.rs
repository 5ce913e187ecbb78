//! Commands from the fleet, as zenoh queries on `rexarm/<cell>/cmd/<command>`: which command a
//! key names, the sample it becomes on the cell, and when its answer is known.
//!
//! | key | sent on | answered once |
//! |---|---|---|
//! | `cmd/stop` | `arm/command` `Stop` (from anyone) | `arm/status` shows the arm no longer following |
//! | `cmd/estop` | `arm/command` `Estop` (from anyone) | `arm/status` shows `estopped` |
//! | `cmd/task/pause` | `task/command` `Pause` | `task/status` shows `paused` |
//! | `cmd/task/resume` | `task/command` `Resume` | `task/status` shows another step |
//! | `cmd/task/cancel` | `task/command` `Cancel` | `task/status` shows `cancelled` |
//!
//! Nothing else: no plans, jogs or pump actions over the fleet (motion only through the servo
//! loop's own services and its lease, from the cell). Pure: the caller passes the time and the
//! newest status, and publishes what it is told to.

use serde::Serialize;
use shared_types::{ArmMode, ArmStatusV2, TaskCommandKind, TaskStatusV2, TaskStep};

/// How long an arm command waits for `arm/status` (10 Hz) to show it, ns.
pub const ARM_ANSWER_TIMEOUT_NS: u64 = 2_000_000_000;
/// How long a task command waits for `task/status` (2 Hz) to show it, ns.
pub const TASK_ANSWER_TIMEOUT_NS: u64 = 3_000_000_000;
/// A `task/status` older than this means no planner is running, ns.
pub const TASK_STATUS_FRESH_NS: u64 = 2_000_000_000;
/// Every command name, for the error that lists them.
pub const COMMANDS: [&str; 5] = ["stop", "estop", "task/pause", "task/resume", "task/cancel"];

/// A command of the fleet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FleetCommand {
    /// Stop smoothly along the path and hold.
    Stop,
    /// Torque off, latched.
    Estop,
    /// Pause, resume or cancel the planner's task.
    Task(TaskCommandKind),
}

impl FleetCommand {
    /// The command `name` (what follows `cmd/` in the key).
    ///
    /// # Errors
    ///
    /// [`CommandError::Unknown`] listing the commands there are.
    pub fn parse(name: &str) -> Result<Self, CommandError> {
        Ok(match name {
            "stop" => Self::Stop,
            "estop" => Self::Estop,
            "task/pause" => Self::Task(TaskCommandKind::Pause),
            "task/resume" => Self::Task(TaskCommandKind::Resume),
            "task/cancel" => Self::Task(TaskCommandKind::Cancel),
            _ => {
                return Err(CommandError::Unknown {
                    name: name.to_owned(),
                });
            }
        })
    }

    /// Its name in keys and replies.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Stop => "stop",
            Self::Estop => "estop",
            Self::Task(TaskCommandKind::Pause) => "task/pause",
            Self::Task(TaskCommandKind::Resume) => "task/resume",
            Self::Task(TaskCommandKind::Cancel) => "task/cancel",
        }
    }
}

/// A command refused or failed; its text is the error reply.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    /// Not a command.
    #[error("unknown command `{name}`: the commands are {}", COMMANDS.join(", "))]
    Unknown {
        /// What the key named.
        name: String,
    },
    /// A task command with no task running.
    #[error("{command}: no task is running (task/status {why})")]
    NoTask {
        /// The command.
        command: &'static str,
        /// What the status says.
        why: String,
    },
    /// The sample could not be sent on the cell.
    #[error("{command}: the sample could not be sent on `{service}`")]
    NotSent {
        /// The command.
        command: &'static str,
        /// The iceoryx2 service.
        service: String,
    },
    /// Sent, but the cell did not show it in time.
    #[error(
        "{command}: sent on `{service}`, but {shown} did not show it within {timeout_ms} ms ({last})"
    )]
    NotShown {
        /// The command.
        command: &'static str,
        /// The iceoryx2 service it went out on.
        service: String,
        /// What was watched.
        shown: &'static str,
        /// How long, ms.
        timeout_ms: u64,
        /// The last thing seen.
        last: String,
    },
    /// The gateway is stopping.
    #[error("{command}: the gateway is stopping")]
    Stopping {
        /// The command.
        command: &'static str,
    },
}

/// The reply to a query: JSON, `{"ok":true,...}` for a command done (a zenoh reply on the
/// command's key) and `{"ok":false,...}` for one refused or failed (a zenoh error reply).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Reply<'a> {
    /// Whether the command was carried out.
    pub ok: bool,
    /// The cell that answers.
    pub cell: &'a str,
    /// The command's name (the key's rest when it is unknown).
    pub command: &'a str,
    /// What happened (ok) or why not (error).
    pub message: String,
}

impl Reply<'_> {
    /// As JSON bytes.
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }
}

/// Whether a command's answer is known.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Not yet.
    Wait,
    /// Shown: the reply's message.
    Done(String),
    /// Not shown in time: what was seen last.
    TimedOut(String),
}

fn mode_of(s: &ArmStatusV2) -> Option<ArmMode> {
    s.mode().ok()
}

/// Whether `arm/status` shows an arm command sent at `sent_ns`: only a status published after
/// it counts.
pub fn judge_arm(
    command: FleetCommand,
    sent_ns: u64,
    status: Option<&ArmStatusV2>,
    now_ns: u64,
) -> Verdict {
    let fresh = status.filter(|s| s.stamp_ns >= sent_ns);
    let shown = match (command, fresh.and_then(mode_of)) {
        (FleetCommand::Estop, Some(ArmMode::Estopped)) => {
            Some("e-stopped: torque off, latched (arm/status mode estopped)".to_owned())
        }
        (FleetCommand::Stop, Some(m)) if m != ArmMode::Following => Some(format!(
            "stopped: the arm is not following a plan (arm/status mode {m})"
        )),
        _ => None,
    };
    match shown {
        Some(m) => Verdict::Done(m),
        None if now_ns.saturating_sub(sent_ns) > ARM_ANSWER_TIMEOUT_NS => {
            Verdict::TimedOut(match status {
                None => "no arm/status at all: is the servo loop running?".to_owned(),
                Some(s) if s.stamp_ns < sent_ns => format!(
                    "the last arm/status is {} ms older than the command: is the servo loop \
                     running?",
                    (sent_ns - s.stamp_ns) / 1_000_000
                ),
                Some(s) => format!("mode {}", mode_of(s).map_or("(undecodable)", ArmMode::name)),
            })
        }
        None => Verdict::Wait,
    }
}

/// Why a task command cannot go now (no fresh `task/status` of a running task), if it cannot.
///
/// # Errors
///
/// [`CommandError::NoTask`] saying what the status shows.
pub fn check_task_running(
    command: FleetCommand,
    status: Option<&TaskStatusV2>,
    now_ns: u64,
) -> Result<(), CommandError> {
    let no = |why: String| CommandError::NoTask {
        command: command.name(),
        why,
    };
    let s = status.ok_or_else(|| no("never seen: no planner".into()))?;
    let age_ns = now_ns.saturating_sub(s.stamp_ns);
    if age_ns > TASK_STATUS_FRESH_NS {
        return Err(no(format!(
            "{} ms old: the planner is gone",
            age_ns / 1_000_000
        )));
    }
    match s.step() {
        Ok(TaskStep::Done | TaskStep::Failed | TaskStep::Cancelled) | Err(_) => {
            let step = s.step().map_or("(undecodable)", TaskStep::name);
            Err(no(format!("step {step}: the task has ended")))
        }
        Ok(_) => Ok(()),
    }
}

/// What a `task/status` published at or after `sent_ns` says of a task command sent then: its
/// message for the operator once the planner shows it (the operator panel judges its own task
/// buttons with this too), `None` before.
pub fn task_shown(
    kind: TaskCommandKind,
    sent_ns: u64,
    status: Option<&TaskStatusV2>,
) -> Option<&'static str> {
    let step = status
        .filter(|s| s.stamp_ns >= sent_ns)
        .and_then(|s| s.step().ok());
    match (kind, step) {
        (TaskCommandKind::Pause, Some(TaskStep::Paused)) => Some("paused: the arm holds"),
        (TaskCommandKind::Resume, Some(s)) if s != TaskStep::Paused => {
            Some("resumed: the planner looks again before it moves")
        }
        (TaskCommandKind::Cancel, Some(TaskStep::Cancelled)) => {
            Some("cancelled: the arm stopped, the lease given back")
        }
        _ => None,
    }
}

/// Whether `task/status` shows a task command sent at `sent_ns`.
pub fn judge_task(
    kind: TaskCommandKind,
    sent_ns: u64,
    status: Option<&TaskStatusV2>,
    now_ns: u64,
) -> Verdict {
    match task_shown(kind, sent_ns, status) {
        Some(m) => Verdict::Done(m.to_owned()),
        None if now_ns.saturating_sub(sent_ns) > TASK_ANSWER_TIMEOUT_NS => Verdict::TimedOut(
            status
                .and_then(|s| s.step().ok())
                .map_or("no task/status".to_owned(), |s| format!("step {s}")),
        ),
        None => Verdict::Wait,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn status(stamp_ns: u64, mode: ArmMode) -> ArmStatusV2 {
        ArmStatusV2 {
            stamp_ns,
            mode: mode.code(),
            ..ArmStatusV2::default()
        }
    }

    fn task(stamp_ns: u64, step: TaskStep) -> TaskStatusV2 {
        TaskStatusV2 {
            stamp_ns,
            step: step.code(),
            task: shared_types::TaskKind::Stack.code(),
            ..TaskStatusV2::default()
        }
    }

    #[test]
    fn every_command_name_parses_back_and_others_are_listed() {
        for name in COMMANDS {
            assert_eq!(FleetCommand::parse(name).unwrap().name(), name);
        }
        let e = FleetCommand::parse("jog").unwrap_err().to_string();
        assert!(e.contains("`jog`") && e.contains("task/cancel"), "{e}");
    }

    #[test]
    fn a_stop_is_answered_once_a_later_status_shows_the_arm_not_following() {
        let sent = 1_000 * MS;
        let old = status(sent - 50 * MS, ArmMode::Holding);
        assert_eq!(
            judge_arm(FleetCommand::Stop, sent, Some(&old), sent + MS),
            Verdict::Wait,
            "a status from before the command proves nothing"
        );
        let moving = status(sent + 100 * MS, ArmMode::Following);
        assert_eq!(
            judge_arm(FleetCommand::Stop, sent, Some(&moving), sent + 100 * MS),
            Verdict::Wait
        );
        let held = status(sent + 300 * MS, ArmMode::Holding);
        assert!(matches!(
            judge_arm(FleetCommand::Stop, sent, Some(&held), sent + 300 * MS),
            Verdict::Done(m) if m.contains("holding")
        ));
        assert!(matches!(
            judge_arm(FleetCommand::Estop, sent, Some(&held), sent + 300 * MS),
            Verdict::Wait
        ));
        let estopped = status(sent + 20 * MS, ArmMode::Estopped);
        assert!(matches!(
            judge_arm(FleetCommand::Estop, sent, Some(&estopped), sent + 20 * MS),
            Verdict::Done(_)
        ));
    }

    #[test]
    fn an_arm_command_times_out_naming_what_was_seen() {
        let sent = 1_000 * MS;
        let late = sent + ARM_ANSWER_TIMEOUT_NS + MS;
        assert!(matches!(
            judge_arm(FleetCommand::Stop, sent, None, late),
            Verdict::TimedOut(m) if m.contains("servo loop")
        ));
        let old = status(sent - 500 * MS, ArmMode::Holding);
        assert!(matches!(
            judge_arm(FleetCommand::Stop, sent, Some(&old), late),
            Verdict::TimedOut(m) if m.contains("500 ms older")
        ));
    }

    #[test]
    fn task_commands_need_a_running_task_and_wait_for_its_step() {
        let now = 10_000 * MS;
        let pause = FleetCommand::Task(TaskCommandKind::Pause);
        assert!(check_task_running(pause, None, now).is_err());
        let stale = task(now - 3_000 * MS, TaskStep::Picking);
        let e = check_task_running(pause, Some(&stale), now).unwrap_err();
        assert!(e.to_string().contains("3000 ms old"), "{e}");
        let done = task(now, TaskStep::Done);
        assert!(check_task_running(pause, Some(&done), now).is_err());
        let picking = task(now, TaskStep::Picking);
        check_task_running(pause, Some(&picking), now).unwrap();

        let sent = now;
        assert_eq!(
            judge_task(TaskCommandKind::Pause, sent, Some(&picking), sent + MS),
            Verdict::Wait
        );
        let paused = task(sent + 400 * MS, TaskStep::Paused);
        assert!(matches!(
            judge_task(TaskCommandKind::Pause, sent, Some(&paused), sent + 400 * MS),
            Verdict::Done(_)
        ));
        assert!(matches!(
            judge_task(
                TaskCommandKind::Cancel,
                sent,
                Some(&paused),
                sent + TASK_ANSWER_TIMEOUT_NS + MS
            ),
            Verdict::TimedOut(m) if m == "step paused"
        ));
    }

    #[test]
    fn replies_are_json_with_ok_cell_and_command() {
        let r = Reply {
            ok: false,
            cell: "A",
            command: "stop",
            message: "why".into(),
        };
        let v: serde_json::Value = serde_json::from_slice(&r.to_json()).unwrap();
        assert_eq!(v["ok"], false);
        assert_eq!(v["cell"], "A");
    }
}
