//! The bridge thread: the one thread that owns the iceoryx2 node and every port. It keeps the
//! newest sample of each stream, shapes the telemetry at `[panel] telemetry_hz` into a tokio
//! `watch` (a slow browser skips to the newest, the cell never waits), hands camera frames to the
//! encoder only while someone watches, and carries out the operator's commands, which reach it
//! over an mpsc channel, each with a oneshot for its answer.
//!
//! It polls every millisecond, so a stop is on `arm/command` within about 1 ms of the request
//! reaching the channel; nothing slow (JPEG encoding, serialising for each browser) runs here.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::time::Duration;

use iceoryx2::prelude::*;
use rt_config::timer::monotonic_ns;
use shared_types::services::ServiceNames;
use shared_types::{
    ArmCommandKind, ArmMode, ArmStateV1, ArmStatusV2, BlockDetectionsV1, Commander,
    TaskCommandKind, TaskCommandV1, TaskStatusV2, TrajectoryV2,
};
use tokio::sync::{mpsc, oneshot, watch};
use vision::Calibration;

use crate::core::command::{Command, RequestError};
use crate::core::motion::MotionModel;
use crate::core::ops::{Awaiting, Gate, Pending, Verdict, judge};
use crate::core::task::{self as task_core, TaskVerdict};
use crate::core::teach::Taught;
use crate::core::telemetry::{
    LatenessWindow, PanelView, Telemetry, Throttle, arm_view, block_views, status_view, task_view,
};
use crate::encoder::RawFrame;
use proc_shell::publish;

use crate::ports::{MotionPorts, Ports};
use crate::tasks::{Runner, RunnerConfig};

/// How long the bridge sleeps between polls.
pub const POLL: Duration = Duration::from_millis(1);
/// Motion enabled but unused this long gives the lease back, ns.
pub const MOTION_IDLE_NS: u64 = 120_000_000_000;

/// A command refused, or failed, with the HTTP status it answers with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    /// Bad input: nothing was sent.
    #[error(transparent)]
    Request(#[from] RequestError),
    /// Not now: motion off, the arm held by another, a move still running, a refusal of the
    /// servo loop.
    #[error("{0}")]
    Conflict(String),
    /// The servo loop is not there (no arm state), or the panel is stopping.
    #[error("{0}")]
    Unavailable(String),
}

/// What a command did.
pub type Answer = Result<String, CommandError>;

/// A command and where its answer goes.
#[derive(Debug)]
pub struct Request {
    /// The command.
    pub command: Command,
    /// The answer.
    pub reply: oneshot::Sender<Answer>,
}

/// What the bridge shares with the web server.
#[derive(Debug, Clone)]
pub struct Links {
    /// The newest telemetry event as JSON.
    pub telemetry: watch::Receiver<Arc<str>>,
    /// Commands.
    pub commands: mpsc::Sender<Request>,
    /// Open video streams: frames are encoded while this is above 0 ...
    pub viewers: Arc<AtomicUsize>,
    /// ... or until this CLOCK_MONOTONIC time, ns (a snapshot asked for).
    pub demand_until_ns: Arc<AtomicU64>,
}

/// The bridge's configuration.
#[derive(Debug)]
pub struct BridgeConfig {
    /// Service names.
    pub names: ServiceNames,
    /// The arm and the cell's limits.
    pub model: MotionModel,
    /// The camera calibration, for the blocks' boxes.
    pub calibration: Option<Arc<Calibration>>,
    /// Block side, mm.
    pub block_mm: f64,
    /// Telemetry events a second.
    pub telemetry_hz: u32,
    /// Frames a second handed to the encoder.
    pub video_fps: u32,
    /// The speed scale the panel starts with.
    pub speed_scale: f64,
    /// The task planners started from the page.
    pub runner: RunnerConfig,
}

/// The bridge's end of the links.
#[derive(Debug)]
pub struct BridgeEnds {
    telemetry: watch::Sender<Arc<str>>,
    commands: mpsc::Receiver<Request>,
    viewers: Arc<AtomicUsize>,
    demand_until_ns: Arc<AtomicU64>,
}

