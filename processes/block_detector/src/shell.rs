//! The process shell: `camera/frame` and `arm/state` in, `vision/blocks` out, around the pure
//! [`BlockFinder`](crate::core::BlockFinder).
//!
//! Each frame is borrowed in place from shared memory (1.5 MB, never copied), detected, and
//! released. The subscriber keeps only the newest frame (`CAMERA_FRAME_QOS`, safe overflow), so
//! the camera never waits for us: the frames we were too busy to see are overwritten in the
//! buffer and counted from the gaps in their `seq`.

use std::path::PathBuf;
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use kinematics::Joints;
use rt_config::timer::monotonic_ns;
use shared_types::services::{self, ServiceNames};
use shared_types::{ArmStateV1, BlockDetectionsV1, CameraFrameV1, ProcessKind};
use vision::Calibration;
use vision::auto::AutoInputs;

use crate::core::{BlockFinder, Counters, Stats, frame_view, joints_of};

/// How often the shell logs a summary, ns.
pub const SUMMARY_EVERY_NS: u64 = 5_000_000_000;
/// How long the shell sleeps when no frame is waiting (iceoryx2 rounds to ms).
pub const POLL: Duration = Duration::from_millis(1);

/// The ports of the process.
#[derive(Debug)]
pub struct Ports {
    frames: Subscriber<ipc::Service, CameraFrameV1, ()>,
    arm_state: Subscriber<ipc::Service, ArmStateV1, ()>,
    blocks: Publisher<ipc::Service, BlockDetectionsV1, ()>,
    heartbeat: proc_shell::Heartbeat,
    /// Full name of the frame service.
    pub frame_service: String,
    /// Full name of the arm state service.
    pub arm_service: String,
    /// Full name of the detections service.
    pub blocks_service: String,
}

/// Where the calibration comes from.
#[derive(Debug)]
pub enum CalibrationPlan {
    /// Loaded from a file before the loop.
    Loaded(Box<Calibration>),
    /// Found by vision's automatic calibration on the first frame that shows the board, then
    /// optionally written to a file.
    Auto {
        /// The cell's inputs (intrinsics, depth formula, board size, discs).
        inputs: Box<AutoInputs>,
        /// Where to write the calibration found.
        write: Option<PathBuf>,
    },
}

/// Why the shell stopped (cleanly).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stopped {
    /// SIGINT or SIGTERM.
    Signal,
}

/// The outcome of a clean run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunReport {
    /// Why it stopped.
    pub stopped: Stopped,
    /// Totals.
    pub counters: Counters,
}

