//! The wire contract of rexarm: the samples its processes exchange over iceoryx2 shared memory,
//! the names and QoS of the services that carry them, and the checks a reader applies.
//!
//! # Rules every message follows
//!
//! * `#[repr(C)]`, [`ZeroCopySend`](iceoryx2::prelude::ZeroCopySend) and an explicit, versioned
//!   iceoryx2 type name (`rexarm::ArmStateV1`). Any layout change bumps the version, and every
//!   size is pinned by a `const` assertion.
//! * No implicit padding: explicit `pad` fields (always zero) fill every gap, so a sample is
//!   fully defined bytes and `..Default::default()` writers leak nothing.
//! * Starts with `seq: u64` (publisher's counter) and `stamp_ns: u64` (CLOCK_MONOTONIC, ns).
//!   Units are in field names; every float on the wire is `f64`.
//! * Enums, bools and counts travel as integers and are decoded by accessors that return a
//!   [`WireError`] naming the field and value; every message has a `validate()` that checks them
//!   all. A reader calls it before acting on a sample from another process.
//! * Fixed arrays with a named capacity (`MAX_KNOTS`) and a count; accessors (`knots()`) return
//!   only the valid prefix and reject a count above capacity.
//! * The 1.5 MB [`CameraFrameV1`] is never built on the stack: see [`camera`] for the loan,
//!   initialise in place, fill, send sequence.
//!
//! Service names and QoS: [`services`].

#![warn(missing_docs)]
// Tests may panic on the impossible; production paths return errors (style rule 5).
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod camera;
pub mod commander;
mod enums;
mod error;
mod heartbeat;
pub mod services;
mod text;

mod arm;
mod status;
mod task;
mod vision;

/// Joints of the arm (servo ids 1 ..= 6); the length of every per-joint array.
pub const JOINT_COUNT: usize = 6;

pub use arm::{
    ArmCommandV2, ArmStateV1, COMMANDER_NAME_CAPACITY, GripperActionV2, KnotV1, MAX_KNOTS,
    PUMP_UNKNOWN, TrajectoryV2, pump_confirmed_code,
};
pub use camera::{
    CameraFrameV1, DEPTH_NO_DATA, FRAME_HEIGHT, FRAME_PIXELS, FRAME_WIDTH, RGB_BYTES,
};
pub use commander::{Commander, DEFAULT_LEASE_MS};
pub use enums::{
    ArmCommandKind, ArmMode, BlockColor, FrameSource, ParseNameError, RejectCode, TaskCommandKind,
    TaskKind, TaskStep,
};
pub use error::{WireError, wire_bool};
pub use heartbeat::{HeartbeatV1, ProcessKind};
pub use status::{ArmStatusV2, NO_COLOR, NO_TASK, TaskStatusV2, faults};
pub use task::TaskCommandV1;
pub use text::{TEXT_CAPACITY, WireText};
pub use vision::{BlockDetectionsV1, BlockV1, MAX_BLOCKS, MAX_LAYER};

#[cfg(test)]
mod layout_tests {
    use super::*;
    use iceoryx2::prelude::ZeroCopySend;