/// The links between the bridge and the server.
pub fn links() -> (Links, BridgeEnds) {
    let (telemetry_tx, telemetry_rx) = watch::channel::<Arc<str>>(Arc::from("{}"));
    let (command_tx, command_rx) = mpsc::channel(64);
    let viewers = Arc::new(AtomicUsize::new(0));
    let demand = Arc::new(AtomicU64::new(0));
    (
        Links {
            telemetry: telemetry_rx,
            commands: command_tx,
            viewers: viewers.clone(),
            demand_until_ns: demand.clone(),
        },
        BridgeEnds {
            telemetry: telemetry_tx,
            commands: command_rx,
            viewers,
            demand_until_ns: demand,
        },
    )
}

/// The bridge could not start: its node or a port (the shell's error names which).
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The node or a port.
    #[error("iceoryx2: {0}")]
    Shell(#[from] proc_shell::ShellError),
}

/// A command in flight: what it waits for and who hears the answer.
struct InFlight {
    pending: Pending,
    reply: Option<oneshot::Sender<Answer>>,
    /// After the lease is granted: the command to carry on with.
    then: Option<Command>,
    /// Give the lease back when done (a torque-on with motion off).
    release_after: bool,
}

struct Bridge {
    cfg: BridgeConfig,
    node: Node<ipc::Service>,
    ports: Ports,
    motion: Option<MotionPorts>,
    ends: BridgeEnds,
    commander: Commander,
    gate: Gate,
    plan_id: u64,
    state: Option<ArmStateV1>,
    status: Option<ArmStatusV2>,
    task: Option<TaskStatusV2>,
    blocks: Option<BlockDetectionsV1>,
    lateness: LatenessWindow,
    telemetry_seq: u64,
    in_flight: Vec<InFlight>,
    frames_out: SyncSender<RawFrame>,
    taught: Taught,
    runner: Runner,
    /// Pause, resume and cancel sent, waiting for the planner to show them.
    task_waits: Vec<TaskWait>,
    task_seq: u64,
}

struct TaskWait {
    command: TaskCommandKind,
    sent_ns: u64,
    reply: Option<oneshot::Sender<Answer>>,
}

/// Opens the node and the ports (on the calling thread, which then runs [`run`]).
///
/// # Errors
///
/// [`BridgeError`] naming the node or the port.
pub fn open(cfg: BridgeConfig) -> Result<(Node<ipc::Service>, Ports, BridgeConfig), BridgeError> {
    let node = proc_shell::node()?;
    let ports = Ports::open(&node, &cfg.names)?;
    Ok((node, ports, cfg))
}

/// Runs the bridge until SIGINT or SIGTERM (iceoryx2's node reports them) or until the server
/// is gone; gives a lease it holds back on the way out.
pub fn run(
    (node, ports, cfg): (Node<ipc::Service>, Ports, BridgeConfig),
    ends: BridgeEnds,
    frames_out: SyncSender<RawFrame>,
) {
    let gate = Gate::new(cfg.speed_scale, MOTION_IDLE_NS);
    let runner = Runner::new(cfg.runner.clone());
    let mut b = Bridge {
        cfg,
        node,
        ports,
        motion: None,
        ends,
        commander: Commander::for_this_process("operator_panel", 1),
        gate,
        plan_id: 0,
        state: None,
        status: None,
        task: None,
        blocks: None,
        lateness: LatenessWindow::default(),
        telemetry_seq: 0,
        in_flight: Vec::new(),
        frames_out,
        taught: Taught::default(),
        runner,
        task_waits: Vec::new(),
        task_seq: 0,
    };
    let mut telemetry = Throttle::hz(b.cfg.telemetry_hz);
    let mut video = Throttle::hz(b.cfg.video_fps);
    let mut loops = 0u64;
    while b.node.wait(POLL).is_ok() {
        loops += 1;
        b.ports.heartbeat.tick(loops);
        let now = monotonic_ns();
        b.receive(now, &mut video);
        if !b.take_commands(now) {
            break;
        }
        b.keep_lease(now);
        b.judge_in_flight(now);
        b.judge_task_waits(now);
        if telemetry.due(now) {
            b.publish_telemetry(now);
        }
    }
    if b.holds_lease() {
        b.send_command(ArmCommandKind::ReleaseLease);
    }
    // A task the panel started stops with it (SIGTERM: the planner stops cleanly).
    b.runner.stop();
    tracing::info!("stopped: signal or server gone");
}

