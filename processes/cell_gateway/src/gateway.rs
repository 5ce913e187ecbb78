//! The gateway's loop: one thread owns the iceoryx2 node and every port. Every millisecond it
//! takes the commands that came in over zenoh (a stop is on `arm/command` within about 1 ms of
//! its query arriving), keeps the newest sample of each stream, puts those that are due on
//! zenoh, and answers the commands whose effect the cell's status now shows.
//!
//! Nothing here waits on the network: puts drop when the router is slow or gone, and the
//! session is opened on another thread. Until it is open (or while the router is away) the cell
//! runs on untouched and the gateway just keeps reading.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::time::Duration;

use iceoryx2::prelude::*;
use rt_config::timer::monotonic_ns;
use shared_types::services::ServiceNames;
use shared_types::{
    ArmCommandKind, ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, Commander,
    TaskCommandV1, TaskStatusV2,
};
use zenoh::query::Query;
use zenoh::{Session, Wait};

use crate::core::command::{
    self, CommandError, FleetCommand, Reply, Verdict, check_task_running, judge_arm, judge_task,
};
use crate::core::encode;
use crate::core::keys::Keys;
use crate::core::throttle::Throttle;
use crate::jpeg::{Jpeg, RawFrame};
use crate::link::Link;
use crate::ports::Ports;
use proc_shell::publish;

/// How long the loop sleeps between polls.
pub const POLL: Duration = Duration::from_millis(1);
/// How often the router's presence is checked (and its changes logged), ns.
pub const CONNECTED_CHECK_NS: u64 = 1_000_000_000;

/// The rates and the cell.
#[derive(Debug, Clone)]
pub struct GatewayConfig {
    /// The cell's services.
    pub names: ServiceNames,
    /// The cell's keys.
    pub keys: Keys,
    /// `arm/state` on zenoh, Hz.
    pub state_hz: f64,
    /// `arm/status` at most, Hz.
    pub status_hz: f64,
    /// `vision/blocks` at most, Hz.
    pub blocks_hz: f64,
    /// `task/status` at most, Hz.
    pub task_hz: f64,
    /// JPEGs, Hz.
    pub jpeg_hz: f64,
}

/// A command sent, waiting for the cell to show it.
struct Pending {
    query: Query,
    command: FleetCommand,
    sent_ns: u64,
}

/// The newest sample of a stream and whether it has gone out.
struct Newest<T> {
    value: Option<T>,
    fresh: bool,
    throttle: Throttle,
}

impl<T> Newest<T> {
    fn new(hz: f64) -> Self {
        Self {
            value: None,
            fresh: false,
            throttle: Throttle::hz(hz),
        }
    }

    fn set(&mut self, v: T) {
        self.value = Some(v);
        self.fresh = true;
    }

    /// The sample to put now, if one is new and due.
    fn take_due(&mut self, now_ns: u64) -> Option<&T> {
        if self.fresh && self.throttle.due(now_ns) {
            self.fresh = false;
            self.value.as_ref()
        } else {
            None
        }
    }
}

/// The channels to the helper threads.
#[derive(Debug)]
pub struct Threads {
    /// The session once the router has been reached.
    pub session: Receiver<Session>,
    /// Frames to the encoder.
    pub frames: SyncSender<RawFrame>,
    /// JPEGs from the encoder.
    pub jpegs: Receiver<Jpeg>,
}

struct Gateway {
    cfg: GatewayConfig,
    ports: Ports,
    threads: Threads,
    link: Option<Link>,
    connected: bool,
    next_check_ns: u64,
    commander: Commander,
    task_seq: u64,
    pending: Vec<Pending>,
    state: Newest<ArmStateV1>,
    status: Newest<ArmStatusV2>,
    task: Newest<TaskStatusV2>,
    blocks: Newest<BlockDetectionsV1>,
    video: Throttle,
}

