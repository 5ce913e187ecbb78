//! Slow-rate health reports: the servo loop's [`ArmStatusV2`] and the planner's
//! [`TaskStatusV2`].

use iceoryx2::prelude::ZeroCopySend;

use crate::{
    ArmMode, BlockColor, COMMANDER_NAME_CAPACITY, JOINT_COUNT, RejectCode, TEXT_CAPACITY, TaskKind,
    TaskStep, WireError, WireText,
};

/// Fault bits of [`ArmStatusV2::faults`].
///
/// A bit is set while its condition holds; the servo loop counts the events behind it in the
/// counters of [`ArmStatusV2`].
pub mod faults {
    use crate::JOINT_COUNT;

    /// No servo answered for the configured timeout, or the serial port failed.
    pub const BUS_LOST: u32 = 1 << 0;
    /// The gripper board does not answer its state query.
    pub const GRIPPER_SILENT: u32 = 1 << 1;
    /// Cycles overran their deadline more often than the configured tolerance.
    pub const DEADLINE_MISSED: u32 = 1 << 2;
    /// A joint stayed further from its goal than the configured tolerance (blocked, collided).
    pub const TRACKING_ERROR: u32 = 1 << 3;
    /// The arm stopped and holds because the gripper went silent with the pump on (a block may
    /// hang on the cup); the lease holder resumes once the board answers again.
    pub const GRIPPER_HOLD: u32 = 1 << 4;

    /// First bit of [`SERVO_SILENT`].
    pub const SERVO_SILENT_SHIFT: u32 = 8;
    /// Servo of joint `i` (id `i + 1`) does not answer: bit `8 + i`.
    pub const SERVO_SILENT: [u32; JOINT_COUNT] = joint_bits(SERVO_SILENT_SHIFT);

    /// First bit of [`SERVO_ERROR`].
    pub const SERVO_ERROR_SHIFT: u32 = 16;
    /// Servo of joint `i` reports a hardware error in its status packet (overload, overheating,
    /// input voltage): bit `16 + i`.
    pub const SERVO_ERROR: [u32; JOINT_COUNT] = joint_bits(SERVO_ERROR_SHIFT);

    /// Every bit defined above; others are reserved and must be zero.
    pub const KNOWN: u32 = BUS_LOST
        | GRIPPER_SILENT
        | DEADLINE_MISSED
        | TRACKING_ERROR
        | GRIPPER_HOLD
        | (((1 << JOINT_COUNT) - 1) << SERVO_SILENT_SHIFT)
        | (((1 << JOINT_COUNT) - 1) << SERVO_ERROR_SHIFT);

    const fn joint_bits(shift: u32) -> [u32; JOINT_COUNT] {
        let mut bits = [0; JOINT_COUNT];
        let mut i = 0;
        while i < JOINT_COUNT {
            bits[i] = 1 << (shift + i as u32);
            i += 1;
        }
        bits
    }

    /// Names of the set bits, for logs and the CLI, e.g. `["bus-lost", "servo-3-silent"]`
    /// (servo ids, not joint indices); unknown bits show as `reserved`.
    pub fn names(faults: u32) -> impl Iterator<Item = &'static str> {
        const NAMES: [&str; 32] = {
            let mut names = ["reserved"; 32];
            names[0] = "bus-lost";
            names[1] = "gripper-silent";
            names[2] = "deadline-missed";
            names[3] = "tracking-error";
            names[4] = "gripper-hold";
            let silent = [
                "servo-1-silent",
                "servo-2-silent",
                "servo-3-silent",
                "servo-4-silent",
                "servo-5-silent",
                "servo-6-silent",
            ];
            let error = [
                "servo-1-error",
                "servo-2-error",
                "servo-3-error",
                "servo-4-error",
                "servo-5-error",
                "servo-6-error",
            ];
            let mut i = 0;
            while i < JOINT_COUNT {
                names[SERVO_SILENT_SHIFT as usize + i] = silent[i];
                names[SERVO_ERROR_SHIFT as usize + i] = error[i];
                i += 1;
            }
            names
        };
        (0..32)
            .filter(move |bit| faults & (1 << bit) != 0)
            .map(|bit| NAMES[bit])
    }
}