impl Bridge {
    fn receive(&mut self, now: u64, video: &mut Throttle) {
        while let Ok(Some(s)) = self.ports.state.receive() {
            let st = *s.payload();
            if st.validate().is_ok() {
                self.lateness.push(st.wake_lateness_ns);
                self.state = Some(st);
            }
        }
        while let Ok(Some(s)) = self.ports.status.receive() {
            if s.payload().validate().is_ok() {
                self.status = Some(*s.payload());
            }
        }
        while let Ok(Some(s)) = self.ports.task.receive() {
            if s.payload().validate().is_ok() {
                self.task = Some(*s.payload());
            }
        }
        while let Ok(Some(s)) = self.ports.blocks.receive() {
            if s.payload().validate().is_ok() {
                self.blocks = Some(*s.payload());
            }
        }
        if let Ok(Some(sample)) = self.ports.frames.receive() {
            let wanted = self.ends.viewers.load(Ordering::Relaxed) > 0
                || now < self.ends.demand_until_ns.load(Ordering::Relaxed);
            let frame: &shared_types::CameraFrameV1 = &sample;
            if wanted && frame.validate().is_ok() && video.due(now) {
                let raw = RawFrame {
                    seq: frame.seq,
                    stamp_ns: frame.stamp_ns,
                    rgb: frame.rgb.to_vec(),
                    depth_raw: frame.depth_raw.to_vec(),
                };
                // The encoder busy with the last one: this one is skipped.
                if let Err(TrySendError::Disconnected(_)) = self.frames_out.try_send(raw) {
                    tracing::warn!("the encoder thread is gone");
                }
            }
        }
    }

    /// Takes the queued commands; false once the server is gone.
    fn take_commands(&mut self, now: u64) -> bool {
        loop {
            match self.ends.commands.try_recv() {
                Ok(req) => self.take(now, req.command, Some(req.reply), false),
                Err(mpsc::error::TryRecvError::Empty) => return true,
                Err(mpsc::error::TryRecvError::Disconnected) => return false,
            }
        }
    }

    fn holds_lease(&self) -> bool {
        self.status
            .as_ref()
            .is_some_and(|s| self.commander.holds(s))
    }

    fn send_command(&mut self, kind: ArmCommandKind) -> bool {
        let c = self.commander.command(monotonic_ns(), kind);
        publish(&self.ports.command, c)
    }

    fn answer(reply: Option<oneshot::Sender<Answer>>, answer: Answer) {
        if let Some(r) = reply {
            // The browser may have gone; nothing to tell then.
            let _ = r.send(answer);
        }
    }

    fn wait_for(
        &mut self,
        now: u64,
        awaiting: Awaiting,
        reply: Option<oneshot::Sender<Answer>>,
        then: Option<Command>,
        release_after: bool,
    ) {
        self.in_flight.push(InFlight {
            pending: Pending::new(awaiting, self.status.as_ref(), now),
            reply,
            then,
            release_after,
        });
    }

