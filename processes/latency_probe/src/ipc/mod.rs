//! `latency_probe ipc`: cross-process round trips of a small sample and of a full Kinect frame
//! over iceoryx2, beside a Unix-domain socket carrying the same bytes.
//!
//! The probe re-executes itself as the echo peer (`latency_probe echo`, hidden), one peer per
//! phase, on services under a namespace of its own for the run (`<ns>/latency_probe/<pid>.<t>`),
//! so parallel runs never meet. The peer is pinned to another core than the probe. See
//! [`transport`] for what is timed and how both sides wait.

pub mod payload;
pub mod peer;
pub mod transport;

use std::os::unix::net::UnixListener;
use std::path::{Path, PathBuf};

use iceoryx2::prelude::*;
use rt_config::timer::monotonic_ns;
use shared_types::CameraFrameV1;
use shared_types::services::ServiceNames;

use crate::report::Measured;
use crate::{ProbeError, signals};
use payload::{PROBE_QOS, ProbeEchoV1};
use peer::{Peer, Phase};
use transport::{IoxFrame, IoxSmall, RoundTrip, Uds, WaitMode, Wake};

/// A measured round trip slower than this fails the run (the peer is taken for dead).
pub const REPLY_TIMEOUT_NS: u64 = 1_000_000_000;
/// Time to wait for the first answer while the peer connects.
pub const CONNECT_TIMEOUT_NS: u64 = 5_000_000_000;
/// Round trips run and discarded before measuring (page faults, cold caches, connection).
pub const WARM_UP_ROUND_TRIPS: u64 = 200;

/// The services of one phase, below the run's namespace.
#[derive(Debug, Clone)]
pub struct PhaseNames {
    /// Pings (or frames), probe to peer.
    pub ping: ServiceName,
    /// Echoes (or acknowledgements), peer to probe.
    pub echo: ServiceName,
    /// Event after each ping ([`WaitMode::Block`]).
    pub ping_event: ServiceName,
    /// Event after each echo ([`WaitMode::Block`]).
    pub echo_event: ServiceName,
}

impl PhaseNames {
    /// The names of `phase` under `names`.
    pub fn new(names: &ServiceNames, phase: Phase) -> Result<Self, ProbeError> {
        let base = phase.name();
        let resolve = |leaf: &str| names.resolve(&format!("latency_probe/{base}/{leaf}"));
        Ok(Self {
            ping: resolve("ping")?,
            echo: resolve("echo")?,
            ping_event: resolve("ping_event")?,
            echo_event: resolve("echo_event")?,
        })
    }
}

/// The event ports of one side: it notifies on `outgoing` and listens on `incoming`.
pub fn wake(
    node: &Node<ipc::Service>,
    outgoing: &ServiceName,
    incoming: &ServiceName,
) -> Result<Wake, ProbeError> {
    let open = |name: &ServiceName| {
        node.service_builder(name)
            .event()
            .open_or_create()
            .map_err(ProbeError::ipc(format!("opening event {name}")))
    };
    let notifier = open(outgoing)?
        .notifier_builder()
        .create()
        .map_err(ProbeError::ipc("creating a notifier"))?;
    let listener = open(incoming)?
        .listener_builder()
        .create()
        .map_err(ProbeError::ipc("creating a listener"))?;
    Ok(Wake { notifier, listener })
}

/// The run's own namespace below `namespace`: process id and clock make it unique.
pub fn run_names(namespace: &str) -> Result<ServiceNames, ProbeError> {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let prefix = if namespace.is_empty() {
        String::new()
    } else {
        format!("{namespace}/")
    };
    Ok(ServiceNames::new(&format!(
        "{prefix}latency_probe/{}.{t:x}",
        std::process::id()
    ))?)
}

/// A node that leaves SIGINT and SIGTERM to the probe's own handler.
pub fn node() -> Result<Node<ipc::Service>, ProbeError> {
    proc_shell::node_with_signals(SignalHandlingMode::Disabled)
        .map_err(ProbeError::ipc("creating the node"))
}

