//! The enums carried on the wire as integer codes.
//!
//! A message stores the raw code (`u8` or `u16`) and decodes it through `TryFrom` or
//! `from_wire`, which return a [`WireError`] naming the field and the bad value. A code is never
//! transmuted into an enum: a byte from another process may hold anything, and an invalid enum
//! value is undefined behaviour in Rust.
//!
//! Codes are part of the wire contract: never renumber a variant; add new ones at the end and bump
//! the version of every message that carries the enum.

use crate::WireError;

/// A [`FromStr`](core::str::FromStr) input named no variant.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{input}` is no {type_name} (expected one of: {expected})")]
pub struct ParseNameError {
    /// The enum that was parsed.
    pub type_name: &'static str,
    /// The text given.
    pub input: String,
    /// The accepted names, comma separated.
    pub expected: &'static str,
}

/// Declares a wire enum with its codes, lowercase names, `ALL`, `TryFrom`, `From`, `Display` and
/// `FromStr`, so the mapping between code, variant and name is written exactly once.
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident: $repr:ident, field $field:literal {
            $( $(#[$vmeta:meta])* $variant:ident = $code:literal, $text:literal; )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr($repr)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $code, )+
        }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: [Self; [$($code),+].len()] = [$(Self::$variant),+];

            /// The wire code.
            pub const fn code(self) -> $repr {
                self as $repr
            }

            /// Decodes a wire code, naming `field` in the error.
            pub const fn from_wire(code: $repr, field: &'static str) -> Result<Self, WireError> {
                match code {
                    $( $code => Ok(Self::$variant), )+
                    // `as u32` widens (u8 and u16 only), it never truncates.
                    code => Err(WireError::InvalidEnum {
                        field,
                        type_name: stringify!($name),
                        value: code as u32,
                    }),
                }
            }

            /// The lowercase name, as used in config files and on the command line.
            pub const fn name(self) -> &'static str {
                match self {
                    $( Self::$variant => $text, )+
                }
            }
        }

        impl TryFrom<$repr> for $name {
            type Error = WireError;

            /// Decodes a wire code; the error names the conventional field.
            fn try_from(code: $repr) -> Result<Self, WireError> {
                Self::from_wire(code, $field)
            }
        }

        impl From<$name> for $repr {
            fn from(value: $name) -> Self {
                value.code()
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl core::str::FromStr for $name {
            type Err = ParseNameError;

            /// Parses the lowercase [`name`](Self::name), ignoring ASCII case.
            fn from_str(s: &str) -> Result<Self, ParseNameError> {
                Self::ALL
                    .into_iter()
                    .find(|v| v.name().eq_ignore_ascii_case(s))
                    .ok_or_else(|| ParseNameError {
                        type_name: stringify!($name),
                        input: s.to_owned(),
                        expected: concat!($($text, ", ",)+).trim_end_matches(", "),
                    })
            }
        }
    };
}

wire_enum! {
    /// The eight block colours, in the order of the "line 'em up" and "stack 'em high" tasks.
    pub enum BlockColor: u8, field "color" {
        /// Black (first in line, bottom of the stack).
        Black = 0, "black";
        /// Red.
        Red = 1, "red";
        /// Orange.
        Orange = 2, "orange";
        /// Yellow.
        Yellow = 3, "yellow";
        /// Green.
        Green = 4, "green";
        /// Blue.
        Blue = 5, "blue";
        /// Violet (hard to tell from blue).
        Violet = 6, "violet";
        /// Pink (hard to tell from red).
        Pink = 7, "pink";
    }
}

wire_enum! {
    /// What the servo loop is doing, in [`ArmStateV1`](crate::ArmStateV1) and
    /// [`ArmStatusV2`](crate::ArmStatusV2).
    pub enum ArmMode: u8, field "mode" {
        /// Bringing the bus and servos up; no motion is commanded.
        Starting = 0, "starting";
        /// Torque on, holding the last goal; plans are accepted.
        Holding = 1, "holding";
        /// Following an accepted plan (`plan_id` says which).
        Following = 2, "following";
        /// A fault (see `ArmStatusV2.faults`) stopped motion; holding where possible.
        Faulted = 3, "faulted";
        /// Emergency stop latched: torque off until an `EnableTorque` command.
        Estopped = 4, "estopped";
        /// Torque off on request (arm limp, for teaching); not an emergency.
        TorqueOff = 5, "torque-off";
    }
}