    fn take(
        &mut self,
        now: u64,
        command: Command,
        reply: Option<oneshot::Sender<Answer>>,
        leased: bool,
    ) {
        match command {
            Command::Stop => {
                let ok = self.send_command(ArmCommandKind::Stop);
                Self::answer(
                    reply,
                    sent(ok, "stop sent: the arm stops along its path and holds"),
                );
            }
            Command::Estop => {
                let ok = self.send_command(ArmCommandKind::Estop);
                Self::answer(reply, sent(ok, "e-stop sent: torque off, latched"));
            }
            Command::EnableMotion => {
                if self.motion.is_none() {
                    match MotionPorts::open(&self.node, &self.cfg.names) {
                        Ok(p) => self.motion = Some(p),
                        Err(e) => {
                            return Self::answer(
                                reply,
                                Err(CommandError::Conflict(format!("cannot send plans: {e}"))),
                            );
                        }
                    }
                }
                self.gate.enable(now);
                self.claim(now);
                self.wait_for(now, Awaiting::Lease, reply, None, false);
            }
            Command::DisableMotion => {
                self.disable_motion();
                Self::answer(reply, Ok("motion off: the lease is given back".into()));
            }
            Command::TorqueOn | Command::Resume if !leased && !self.holds_lease() => {
                // The lease first; the command once it is granted.
                self.claim(now);
                let release = !self.gate.enabled();
                self.wait_for(now, Awaiting::Lease, reply, Some(command), release);
            }
            Command::TorqueOn => {
                self.send_command(ArmCommandKind::EnableTorque);
                let release = !self.gate.enabled();
                self.wait_for(now, Awaiting::Mode(ArmMode::Holding), reply, None, release);
            }
            Command::Resume => {
                self.send_command(ArmCommandKind::Resume);
                let release = !self.gate.enabled();
                self.wait_for(now, Awaiting::Mode(ArmMode::Holding), reply, None, release);
            }
            Command::Speed(s) => {
                self.gate.set_speed_scale(s.scale);
                Self::answer(reply, Ok(format!("speed scale {:.0} %", s.scale * 100.0)));
            }
            Command::TorqueOff => {
                if !(self.gate.enabled() && self.holds_lease()) {
                    return Self::answer(
                        reply,
                        Err(CommandError::Conflict(
                            "torque off needs motion enabled (the panel holding the arm)".into(),
                        )),
                    );
                }
                self.send_command(ArmCommandKind::DisableTorque);
                self.wait_for(now, Awaiting::Mode(ArmMode::TorqueOff), reply, None, false);
            }
            Command::TeachRecord => {
                let answer = match self.state {
                    Some(st) => self
                        .taught
                        .record(st.position_rad, st.pump_on == 1)
                        .map(|n| format!("waypoint {} recorded", n - 1))
                        .map_err(CommandError::from),
                    None => Err(CommandError::Unavailable(
                        "no arm/state from the servo loop: is it running?".into(),
                    )),
                };
                Self::answer(reply, answer);
            }
            Command::TeachDelete(d) => {
                let answer = self
                    .taught
                    .delete(d.index)
                    .map(|()| format!("waypoint {} deleted", d.index))
                    .map_err(CommandError::from);
                Self::answer(reply, answer);
            }
            Command::TeachClear => {
                self.taught.clear();
                Self::answer(reply, Ok("the table is empty".into()));
            }
            Command::TaskStart(launch) => {
                let answer = self.start_task(now, &launch);
                Self::answer(reply, answer);
            }
            Command::Task(kind) => self.command_task(now, kind, reply),
            Command::Jog(_) | Command::Nudge(_) | Command::Pump(_) | Command::Repeat => {
                let result = self.move_arm(now, &command);
                match result {
                    Ok(Some(awaiting)) => self.wait_for(now, awaiting, reply, None, false),
                    Ok(None) => Self::answer(reply, Ok("pump command sent".into())),
                    Err(e) => Self::answer(reply, Err(e)),
                }
            }
        }
    }

    /// A jog, nudge or pump action: checked, planned and sent; what to wait for.
    fn move_arm(&mut self, now: u64, command: &Command) -> Result<Option<Awaiting>, CommandError> {
        if !self.gate.enabled() || self.motion.is_none() {
            return Err(CommandError::Conflict(
                "motion is not enabled: enable it first (POST /api/enable-motion)".into(),
            ));
        }
        let Some(state) = self.state else {
            return Err(CommandError::Unavailable(
                "no arm/state from the servo loop: is it running?".into(),
            ));
        };
        if !self.holds_lease() {
            let who = self.status.as_ref().map_or_else(
                || "nobody".to_owned(),
                |s| s.lease_holder_name().unwrap_or("?").to_owned(),
            );
            return Err(CommandError::Conflict(format!(
                "the panel does not hold the arm (held by {who}); enable motion again"
            )));
        }
        self.gate.touch(now);
        let pump_on = state.pump_on == 1;
        if let Command::Pump(p) = command {
            let action = self.commander.gripper_action(now, p.on);
            let ok = self
                .motion
                .as_ref()
                .is_some_and(|m| publish(&m.gripper, action));
            return if ok {
                Ok(None)
            } else {
                Err(CommandError::Unavailable(
                    "gripper/action: could not send".into(),
                ))
            };
        }
        match state.mode() {
            Ok(ArmMode::Holding) => {}
            Ok(ArmMode::Following) => {
                return Err(CommandError::Conflict(format!(
                    "the arm is still following plan {}: wait for it or stop",
                    state.plan_id
                )));
            }
            Ok(mode) => {
                return Err(CommandError::Conflict(format!(
                    "the arm is {mode}: it takes no plans (torque on or resume first)"
                )));
            }
            Err(e) => return Err(CommandError::Unavailable(e.to_string())),
        }
        let present = state.position_rad;
        let scale = self.gate.speed_scale();
        let model = &self.cfg.model;
        let plan = match command {
            Command::Jog(j) => {
                model.plan(&present, &model.jog_target(&present, j)?, pump_on, scale)?
            }
            Command::Nudge(n) => {
                model.plan(&present, &model.nudge_target(&present, n)?, pump_on, scale)?
            }
            Command::Repeat if self.taught.points().is_empty() => {
                return Err(CommandError::Conflict(
                    "the table is empty: record waypoints first".into(),
                ));
            }
            Command::Repeat => {
                let start = trajectory::Waypoint {
                    q_rad: present,
                    pump_on,
                };
                model.plan_through(&start, self.taught.points(), scale)?
            }
            _ => return Ok(None),
        };
        self.plan_id += 1;
        let plan_id = self.plan_id;
        let accepted_before = self.status.as_ref().map_or(0, |s| s.accepted_plans);
        let Some(motion) = self.motion.as_ref() else {
            return Err(CommandError::Unavailable("no plan publisher".into()));
        };
        let mut sample = TrajectoryV2::default();
        sample
            .write_plan(plan_id, now, (self.commander.id(), plan_id), &plan)
            .map_err(|e| RequestError::Plan {
                reason: e.to_string(),
            })?;
        if !publish(&motion.trajectory, sample) {
            return Err(CommandError::Unavailable(
                "arm/trajectory: could not send".into(),
            ));
        }
        Ok(Some(Awaiting::Plan {
            plan_id,
            accepted_before,
        }))
    }

