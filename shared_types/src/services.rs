//! Every iceoryx2 service of rexarm: its name, payload and quality of service, in one place.
//!
//! All services are publish-subscribe. A name constant is the path *below* the namespace;
//! processes never use it raw but resolve it through [`ServiceNames`], so the production set
//! (`rexarm/arm/state`, ...) and each test's isolated set never meet.
//!
//! Every process that opens a service applies the same [`Qos`] ([`Qos::apply`]): the first to
//! open creates the service with these settings, and the others' open then succeeds because it
//! asks for no more than was created. All services use safe overflow: a full subscriber buffer
//! drops its *oldest* sample, so a publisher (the 1 kHz servo loop above all) never blocks and
//! never fails because a reader is slow or dead.
//!
//! | service | payload | rate | history | buffer (max) | why |
//! |---|---|---|---|---|---|
//! | [`ARM_STATE`] | [`ArmStateV1`](crate::ArmStateV1) | 1 kHz | 1 | 1 (64) | latest value; a recorder may buffer 64 ms |
//! | [`ARM_STATUS`] | [`ArmStatusV2`](crate::ArmStatusV2) | ~10 Hz + changes | 1 | 4 (16) | latest value |
//! | [`ARM_TRAJECTORY`] | [`TrajectoryV2`](crate::TrajectoryV2) | on demand | **0** | 4 (4) | a restarted servo loop must never replay an old plan |
//! | [`ARM_COMMAND`] | [`ArmCommandV2`](crate::ArmCommandV2) | on demand | **0** | 8 (8) | never replay a `resume` to a late joiner |
//! | [`GRIPPER_ACTION`] | [`GripperActionV2`](crate::GripperActionV2) | on demand | **0** | 4 (4) | as for commands |
//! | [`CAMERA_FRAME`] | [`CameraFrameV1`](crate::CameraFrameV1) | 30 Hz | 1 | 1 (2) | newest frame only; 1.5 MB per sample |
//! | [`SIM_KINECT`] | [`CameraFrameV1`](crate::CameraFrameV1) | 30 Hz | 1 | 1 (2) | as camera/frame |
//! | [`SIM_TRUTH`] | [`BlockDetectionsV1`](crate::BlockDetectionsV1) | 30 Hz | 1 | 1 (4) | latest value |
//! | [`VISION_BLOCKS`] | [`BlockDetectionsV1`](crate::BlockDetectionsV1) | ≤ 30 Hz | 1 | 1 (4) | latest value |
//! | [`TASK_STATUS`] | [`TaskStatusV2`](crate::TaskStatusV2) | ~10 Hz + changes | 1 | 4 (16) | latest value |
//! | [`HEARTBEAT`] | [`HeartbeatV1`](crate::HeartbeatV1) | ~10 Hz per process | 0 | 64 (64) | every beat of every process reaches the supervisor |

use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2::prelude::{IceoryxSend, Service, ServiceName, ZeroCopySend};
use iceoryx2::service::builder::publish_subscribe::Builder;
use iceoryx2::service::port_factory::publisher::PortFactoryPublisher;
use iceoryx2::service::port_factory::subscriber::PortFactorySubscriber;

/// Quality of service of one publish-subscribe service.
///
/// The service-wide fields are fixed when the service is created; the port fields
/// (`subscriber_buffer_size`, `publisher_max_loaned_samples`) are each port's own.
///
/// A publisher preallocates `max_subscribers * (subscriber_max_buffer_size +
/// subscriber_max_borrowed_samples) + history_size + publisher_max_loaned_samples` samples in
/// shared memory ([`samples_per_publisher`](Self::samples_per_publisher)); that is what keeps the
/// big frames' services small.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a late-joining subscriber receives on connection (0: none).
    pub history_size: usize,
    /// Largest buffer a subscriber may ask for.
    pub subscriber_max_buffer_size: usize,
    /// The buffer subscribers ask for (≤ the maximum); 1 means "latest value".
    pub subscriber_buffer_size: usize,
    /// Samples a subscriber may hold at once.
    pub subscriber_max_borrowed_samples: usize,
    /// Publishers the service admits (one spare for a restart overlapping a dying process).
    pub max_publishers: usize,
    /// Subscribers the service admits.
    pub max_subscribers: usize,
    /// Nodes that may open the service at once.
    pub max_nodes: usize,
    /// Samples a publisher may have loaned at once.
    pub publisher_max_loaned_samples: usize,
    /// Whether a full subscriber buffer drops its oldest sample (true everywhere in rexarm).
    pub enable_safe_overflow: bool,
}

