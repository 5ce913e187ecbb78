//! The panel's iceoryx2 ports, created on the bridge thread that uses them (ports are not
//! `Send`), with the QoS of `shared_types::services`.
//!
//! The panel subscribes to everything the cell publishes that an operator reads, and publishes
//! on `arm/command` (stop and e-stop from anyone; the lease). Plans and pump actions go out only
//! while the operator has enabled motion: those publishers are opened then and closed after, so
//! the panel takes no publisher slot of `arm/trajectory` (two: the planner and the CLI) while it
//! only watches.

use core::fmt::Debug;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use proc_shell::ports::{publisher, subscriber};
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmCommandV2, ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, GripperActionV2,
    ProcessKind, TaskCommandV1, TaskStatusV2, TrajectoryV2,
};

/// A port could not be opened: the shell's error, naming the port and the service.
pub type PortError = proc_shell::ShellError;

/// The ports the panel always has.
pub struct Ports {
    /// Every `arm/state` (1 kHz, kept between polls for the lateness figures).
    pub state: Subscriber<ipc::Service, ArmStateV1, ()>,
    /// `arm/status`.
    pub status: Subscriber<ipc::Service, ArmStatusV2, ()>,
    /// `task/status`.
    pub task: Subscriber<ipc::Service, TaskStatusV2, ()>,
    /// `vision/blocks`.
    pub blocks: Subscriber<ipc::Service, BlockDetectionsV1, ()>,
    /// `camera/frame`, newest only, borrowed in place.
    pub frames: Subscriber<ipc::Service, CameraFrameV1, ()>,
    /// `arm/command`.
    pub command: Publisher<ipc::Service, ArmCommandV2, ()>,
    /// `task/command`: pause, resume, cancel.
    pub task_command: Publisher<ipc::Service, TaskCommandV1, ()>,
    /// The main loop's beat.
    pub heartbeat: proc_shell::Heartbeat,
}

impl Debug for Ports {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Ports").finish_non_exhaustive()
    }
}

/// The publishers opened while motion is enabled.
pub struct MotionPorts {
    /// `arm/trajectory`.
    pub trajectory: Publisher<ipc::Service, TrajectoryV2, ()>,
    /// `gripper/action`.
    pub gripper: Publisher<ipc::Service, GripperActionV2, ()>,
}

impl Debug for MotionPorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("MotionPorts").finish_non_exhaustive()
    }
}

impl Ports {
    /// Opens every service under `names`.
    ///
    /// # Errors
    ///
    /// [`PortError`] naming the service.
    pub fn open(node: &Node<ipc::Service>, names: &ServiceNames) -> Result<Self, PortError> {
        Ok(Self {
            state: subscriber(node, names.arm_state(), services::ARM_STATE_QOS, true)?,
            status: subscriber(node, names.arm_status(), services::ARM_STATUS_QOS, false)?,
            task: subscriber(node, names.task_status(), services::TASK_STATUS_QOS, false)?,
            blocks: subscriber(
                node,
                names.vision_blocks(),
                services::VISION_BLOCKS_QOS,
                false,
            )?,
            frames: subscriber(
                node,
                names.camera_frame(),
                services::CAMERA_FRAME_QOS,
                false,
            )?,
            command: publisher(node, names.arm_command(), services::ARM_COMMAND_QOS)?,
            task_command: publisher(node, names.task_command(), services::TASK_COMMAND_QOS)?,
            // The panel is an operator's tool like the CLI; the supervisor matches beats by pid.
            heartbeat: proc_shell::Heartbeat::open(node, names, ProcessKind::Cli)?,
        })
    }
}

impl MotionPorts {
    /// Opens the plan and pump publishers.
    ///
    /// # Errors
    ///
    /// [`PortError`]: e.g. both publisher slots of `arm/trajectory` taken.
    pub fn open(node: &Node<ipc::Service>, names: &ServiceNames) -> Result<Self, PortError> {
        Ok(Self {
            trajectory: publisher(node, names.arm_trajectory(), services::ARM_TRAJECTORY_QOS)?,
            gripper: publisher(node, names.gripper_action(), services::GRIPPER_ACTION_QOS)?,
        })
    }
}
