//! Opening a process's publish-subscribe ports with a service's [`Qos`], each failure naming the
//! port and the service.

use core::fmt::Debug;

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ServiceName, ZeroCopySend, ipc};
use shared_types::services::Qos;

use crate::ShellError;

/// A publish-subscribe service, opened or created.
pub type Factory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

fn port_error(what: &'static str, name: &ServiceName, e: &dyn Debug) -> ShellError {
    ShellError::Port {
        what,
        service: name.to_string(),
        reason: format!("{e:?}"),
    }
}

/// Opens (or creates) `name` with `qos`.
///
/// # Errors
///
/// [`ShellError::Port`] naming the service.
pub fn service<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
) -> Result<Factory<T>, ShellError> {
    qos.apply(node.service_builder(name).publish_subscribe::<T>())
        .open_or_create()
        .map_err(|e| port_error("service", name, &e))
}

/// A subscriber of `name`: the newest samples only, or (`keep_all`) the largest buffer the
/// service allows, for a reader that wants every sample between its polls.
///
/// # Errors
///
/// [`ShellError::Port`] naming the service.
pub fn subscriber<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
    keep_all: bool,
) -> Result<Subscriber<ipc::Service, T, ()>, ShellError> {
    let s = service::<T>(node, name, qos)?;
    let b = if keep_all {
        qos.apply_keep_all_subscriber(s.subscriber_builder())
    } else {
        qos.apply_subscriber(s.subscriber_builder())
    };
    b.create().map_err(|e| port_error("subscriber", name, &e))
}

/// A publisher on `name`.
///
/// # Errors
///
/// [`ShellError::Port`] naming the service.
pub fn publisher<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
) -> Result<Publisher<ipc::Service, T, ()>, ShellError> {
    let s = service::<T>(node, name, qos)?;
    qos.apply_publisher(s.publisher_builder())
        .create()
        .map_err(|e| port_error("publisher", name, &e))
}