    fn claim(&mut self, now: u64) {
        // A claim now, whatever the quarter-lease clock says: the operator is waiting.
        let c = self
            .commander
            .claim_due(now)
            .unwrap_or_else(|| self.commander.command(now, ArmCommandKind::TakeLease));
        publish(&self.ports.command, c);
    }

    fn disable_motion(&mut self) {
        self.gate.disable();
        self.motion = None;
        if self.holds_lease() {
            self.send_command(ArmCommandKind::ReleaseLease);
        }
    }

    /// While motion is on (or a command waits for the lease), the lease is renewed every
    /// quarter lease; motion unused past the idle timeout is turned off.
    fn keep_lease(&mut self, now: u64) {
        if self.gate.idle(now) {
            tracing::info!(
                "motion unused for {} s: turned off",
                MOTION_IDLE_NS / 1_000_000_000
            );
            self.disable_motion();
        }
        let waiting = self
            .in_flight
            .iter()
            .any(|f| f.then.is_some() || f.release_after);
        if (self.gate.enabled() || waiting)
            && let Some(c) = self.commander.claim_due(now)
        {
            publish(&self.ports.command, c);
        }
    }

    fn judge_in_flight(&mut self, now: u64) {
        let our_id = self.commander.id();
        let mut i = 0;
        while i < self.in_flight.len() {
            let verdict = judge(
                &self.in_flight[i].pending,
                our_id,
                self.status.as_ref(),
                self.state.as_ref(),
                now,
            );
            if verdict == Verdict::Wait {
                i += 1;
                continue;
            }
            let f = self.in_flight.swap_remove(i);
            match (verdict, f.then) {
                (Verdict::Done(_), Some(next)) => {
                    // The lease granted: on with the command.
                    self.take(now, next, f.reply, true);
                }
                (v, _) => {
                    if f.release_after && !self.gate.enabled() {
                        self.send_command(ArmCommandKind::ReleaseLease);
                    }
                    let answer = match v {
                        Verdict::Failed(m) => {
                            if matches!(f.pending.awaiting, Awaiting::Lease) && self.gate.enabled()
                            {
                                self.disable_motion();
                            }
                            Err(CommandError::Conflict(m))
                        }
                        Verdict::Done(m) => Ok(m),
                        Verdict::Wait => Ok(String::new()),
                    };
                    Self::answer(f.reply, answer);
                }
            }
        }
    }

