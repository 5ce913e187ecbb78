//! What an operator asks of the running task on `task/command` (pause, resume, cancel), decided
//! without I/O: the shell feeds it commands and the arm's mode, and does what it answers.

use shared_types::{ArmMode, TaskCommandKind, TaskCommandV1, TaskStatusV2, TaskStep, WireText};

/// While paused, a plan seen running again (one sent just before the pause and taken after the
/// stop) is stopped again, at most this often, ns.
const RESTOP_PERIOD_NS: u64 = 100_000_000;

/// What the shell does for a command or a cycle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Nothing.
    None,
    /// Stop the arm smoothly (and hold): a pause, or a plan running while paused.
    StopArm,
    /// Go on stepping the planner.
    Resume,
    /// Stop the arm, give the lease back and end the task as cancelled.
    Cancel,
}

/// The operator's hold on the task.
#[derive(Debug, Clone, Default)]
pub struct Operator {
    paused: Option<Paused>,
    cancelled_by: Option<String>,
    last_stop_ns: u64,
}

#[derive(Debug, Clone)]
struct Paused {
    by: String,
    since_ns: u64,
}

impl Operator {
    /// Whether the task is paused (the planner is not stepped).
    pub const fn paused(&self) -> bool {
        self.paused.is_some()
    }

    /// Who cancelled the task, once it is.
    pub fn cancelled_by(&self) -> Option<&str> {
        self.cancelled_by.as_deref()
    }

    /// One command: what to do, or why it is ignored (logged by the shell).
    ///
    /// # Errors
    ///
    /// A malformed sample, a pause while paused, a resume while running, anything after a
    /// cancel: the reason, naming the command and who sent it.
    pub fn take(&mut self, now_ns: u64, command: &TaskCommandV1) -> Result<Action, String> {
        command
            .validate()
            .map_err(|e| format!("task/command refused: {e}"))?;
        let kind = command.command().map_err(|e| e.to_string())?;
        let by = command.commander_name().unwrap_or("?").to_owned();
        if self.cancelled_by.is_some() {
            return Err(format!("{kind} from {by:?} ignored: the task is cancelled"));
        }
        match (kind, self.paused.is_some()) {
            (TaskCommandKind::Pause, false) => {
                self.paused = Some(Paused {
                    by,
                    since_ns: now_ns,
                });
                self.last_stop_ns = now_ns;
                Ok(Action::StopArm)
            }
            (TaskCommandKind::Pause, true) => {
                Err(format!("pause from {by:?} ignored: already paused"))
            }
            (TaskCommandKind::Resume, true) => {
                self.paused = None;
                Ok(Action::Resume)
            }
            (TaskCommandKind::Resume, false) => Err(format!(
                "resume from {by:?} ignored: the task is not paused"
            )),
            (TaskCommandKind::Cancel, _) => {
                self.paused = None;
                self.cancelled_by = Some(by);
                Ok(Action::Cancel)
            }
        }
    }

    /// Each cycle while paused: stop the arm again if it follows a plan.
    pub fn while_paused(&mut self, now_ns: u64, mode: Option<ArmMode>) -> Action {
        if self.paused.is_some()
            && mode == Some(ArmMode::Following)
            && now_ns.saturating_sub(self.last_stop_ns) >= RESTOP_PERIOD_NS
        {
            self.last_stop_ns = now_ns;
            return Action::StopArm;
        }
        Action::None
    }

    /// The status to publish instead of the planner's while paused or once cancelled: the
    /// planner's last, with the step and a message saying who and since when.
    pub fn status(&self, now_ns: u64, last: &TaskStatusV2) -> Option<TaskStatusV2> {
        let (step, message) = if let Some(by) = &self.cancelled_by {
            (TaskStep::Cancelled, format!("cancelled by {by}"))
        } else if let Some(p) = &self.paused {
            let for_s = now_ns.saturating_sub(p.since_ns) as f64 / 1e9;
            let was = last.step().map_or("?", TaskStep::name);
            (
                TaskStep::Paused,
                format!("paused by {} for {for_s:.1} s (was {was})", p.by),
            )
        } else {
            return None;
        };
        let mut status = *last;
        status.stamp_ns = now_ns;
        status.step = step.code();
        status.message = WireText::new(&message);
        Some(status)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(kind: TaskCommandKind) -> TaskCommandV1 {
        TaskCommandV1::new(1, 0, (7, "operator_panel"), kind)
    }

    #[test]
    fn pause_stops_the_arm_once_resume_goes_on_and_doubles_are_refused() {
        let mut op = Operator::default();
        let e = op.take(0, &cmd(TaskCommandKind::Resume)).unwrap_err();
        assert!(e.contains("not paused"), "{e}");
        assert_eq!(
            op.take(10, &cmd(TaskCommandKind::Pause)),
            Ok(Action::StopArm)
        );
        assert!(op.paused());
        let e = op.take(20, &cmd(TaskCommandKind::Pause)).unwrap_err();
        assert!(
            e.contains("already paused") && e.contains("operator_panel"),
            "{e}"
        );
        let last = TaskStatusV2 {
            step: TaskStep::Placing.code(),
            ..TaskStatusV2::default()
        };
        let s = op.status(2_000_000_010, &last).unwrap();
        assert_eq!(s.step().unwrap(), TaskStep::Paused);
        let m = s.message().unwrap();
        assert!(
            m.contains("paused by operator_panel for 2.0 s (was placing)"),
            "{m}"
        );
        assert_eq!(
            op.take(30, &cmd(TaskCommandKind::Resume)),
            Ok(Action::Resume)
        );
        assert!(!op.paused());
        assert_eq!(op.status(40, &last), None);
    }

    #[test]
    fn a_plan_running_while_paused_is_stopped_again_at_most_every_100_ms() {
        let mut op = Operator::default();
        assert_eq!(op.while_paused(0, Some(ArmMode::Following)), Action::None);
        op.take(0, &cmd(TaskCommandKind::Pause)).unwrap();
        let following = Some(ArmMode::Following);
        assert_eq!(op.while_paused(50_000_000, following), Action::None);
        assert_eq!(op.while_paused(100_000_000, following), Action::StopArm);
        assert_eq!(op.while_paused(150_000_000, following), Action::None);
        assert_eq!(
            op.while_paused(300_000_000, Some(ArmMode::Holding)),
            Action::None
        );
    }

    #[test]
    fn cancel_ends_everything_and_a_malformed_command_is_named() {
        let mut op = Operator::default();
        let mut bad = cmd(TaskCommandKind::Pause);
        bad.command = 9;
        let e = op.take(0, &bad).unwrap_err();
        assert!(
            e.contains("TaskCommandV1.command") && e.contains('9'),
            "{e}"
        );
        assert!(!op.paused());
        op.take(0, &cmd(TaskCommandKind::Pause)).unwrap();
        assert_eq!(
            op.take(5, &cmd(TaskCommandKind::Cancel)),
            Ok(Action::Cancel)
        );
        assert_eq!(op.cancelled_by(), Some("operator_panel"));
        let s = op.status(6, &TaskStatusV2::default()).unwrap();
        assert_eq!(s.step().unwrap(), TaskStep::Cancelled);
        let e = op.take(7, &cmd(TaskCommandKind::Resume)).unwrap_err();
        assert!(e.contains("cancelled"), "{e}");
    }
}