wire_enum! {
    /// Operator command to the servo loop, in [`ArmCommandV2`](crate::ArmCommandV2).
    ///
    /// Code 0 is deliberately unused: an all-zero sample (a forgotten field, a zeroed buffer) is
    /// rejected instead of being read as a command.
    pub enum ArmCommandKind: u8, field "command" {
        /// Emergency stop: torque off at once, drop the plan, latch [`ArmMode::Estopped`].
        Estop = 1, "estop";
        /// Torque off without an emergency ([`ArmMode::TorqueOff`]), e.g. to teach by hand.
        DisableTorque = 2, "disable-torque";
        /// Torque on, holding the present position ([`ArmMode::Holding`]); clears an e-stop.
        EnableTorque = 3, "enable-torque";
        /// Leave a fault hold and accept plans again, once the fault has cleared.
        Resume = 4, "resume";
        /// Stop smoothly along the path being followed and hold there, torque on (from anyone).
        Stop = 5, "stop";
        /// Ask for the lease on the arm for `lease_ms`: granted when nobody else holds it.
        TakeLease = 6, "take-lease";
        /// Extend the lease held (any accepted plan or command from the holder extends it too).
        RenewLease = 7, "renew-lease";
        /// Give the lease up; a plan still running is stopped smoothly.
        ReleaseLease = 8, "release-lease";
    }
}

wire_enum! {
    /// Where a [`CameraFrameV1`](crate::CameraFrameV1) came from.
    pub enum FrameSource: u8, field "source" {
        /// A live Kinect through libfreenect.
        Kinect = 0, "kinect";
        /// A recording replayed (fakenect or a frame file).
        Recording = 1, "recording";
        /// The virtual cell's renderer.
        VirtualCell = 2, "virtual-cell";
    }
}

wire_enum! {
    /// The task a [`TaskStatusV2`](crate::TaskStatusV2) reports on. Codes are the task numbers
    /// of the armlab "Blocks Pentathlon"; 0 is [`NO_TASK`](crate::NO_TASK).
    pub enum TaskKind: u8, field "task" {
        /// Task 1, "pick 'n stack": blocks of three colours into one stack.
        PickStack = 1, "pick-stack";
        /// Task 2, "line 'em up": all eight colours in a line, in colour order.
        Line = 2, "line";
        /// Task 3, "stack 'em high": all eight in one stack, black at the bottom.
        Stack = 3, "stack";
        /// The arm calibration routine: three blocks stacked in turn at four sites, then a fit
        /// of the arm's zero offsets and link lengths.
        CalibrateArm = 4, "calibrate-arm";
        /// One block of a colour picked and placed on the board where the operator says (the
        /// panel's "click a block and a place").
        Place = 5, "place";
        /// "To the sky": as many blocks as the arm can stack in one tower, any colours.
        Sky = 6, "sky";
        /// "Pick 'n sort": every block to its colour's zone, flat and square.
        Sort = 7, "sort";
    }
}

wire_enum! {
    /// The phase of the task planner's state machine, in [`TaskStatusV2`](crate::TaskStatusV2).
    pub enum TaskStep: u8, field "step" {
        /// No task running.
        Idle = 0, "idle";
        /// Waiting for a fresh detection taken after the last motion.
        Observing = 1, "observing";
        /// Moving to and gripping a block.
        Picking = 2, "picking";
        /// Carrying and releasing a block.
        Placing = 3, "placing";
        /// Checking the result against a new detection.
        Verifying = 4, "verifying";
        /// Recovering from a failed pick or place.
        Recovering = 5, "recovering";
        /// Task finished successfully.
        Done = 6, "done";
        /// Task gave up (see the message).
        Failed = 7, "failed";
        /// Paused by an operator (`task/command`): the arm holds where it stopped, the planner
        /// keeps the lease and waits for a resume or a cancel.
        Paused = 8, "paused";
        /// Cancelled by an operator: the arm stopped, the lease given back, the task ended.
        Cancelled = 9, "cancelled";
    }
}

wire_enum! {
    /// What an operator asks of the running task, in [`TaskCommandV1`](crate::TaskCommandV1).
    ///
    /// Code 0 is unused, so a zeroed sample asks nothing.
    pub enum TaskCommandKind: u8, field "command" {
        /// Stop the arm smoothly and hold; the task waits (its lease kept).
        Pause = 1, "pause";
        /// Go on from where the arm stands (the planner looks again before it moves).
        Resume = 2, "resume";
        /// Stop the arm, give the lease back and end the task (the planner exits with 3).
        Cancel = 3, "cancel";
    }
}

