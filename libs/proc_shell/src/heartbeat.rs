//! The heartbeat: a [`HeartbeatV1`] from the process's main loop, about 10 Hz
//! ([`HEARTBEAT_PERIOD_NS`]), on the set's [`services::HEARTBEAT`].
//!
//! Call [`Heartbeat::tick`] once per iteration of the loop that does the work (it reads the clock
//! and sends at most one beat a period), or [`Heartbeat::beat`] every n-th cycle of a fixed-rate
//! loop (the servo loop: every 100th). Never from a side thread: a beat says the main loop is
//! turning. Sending loans a sample from shared memory and allocates nothing.

use std::cell::Cell;

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;
use rt_config::timer::monotonic_ns;
use shared_types::services::{self, HEARTBEAT_PERIOD_NS, ServiceNames};
use shared_types::{HeartbeatV1, ProcessKind};

use crate::ShellError;

/// The publishing end: one per process.
#[derive(Debug)]
pub struct Heartbeat {
    publisher: Publisher<ipc::Service, HeartbeatV1, ()>,
    pid: u32,
    kind: ProcessKind,
    // Cells: a beat is sent through `&self`, so the heartbeat sits in a process's shared ports.
    seq: Cell<u64>,
    next_ns: Cell<u64>,
    failed: Cell<u64>,
}

fn service(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, HeartbeatV1, ()>,
    ShellError,
> {
    services::HEARTBEAT_QOS
        .apply(
            node.service_builder(names.heartbeat())
                .publish_subscribe::<HeartbeatV1>(),
        )
        .open_or_create()
        .map_err(|e| ShellError::Port {
            what: "service",
            service: names.heartbeat().to_string(),
            reason: format!("{e:?}"),
        })
}

impl Heartbeat {
    /// Opens the publisher on `names`' heartbeat service for a process of `kind`.
    ///
    /// # Errors
    ///
    /// [`ShellError::Port`]: the service or the publisher could not be opened.
    pub fn open(
        node: &Node<ipc::Service>,
        names: &ServiceNames,
        kind: ProcessKind,
    ) -> Result<Self, ShellError> {
        let publisher = services::HEARTBEAT_QOS
            .apply_publisher(service(node, names)?.publisher_builder())
            .create()
            .map_err(|e| ShellError::Port {
                what: "publisher",
                service: names.heartbeat().to_string(),
                reason: format!("{e:?}"),
            })?;
        Ok(Self {
            publisher,
            pid: std::process::id(),
            kind,
            seq: Cell::new(0),
            next_ns: Cell::new(0),
            failed: Cell::new(0),
        })
    }

    /// Sends a beat if a period has passed since the last one; `loops` is the main loop's
    /// iteration count. Returns whether it sent.
    pub fn tick(&self, loops: u64) -> bool {
        let now_ns = monotonic_ns();
        if now_ns < self.next_ns.get() {
            return false;
        }
        self.beat_at(now_ns, loops)
    }

    /// Sends a beat now (for a fixed-rate loop that calls it every n-th cycle).
    pub fn beat(&self, loops: u64) -> bool {
        self.beat_at(monotonic_ns(), loops)
    }

    fn beat_at(&self, now_ns: u64, loops: u64) -> bool {
        self.next_ns.set(now_ns.saturating_add(HEARTBEAT_PERIOD_NS));
        let beat = HeartbeatV1 {
            seq: self.seq.get(),
            stamp_ns: now_ns,
            loops,
            pid: self.pid,
            kind: self.kind.code(),
            pad: [0; 3],
        };
        let sent = match self.publisher.loan_uninit() {
            Ok(sample) => sample.write_payload(beat).send().is_ok(),
            Err(_) => false,
        };
        self.seq.set(self.seq.get() + 1);
        if !sent {
            self.failed.set(self.failed.get() + 1);
        }
        sent
    }

    /// Beats that could not be sent.
    pub fn failed(&self) -> u64 {
        self.failed.get()
    }
}

/// The reading end: the supervisor's, or a test's.
#[derive(Debug)]
pub struct HeartbeatReader {
    subscriber: Subscriber<ipc::Service, HeartbeatV1, ()>,
    invalid: u64,
}

impl HeartbeatReader {
    /// Opens a subscriber on `names`' heartbeat service that keeps every beat between polls.
    ///
    /// # Errors
    ///
    /// [`ShellError::Port`]: the service or the subscriber could not be opened.
    pub fn open(node: &Node<ipc::Service>, names: &ServiceNames) -> Result<Self, ShellError> {
        let subscriber = services::HEARTBEAT_QOS
            .apply_subscriber(service(node, names)?.subscriber_builder())
            .create()
            .map_err(|e| ShellError::Port {
                what: "subscriber",
                service: names.heartbeat().to_string(),
                reason: format!("{e:?}"),
            })?;
        Ok(Self {
            subscriber,
            invalid: 0,
        })
    }

    /// The next valid beat received, if any (invalid ones are counted and skipped).
    pub fn next_beat(&mut self) -> Option<HeartbeatV1> {
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    let beat = *sample.payload();
                    if beat.validate().is_ok() {
                        return Some(beat);
                    }
                    self.invalid += 1;
                }
                Ok(None) | Err(_) => return None,
            }
        }
    }

    /// Beats dropped because they did not validate.
    pub fn invalid(&self) -> u64 {
        self.invalid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beats_are_rate_limited_and_carry_pid_kind_and_loops() {
        let names = ServiceNames::isolated("proc-shell-beat").unwrap();
        let node = crate::node().unwrap();
        let mut reader = HeartbeatReader::open(&node, &names).unwrap();
        let hb = Heartbeat::open(&node, &names, ProcessKind::Test).unwrap();
        assert!(hb.tick(1));
        // Within the period: no second beat.
        assert!(!hb.tick(2));
        assert!(hb.beat(3));
        let a = reader.next_beat().unwrap();
        let b = reader.next_beat().unwrap();
        assert!(reader.next_beat().is_none());
        assert_eq!((a.seq, a.loops, b.seq, b.loops), (0, 1, 1, 3));
        assert_eq!(a.pid, std::process::id());
        assert_eq!(a.kind(), Ok(ProcessKind::Test));
        assert!(b.stamp_ns >= a.stamp_ns);
        assert_eq!(hb.failed(), 0);
    }
}
