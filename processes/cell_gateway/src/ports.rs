//! The gateway's iceoryx2 ports, opened on the thread that uses them (ports are not `Send`),
//! with the QoS of `shared_types::services`. Services a cell does not run (no camera, no
//! planner) are created empty, as the operator panel does: their owner opens them later.

use core::fmt::Debug;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use proc_shell::ports::{publisher, subscriber};
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmCommandV2, ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, ProcessKind,
    TaskCommandV1, TaskStatusV2,
};

/// A port could not be opened: the shell's error, naming the port and the service.
pub type PortError = proc_shell::ShellError;

/// Every port of the gateway.
pub struct Ports {
    /// `arm/state`, newest only (decimated anyway).
    pub state: Subscriber<ipc::Service, ArmStateV1, ()>,
    /// `arm/status`.
    pub status: Subscriber<ipc::Service, ArmStatusV2, ()>,
    /// `task/status`.
    pub task: Subscriber<ipc::Service, TaskStatusV2, ()>,
    /// `vision/blocks`.
    pub blocks: Subscriber<ipc::Service, BlockDetectionsV1, ()>,
    /// `camera/frame`, newest only, borrowed in place (absent when `--jpeg-hz 0`).
    pub frames: Option<Subscriber<ipc::Service, CameraFrameV1, ()>>,
    /// `arm/command`: stop and e-stop.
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

impl Ports {
    /// Opens every service under `names`; the camera only when `camera` (it takes one of the
    /// frame service's four subscriber slots).
    ///
    /// # Errors
    ///
    /// [`PortError`] naming the service.
    pub fn open(
        node: &Node<ipc::Service>,
        names: &ServiceNames,
        camera: bool,
    ) -> Result<Self, PortError> {
        let frames = if camera {
            Some(subscriber(
                node,
                names.camera_frame(),
                services::CAMERA_FRAME_QOS,
                false,
            )?)
        } else {
            None
        };
        Ok(Self {
            state: subscriber(node, names.arm_state(), services::ARM_STATE_QOS, false)?,
            status: subscriber(node, names.arm_status(), services::ARM_STATUS_QOS, false)?,
            task: subscriber(node, names.task_status(), services::TASK_STATUS_QOS, false)?,
            blocks: subscriber(
                node,
                names.vision_blocks(),
                services::VISION_BLOCKS_QOS,
                false,
            )?,
            frames,
            command: publisher(node, names.arm_command(), services::ARM_COMMAND_QOS)?,
            task_command: publisher(node, names.task_command(), services::TASK_COMMAND_QOS)?,
            // An operator's tool like the panel; the supervisor matches beats by pid.
            heartbeat: proc_shell::Heartbeat::open(node, names, ProcessKind::Cli)?,
        })
    }
}