/// The servo loop's health, published at a slow rate and on every change, on
/// [`services::ARM_STATUS`](crate::services::ARM_STATUS).
///
/// Counters count since the servo loop started and never reset, so a reader can difference two
/// samples.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("rexarm::ArmStatusV2")]
#[repr(C)]
pub struct ArmStatusV2 {
    /// Sample counter of the publisher, +1 per sample.
    pub seq: u64,
    /// CLOCK_MONOTONIC time of publication, ns.
    pub stamp_ns: u64,
    /// Control cycles run.
    pub cycles: u64,
    /// Cycles that ended after the next deadline.
    pub overruns: u64,
    /// Status packets that did not arrive in time.
    pub bus_timeouts: u64,
    /// Status packets with a bad checksum.
    pub checksum_errors: u64,
    /// Plans refused.
    pub rejected_plans: u64,
    /// Plans accepted.
    pub accepted_plans: u64,
    /// Id of the plan being followed; 0 when none.
    pub active_plan_id: u64,
    /// Id of the last refused plan; 0 when none.
    pub last_reject_plan_id: u64,
    /// Bitmask of [`faults`].
    pub faults: u32,
    /// [`RejectCode`] of the last refused plan.
    pub last_reject_code: u16,
    /// [`ArmMode`] code.
    pub mode: u8,
    /// Explicit padding, always zero.
    pub pad: u8,
    /// Why the last plan was refused, for people (e.g. "knot 3: joint 2 at 2.31 rad > 2.18").
    pub last_reject_text: WireText<TEXT_CAPACITY>,
    /// The commander holding the lease on the arm; 0 when nobody does.
    pub lease_holder_id: u64,
    /// Commands refused (a lease held by another, an e-stop cleared while unsafe, a bad field).
    pub rejected_commands: u64,
    /// How long the lease lasts without another word from its holder, ms (0: no lease).
    pub lease_remaining_ms: u32,
    /// Explicit padding, always zero.
    pub pad2: [u8; 4],
    /// The lease holder's name, for people.
    pub lease_holder_name: WireText<COMMANDER_NAME_CAPACITY>,
    /// Why the last command was refused, for people.
    pub last_command_reject_text: WireText<TEXT_CAPACITY>,
}
const _: () =
    assert!(size_of::<ArmStatusV2>() == 88 + 24 + COMMANDER_NAME_CAPACITY + 2 * TEXT_CAPACITY);

impl ArmStatusV2 {
    /// The decoded [`mode`](Self::mode) field.
    pub const fn mode(&self) -> Result<ArmMode, WireError> {
        ArmMode::from_wire(self.mode, "ArmStatusV2.mode")
    }

    /// The decoded [`last_reject_code`](Self::last_reject_code) field.
    pub const fn last_reject_code(&self) -> Result<RejectCode, WireError> {
        RejectCode::from_wire(self.last_reject_code, "ArmStatusV2.last_reject_code")
    }

    /// The decoded [`last_reject_text`](Self::last_reject_text) field.
    pub fn last_reject_text(&self) -> Result<&str, WireError> {
        self.last_reject_text.decode("ArmStatusV2.last_reject_text")
    }

    /// Records a refusal: plan, code and text (truncated to [`TEXT_CAPACITY`] bytes on a char
    /// boundary), and counts it.
    pub fn record_reject(&mut self, plan_id: u64, code: RejectCode, text: &str) {
        self.last_reject_plan_id = plan_id;
        self.last_reject_code = code.code();
        self.last_reject_text.set(text);
        self.rejected_plans += 1;
    }