wire_enum! {
    /// Why the servo loop refused the last plan, in `ArmStatusV2.last_reject_code`.
    pub enum RejectCode: u16, field "last_reject_code" {
        /// No plan was rejected yet.
        None = 0, "none";
        /// The sample failed wire validation (bad count, enum, times, NaN, plan id 0).
        Malformed = 1, "malformed";
        /// The arm is in a mode that takes no plans (starting, faulted, e-stopped, torque off).
        NotAccepting = 2, "not-accepting";
        /// A knot lies outside a joint's limits.
        JointLimit = 3, "joint-limit";
        /// A segment needs more speed than a joint may move.
        SpeedLimit = 4, "speed-limit";
        /// The plan's `stamp_ns` is too old.
        Stale = 5, "stale";
        /// The first knot is too far from where the arm is.
        StartMismatch = 6, "start-mismatch";
        /// The path puts a link or the cup into the board, the base or another link.
        Workspace = 7, "workspace";
        /// The sender does not hold the lease on the arm (someone else does, or nobody).
        NotLeaseHolder = 8, "not-lease-holder";
        /// A segment accelerates a joint harder than its bound.
        AccelLimit = 9, "accel-limit";
        /// The plan's `stamp_ns` lies in the future beyond the clock tolerance.
        FutureStamp = 10, "future-stamp";
        /// The plan id is not above the last one of its commander: a replay or an old plan.
        Replay = 11, "replay";
        /// The plan starts at another velocity than the motion in progress.
        Junction = 12, "junction";
        /// A command was refused: the lease is held by another, or the arm is not safe to
        /// re-enable (see the text).
        CommandRefused = 13, "command-refused";
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_colours_are_the_wire_codes_0_to_7_in_task_order() {
        let names: Vec<&str> = BlockColor::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(
            names,
            [
                "black", "red", "orange", "yellow", "green", "blue", "violet", "pink"
            ]
        );
        for (i, c) in BlockColor::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(c.code()), i);
            assert_eq!(BlockColor::try_from(c.code()), Ok(c));
            assert_eq!(c.name().parse::<BlockColor>(), Ok(c));
        }
    }

    #[test]
    fn try_from_names_the_field_and_the_bad_code() {
        assert_eq!(
            BlockColor::try_from(8),
            Err(WireError::InvalidEnum {
                field: "color",
                type_name: "BlockColor",
                value: 8
            })
        );
        assert_eq!(
            ArmMode::from_wire(200, "ArmStateV1.mode"),
            Err(WireError::InvalidEnum {
                field: "ArmStateV1.mode",
                type_name: "ArmMode",
                value: 200
            })
        );
        assert_eq!(
            RejectCode::try_from(0xBEEF),
            Err(WireError::InvalidEnum {
                field: "last_reject_code",
                type_name: "RejectCode",
                value: 0xBEEF
            })
        );
        let text = BlockColor::try_from(9).err().map(|e| e.to_string());
        assert_eq!(
            text.as_deref(),
            Some("field `color` holds 9, which is no BlockColor")
        );
    }

    #[test]
    fn every_code_of_every_enum_round_trips_and_every_other_code_fails() {
        fn check<E>(all: &[E], code: fn(E) -> u8, decode: fn(u8) -> Result<E, WireError>)
        where
            E: Copy + PartialEq + core::fmt::Debug,
        {
            for byte in 0..=u8::MAX {
                match all.iter().find(|&&e| code(e) == byte) {
                    Some(&e) => assert_eq!(decode(byte), Ok(e)),
                    None => assert!(decode(byte).is_err(), "code {byte} decoded"),
                }
            }
        }
        check(&BlockColor::ALL, BlockColor::code, |b| b.try_into());
        check(&ArmMode::ALL, ArmMode::code, |b| b.try_into());
        check(&ArmCommandKind::ALL, ArmCommandKind::code, |b| b.try_into());
        check(&FrameSource::ALL, FrameSource::code, |b| b.try_into());
        check(&TaskKind::ALL, TaskKind::code, |b| b.try_into());
        check(&TaskStep::ALL, TaskStep::code, |b| b.try_into());
        for code in 0..=u16::MAX {
            let decoded = RejectCode::try_from(code);
            assert_eq!(decoded.is_ok(), usize::from(code) < RejectCode::ALL.len());
        }
    }

    #[test]
    fn arm_command_code_zero_is_rejected() {
        assert!(ArmCommandKind::try_from(0).is_err());
    }

    #[test]
    fn from_str_ignores_case_and_lists_the_names_on_error() {
        assert_eq!("Pink".parse::<BlockColor>(), Ok(BlockColor::Pink));
        assert_eq!("torque-off".parse::<ArmMode>(), Ok(ArmMode::TorqueOff));
        assert_eq!("pick-stack".parse::<TaskKind>(), Ok(TaskKind::PickStack));
        let err = "purple".parse::<BlockColor>().err();
        assert_eq!(
            err.map(|e| e.to_string()).as_deref(),
            Some(
                "`purple` is no BlockColor (expected one of: \
                 black, red, orange, yellow, green, blue, violet, pink)"
            )
        );
    }

    #[test]
    fn display_is_the_name() {
        assert_eq!(BlockColor::Violet.to_string(), "violet");
        assert_eq!(ArmCommandKind::EnableTorque.to_string(), "enable-torque");
    }
}