/// Runs until SIGINT or SIGTERM (iceoryx2's node reports them); answers the commands still
/// waiting with "stopping" on the way out.
pub fn run(node: &Node<ipc::Service>, ports: Ports, threads: Threads, cfg: GatewayConfig) {
    let mut g = Gateway {
        state: Newest::new(cfg.state_hz),
        status: Newest::new(cfg.status_hz),
        task: Newest::new(cfg.task_hz),
        blocks: Newest::new(cfg.blocks_hz),
        video: Throttle::hz(cfg.jpeg_hz),
        cfg,
        ports,
        threads,
        link: None,
        connected: false,
        next_check_ns: 0,
        commander: Commander::for_this_process("cell_gateway", 1),
        task_seq: 0,
        pending: Vec::new(),
    };
    let mut loops = 0u64;
    while node.wait(POLL).is_ok() {
        loops += 1;
        g.ports.heartbeat.tick(loops);
        let now = monotonic_ns();
        g.take_session(now);
        g.take_commands(now);
        g.receive(now);
        g.put_due(now);
        g.judge_pending(now);
    }
    for p in std::mem::take(&mut g.pending) {
        let cell = g.cfg.keys.cell().as_str();
        let e = CommandError::Stopping {
            command: p.command.name(),
        };
        reply_err(&p.query, cell, p.command.name(), &e.to_string());
    }
    if let Some(link) = g.link.take() {
        let _ = link.session.close().wait();
    }
    tracing::info!("stopped: signal");
}

fn reply_ok(query: &Query, cell: &str, command: &str, message: String) {
    let r = Reply {
        ok: true,
        cell,
        command,
        message,
    };
    // The querier may have gone: nothing to tell then.
    let _ = query
        .reply(query.key_expr().clone(), r.to_json())
        .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
        .wait();
}

fn reply_err(query: &Query, cell: &str, command: &str, message: &str) {
    let r = Reply {
        ok: false,
        cell,
        command,
        message: message.to_owned(),
    };
    let _ = query
        .reply_err(r.to_json())
        .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
        .wait();
}

impl Gateway {
    fn take_session(&mut self, now: u64) {
        if self.link.is_none()
            && let Ok(session) = self.threads.session.try_recv()
        {
            match Link::declare(session, &self.cfg.keys) {
                Ok(link) => {
                    tracing::info!(
                        zid = %link.session.zid(),
                        "zenoh session open: publishing under rexarm/{}/",
                        self.cfg.keys.cell()
                    );
                    self.link = Some(link);
                }
                Err(e) => tracing::error!("zenoh declarations refused: {e}"),
            }
        }
        if let Some(link) = &self.link
            && now >= self.next_check_ns
        {
            self.next_check_ns = now + CONNECTED_CHECK_NS;
            let connected = link.connected();
            if connected != self.connected {
                if connected {
                    tracing::info!("router connected");
                } else {
                    tracing::warn!("router lost: the cell runs on, zenoh retries");
                }
                self.connected = connected;
            }
        }
    }

    fn receive(&mut self, now: u64) {
        while let Ok(Some(s)) = self.ports.state.receive() {
            self.state.set(*s.payload());
        }
        while let Ok(Some(s)) = self.ports.status.receive() {
            self.status.set(*s.payload());
        }
        while let Ok(Some(s)) = self.ports.task.receive() {
            self.task.set(*s.payload());
        }
        while let Ok(Some(s)) = self.ports.blocks.receive() {
            self.blocks.set(*s.payload());
        }
        let Some(frames) = &self.ports.frames else {
            return;
        };
        if let Ok(Some(sample)) = frames.receive() {
            let frame: &CameraFrameV1 = &sample;
            // Frames are copied only for a connected link and when one is due.
            if self.link.is_some() && frame.validate().is_ok() && self.video.due(now) {
                let raw = RawFrame {
                    seq: frame.seq,
                    stamp_ns: frame.stamp_ns,
                    width_px: frame.width,
                    height_px: frame.height,
                    rgb: frame.rgb.to_vec(),
                };
                // The encoder busy with the last one: this one is skipped.
                if let Err(TrySendError::Disconnected(_)) = self.threads.frames.try_send(raw) {
                    tracing::warn!("the JPEG encoder thread is gone");
                }
            }
        }
    }

    fn put_due(&mut self, now: u64) {
        let Some(link) = &self.link else {
            return;
        };
        let cell = self.cfg.keys.cell().as_str();
        // A sample whose codes do not decode is not forwarded (its reader would choke too).
        if let Some(s) = self.state.take_due(now)
            && let Ok(json) = encode::arm_state(cell, s)
        {
            let _ = link.arm_state.put(json).wait();
        }
        if let Some(s) = self.status.take_due(now)
            && let Ok(json) = encode::arm_status(cell, s)
        {
            let _ = link.arm_status.put(json).wait();
        }
        if let Some(s) = self.task.take_due(now)
            && let Ok(json) = encode::task_status(cell, s)
        {
            let _ = link.task_status.put(json).wait();
        }
        if let Some(s) = self.blocks.take_due(now)
            && let Ok(json) = encode::blocks(cell, s)
        {
            let _ = link.blocks.put(json).wait();
        }
        while let Ok(j) = self.threads.jpegs.try_recv() {
            let meta = encode::jpeg_meta(cell, j.seq, j.stamp_ns, j.width_px, j.height_px);
            let _ = link.jpeg.put(j.bytes).attachment(meta).wait();
        }
    }

