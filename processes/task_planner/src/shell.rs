//! The process shell: iceoryx2 ports around the pure [`Planner`], on the monotonic clock.

use core::fmt::Debug;
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rt_config::CellConfig;
use rt_config::timer::monotonic_ns;
use shared_types::services::{self, Qos, ServiceNames};
use shared_types::{
    ArmCommandKind, ArmCommandV2, ArmStateV1, ArmStatusV2, BlockDetectionsV1, Commander,
    ProcessKind, TaskCommandV1, TaskStatusV2, TaskStep, TrajectoryV2,
};

use crate::calibrate::{ArmCalibrationFile, ArmCalibrator};
use crate::cli::Args;
use crate::config::PlannerConfig;
use crate::core::Planner;
use crate::error::SetupError;
use crate::job::Job;
use crate::operator::{Action, Operator};
use crate::worker::{StepInputs, Worker};

/// How often the shell steps the planner.
const CYCLE: Duration = Duration::from_millis(5);
/// The status is republished at least this often, ns.
const STATUS_PERIOD_NS: u64 = 500_000_000;
/// A step of the planner running longer than this is hung: the loop stops beating, and the
/// supervisor kills and restarts the planner, ns.
const STEP_HANG_NS: u64 = 20_000_000_000;

/// Why the process ends with a non-zero status.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad config, flags or namespace: exit status 1.
    #[error("{0}")]
    Setup(#[from] SetupError),
    /// iceoryx2 failed: exit status 2.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// The task failed (the reason was logged and published): exit status 3.
    #[error("task failed: {0}")]
    TaskFailed(String),
    /// The planner's thread could not start: exit status 2.
    #[error("the planner's thread: {0}")]
    Thread(String),
}

impl RunError {
    /// The process exit status for this error.
    pub const fn exit_code(&self) -> u8 {
        match self {
            Self::Setup(_) => 1,
            Self::Ipc(_) | Self::Thread(_) => 2,
            Self::TaskFailed(_) => 3,
        }
    }
}

fn ipc(what: &str, name: &ServiceName, e: impl Debug) -> RunError {
    RunError::Ipc(format!("{what} {name}: {e:?}"))
}

fn publisher<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
) -> Result<Publisher<ipc::Service, T, ()>, RunError> {
    let service = qos
        .apply(node.service_builder(name).publish_subscribe::<T>())
        .open_or_create()
        .map_err(|e| ipc("service", name, e))?;
    qos.apply_publisher(service.publisher_builder())
        .create()
        .map_err(|e| ipc("publisher on", name, e))
}

fn subscriber<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
) -> Result<Subscriber<ipc::Service, T, ()>, RunError> {
    let service = qos
        .apply(node.service_builder(name).publish_subscribe::<T>())
        .open_or_create()
        .map_err(|e| ipc("service", name, e))?;
    qos.apply_subscriber(service.subscriber_builder())
        .create()
        .map_err(|e| ipc("subscriber on", name, e))
}

/// Keeps the newest sample of `sub` in `slot`.
fn newest<T: ZeroCopySend + Debug + Copy + 'static>(
    sub: &Subscriber<ipc::Service, T, ()>,
    slot: &mut Option<T>,
) {
    while let Ok(Some(sample)) = sub.receive() {
        *slot = Some(*sample.payload());
    }
}