/// What every phase of a run shares.
#[derive(Debug, Clone)]
pub struct IpcPlan {
    /// The run's own namespace.
    pub names: ServiceNames,
    /// How both sides wait.
    pub wait: WaitMode,
    /// Measuring time per phase, ns.
    pub duration_ns: u64,
    /// The core the peers are pinned to.
    pub peer_core: Option<usize>,
}

/// Runs the round trips of `phase` against a fresh peer; returns the round trips, ns.
pub fn measure_phase(plan: &IpcPlan, phase: Phase) -> Result<Vec<u64>, ProbeError> {
    let PhaseNames {
        ping,
        echo,
        ping_event,
        echo_event,
    } = PhaseNames::new(&plan.names, phase)?;
    let (namespace, wait, duration_ns) = (plan.names.namespace(), plan.wait, plan.duration_ns);
    match phase {
        Phase::Small | Phase::Frame => {
            let node = node()?;
            let make_wake = || match wait {
                WaitMode::Busy => Ok(None),
                WaitMode::Block => wake(&node, &ping_event, &echo_event).map(Some),
            };
            let echo_service = PROBE_QOS
                .apply(
                    node.service_builder(&echo)
                        .publish_subscribe::<ProbeEchoV1>(),
                )
                .create()
                .map_err(ProbeError::ipc(format!("creating {echo}")))?;
            let echoes = PROBE_QOS
                .apply_subscriber(echo_service.subscriber_builder())
                .create()
                .map_err(ProbeError::ipc("subscribing to echoes"))?;
            let mut client: Box<dyn RoundTrip> = if phase == Phase::Small {
                let service = PROBE_QOS
                    .apply(
                        node.service_builder(&ping)
                            .publish_subscribe::<ProbeEchoV1>(),
                    )
                    .create()
                    .map_err(ProbeError::ipc(format!("creating {ping}")))?;
                let publisher = PROBE_QOS
                    .apply_publisher(service.publisher_builder())
                    .create()
                    .map_err(ProbeError::ipc("publishing pings"))?;
                Box::new(IoxSmall {
                    ping: publisher,
                    echo: echoes,
                    wake: make_wake()?,
                })
            } else {
                let service = PROBE_QOS
                    .apply(
                        node.service_builder(&ping)
                            .publish_subscribe::<CameraFrameV1>(),
                    )
                    .create()
                    .map_err(ProbeError::ipc(format!("creating {ping}")))?;
                let publisher = PROBE_QOS
                    .apply_publisher(service.publisher_builder())
                    .create()
                    .map_err(ProbeError::ipc("publishing frames"))?;
                Box::new(IoxFrame {
                    frames: publisher,
                    acks: echoes,
                    wake: make_wake()?,
                })
            };
            let peer = Peer::spawn(phase, namespace, wait, None, plan.peer_core)?;
            let result = drive(phase, client.as_mut(), duration_ns, 50_000_000);
            peer.stop();
            result
        }
        Phase::SmallUds | Phase::FrameUds => {
            let socket = SocketPath::new(phase)?;
            let listener = UnixListener::bind(socket.path()).map_err(ProbeError::io(format!(
                "binding {}",
                socket.path().display()
            )))?;
            let peer = Peer::spawn(phase, namespace, wait, Some(socket.path()), plan.peer_core)?;
            let stream = peer::accept(&listener, phase)?;
            transport::configure_stream(&stream, wait)
                .map_err(ProbeError::io(format!("{}: socket options", phase.name())))?;
            let frame = (phase == Phase::FrameUds)
                .then(|| CameraFrameV1::new_boxed(0, 0, shared_types::FrameSource::VirtualCell));
            let mut client = Uds { stream, frame };
            let result = drive(phase, &mut client, duration_ns, REPLY_TIMEOUT_NS);
            // Closing the stream ends the peer's loop.
            drop(client);
            peer.stop();
            result
        }
    }
}