    fn take_commands(&mut self, now: u64) {
        let mut queries = Vec::new();
        if let Some(link) = &self.link {
            while let Ok(Some(q)) = link.commands.try_recv() {
                queries.push(q);
            }
        }
        for q in queries {
            self.take(now, q);
        }
    }

    fn take(&mut self, now: u64, query: Query) {
        let cell = self.cfg.keys.cell().as_str().to_owned();
        let key = query.key_expr().as_str().to_owned();
        // The queryable is declared on this cell's keys only; a wildcard query (`rexarm/*/cmd/
        // stop`) still reaches it, and is refused: a command names its cell.
        let Some(name) = self.cfg.keys.command_of(&key) else {
            let why = format!(
                "`{key}` is not a command key of cell {cell}: name the cell, \
                 {}",
                self.cfg.keys.command_key("<command>")
            );
            tracing::warn!("refused: {why}");
            return reply_err(&query, &cell, &key, &why);
        };
        let command = match FleetCommand::parse(name) {
            Ok(c) => c,
            Err(e) => return reply_err(&query, &cell, name, &e.to_string()),
        };
        let sent = match command {
            FleetCommand::Stop | FleetCommand::Estop => self.send_arm(now, command),
            FleetCommand::Task(kind) => self.send_task(now, command, kind),
        };
        match sent {
            Ok(()) => {
                tracing::info!(command = command.name(), "command from the fleet sent");
                self.pending.push(Pending {
                    query,
                    command,
                    sent_ns: now,
                });
            }
            Err(e) => {
                tracing::warn!(command = command.name(), "command refused: {e}");
                reply_err(&query, &cell, command.name(), &e.to_string());
            }
        }
    }

    fn send_arm(&mut self, now: u64, command: FleetCommand) -> Result<(), CommandError> {
        let kind = if command == FleetCommand::Estop {
            ArmCommandKind::Estop
        } else {
            ArmCommandKind::Stop
        };
        // Exactly what the operator panel sends: a stop or e-stop of this process's commander,
        // taken from anyone without the lease.
        let c = self.commander.command(now, kind);
        if publish(&self.ports.command, c) {
            Ok(())
        } else {
            Err(CommandError::NotSent {
                command: command.name(),
                service: self.cfg.names.arm_command().to_string(),
            })
        }
    }

    fn send_task(
        &mut self,
        now: u64,
        command: FleetCommand,
        kind: shared_types::TaskCommandKind,
    ) -> Result<(), CommandError> {
        check_task_running(command, self.task.value.as_ref(), now)?;
        self.task_seq += 1;
        let c = TaskCommandV1::new(
            self.task_seq,
            now,
            (self.commander.id(), "cell_gateway"),
            kind,
        );
        if publish(&self.ports.task_command, c) {
            Ok(())
        } else {
            Err(CommandError::NotSent {
                command: command.name(),
                service: self.cfg.names.task_command().to_string(),
            })
        }
    }

    fn judge_pending(&mut self, now: u64) {
        let mut i = 0;
        while i < self.pending.len() {
            let p = &self.pending[i];
            let (verdict, service, shown, timeout_ns) = match p.command {
                FleetCommand::Task(kind) => (
                    judge_task(kind, p.sent_ns, self.task.value.as_ref(), now),
                    self.cfg.names.task_command(),
                    "task/status",
                    command::TASK_ANSWER_TIMEOUT_NS,
                ),
                c => (
                    judge_arm(c, p.sent_ns, self.status.value.as_ref(), now),
                    self.cfg.names.arm_command(),
                    "arm/status",
                    command::ARM_ANSWER_TIMEOUT_NS,
                ),
            };
            let service = service.to_string();
            let p = match verdict {
                Verdict::Wait => {
                    i += 1;
                    continue;
                }
                _ => self.pending.swap_remove(i),
            };
            let cell = self.cfg.keys.cell().as_str();
            match verdict {
                Verdict::Done(m) => reply_ok(&p.query, cell, p.command.name(), m),
                Verdict::TimedOut(last) => {
                    let e = CommandError::NotShown {
                        command: p.command.name(),
                        service,
                        shown,
                        timeout_ms: timeout_ns / 1_000_000,
                        last,
                    };
                    tracing::warn!("{e}");
                    reply_err(&p.query, cell, p.command.name(), &e.to_string());
                }
                Verdict::Wait => {}
            }
        }
    }
}