/// Runs the task: loads the cell, opens the ports, steps the planner every 5 ms until the task
/// ends (or SIGINT/SIGTERM: a clean stop).
///
/// # Errors
///
/// [`RunError`]: bad input (1), iceoryx2 (2), the task failed (3).
pub fn run(args: &Args) -> Result<(), RunError> {
    let cell = CellConfig::load(&args.config).map_err(SetupError::from)?;
    let cfg = PlannerConfig::from_cell(&cell, args.tuning())?;
    let names =
        ServiceNames::new(&args.namespace).map_err(|e| SetupError::Namespace(e.to_string()))?;
    // Plan ids unique across restarts: the start time, in ms, as the first id.
    let planner = args.job(cfg, monotonic_ns() / 1_000_000)?;

    let node = proc_shell::node().map_err(|e| RunError::Ipc(e.to_string()))?;
    // iceoryx2 installs its SIGINT/SIGTERM handler at the first wait.
    if node.wait(Duration::ZERO).is_err() {
        return Ok(());
    }
    let state_sub = subscriber::<ArmStateV1>(&node, names.arm_state(), services::ARM_STATE_QOS)?;
    let status_sub =
        subscriber::<ArmStatusV2>(&node, names.arm_status(), services::ARM_STATUS_QOS)?;
    let blocks_sub =
        subscriber::<BlockDetectionsV1>(&node, names.vision_blocks(), services::VISION_BLOCKS_QOS)?;
    let trajectory_pub =
        publisher::<TrajectoryV2>(&node, names.arm_trajectory(), services::ARM_TRAJECTORY_QOS)?;
    let command_pub =
        publisher::<ArmCommandV2>(&node, names.arm_command(), services::ARM_COMMAND_QOS)?;
    // The planner moves the arm only while it holds the lease; it claims it at once and every
    // quarter lease after (taken as soon as a dead planner's lease lapses).
    let mut commander = Commander::for_this_process("task_planner", 1);
    let status_pub =
        publisher::<TaskStatusV2>(&node, names.task_status(), services::TASK_STATUS_QOS)?;
    let task_command_sub =
        subscriber::<TaskCommandV1>(&node, names.task_command(), services::TASK_COMMAND_QOS)?;
    let blocks = match &planner {
        Job::Task(p) => p.slots().len(),
        Job::CalibrateArm(_) => crate::calibrate::TOWER,
    };
    tracing::info!(
        task = %planner.kind(),
        namespace = names.namespace(),
        arm = args.arm_calib.as_ref().map_or("nominal".to_owned(), |p| p.display().to_string()),
        "ready: planning {}, {blocks} blocks",
        planner.kind(),
    );
    let mut worker = Worker::spawn(planner).map_err(|e| RunError::Thread(e.to_string()))?;

    let mut state = None;
    let mut status = None;
    let mut blocks = None;
    let mut plan_seq = 0u64;
    let mut lease_wait_logged = false;
    let mut last_status_ns = 0u64;
    let mut last_status = TaskStatusV2::default();
    let mut operator = Operator::default();
    let heartbeat = proc_shell::Heartbeat::open(&node, &names, ProcessKind::TaskPlanner)
        .map_err(|e| RunError::Ipc(e.to_string()))?;
    let mut loops = 0u64;
    while node.wait(CYCLE).is_ok() {
        loops += 1;
        // The loop beats while the planner's step is not hung (a long plan is not a hang).
        if worker.busy_ns(monotonic_ns()) < STEP_HANG_NS {
            heartbeat.tick(loops);
        }
        newest(&state_sub, &mut state);
        newest(&status_sub, &mut status);
        newest(&blocks_sub, &mut blocks);
        let now_ns = monotonic_ns();
        if let Some(claim) = commander.claim_due(now_ns) {
            send(&command_pub, claim, names.arm_command())?;
        }
        // A hold after a silent gripper whose board answers again: resume, and the planner
        // finds what the cup held with the camera (the arm stopped mid-motion; it verifies).
        if let Some(resume) = status
            .as_ref()
            .and_then(|s| commander.resume_due(now_ns, s))
        {
            tracing::warn!("the gripper answers again: resuming the arm");
            send(&command_pub, resume, names.arm_command())?;
        }
        // The operator's pause, resume and cancel (task/command), before the planner's step.
        let mut operator_changed = false;
        while let Ok(Some(sample)) = task_command_sub.receive() {
            let command = *sample.payload();
            let by = command.commander_name().unwrap_or("?").to_owned();
            match operator.take(now_ns, &command) {
                Ok(Action::StopArm) => {
                    tracing::warn!("paused by {by}: the arm stops and holds");
                    let stop = commander.command(now_ns, ArmCommandKind::Stop);
                    send(&command_pub, stop, names.arm_command())?;
                }
                Ok(Action::Resume) => {
                    tracing::info!("resumed by {by}: looking again before moving");
                }
                Ok(Action::Cancel) => {
                    tracing::warn!("cancelled by {by}: the arm stops, the lease is given back");
                    for kind in [ArmCommandKind::Stop, ArmCommandKind::ReleaseLease] {
                        send(
                            &command_pub,
                            commander.command(now_ns, kind),
                            names.arm_command(),
                        )?;
                    }
                    if let Some(status) = operator.status(now_ns, &last_status) {
                        publish_status(&status_pub, status, names.task_status());
                    }
                    // The step in flight, if any, ends first (its plan is not sent).
                    if let Some(Job::Task(p)) = worker.join() {
                        write_summary(args, &p, now_ns);
                    }
                    return Err(RunError::TaskFailed(format!("cancelled by {by}")));
                }
                Ok(Action::None) => {}
                Err(why) => tracing::warn!("{why}"),
            }
            operator_changed = true;
        }
        let mut publish_now =
            operator_changed || now_ns.saturating_sub(last_status_ns) >= STATUS_PERIOD_NS;
        if let Some(done) = worker
            .take()
            .map_err(|e| RunError::TaskFailed(e.to_string()))?
        {
            let out = done.out;
            last_status = out.status;
            publish_now |= out.status_changed;
            let elapsed_s = out.status.elapsed_ns as f64 / 1e9;
            for event in &out.events {
                if event.is_warning() {
                    tracing::warn!(elapsed_s, "{event}");
                } else {
                    tracing::info!(elapsed_s, "{event}");
                }
            }
            if let Some(plan) = &out.plan {
                if operator.paused() {
                    // Planned as the pause came: the arm stopped elsewhere; the planner looks
                    // again after the resume (the plan counts as not taken).
                    tracing::warn!("plan {} not sent: the task is paused", plan.plan_id);
                } else {
                    plan_seq += 1;
                    send_plan(&trajectory_pub, plan_seq, commander.id(), plan, &names)?;
                }
            }
            if done.finished {
                publish_status(&status_pub, out.status, names.task_status());
                let release = commander.command(now_ns, ArmCommandKind::ReleaseLease);
                send(&command_pub, release, names.arm_command())?;
                let message = out.status.message().unwrap_or("").to_owned();
                let job = worker.join().ok_or_else(|| {
                    RunError::TaskFailed("the planner's thread panicked at the end".to_owned())
                })?;
                match &job {
                    Job::Task(p) => write_summary(args, p, done.now_ns),
                    Job::CalibrateArm(c) => return write_arm_calibration(args, c),
                }
                return match job.task_step() {
                    TaskStep::Done => Ok(()),
                    _ => Err(RunError::TaskFailed(message)),
                };
            }
        }
        if operator.paused() {
            let mode = state.as_ref().and_then(|s| s.mode().ok());
            if operator.while_paused(now_ns, mode) == Action::StopArm {
                tracing::warn!("a plan runs while paused: stopping it again");
                let stop = commander.command(now_ns, ArmCommandKind::Stop);
                send(&command_pub, stop, names.arm_command())?;
            }
            if publish_now {
                last_status_ns = now_ns;
                if let Some(status) = operator.status(now_ns, &last_status) {
                    publish_status(&status_pub, status, names.task_status());
                }
            }
            continue;
        }
        if publish_now {
            last_status_ns = now_ns;
            // Restamped: a planner deep in a long step is still there.
            let mut fresh = last_status;
            fresh.stamp_ns = now_ns;
            publish_status(&status_pub, fresh, names.task_status());
        }
        // Without the lease the arm is not ours: the planner waits as for an absent arm.
        let holds = status.as_ref().is_some_and(|s| commander.holds(s));
        if !holds && status.is_some() && !lease_wait_logged {
            lease_wait_logged = true;
            let holder = status
                .as_ref()
                .map_or("", |s| s.lease_holder_name().unwrap_or("?"));
            tracing::info!("waiting for the lease on the arm (held by {holder:?})");
        }
        worker.offer(StepInputs {
            now_ns,
            arm_state: state.filter(|_| holds),
            arm_status: status.filter(|_| holds),
            detections: blocks,
        });
    }
    tracing::info!("stopped by signal");
    if let Some(Job::Task(p)) = worker.join() {
        write_summary(args, &p, monotonic_ns());
    }
    Ok(())
}

