//! Process health: the [`HeartbeatV1`] every long-running process publishes from its main loop on
//! [`services::HEARTBEAT`](crate::services::HEARTBEAT), and the [`ProcessKind`] it names.
//!
//! A beat comes from the loop that does the process's work, never from a side thread: a process
//! whose main loop hangs (a deadlock, a blocking read, SIGSTOP) falls silent, and the supervisor
//! kills and restarts it.

use iceoryx2::prelude::ZeroCopySend;

use crate::WireError;

/// Which process of the set a [`HeartbeatV1`] comes from. Wire code: `u8`; never renumber.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ProcessKind {
    /// `virtual_cell`.
    VirtualCell = 0,
    /// `servo_loop`.
    ServoLoop = 1,
    /// `camera_ingest`.
    CameraIngest = 2,
    /// `block_detector`.
    BlockDetector = 3,
    /// `task_planner`.
    TaskPlanner = 4,
    /// `rexarm` (the operator's CLI, in its long-running commands).
    Cli = 5,
    /// `latency_probe`.
    LatencyProbe = 6,
    /// `supervisor`.
    Supervisor = 7,
    /// A test's stand-in for a process.
    Test = 255,
}

impl ProcessKind {
    /// Every variant, in code order.
    pub const ALL: [Self; 9] = [
        Self::VirtualCell,
        Self::ServoLoop,
        Self::CameraIngest,
        Self::BlockDetector,
        Self::TaskPlanner,
        Self::Cli,
        Self::LatencyProbe,
        Self::Supervisor,
        Self::Test,
    ];

    /// The wire code.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The binary's name (`servo_loop`), or `test`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::VirtualCell => "virtual_cell",
            Self::ServoLoop => "servo_loop",
            Self::CameraIngest => "camera_ingest",
            Self::BlockDetector => "block_detector",
            Self::TaskPlanner => "task_planner",
            Self::Cli => "rexarm",
            Self::LatencyProbe => "latency_probe",
            Self::Supervisor => "supervisor",
            Self::Test => "test",
        }
    }

    /// Decodes a wire code, naming `field` in the error.
    pub const fn from_wire(code: u8, field: &'static str) -> Result<Self, WireError> {
        match code {
            0 => Ok(Self::VirtualCell),
            1 => Ok(Self::ServoLoop),
            2 => Ok(Self::CameraIngest),
            3 => Ok(Self::BlockDetector),
            4 => Ok(Self::TaskPlanner),
            5 => Ok(Self::Cli),
            6 => Ok(Self::LatencyProbe),
            7 => Ok(Self::Supervisor),
            255 => Ok(Self::Test),
            code => Err(WireError::InvalidEnum {
                field,
                type_name: "ProcessKind",
                value: code as u32,
            }),
        }
    }
}

impl core::fmt::Display for ProcessKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// One beat of a process's main loop, on [`services::HEARTBEAT`](crate::services::HEARTBEAT),
/// about 10 Hz per process (the servo loop: every 100th 1 kHz cycle).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("rexarm::HeartbeatV1")]
#[repr(C)]
pub struct HeartbeatV1 {
    /// Sample counter of the publisher, +1 per beat (from 0 at the process's start).
    pub seq: u64,
    /// CLOCK_MONOTONIC time of the beat, ns.
    pub stamp_ns: u64,
    /// Iterations of the main loop since the process started (the servo loop: cycles), so a
    /// reader sees the loop advance, not only the beat.
    pub loops: u64,
    /// The process id of the sender (`getpid`): the supervisor matches beats to its children.
    pub pid: u32,
    /// [`ProcessKind`] code.
    pub kind: u8,
    /// Explicit padding, always zero.
    pub pad: [u8; 3],
}
const _: () = assert!(size_of::<HeartbeatV1>() == 32);

impl HeartbeatV1 {
    /// The decoded [`kind`](Self::kind) field.
    pub const fn kind(&self) -> Result<ProcessKind, WireError> {
        ProcessKind::from_wire(self.kind, "HeartbeatV1.kind")
    }

    /// Checks every field a reader decodes.
    pub fn validate(&self) -> Result<(), WireError> {
        self.kind()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn layout_is_pinned_and_starts_with_seq_and_stamp() {
        assert_eq!(size_of::<HeartbeatV1>(), 32);
        assert_eq!(align_of::<HeartbeatV1>(), 8);
        assert_eq!(offset_of!(HeartbeatV1, seq), 0);
        assert_eq!(offset_of!(HeartbeatV1, stamp_ns), 8);
        assert_eq!(offset_of!(HeartbeatV1, pid), 24);
        assert_eq!(offset_of!(HeartbeatV1, kind), 28);
        // SAFETY: the impl is derived.
        let name = unsafe { <HeartbeatV1 as ZeroCopySend>::type_name() };
        assert_eq!(name, "rexarm::HeartbeatV1");
    }

    #[test]
    fn kinds_round_trip_and_bad_codes_name_the_field() {
        for k in ProcessKind::ALL {
            assert_eq!(ProcessKind::from_wire(k.code(), "f"), Ok(k));
        }
        let beat = HeartbeatV1 {
            kind: 9,
            ..HeartbeatV1::default()
        };
        assert_eq!(
            beat.validate(),
            Err(WireError::InvalidEnum {
                field: "HeartbeatV1.kind",
                type_name: "ProcessKind",
                value: 9
            })
        );
    }
}