impl Qos {
    /// Applies the service-wide settings to a service builder.
    pub fn apply<P, H, S>(&self, builder: Builder<P, H, S>) -> Builder<P, H, S>
    where
        P: core::fmt::Debug + IceoryxSend + ?Sized,
        H: core::fmt::Debug + ZeroCopySend,
        S: Service,
    {
        builder
            .history_size(self.history_size)
            .subscriber_max_buffer_size(self.subscriber_max_buffer_size)
            .subscriber_max_borrowed_samples(self.subscriber_max_borrowed_samples)
            .max_publishers(self.max_publishers)
            .max_subscribers(self.max_subscribers)
            .max_nodes(self.max_nodes)
            .enable_safe_overflow(self.enable_safe_overflow)
    }

    /// Applies the publisher settings to a publisher builder.
    pub fn apply_publisher<'f, P, H, S>(
        &self,
        builder: PortFactoryPublisher<'f, S, P, H>,
    ) -> PortFactoryPublisher<'f, S, P, H>
    where
        P: core::fmt::Debug + IceoryxSend + ?Sized,
        H: core::fmt::Debug + ZeroCopySend,
        S: Service,
    {
        builder.max_loaned_samples(self.publisher_max_loaned_samples)
    }

    /// Applies the subscriber settings to a subscriber builder.
    pub fn apply_subscriber<'f, P, H, S>(
        &self,
        builder: PortFactorySubscriber<'f, S, P, H>,
    ) -> PortFactorySubscriber<'f, S, P, H>
    where
        P: core::fmt::Debug + IceoryxSend + ?Sized,
        H: core::fmt::Debug + ZeroCopySend,
        S: Service,
    {
        builder.buffer_size(self.subscriber_buffer_size)
    }

    /// Applies the largest buffer the service allows to a subscriber builder: for a reader that
    /// must see every sample between two polls (a recorder, a test), not only the newest.
    pub fn apply_keep_all_subscriber<'f, P, H, S>(
        &self,
        builder: PortFactorySubscriber<'f, S, P, H>,
    ) -> PortFactorySubscriber<'f, S, P, H>
    where
        P: core::fmt::Debug + IceoryxSend + ?Sized,
        H: core::fmt::Debug + ZeroCopySend,
        S: Service,
    {
        builder.buffer_size(self.subscriber_max_buffer_size)
    }

    /// Samples each publisher preallocates in shared memory.
    pub const fn samples_per_publisher(&self) -> usize {
        self.max_subscribers
            * (self.subscriber_max_buffer_size + self.subscriber_max_borrowed_samples)
            + self.history_size
            + self.publisher_max_loaned_samples
    }

    /// Latest-value state topic: history 1, a subscriber keeps only the newest sample.
    const fn latest(max_buffer: usize) -> Self {
        Self {
            history_size: 1,
            subscriber_max_buffer_size: max_buffer,
            subscriber_buffer_size: 1,
            subscriber_max_borrowed_samples: 2,
            max_publishers: 2,
            max_subscribers: 8,
            max_nodes: 16,
            publisher_max_loaned_samples: 2,
            enable_safe_overflow: true,
        }
    }

    /// Command topic: no history (never replayed to a late joiner), every sample queued.
    const fn command(buffer: usize, max_publishers: usize) -> Self {
        Self {
            history_size: 0,
            subscriber_max_buffer_size: buffer,
            subscriber_buffer_size: buffer,
            subscriber_max_borrowed_samples: 2,
            max_publishers,
            max_subscribers: 4,
            max_nodes: 16,
            publisher_max_loaned_samples: 2,
            enable_safe_overflow: true,
        }
    }

    /// 1.5 MB frame topic: newest frame only, few subscribers, one loan and one borrow each,
    /// so a publisher needs 4 * (2 + 1) + 1 + 1 = 14 frames (21.5 MB) of shared memory.
    const fn frame() -> Self {
        Self {
            history_size: 1,
            subscriber_max_buffer_size: 2,
            subscriber_buffer_size: 1,
            subscriber_max_borrowed_samples: 1,
            max_publishers: 2,
            max_subscribers: 4,
            max_nodes: 8,
            publisher_max_loaned_samples: 1,
            enable_safe_overflow: true,
        }
    }
}

