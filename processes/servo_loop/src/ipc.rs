//! The loop's iceoryx2 ports (plans go to the checker thread, `crate::checker`), created before the loop starts (and on the loop's thread: ports
//! are not `Send`), with the QoS of `shared_types::services`.

use core::fmt::Debug;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::services::{self, Qos, ServiceNames};
use shared_types::{ArmCommandV2, ArmStateV1, ArmStatusV2, GripperActionV2, ProcessKind};

/// Samples of one kind read per cycle at most; the rest wait in the subscriber's queue.
pub const MAX_PER_CYCLE: usize = 8;

/// Every port the loop uses.
pub struct LoopPorts {
    state: Publisher<ipc::Service, ArmStateV1, ()>,
    status: Publisher<ipc::Service, ArmStatusV2, ()>,
    commands: Subscriber<ipc::Service, ArmCommandV2, ()>,
    gripper_actions: Subscriber<ipc::Service, GripperActionV2, ()>,
    heartbeat: proc_shell::Heartbeat,
    // Declared last: dropped after the ports.
    _node: Node<ipc::Service>,
}

impl Debug for LoopPorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LoopPorts").finish_non_exhaustive()
    }
}

type BoxError = Box<dyn core::error::Error + Send + Sync>;

fn publisher<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
) -> Result<Publisher<ipc::Service, T, ()>, BoxError> {
    let service = qos
        .apply(node.service_builder(name).publish_subscribe::<T>())
        .open_or_create()
        .map_err(|e| format!("service {name}: {e:?}"))?;
    let port = qos
        .apply_publisher(service.publisher_builder())
        .create()
        .map_err(|e| format!("publisher on {name}: {e:?}"))?;
    Ok(port)
}

fn subscriber<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
) -> Result<Subscriber<ipc::Service, T, ()>, BoxError> {
    let service = qos
        .apply(node.service_builder(name).publish_subscribe::<T>())
        .open_or_create()
        .map_err(|e| format!("service {name}: {e:?}"))?;
    let port = qos
        .apply_subscriber(service.subscriber_builder())
        .create()
        .map_err(|e| format!("subscriber on {name}: {e:?}"))?;
    Ok(port)
}

/// Drains up to `into.len()` samples of `sub` into `into`; returns how many.
fn drain<T: ZeroCopySend + Debug + Copy + 'static>(
    sub: &Subscriber<ipc::Service, T, ()>,
    into: &mut [T],
) -> usize {
    let mut n = 0;
    while n < into.len() {
        match sub.receive() {
            Ok(Some(sample)) => {
                into[n] = *sample.payload();
                n += 1;
            }
            Ok(None) | Err(_) => break,
        }
    }
    n
}

impl LoopPorts {
    /// Creates the node (iceoryx2's own signal handling off: the loop has its own) and every
    /// port under `names`.
    pub fn create(names: &ServiceNames) -> Result<Self, BoxError> {
        // A node of a killed process leaves stale services behind; creating a node cleans them.
        let node = proc_shell::node_with_signals(SignalHandlingMode::Disabled)?;
        Ok(Self {
            state: publisher(&node, names.arm_state(), services::ARM_STATE_QOS)?,
            status: publisher(&node, names.arm_status(), services::ARM_STATUS_QOS)?,
            commands: subscriber(&node, names.arm_command(), services::ARM_COMMAND_QOS)?,
            gripper_actions: subscriber(
                &node,
                names.gripper_action(),
                services::GRIPPER_ACTION_QOS,
            )?,
            heartbeat: proc_shell::Heartbeat::open(&node, names, ProcessKind::ServoLoop)?,
            _node: node,
        })
    }

    /// Commands received, up to the capacity of `into`.
    pub fn take_commands(&self, into: &mut [ArmCommandV2]) -> usize {
        drain(&self.commands, into)
    }

    /// Gripper actions received, up to the capacity of `into`.
    pub fn take_gripper_actions(&self, into: &mut [GripperActionV2]) -> usize {
        drain(&self.gripper_actions, into)
    }

    /// Publishes the arm state; `false` if it could not be sent (counted by the caller).
    pub fn publish_state(&self, state: &ArmStateV1) -> bool {
        proc_shell::publish(&self.state, *state)
    }

    /// Sends a heartbeat with the cycle count (the loop calls it every 100th cycle: loan, write,
    /// send, no allocation); `false` if it could not be sent.
    pub fn beat(&self, cycles: u64) -> bool {
        self.heartbeat.beat(cycles)
    }

    /// Publishes the status; `false` if it could not be sent.
    pub fn publish_status(&self, status: &ArmStatusV2) -> bool {
        proc_shell::publish(&self.status, *status)
    }
}