    fn type_name<T: ZeroCopySend>() -> &'static str {
        // SAFETY: `type_name` is unsafe only because an impl could lie about layout; ours are
        // derived.
        unsafe { <T as ZeroCopySend>::type_name() }
    }

    #[test]
    fn type_names_are_explicit_and_versioned_and_match_the_topic_table() {
        assert_eq!(type_name::<ArmStateV1>(), "rexarm::ArmStateV1");
        assert_eq!(type_name::<TrajectoryV2>(), "rexarm::TrajectoryV2");
        assert_eq!(type_name::<KnotV1>(), "rexarm::KnotV1");
        assert_eq!(type_name::<GripperActionV2>(), "rexarm::GripperActionV2");
        assert_eq!(type_name::<ArmCommandV2>(), "rexarm::ArmCommandV2");
        assert_eq!(type_name::<CameraFrameV1>(), "rexarm::CameraFrameV1");
        assert_eq!(
            type_name::<BlockDetectionsV1>(),
            "rexarm::BlockDetectionsV1"
        );
        assert_eq!(type_name::<BlockV1>(), "rexarm::BlockV1");
        assert_eq!(type_name::<ArmStatusV2>(), "rexarm::ArmStatusV2");
        assert_eq!(type_name::<TaskStatusV2>(), "rexarm::TaskStatusV2");
        assert_eq!(type_name::<TaskCommandV1>(), "rexarm::TaskCommandV1");

        let by_service = [
            (services::ARM_STATE, type_name::<ArmStateV1>()),
            (services::ARM_STATUS, type_name::<ArmStatusV2>()),
            (services::ARM_TRAJECTORY, type_name::<TrajectoryV2>()),
            (services::ARM_COMMAND, type_name::<ArmCommandV2>()),
            (services::GRIPPER_ACTION, type_name::<GripperActionV2>()),
            (services::CAMERA_FRAME, type_name::<CameraFrameV1>()),
            (services::SIM_KINECT, type_name::<CameraFrameV1>()),
            (services::SIM_TRUTH, type_name::<BlockDetectionsV1>()),
            (services::VISION_BLOCKS, type_name::<BlockDetectionsV1>()),
            (services::TASK_STATUS, type_name::<TaskStatusV2>()),
            (services::TASK_COMMAND, type_name::<TaskCommandV1>()),
            (services::HEARTBEAT, type_name::<HeartbeatV1>()),
        ];
        for (topic, (name, payload)) in services::TOPICS.iter().zip(by_service) {
            assert_eq!((topic.name, topic.payload_type), (name, payload));
        }
    }

    #[test]
    fn sizes_and_alignments() {
        let layouts = [
            (
                "ArmStateV1",
                size_of::<ArmStateV1>(),
                align_of::<ArmStateV1>(),
            ),
            ("KnotV1", size_of::<KnotV1>(), align_of::<KnotV1>()),
            (
                "TrajectoryV2",
                size_of::<TrajectoryV2>(),
                align_of::<TrajectoryV2>(),
            ),
            (
                "GripperActionV2",
                size_of::<GripperActionV2>(),
                align_of::<GripperActionV2>(),
            ),
            (
                "ArmCommandV2",
                size_of::<ArmCommandV2>(),
                align_of::<ArmCommandV2>(),
            ),
            (
                "CameraFrameV1",
                size_of::<CameraFrameV1>(),
                align_of::<CameraFrameV1>(),
            ),
            ("BlockV1", size_of::<BlockV1>(), align_of::<BlockV1>()),
            (
                "BlockDetectionsV1",
                size_of::<BlockDetectionsV1>(),
                align_of::<BlockDetectionsV1>(),
            ),
            (
                "ArmStatusV2",
                size_of::<ArmStatusV2>(),
                align_of::<ArmStatusV2>(),
            ),
            (
                "TaskStatusV2",
                size_of::<TaskStatusV2>(),
                align_of::<TaskStatusV2>(),
            ),
            (
                "TaskCommandV1",
                size_of::<TaskCommandV1>(),
                align_of::<TaskCommandV1>(),
            ),
        ];
        for (name, size, align) in layouts {
            println!("{name:>18}: {size:>8} bytes, align {align}");
            assert_eq!(
                align, 8,
                "{name}: every message is 8-aligned (u64/f64 first)"
            );
            assert_eq!(size % align, 0, "{name}: no tail padding");
        }
        assert_eq!(size_of::<CameraFrameV1>(), 1_536_032);
        assert_eq!(size_of::<TrajectoryV2>(), 4_136);
        assert_eq!(size_of::<BlockDetectionsV1>(), 4_144);
    }

    #[test]
    fn big_arrays_start_on_their_alignment() {
        use core::mem::offset_of;
        assert_eq!(offset_of!(CameraFrameV1, rgb), 32);
        assert_eq!(offset_of!(CameraFrameV1, depth_raw), 32 + RGB_BYTES);
        assert_eq!(offset_of!(CameraFrameV1, depth_raw) % align_of::<u16>(), 0);
        // Cache-line aligned payload starts make no promise here; 8 is what iceoryx2 guarantees
        // for these types. Rows of depth start 16-aligned relative to the array.
        assert_eq!((FRAME_WIDTH * size_of::<u16>()) % 16, 0);
        assert_eq!(offset_of!(TrajectoryV2, knots), 40);
        assert_eq!(offset_of!(BlockDetectionsV1, blocks), 48);
        assert_eq!(offset_of!(ArmStatusV2, last_reject_text), 88);
        assert_eq!(offset_of!(TaskStatusV2, message), 32);
    }

    #[test]
    fn every_message_starts_with_seq_and_stamp() {
        use core::mem::offset_of;
        macro_rules! header {
            ($($t:ty),+) => {$(
                assert_eq!(offset_of!($t, seq), 0, stringify!($t));
                assert_eq!(offset_of!($t, stamp_ns), 8, stringify!($t));
            )+};
        }
        header!(
            ArmStateV1,
            TrajectoryV2,
            GripperActionV2,
            ArmCommandV2,
            CameraFrameV1,
            BlockDetectionsV1,
            ArmStatusV2,
            TaskStatusV2
        );
    }
}