/// Arm state from the servo loop, [`ArmStateV1`](crate::ArmStateV1), 1 kHz.
pub const ARM_STATE: &str = "arm/state";
/// QoS of [`ARM_STATE`].
pub const ARM_STATE_QOS: Qos = Qos::latest(64);

/// Servo loop health, [`ArmStatusV2`](crate::ArmStatusV2).
pub const ARM_STATUS: &str = "arm/status";
/// QoS of [`ARM_STATUS`]: subscribers keep 4 so no mode change is missed between polls.
pub const ARM_STATUS_QOS: Qos = Qos {
    subscriber_buffer_size: 4,
    ..Qos::latest(16)
};

/// Plans to the servo loop, [`TrajectoryV2`](crate::TrajectoryV2); planner and CLI publish.
pub const ARM_TRAJECTORY: &str = "arm/trajectory";
/// QoS of [`ARM_TRAJECTORY`].
pub const ARM_TRAJECTORY_QOS: Qos = Qos::command(4, 2);

/// Operator commands to the servo loop, [`ArmCommandV2`](crate::ArmCommandV2).
pub const ARM_COMMAND: &str = "arm/command";
/// QoS of [`ARM_COMMAND`]: CLI, supervisor, planner and a spare may publish.
pub const ARM_COMMAND_QOS: Qos = Qos::command(8, 4);

/// Pump switching outside a plan, [`GripperActionV2`](crate::GripperActionV2).
pub const GRIPPER_ACTION: &str = "gripper/action";
/// QoS of [`GRIPPER_ACTION`].
pub const GRIPPER_ACTION_QOS: Qos = Qos::command(4, 2);

/// Frames from camera_ingest, [`CameraFrameV1`](crate::CameraFrameV1), 30 Hz.
pub const CAMERA_FRAME: &str = "camera/frame";
/// QoS of [`CAMERA_FRAME`].
pub const CAMERA_FRAME_QOS: Qos = Qos::frame();

/// The virtual cell's rendered Kinect, [`CameraFrameV1`](crate::CameraFrameV1), 30 Hz;
/// camera_ingest republishes it on [`CAMERA_FRAME`] as it would a real Kinect.
pub const SIM_KINECT: &str = "sim/kinect";
/// QoS of [`SIM_KINECT`].
pub const SIM_KINECT_QOS: Qos = Qos::frame();

/// The virtual cell's true block poses, [`BlockDetectionsV1`](crate::BlockDetectionsV1) with
/// confidence 1, for evaluation only (no process may act on it).
pub const SIM_TRUTH: &str = "sim/truth";
/// QoS of [`SIM_TRUTH`].
pub const SIM_TRUTH_QOS: Qos = Qos::latest(4);

/// Detections from block_detector, [`BlockDetectionsV1`](crate::BlockDetectionsV1).
pub const VISION_BLOCKS: &str = "vision/blocks";
/// QoS of [`VISION_BLOCKS`].
pub const VISION_BLOCKS_QOS: Qos = Qos::latest(4);

/// Task planner progress, [`TaskStatusV2`](crate::TaskStatusV2).
pub const TASK_STATUS: &str = "task/status";
/// QoS of [`TASK_STATUS`].
pub const TASK_STATUS_QOS: Qos = Qos {
    subscriber_buffer_size: 4,
    ..Qos::latest(16)
};

/// Operator commands to the running task, [`TaskCommandV1`](crate::TaskCommandV1): pause,
/// resume, cancel.
pub const TASK_COMMAND: &str = "task/command";
/// QoS of [`TASK_COMMAND`]: the panel, the CLI and a spare may publish; never replayed.
pub const TASK_COMMAND_QOS: Qos = Qos::command(4, 3);