/// Connects (retrying pings of `connect_try_ns` until one is answered), warms up, then
/// measures for `duration_ns`.
fn drive(
    phase: Phase,
    client: &mut dyn RoundTrip,
    duration_ns: u64,
    connect_try_ns: u64,
) -> Result<Vec<u64>, ProbeError> {
    let mut seq = 0;
    let connect_start = monotonic_ns();
    loop {
        seq += 1;
        if client.round_trip(seq, connect_try_ns)?.is_some() {
            break;
        }
        if signals::stop_requested() {
            return Ok(Vec::new());
        }
        if monotonic_ns().saturating_sub(connect_start) > CONNECT_TIMEOUT_NS {
            return Err(ProbeError::NoReply {
                phase: phase.name(),
                seq,
                waited_ms: CONNECT_TIMEOUT_NS / 1_000_000,
            });
        }
    }
    let no_reply = |seq| ProbeError::NoReply {
        phase: phase.name(),
        seq,
        waited_ms: REPLY_TIMEOUT_NS / 1_000_000,
    };
    for _ in 0..WARM_UP_ROUND_TRIPS {
        seq += 1;
        if client.round_trip(seq, REPLY_TIMEOUT_NS)?.is_none() {
            return stopped_or(no_reply(seq), Vec::new());
        }
    }
    let mut rtts = Vec::with_capacity(1 << 16);
    let end_ns = monotonic_ns().saturating_add(duration_ns);
    while monotonic_ns() < end_ns {
        seq += 1;
        match client.round_trip(seq, REPLY_TIMEOUT_NS)? {
            Some(rtt) => rtts.push(rtt),
            None => return stopped_or(no_reply(seq), rtts),
        }
    }
    Ok(rtts)
}

/// What a timed-out round trip means: the figures so far after a stop request, else `err`.
fn stopped_or(err: ProbeError, so_far: Vec<u64>) -> Result<Vec<u64>, ProbeError> {
    if signals::stop_requested() {
        Ok(so_far)
    } else {
        Err(err)
    }
}

/// A socket path in the temporary directory, removed on drop.
struct SocketPath(PathBuf);

impl SocketPath {
    fn new(phase: Phase) -> Result<Self, ProbeError> {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let path = std::env::temp_dir().join(format!(
            "latency_probe-{}-{}-{t:x}.sock",
            std::process::id(),
            phase.name()
        ));
        // A leftover of a crashed run with the same name cannot exist (pid and clock), but a
        // stale file would make bind fail, so it is cleared.
        let _ = std::fs::remove_file(&path);
        Ok(Self(path))
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for SocketPath {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The four measured quantities of an ipc run, in their JSON keys' order.
#[derive(Debug)]
pub struct IpcRun {
    /// Small sample over iceoryx2.
    pub small: Measured,
    /// Frame over iceoryx2.
    pub frame: Measured,
    /// Frame over the socket.
    pub frame_uds: Measured,
    /// Small sample over the socket.
    pub small_uds: Measured,
    /// All phases, ns.
    pub elapsed_ns: u64,
}

/// Runs every phase of `plan`; a round trip over `period_ns` is an overrun.
pub fn measure(plan: &IpcPlan, period_ns: u64) -> Result<IpcRun, ProbeError> {
    let start = monotonic_ns();
    let run = |phase: Phase| -> Result<Measured, ProbeError> {
        let rtts = measure_phase(plan, phase)?;
        let overruns = rtts.iter().filter(|&&r| r > period_ns).count() as u64;
        Ok(Measured::new(phase.label(), rtts, overruns))
    };
    let small = run(Phase::Small)?;
    let frame = run(Phase::Frame)?;
    let frame_uds = run(Phase::FrameUds)?;
    let small_uds = run(Phase::SmallUds)?;
    Ok(IpcRun {
        small,
        frame,
        frame_uds,
        small_uds,
        elapsed_ns: monotonic_ns().saturating_sub(start),
    })
}