    /// Records a refused command and why, and counts it.
    pub fn record_command_reject(&mut self, text: &str) {
        self.last_command_reject_text.set(text);
        self.rejected_commands += 1;
    }

    /// The decoded [`lease_holder_name`](Self::lease_holder_name) field.
    pub fn lease_holder_name(&self) -> Result<&str, WireError> {
        self.lease_holder_name
            .decode("ArmStatusV2.lease_holder_name")
    }

    /// The decoded [`last_command_reject_text`](Self::last_command_reject_text) field.
    pub fn last_command_reject_text(&self) -> Result<&str, WireError> {
        self.last_command_reject_text
            .decode("ArmStatusV2.last_command_reject_text")
    }

    /// Whether servo `joint` (index, id `joint + 1`) is flagged silent.
    pub const fn servo_silent(&self, joint: usize) -> bool {
        joint < JOINT_COUNT && self.faults & faults::SERVO_SILENT[joint] != 0
    }

    /// Checks every coded field, reserved fault bits included.
    pub fn validate(&self) -> Result<(), WireError> {
        self.mode()?;
        self.last_reject_code()?;
        self.last_reject_text()?;
        self.lease_holder_name()?;
        self.last_command_reject_text()?;
        let reserved = self.faults & !faults::KNOWN;
        if reserved != 0 {
            return Err(WireError::ReservedBits {
                field: "ArmStatusV2.faults",
                value: self.faults,
                reserved,
            });
        }
        Ok(())
    }
}

/// `TaskStatusV2.task` when no task has been started.
pub const NO_TASK: u8 = 0;
/// `TaskStatusV2.target_color` when no block is targeted.
pub const NO_COLOR: u8 = 255;

/// The task planner's progress, on [`services::TASK_STATUS`](crate::services::TASK_STATUS).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("rexarm::TaskStatusV2")]
#[repr(C)]
pub struct TaskStatusV2 {
    /// Sample counter of the publisher, +1 per sample.
    pub seq: u64,
    /// CLOCK_MONOTONIC time of publication, ns.
    pub stamp_ns: u64,
    /// Time since the task started, ns.
    pub elapsed_ns: u64,
    /// [`TaskKind`] code, or [`NO_TASK`].
    pub task: u8,
    /// Index of the task's own state-machine state, for logs (meaning is task specific).
    pub state: u8,
    /// Blocks placed so far.
    pub blocks_placed: u8,
    /// [`BlockColor`] code of the block being handled, or [`NO_COLOR`].
    pub target_color: u8,
    /// [`TaskStep`] code.
    pub step: u8,
    /// Explicit padding, always zero.
    pub pad: [u8; 3],
    /// What the planner is doing or why it failed, for people.
    pub message: WireText<TEXT_CAPACITY>,
}
const _: () = assert!(size_of::<TaskStatusV2>() == 32 + TEXT_CAPACITY);

impl TaskStatusV2 {
    /// The decoded [`task`](Self::task) field; `None` for [`NO_TASK`].
    pub const fn task(&self) -> Result<Option<TaskKind>, WireError> {
        match self.task {
            NO_TASK => Ok(None),
            code => match TaskKind::from_wire(code, "TaskStatusV2.task") {
                Ok(kind) => Ok(Some(kind)),
                Err(e) => Err(e),
            },
        }
    }

    /// The decoded [`step`](Self::step) field.
    pub const fn step(&self) -> Result<TaskStep, WireError> {
        TaskStep::from_wire(self.step, "TaskStatusV2.step")
    }

    /// The decoded [`target_color`](Self::target_color) field; `None` for [`NO_COLOR`].
    pub const fn target_color(&self) -> Result<Option<BlockColor>, WireError> {
        match self.target_color {
            NO_COLOR => Ok(None),
            code => match BlockColor::from_wire(code, "TaskStatusV2.target_color") {
                Ok(color) => Ok(Some(color)),
                Err(e) => Err(e),
            },
        }
    }