/// Sends `plan` on `arm/trajectory`, stamped as it goes out (planning a hard move takes a while,
/// and the servo loop's age check is about the wire).
fn send_plan(
    port: &Publisher<ipc::Service, TrajectoryV2, ()>,
    seq: u64,
    commander_id: u64,
    plan: &crate::core::PlanOut,
    names: &ServiceNames,
) -> Result<(), RunError> {
    let mut sample = port
        .loan_uninit()
        .map_err(|e| ipc("loan on", names.arm_trajectory(), e))?
        .write_payload(TrajectoryV2::default());
    sample
        .payload_mut()
        .write_plan(
            seq,
            monotonic_ns(),
            (commander_id, plan.plan_id),
            &plan.plan,
        )
        .map_err(|e| RunError::Ipc(format!("plan {}: {e}", plan.plan_id)))?;
    sample
        .send()
        .map(drop)
        .map_err(|e| ipc("send on", names.arm_trajectory(), e))
}

/// Writes the arm calibration found to `--write-arm-calib` (through a temporary file).
fn write_arm_calibration(args: &Args, c: &ArmCalibrator) -> Result<(), RunError> {
    let fit = match c.result() {
        Some(Ok(fit)) => fit,
        Some(Err(why)) => return Err(RunError::TaskFailed(format!("arm calibration: {why}"))),
        None => {
            return Err(RunError::TaskFailed(
                "arm calibration not finished".to_owned(),
            ));
        }
    };
    let Some(path) = &args.write_arm_calib else {
        return Err(RunError::TaskFailed("no --write-arm-calib".to_owned()));
    };
    let file = ArmCalibrationFile::from_fit(fit, c.transfers().len());
    file.store(path).map_err(RunError::TaskFailed)?;
    tracing::info!(
        "arm calibration written to {}: zero offsets {:?} deg, links {:?} mm",
        path.display(),
        file.zero_offset_deg.map(|v| (v * 100.0).round() / 100.0),
        file.link_error_mm.map(|v| (v * 100.0).round() / 100.0),
    );
    Ok(())
}