    /// Starts a planner for `launch`, unless a task runs (the panel's or anyone's).
    fn start_task(&mut self, now: u64, launch: &task_core::TaskLaunch) -> Answer {
        if self.runner.busy() {
            return Err(CommandError::Conflict(
                "the panel's task still runs: pause or cancel it first".into(),
            ));
        }
        if let Some(what) = task_core::running(self.task.as_ref(), now) {
            return Err(CommandError::Conflict(format!(
                "a task runs ({what}): pause or cancel it first"
            )));
        }
        let Some(state) = self.state else {
            return Err(CommandError::Unavailable(
                "no arm/state from the servo loop: is it running?".into(),
            ));
        };
        if let Some([x, y]) = launch.to_mm {
            // Refused here, with the IK's reason, before a planner starts.
            self.cfg
                .model
                .reach_board(&state.position_rad, x, y, self.cfg.block_mm)?;
        }
        if self.gate.enabled() {
            // The planner needs the lease: the operator's motion switch gives it up.
            self.disable_motion();
        }
        let pid = self
            .runner
            .start(launch)
            .map_err(CommandError::Unavailable)?;
        Ok(format!("{} started (task_planner pid {pid})", launch.task))
    }

    /// Pause, resume or cancel the running task: sent on `task/command`, answered once the
    /// planner's `task/status` shows it.
    fn command_task(
        &mut self,
        now: u64,
        kind: TaskCommandKind,
        reply: Option<oneshot::Sender<Answer>>,
    ) {
        if task_core::running(self.task.as_ref(), now).is_none() {
            return Self::answer(
                reply,
                Err(CommandError::Conflict(format!(
                    "{kind}: no task is running"
                ))),
            );
        }
        self.task_seq += 1;
        let c = TaskCommandV1::new(
            self.task_seq,
            now,
            (self.commander.id(), "operator_panel"),
            kind,
        );
        if !publish(&self.ports.task_command, c) {
            return Self::answer(
                reply,
                Err(CommandError::Unavailable(
                    "task/command: the sample could not be sent".into(),
                )),
            );
        }
        self.task_waits.push(TaskWait {
            command: kind,
            sent_ns: now,
            reply,
        });
    }

    fn judge_task_waits(&mut self, now: u64) {
        let mut i = 0;
        while i < self.task_waits.len() {
            let w = &self.task_waits[i];
            let answer = match task_core::judge(w.command, w.sent_ns, self.task.as_ref(), now) {
                TaskVerdict::Wait => {
                    i += 1;
                    continue;
                }
                TaskVerdict::Done(m) => Ok(m),
                TaskVerdict::Failed(m) => Err(CommandError::Conflict(m)),
            };
            let w = self.task_waits.swap_remove(i);
            Self::answer(w.reply, answer);
        }
    }

    fn publish_telemetry(&mut self, now: u64) {
        self.telemetry_seq += 1;
        let our_id = self.commander.id();
        let cal = self.cfg.calibration.clone();
        let project =
            move |x: f64, y: f64, z: f64| cal.as_ref().and_then(|c| c.world_to_rgb(x, y, z));
        let t = Telemetry {
            seq: self.telemetry_seq,
            stamp_ns: now,
            arm: self
                .state
                .as_ref()
                .map(|s| arm_view(s, self.cfg.model.arm(), now)),
            status: self.status.as_ref().map(|s| status_view(s, our_id, now)),
            task: self.task.as_ref().map(|t| task_view(t, now)),
            blocks_seq: self.blocks.as_ref().map_or(0, |b| b.seq),
            blocks_age_ms: self
                .blocks
                .as_ref()
                .map(|b| now.saturating_sub(b.stamp_ns) as f64 / 1e6),
            blocks: self
                .blocks
                .as_ref()
                .map(|b| block_views(b, self.cfg.block_mm, &project))
                .unwrap_or_default(),
            lateness: self.lateness.figures(),
            taught: self.taught.view(),
            panel: PanelView {
                motion_enabled: self.gate.enabled(),
                speed_scale: self.gate.speed_scale(),
                commander_id: our_id,
            },
            run: {
                self.runner.poll();
                self.runner.view()
            },
        };
        match serde_json::to_string(&t) {
            Ok(json) => {
                self.ends.telemetry.send_replace(Arc::from(json));
            }
            Err(e) => tracing::warn!("telemetry not serialised: {e}"),
        }
    }
}

fn sent(ok: bool, what: &str) -> Answer {
    if ok {
        Ok(what.to_owned())
    } else {
        Err(CommandError::Unavailable(
            "arm/command: the sample could not be sent".into(),
        ))
    }
}
