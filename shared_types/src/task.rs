//! Operator commands to the running task: [`TaskCommandV1`] on
//! [`services::TASK_COMMAND`](crate::services::TASK_COMMAND).

use iceoryx2::prelude::ZeroCopySend;

use crate::{COMMANDER_NAME_CAPACITY, TaskCommandKind, WireError, WireText};

/// Pause, resume or cancel the task planner's task, from the operator panel or the CLI.
///
/// There is one planner per namespace, so a command names no task; it names who gives it (a
/// nonzero id, see [`ArmCommandV2::commander_id_for`](crate::ArmCommandV2::commander_id_for)),
/// which the planner logs. The planner answers on `task/status` (step `paused`, back to its
/// work, or `cancelled`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rexarm::TaskCommandV1")]
#[repr(C)]
pub struct TaskCommandV1 {
    /// Sample counter of the publisher, +1 per sample.
    pub seq: u64,
    /// CLOCK_MONOTONIC time the command was given, ns.
    pub stamp_ns: u64,
    /// Who gives it (never 0).
    pub commander_id: u64,
    /// [`TaskCommandKind`] code (0 is invalid, so a zeroed sample asks nothing).
    pub command: u8,
    /// Explicit padding, always zero.
    pub pad: [u8; 7],
    /// The commander's name for people (`operator_panel`, `rexarm task`).
    pub commander_name: WireText<COMMANDER_NAME_CAPACITY>,
}
const _: () = assert!(size_of::<TaskCommandV1>() == 32 + COMMANDER_NAME_CAPACITY);

impl Default for TaskCommandV1 {
    fn default() -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            commander_id: 0,
            command: 0,
            pad: [0; 7],
            commander_name: WireText::EMPTY,
        }
    }
}

impl TaskCommandV1 {
    /// A command from `commander` (id, name) with zero padding.
    pub fn new(
        seq: u64,
        stamp_ns: u64,
        (commander_id, name): (u64, &str),
        command: TaskCommandKind,
    ) -> Self {
        Self {
            seq,
            stamp_ns,
            commander_id,
            command: command.code(),
            pad: [0; 7],
            commander_name: WireText::new(name),
        }
    }

    /// The decoded [`command`](Self::command) field.
    pub const fn command(&self) -> Result<TaskCommandKind, WireError> {
        TaskCommandKind::from_wire(self.command, "TaskCommandV1.command")
    }

    /// The decoded commander name.
    pub fn commander_name(&self) -> Result<&str, WireError> {
        self.commander_name.decode("TaskCommandV1.commander_name")
    }

    /// Checks every coded field: the command, a nonzero commander, a readable name.
    pub fn validate(&self) -> Result<(), WireError> {
        self.command()?;
        if self.commander_id == 0 {
            return Err(WireError::ZeroCommander {
                field: "TaskCommandV1.commander_id",
            });
        }
        self.commander_name().map(drop)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_reads_back_and_a_zeroed_or_anonymous_one_is_refused() {
        let c = TaskCommandV1::new(3, 7, (42, "operator_panel"), TaskCommandKind::Pause);
        c.validate().unwrap();
        assert_eq!(c.command().unwrap(), TaskCommandKind::Pause);
        assert_eq!(c.commander_name().unwrap(), "operator_panel");
        let zeroed = TaskCommandV1::default();
        let e = zeroed.validate().unwrap_err().to_string();
        assert!(e.contains("TaskCommandV1.command"), "{e}");
        let anonymous = TaskCommandV1 {
            commander_id: 0,
            ..c
        };
        let e = anonymous.validate().unwrap_err().to_string();
        assert!(e.contains("TaskCommandV1.commander_id"), "{e}");
    }
}