/// The shell failed.
#[derive(Debug, thiserror::Error)]
pub enum ShellError {
    /// iceoryx2 refused an operation.
    #[error("`{service}`: {what}: {reason}")]
    Ipc {
        /// What was attempted.
        what: &'static str,
        /// The service name.
        service: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// The heartbeat's service or publisher could not be opened.
    #[error("heartbeat: {0}")]
    Heartbeat(proc_shell::ShellError),
    /// The automatic calibration could not be written to `--write-calib`.
    #[error("--write-calib: {0}")]
    WriteCalibration(vision::VisionError),
}

impl ShellError {
    /// Whether this is bad input (exit status 1) rather than a runtime failure.
    pub fn is_input_error(&self) -> bool {
        matches!(self, Self::WriteCalibration(_))
    }
}

fn ipc(what: &'static str, service: &str, reason: impl core::fmt::Debug) -> ShellError {
    ShellError::Ipc {
        what,
        service: service.to_owned(),
        reason: format!("{reason:?}"),
    }
}

/// Opens (or creates) the three services under `names` with their QoS, and the ports.
pub fn open_ports(node: &Node<ipc::Service>, names: &ServiceNames) -> Result<Ports, ShellError> {
    let frame_service = names.camera_frame().as_str().to_owned();
    let qos = services::CAMERA_FRAME_QOS;
    let service = qos
        .apply(
            node.service_builder(names.camera_frame())
                .publish_subscribe::<CameraFrameV1>(),
        )
        .open_or_create()
        .map_err(|e| ipc("open service", &frame_service, e))?;
    let frames = qos
        .apply_subscriber(service.subscriber_builder())
        .create()
        .map_err(|e| ipc("create subscriber", &frame_service, e))?;

    let arm_service = names.arm_state().as_str().to_owned();
    let qos = services::ARM_STATE_QOS;
    let service = qos
        .apply(
            node.service_builder(names.arm_state())
                .publish_subscribe::<ArmStateV1>(),
        )
        .open_or_create()
        .map_err(|e| ipc("open service", &arm_service, e))?;
    let arm_state = qos
        .apply_subscriber(service.subscriber_builder())
        .create()
        .map_err(|e| ipc("create subscriber", &arm_service, e))?;

    let blocks_service = names.vision_blocks().as_str().to_owned();
    let qos = services::VISION_BLOCKS_QOS;
    let service = qos
        .apply(
            node.service_builder(names.vision_blocks())
                .publish_subscribe::<BlockDetectionsV1>(),
        )
        .open_or_create()
        .map_err(|e| ipc("open service", &blocks_service, e))?;
    let blocks = qos
        .apply_publisher(service.publisher_builder())
        .create()
        .map_err(|e| ipc("create publisher", &blocks_service, e))?;
    let heartbeat = proc_shell::Heartbeat::open(node, names, ProcessKind::BlockDetector)
        .map_err(ShellError::Heartbeat)?;
    Ok(Ports {
        heartbeat,
        frames,
        arm_state,
        blocks,
        frame_service,
        arm_service,
        blocks_service,
    })
}

/// Whether SIGINT or SIGTERM arrived (iceoryx2's node handles both; its handler is installed
/// by the first call, so call this once right after creating the node).
pub fn termination_requested(node: &Node<ipc::Service>) -> bool {
    node.wait(Duration::ZERO).is_err()
}

/// Whether the `n`-th of a repeated warning is logged (the first five, then every 100th).
fn worth_logging(n: u64) -> bool {
    n <= 5 || n.is_multiple_of(100)
}

/// Logs the calibration line every consumer logs.
pub fn log_calibration(cal: &Calibration, from: &str) {
    tracing::info!("calibration: {} ({from})", cal.describe());
}

/// Runs until SIGINT or SIGTERM.
pub fn run(
    node: &Node<ipc::Service>,
    ports: &Ports,
    finder: &mut BlockFinder,
    plan: CalibrationPlan,
) -> Result<RunReport, ShellError> {
    let mut stats = Stats::new(monotonic_ns(), SUMMARY_EVERY_NS);
    let (mut calibration, auto) = match plan {
        CalibrationPlan::Loaded(cal) => {
            log_ready(ports, "calibration loaded");
            (Some(*cal), None)
        }
        CalibrationPlan::Auto { inputs, write } => {
            tracing::info!(
                "waiting for a frame of the board on `{}` to calibrate from",
                ports.frame_service
            );
            (None, Some((inputs, write)))
        }
    };
    let mut joints: Option<Joints> = None;
    let mut seq = 0u64;
    let mut busy = false;
    let mut loops = 0u64;
    let stopped = loop {
        let pause = if busy { Duration::ZERO } else { POLL };
        if node.wait(pause).is_err() {
            break Stopped::Signal;
        }
        loops += 1;
        ports.heartbeat.tick(loops);
        busy = false;
        while let Some(state) = ports
            .arm_state
            .receive()
            .map_err(|e| ipc("receive", &ports.arm_service, e))?
        {
            match joints_of(&state) {
                Some(q) => joints = Some(q),
                None => {
                    stats.on_arm_rejected();
                    let n = stats.counters().arm_rejected;
                    if worth_logging(n) {
                        tracing::warn!(arm_rejected = n, seq = state.seq, "arm state refused");
                    }
                }
            }
        }
        let received = ports
            .frames
            .receive()
            .map_err(|e| ipc("receive", &ports.frame_service, e))?;
        if let Some(sample) = received {
            busy = true;
            // Borrowed in place from shared memory.
            let frame: &CameraFrameV1 = &sample;
            stats.on_frame(frame.seq);
            if calibration.is_none()
                && let Some((inputs, write)) = &auto
            {
                calibration = calibrate(frame, inputs, write.as_ref(), ports, &mut stats)?;
            }
            if let Some(cal) = &calibration {
                detect_one(
                    frame,
                    cal,
                    joints.as_ref(),
                    ports,
                    finder,
                    &mut stats,
                    &mut seq,
                )?;
            }
        }
        if let Some(s) = stats.summary(monotonic_ns()) {
            tracing::info!(
                frames_seen = s.window_seen,
                detected = s.window_detected,
                dropped = s.window_dropped,
                rejected = s.totals.rejected,
                detect_mean_ms = format_args!("{:.2}", s.mean_detect_ms),
                detect_max_ms = format_args!("{:.2}", s.max_detect_ms),
                blocks = s.last_blocks,
                mean_blocks = format_args!("{:.1}", s.mean_blocks),
                truncated = s.totals.truncated,
                arm_joints = joints.is_some(),
                "summary (5 s)"
            );
        }
    };
    Ok(RunReport {
        stopped,
        counters: stats.counters(),
    })
}

fn log_ready(ports: &Ports, how: &str) {
    tracing::info!(
        "ready: block_detector ({how}) on `{}` + `{}`, publishing `{}`",
        ports.frame_service,
        ports.arm_service,
        ports.blocks_service
    );
}

/// One attempt at the automatic calibration on `frame`.
fn calibrate(
    frame: &CameraFrameV1,
    inputs: &AutoInputs,
    write: Option<&PathBuf>,
    ports: &Ports,
    stats: &mut Stats,
) -> Result<Option<Calibration>, ShellError> {
    let view = match frame_view(frame) {
        Ok(view) => view,
        Err(e) => {
            stats.on_rejected();
            let n = stats.counters().rejected;
            if worth_logging(n) {
                tracing::warn!(rejected = n, "{e}");
            }
            return Ok(None);
        }
    };
    let mut inputs = inputs.clone();
    inputs.created_utc = vision::calibration::utc_now();
    inputs.sources = vec![format!("{} seq {}", ports.frame_service, frame.seq)];
    match vision::auto::auto_calibrate(view, &inputs) {
        Ok((cal, report)) => {
            log_calibration(&cal, &format!("automatic, from frame {}", frame.seq));
            let f = cal.file();
            tracing::info!(
                registration_rms_px = f.registration.rms_px,
                plane_rms_raw = f.depth.plane_rms_raw,
                pose_rms_px = f.extrinsic.rms_px,
                pose_rms_mm = f.extrinsic.rms_mm,
                fiducials = report.fiducials_matched,
                "automatic calibration: {}",
                f.extrinsic.source
            );
            if let Some(path) = write {
                cal.store(path).map_err(ShellError::WriteCalibration)?;
                tracing::info!("calibration written to {}", path.display());
            }
            log_ready(ports, "calibrated from the camera");
            Ok(Some(cal))
        }
        Err(e) => {
            stats.on_calibration_failure();
            let n = stats.counters().calibration_failures;
            if worth_logging(n) {
                tracing::warn!(
                    calibration_failures = n,
                    "frame {}: automatic calibration failed: {e}",
                    frame.seq
                );
            }
            Ok(None)
        }
    }
}

/// Detects one frame and publishes the result (or counts the refusal).
fn detect_one(
    frame: &CameraFrameV1,
    cal: &Calibration,
    joints: Option<&Joints>,
    ports: &Ports,
    finder: &mut BlockFinder,
    stats: &mut Stats,
    seq: &mut u64,
) -> Result<(), ShellError> {
    let mut out = ports
        .blocks
        .loan()
        .map_err(|e| ipc("loan", &ports.blocks_service, e))?;
    let start = monotonic_ns();
    match finder.detect_into(frame, cal, joints, &mut out) {
        Ok(found) => {
            let now = monotonic_ns();
            *seq += 1;
            out.seq = *seq;
            out.stamp_ns = now;
            out.send()
                .map_err(|e| ipc("send", &ports.blocks_service, e))?;
            stats.on_detected(now.saturating_sub(start), found);
            if found.truncated() && worth_logging(stats.counters().truncated) {
                tracing::warn!(
                    truncated = stats.counters().truncated,
                    "frame {}: {} blocks found, the {} most confident published (MAX_BLOCKS)",
                    frame.seq,
                    found.found,
                    found.written
                );
            }
        }
        Err(e) => {
            stats.on_rejected();
            let n = stats.counters().rejected;
            if worth_logging(n) {
                tracing::warn!(rejected = n, "{e}");
            }
        }
    }
    Ok(())
}