/// Main-loop beats of every long-running process, [`HeartbeatV1`](crate::HeartbeatV1).
pub const HEARTBEAT: &str = "health/heartbeat";
/// QoS of [`HEARTBEAT`]: one service for the whole set, so many publishers (each process, a
/// restart overlapping its dying predecessor, the tools); no history (an old beat says nothing
/// about now); the supervisor's buffer holds 64 beats, six seconds of the set at 10 Hz between
/// its 20 ms polls.
pub const HEARTBEAT_QOS: Qos = Qos {
    history_size: 0,
    subscriber_max_buffer_size: 64,
    subscriber_buffer_size: 64,
    subscriber_max_borrowed_samples: 2,
    max_publishers: 16,
    max_subscribers: 4,
    max_nodes: 24,
    publisher_max_loaned_samples: 1,
    enable_safe_overflow: true,
};
/// The beat period every process aims at (10 Hz).
pub const HEARTBEAT_PERIOD_NS: u64 = 100_000_000;

/// One row of [`TOPICS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topic {
    /// Name below the namespace.
    pub name: &'static str,
    /// The payload's iceoryx2 type name (its `#[type_name]`).
    pub payload_type: &'static str,
    /// Quality of service.
    pub qos: Qos,
}

/// Every service, for tools that list, probe or clean them up.
pub const TOPICS: [Topic; 12] = [
    Topic {
        name: ARM_STATE,
        payload_type: "rexarm::ArmStateV1",
        qos: ARM_STATE_QOS,
    },
    Topic {
        name: ARM_STATUS,
        payload_type: "rexarm::ArmStatusV2",
        qos: ARM_STATUS_QOS,
    },
    Topic {
        name: ARM_TRAJECTORY,
        payload_type: "rexarm::TrajectoryV2",
        qos: ARM_TRAJECTORY_QOS,
    },
    Topic {
        name: ARM_COMMAND,
        payload_type: "rexarm::ArmCommandV2",
        qos: ARM_COMMAND_QOS,
    },
    Topic {
        name: GRIPPER_ACTION,
        payload_type: "rexarm::GripperActionV2",
        qos: GRIPPER_ACTION_QOS,
    },
    Topic {
        name: CAMERA_FRAME,
        payload_type: "rexarm::CameraFrameV1",
        qos: CAMERA_FRAME_QOS,
    },
    Topic {
        name: SIM_KINECT,
        payload_type: "rexarm::CameraFrameV1",
        qos: SIM_KINECT_QOS,
    },
    Topic {
        name: SIM_TRUTH,
        payload_type: "rexarm::BlockDetectionsV1",
        qos: SIM_TRUTH_QOS,
    },
    Topic {
        name: VISION_BLOCKS,
        payload_type: "rexarm::BlockDetectionsV1",
        qos: VISION_BLOCKS_QOS,
    },
    Topic {
        name: TASK_STATUS,
        payload_type: "rexarm::TaskStatusV2",
        qos: TASK_STATUS_QOS,
    },
    Topic {
        name: TASK_COMMAND,
        payload_type: "rexarm::TaskCommandV1",
        qos: TASK_COMMAND_QOS,
    },
    Topic {
        name: HEARTBEAT,
        payload_type: "rexarm::HeartbeatV1",
        qos: HEARTBEAT_QOS,
    },
];

/// A namespace could not be turned into service names.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ServiceNamesError {
    /// The namespace breaks a naming rule.
    #[error("service namespace `{namespace}` is invalid: {reason}")]
    InvalidNamespace {
        /// The namespace given.
        namespace: String,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// iceoryx2 refused the full name.
    #[error("iceoryx2 refused service name `{name}`: {reason:?}")]
    Refused {
        /// The full name.
        name: String,
        /// iceoryx2's error.
        reason: iceoryx2::service::service_name::ServiceNameError,
    },
}

/// The resolved name of every service under one namespace.
///
/// ```
/// use shared_types::services::ServiceNames;
///
/// let names = ServiceNames::new("rexarm")?;
/// assert_eq!(names.arm_state().as_str(), "rexarm/arm/state");
///
/// // A test's own set: unique per call, even across parallel tests and processes. Children of a
/// // process test get the same set through `ServiceNames::new(names.namespace())`.
/// let a = ServiceNames::isolated("servo-loop")?;
/// let b = ServiceNames::isolated("servo-loop")?;
/// assert_ne!(a.arm_state(), b.arm_state());
/// # Ok::<(), shared_types::services::ServiceNamesError>(())
/// ```
#[derive(Debug, Clone)]
pub struct ServiceNames {
    namespace: String,
    arm_state: ServiceName,
    arm_status: ServiceName,
    arm_trajectory: ServiceName,
    arm_command: ServiceName,
    gripper_action: ServiceName,
    camera_frame: ServiceName,
    sim_kinect: ServiceName,
    sim_truth: ServiceName,
    vision_blocks: ServiceName,
    task_status: ServiceName,
    task_command: ServiceName,
    heartbeat: ServiceName,
}

