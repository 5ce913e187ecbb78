//! The system tests' side of the wire.

// Test support: every failure here is the failing test's panic, with its message.
#![allow(clippy::unwrap_used)]

use core::fmt::Debug;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::services::Qos;

/// A subscriber of `name` with the service's `qos` that keeps every sample between polls (the
/// largest buffer the service allows, [`Qos::apply_keep_all_subscriber`]), so a test sees every
/// 1 kHz arm state.
///
/// # Panics
/// When the service cannot be opened with `qos` or the port cannot be created.
pub fn keep_all_subscriber<T>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
) -> Subscriber<ipc::Service, T, ()>
where
    T: ZeroCopySend + Debug + 'static,
{
    let service = qos
        .apply(node.service_builder(name).publish_subscribe::<T>())
        .open_or_create()
        .unwrap();
    qos.apply_keep_all_subscriber(service.subscriber_builder())
        .create()
        .unwrap()
}