/// Publishes a status; a failure is logged (the task goes on).
fn publish_status(
    port: &Publisher<ipc::Service, TaskStatusV2, ()>,
    status: TaskStatusV2,
    name: &ServiceName,
) {
    if let Err(e) = send(port, status, name) {
        tracing::warn!("task/status not sent: {e}");
    }
}

/// Sends one small sample on `port`.
fn send<T: ZeroCopySend + Debug + 'static>(
    port: &Publisher<ipc::Service, T, ()>,
    value: T,
    name: &ServiceName,
) -> Result<(), RunError> {
    port.loan_uninit()
        .map_err(|e| ipc("loan on", name, e))?
        .write_payload(value)
        .send()
        .map(drop)
        .map_err(|e| ipc("send on", name, e))
}

/// Writes the planner's account to `--summary` (through a temporary file, so a reader never sees
/// half of it); a failure to write is logged, the task's result stands.
fn write_summary(args: &Args, planner: &Planner, now_ns: u64) {
    let Some(path) = &args.summary else {
        return;
    };
    let summary = planner.summary(now_ns);
    let tmp = path.with_extension("json.tmp");
    let written =
        std::fs::write(&tmp, summary.to_json()).and_then(|()| std::fs::rename(&tmp, path));
    match written {
        Ok(()) => tracing::info!(
            "summary: {} {}, {} placed, {:.1} s, written to {}",
            summary.task,
            if summary.success { "done" } else { "not done" },
            summary.blocks_placed,
            summary.duration_s,
            path.display()
        ),
        Err(e) => tracing::error!("summary not written to {}: {e}", path.display()),
    }
}