impl ServiceNames {
    /// The production namespace.
    pub const DEFAULT_NAMESPACE: &str = "rexarm";
    /// Prefix of every [`isolated`](Self::isolated) namespace.
    pub const ISOLATED_PREFIX: &str = "rexarm-test";

    /// Names under `namespace` (`"rexarm"` in production; `""` for the bare names).
    ///
    /// A namespace is printable ASCII without spaces, and neither starts nor ends with `/`.
    pub fn new(namespace: &str) -> Result<Self, ServiceNamesError> {
        let invalid = |reason| ServiceNamesError::InvalidNamespace {
            namespace: namespace.to_owned(),
            reason,
        };
        if !namespace.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(invalid("only printable ASCII without spaces is allowed"));
        }
        if namespace.starts_with('/') || namespace.ends_with('/') {
            return Err(invalid("it must not start or end with '/'"));
        }
        let resolve = |base| Self::resolve_in(namespace, base);
        Ok(Self {
            namespace: namespace.to_owned(),
            arm_state: resolve(ARM_STATE)?,
            arm_status: resolve(ARM_STATUS)?,
            arm_trajectory: resolve(ARM_TRAJECTORY)?,
            arm_command: resolve(ARM_COMMAND)?,
            gripper_action: resolve(GRIPPER_ACTION)?,
            camera_frame: resolve(CAMERA_FRAME)?,
            sim_kinect: resolve(SIM_KINECT)?,
            sim_truth: resolve(SIM_TRUTH)?,
            vision_blocks: resolve(VISION_BLOCKS)?,
            task_status: resolve(TASK_STATUS)?,
            task_command: resolve(TASK_COMMAND)?,
            heartbeat: resolve(HEARTBEAT)?,
        })
    }

    /// The production set, under [`DEFAULT_NAMESPACE`](Self::DEFAULT_NAMESPACE).
    pub fn production() -> Result<Self, ServiceNamesError> {
        Self::new(Self::DEFAULT_NAMESPACE)
    }

    /// A fresh namespace `rexarm-test/<tag>/<pid>.<n>.<t>` for one test: process id, a
    /// per-process counter and the wall clock in ns make it unique across parallel tests, test
    /// binaries and reruns that meet stale files of a crashed run.
    pub fn isolated(tag: &str) -> Result<Self, ServiceNamesError> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        // Only uniqueness matters here, so a clock before 1970 may read as 0.
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let pid = std::process::id();
        Self::new(&format!("{}/{tag}/{pid}.{n}.{t:x}", Self::ISOLATED_PREFIX))
    }

    /// The namespace, to hand to child processes.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// Resolves any name below the namespace (for services outside this table, e.g. a probe's).
    pub fn resolve(&self, base: &str) -> Result<ServiceName, ServiceNamesError> {
        Self::resolve_in(&self.namespace, base)
    }

    fn resolve_in(namespace: &str, base: &str) -> Result<ServiceName, ServiceNamesError> {
        let name = if namespace.is_empty() {
            base.to_owned()
        } else {
            format!("{namespace}/{base}")
        };
        ServiceName::new(&name).map_err(|reason| ServiceNamesError::Refused { name, reason })
    }

    /// [`ARM_STATE`] under the namespace.
    pub fn arm_state(&self) -> &ServiceName {
        &self.arm_state
    }
    /// [`ARM_STATUS`] under the namespace.
    pub fn arm_status(&self) -> &ServiceName {
        &self.arm_status
    }
    /// [`ARM_TRAJECTORY`] under the namespace.
    pub fn arm_trajectory(&self) -> &ServiceName {
        &self.arm_trajectory
    }
    /// [`ARM_COMMAND`] under the namespace.
    pub fn arm_command(&self) -> &ServiceName {
        &self.arm_command
    }
    /// [`GRIPPER_ACTION`] under the namespace.
    pub fn gripper_action(&self) -> &ServiceName {
        &self.gripper_action
    }
    /// [`CAMERA_FRAME`] under the namespace.
    pub fn camera_frame(&self) -> &ServiceName {
        &self.camera_frame
    }
    /// [`SIM_KINECT`] under the namespace.
    pub fn sim_kinect(&self) -> &ServiceName {
        &self.sim_kinect
    }
    /// [`SIM_TRUTH`] under the namespace.
    pub fn sim_truth(&self) -> &ServiceName {
        &self.sim_truth
    }
    /// [`VISION_BLOCKS`] under the namespace.
    pub fn vision_blocks(&self) -> &ServiceName {
        &self.vision_blocks
    }
    /// [`TASK_STATUS`] under the namespace.
    pub fn task_status(&self) -> &ServiceName {
        &self.task_status
    }
    /// [`TASK_COMMAND`] under the namespace.
    pub fn task_command(&self) -> &ServiceName {
        &self.task_command
    }
    /// [`HEARTBEAT`] under the namespace.
    pub fn heartbeat(&self) -> &ServiceName {
        &self.heartbeat
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_prefixed_by_the_namespace() {
        let names = ServiceNames::production().expect("valid");
        assert_eq!(names.namespace(), "rexarm");
        assert_eq!(names.camera_frame().as_str(), "rexarm/camera/frame");
        assert_eq!(names.vision_blocks().as_str(), "rexarm/vision/blocks");
        let bare = ServiceNames::new("").expect("valid");
        assert_eq!(bare.arm_trajectory().as_str(), "arm/trajectory");
        assert_eq!(
            names.resolve("probe/ping").map(|n| n.as_str().to_owned()),
            Ok("rexarm/probe/ping".to_owned())
        );
    }

    #[test]
    fn bad_namespaces_are_refused_with_the_rule() {
        for bad in ["/rexarm", "rexarm/", "rex arm", "rexärm", "a\tb"] {
            assert!(
                matches!(
                    ServiceNames::new(bad),
                    Err(ServiceNamesError::InvalidNamespace { .. })
                ),
                "{bad:?} accepted"
            );
        }
        let long = "x".repeat(300);
        assert!(matches!(
            ServiceNames::new(&long),
            Err(ServiceNamesError::Refused { .. })
        ));
    }

    #[test]
    fn isolated_sets_differ_and_reopen_by_namespace() {
        let a = ServiceNames::isolated("t").expect("valid");
        let b = ServiceNames::isolated("t").expect("valid");
        assert_ne!(a.namespace(), b.namespace());
        assert!(a.namespace().starts_with("rexarm-test/t/"));
        let again = ServiceNames::new(a.namespace()).expect("valid");
        assert_eq!(again.arm_state(), a.arm_state());
    }

    #[test]
    fn the_topic_table_lists_every_name_once_with_sound_qos() {
        let mut names: Vec<_> = TOPICS.iter().map(|t| t.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), TOPICS.len());
        for t in TOPICS {
            let q = t.qos;
            assert!(
                q.enable_safe_overflow,
                "{}: publishers must never block",
                t.name
            );
            assert!(q.subscriber_buffer_size >= 1);
            assert!(
                q.subscriber_buffer_size <= q.subscriber_max_buffer_size,
                "{}",
                t.name
            );
            assert!(q.history_size <= q.subscriber_buffer_size, "{}", t.name);
            assert!(q.subscriber_max_borrowed_samples >= 1);
        }
        for commands in [ARM_TRAJECTORY_QOS, ARM_COMMAND_QOS, GRIPPER_ACTION_QOS] {
            assert_eq!(commands.history_size, 0, "commands are never replayed");
        }
    }

    #[test]
    fn a_frame_publisher_preallocates_14_frames() {
        assert_eq!(CAMERA_FRAME_QOS.samples_per_publisher(), 14);
        let bytes = CAMERA_FRAME_QOS.samples_per_publisher() * size_of::<crate::CameraFrameV1>();
        assert!(
            bytes < 32 << 20,
            "{bytes} bytes of shared memory per frame publisher"
        );
    }
}