    /// The decoded [`message`](Self::message) field.
    pub fn message(&self) -> Result<&str, WireError> {
        self.message.decode("TaskStatusV2.message")
    }

    /// Checks every coded field.
    pub fn validate(&self) -> Result<(), WireError> {
        self.task()?;
        self.step()?;
        self.target_color()?;
        self.message()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_bits_are_distinct_and_named() {
        let mut seen = 0u32;
        for bit in [
            faults::BUS_LOST,
            faults::GRIPPER_SILENT,
            faults::DEADLINE_MISSED,
            faults::TRACKING_ERROR,
            faults::GRIPPER_HOLD,
        ]
        .into_iter()
        .chain(faults::SERVO_SILENT)
        .chain(faults::SERVO_ERROR)
        {
            assert_eq!(bit.count_ones(), 1);
            assert_eq!(seen & bit, 0, "bit {bit:#x} defined twice");
            seen |= bit;
        }
        assert_eq!(seen, faults::KNOWN);
        let names: Vec<_> =
            faults::names(faults::BUS_LOST | faults::SERVO_SILENT[2] | 1 << 31).collect();
        assert_eq!(names, ["bus-lost", "servo-3-silent", "reserved"]);
    }

    #[test]
    fn record_reject_truncates_the_text_and_counts() {
        let mut s = ArmStatusV2::default();
        let long = "joint 2 beyond its limit: ".repeat(10);
        s.record_reject(42, RejectCode::JointLimit, &long);
        assert_eq!(s.rejected_plans, 1);
        assert_eq!(s.last_reject_plan_id, 42);
        assert_eq!(s.last_reject_code(), Ok(RejectCode::JointLimit));
        let text = s.last_reject_text().expect("valid UTF-8");
        assert_eq!(text.len(), TEXT_CAPACITY);
        assert!(long.starts_with(text));
        assert_eq!(s.validate(), Ok(()));
    }

    #[test]
    fn arm_status_rejects_reserved_fault_bits_and_bad_codes() {
        let mut s = ArmStatusV2 {
            faults: faults::SERVO_ERROR[5],
            ..ArmStatusV2::default()
        };
        assert_eq!(s.validate(), Ok(()));
        assert!(!s.servo_silent(5));
        s.faults |= faults::SERVO_SILENT[5];
        assert!(s.servo_silent(5));
        assert!(!s.servo_silent(JOINT_COUNT));
        s.faults |= 1 << 30;
        assert_eq!(
            s.validate(),
            Err(WireError::ReservedBits {
                field: "ArmStatusV2.faults",
                value: s.faults,
                reserved: 1 << 30
            })
        );
        s.faults = 0;
        s.last_reject_code = 999;
        assert!(matches!(
            s.validate(),
            Err(WireError::InvalidEnum {
                field: "ArmStatusV2.last_reject_code",
                value: 999,
                ..
            })
        ));
    }

    #[test]
    fn task_status_sentinels_decode_to_none() {
        let mut s = TaskStatusV2 {
            task: NO_TASK,
            target_color: NO_COLOR,
            ..TaskStatusV2::default()
        };
        assert_eq!(s.task(), Ok(None));
        assert_eq!(s.target_color(), Ok(None));
        assert_eq!(s.step(), Ok(TaskStep::Idle));
        s.task = TaskKind::Stack.code();
        s.target_color = BlockColor::Pink.code();
        s.step = TaskStep::Placing.code();
        s.message.set("placing pink on layer 8");
        assert_eq!(s.task(), Ok(Some(TaskKind::Stack)));
        assert_eq!(s.target_color(), Ok(Some(BlockColor::Pink)));
        assert_eq!(s.message(), Ok("placing pink on layer 8"));
        assert_eq!(s.validate(), Ok(()));
        s.target_color = 8;
        assert!(matches!(
            s.validate(),
            Err(WireError::InvalidEnum {
                field: "TaskStatusV2.target_color",
                value: 8,
                ..
            })
        ));
    }
}
