//! The shell of `rexarm record`: the iceoryx2 subscriptions and the polling loop that runs until
//! SIGINT or SIGTERM.

use std::time::{Duration, Instant};

use anyhow::anyhow;
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ServiceName, ipc};
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, FrameSource, TaskStatusV2, TaskStep,
};

use super::data::Recorded;
use super::mcap_tap::{Item, Tap};

/// How long the loop sleeps between polls; `arm/state`'s largest buffer (64 samples at 1 kHz)
/// holds 32 of these.
pub const POLL: Duration = Duration::from_millis(2);
/// How often the newest camera frame is copied out (a 1.5 MB copy each time).
pub const FRAME_EVERY: Duration = Duration::from_millis(250);
/// Most `arm/state` samples kept (an hour at 1 kHz, about 300 MB); later ones are counted only.
pub const MAX_JOINT_ROWS: usize = 3_600_000;

/// What the loop saw besides the time series.
#[derive(Debug)]
pub struct Seen {
    /// The time series and the task changes.
    pub recorded: Recorded,
    /// A copy of the first camera frame (for the automatic calibration: the board as it was).
    pub first_frame: Option<Box<CameraFrameV1>>,
    /// A copy of the newest camera frame.
    pub last_frame: Option<Box<CameraFrameV1>>,
    /// The newest `vision/blocks` sample.
    pub last_blocks: Option<BlockDetectionsV1>,
    /// `arm/state` samples not kept (beyond [`MAX_JOINT_ROWS`]).
    pub not_kept: u64,
    /// Samples that failed validation and were left out, per service.
    pub invalid: u64,
    /// How long it recorded.
    pub elapsed: Duration,
}

fn copy_frame(into: &mut Option<Box<CameraFrameV1>>, f: &CameraFrameV1) {
    let dst = into.get_or_insert_with(|| {
        CameraFrameV1::new_boxed(
            f.seq,
            f.stamp_ns,
            f.source().unwrap_or(FrameSource::VirtualCell),
        )
    });
    dst.seq = f.seq;
    dst.stamp_ns = f.stamp_ns;
    dst.width = f.width;
    dst.height = f.height;
    dst.source = f.source;
    dst.rgb.copy_from_slice(&f.rgb);
    dst.depth_raw.copy_from_slice(&f.depth_raw);
}

macro_rules! subscribe {
    ($node:expr, $name:expr, $ty:ty, $qos:expr, keep_all) => {{
        let service = $qos
            .apply($node.service_builder($name).publish_subscribe::<$ty>())
            .open_or_create()
            .map_err(|e| anyhow!("service {}: {e:?}", $name))?;
        $qos.apply_keep_all_subscriber(service.subscriber_builder())
            .create()
            .map_err(|e| anyhow!("subscribing to {}: {e:?}", $name))?
    }};
    ($node:expr, $name:expr, $ty:ty, $qos:expr) => {{
        let service = $qos
            .apply($node.service_builder($name).publish_subscribe::<$ty>())
            .open_or_create()
            .map_err(|e| anyhow!("service {}: {e:?}", $name))?;
        $qos.apply_subscriber(service.subscriber_builder())
            .create()
            .map_err(|e| anyhow!("subscribing to {}: {e:?}", $name))?
    }};
}

/// What `listen` records and how.
#[derive(Debug)]
pub struct Listen<'a> {
    /// What the `ready:` line says it records into.
    pub into: String,
    /// Stop once `task/status` says the task is done or failed.
    pub until_task_end: bool,
    /// Keep the time series and frame copies for the CSV files and pictures (`--out`).
    pub keep_rows: bool,
    /// Hand every sample to the MCAP writer (`--mcap`).
    pub tap: Option<&'a mut Tap>,
    /// Beat on `health/heartbeat` (a member of the supervisor's set must).
    pub heartbeat: bool,
}

type Sub<T> = Subscriber<ipc::Service, T, ()>;

/// The recorder's subscriptions.
struct Ports {
    state: Sub<ArmStateV1>,
    task: Sub<TaskStatusV2>,
    frames: Sub<CameraFrameV1>,
    blocks: Sub<BlockDetectionsV1>,
    /// `arm/status` and `sim/truth`, for the MCAP only.
    mcap: Option<(Sub<ArmStatusV2>, Sub<BlockDetectionsV1>)>,
}

impl Ports {
    fn open(node: &Node<ipc::Service>, names: &ServiceNames, mcap: bool) -> anyhow::Result<Self> {
        let frames = if mcap {
            subscribe!(
                node,
                names.camera_frame(),
                CameraFrameV1,
                services::CAMERA_FRAME_QOS,
                keep_all
            )
        } else {
            subscribe!(
                node,
                names.camera_frame(),
                CameraFrameV1,
                services::CAMERA_FRAME_QOS
            )
        };
        // The MCAP keeps every detection; the pictures only the newest.
        let blocks = if mcap {
            subscribe!(
                node,
                names.vision_blocks(),
                BlockDetectionsV1,
                services::VISION_BLOCKS_QOS,
                keep_all
            )
        } else {
            subscribe!(
                node,
                names.vision_blocks(),
                BlockDetectionsV1,
                services::VISION_BLOCKS_QOS
            )
        };
        let mcap = if mcap {
            let status = subscribe!(
                node,
                names.arm_status(),
                ArmStatusV2,
                services::ARM_STATUS_QOS,
                keep_all
            );
            let truth = subscribe!(
                node,
                names.sim_truth(),
                BlockDetectionsV1,
                services::SIM_TRUTH_QOS,
                keep_all
            );
            Some((status, truth))
        } else {
            None
        };
        Ok(Self {
            state: subscribe!(
                node,
                names.arm_state(),
                ArmStateV1,
                services::ARM_STATE_QOS,
                keep_all
            ),
            task: subscribe!(
                node,
                names.task_status(),
                TaskStatusV2,
                services::TASK_STATUS_QOS,
                keep_all
            ),
            frames,
            blocks,
            mcap,
        })
    }
}

fn recv_error(what: &ServiceName, e: &dyn core::fmt::Debug) -> anyhow::Error {
    anyhow!("receiving {what}: {e:?}")
}

/// Drains `arm/state`, `task/status` and `vision/blocks`; true once the task has ended (with
/// `until_task_end`).
fn poll_samples(
    ports: &Ports,
    names: &ServiceNames,
    how: &mut Listen<'_>,
    seen: &mut Seen,
) -> anyhow::Result<bool> {
    let mut task_ended = false;
    while let Some(s) = ports
        .state
        .receive()
        .map_err(|e| recv_error(names.arm_state(), &e))?
    {
        if s.validate().is_err() {
            seen.invalid += 1;
            continue;
        }
        if let Some(tap) = how.tap.as_deref_mut() {
            tap.send(Item::State(Box::new(*s)));
        }
        if how.keep_rows && seen.recorded.joints.len() < MAX_JOINT_ROWS {
            seen.recorded.push_state(&s);
        } else {
            let t = &mut seen.recorded.tracker;
            t.observe(s.seq, s.stamp_ns, s.wake_lateness_ns, s.cycle_duration_ns);
            seen.not_kept += u64::from(how.keep_rows);
        }
    }
    while let Some(s) = ports
        .task
        .receive()
        .map_err(|e| recv_error(names.task_status(), &e))?
    {
        if s.validate().is_err() {
            seen.invalid += 1;
            continue;
        }
        if let Some(tap) = how.tap.as_deref_mut() {
            tap.send(Item::Task(Box::new(*s)));
        }
        seen.recorded.push_task(&s);
        task_ended |=
            how.until_task_end && matches!(s.step(), Ok(TaskStep::Done | TaskStep::Failed));
    }
    while let Some(s) = ports
        .blocks
        .receive()
        .map_err(|e| recv_error(names.vision_blocks(), &e))?
    {
        if s.validate().is_err() {
            seen.invalid += 1;
            continue;
        }
        if let Some(tap) = how.tap.as_deref_mut() {
            tap.send(Item::Blocks(Box::new(*s)));
        }
        seen.last_blocks = Some(*s);
    }
    if let (Some((status, truth)), Some(tap)) = (&ports.mcap, how.tap.as_deref_mut()) {
        while let Some(s) = status
            .receive()
            .map_err(|e| recv_error(names.arm_status(), &e))?
        {
            if s.validate().is_err() {
                seen.invalid += 1;
            } else {
                tap.send(Item::Status(Box::new(*s)));
            }
        }
        while let Some(s) = truth
            .receive()
            .map_err(|e| recv_error(names.sim_truth(), &e))?
        {
            if s.validate().is_err() {
                seen.invalid += 1;
            } else {
                tap.send(Item::Truth(Box::new(*s)));
            }
        }
    }
    Ok(task_ended)
}

/// Takes the camera frames: every one for the MCAP, the newest four times a second for the
/// pictures (and the last one at the task's end).
fn poll_frames(
    ports: &Ports,
    names: &ServiceNames,
    how: &mut Listen<'_>,
    seen: &mut Seen,
    next_picture: &mut Instant,
    task_ended: bool,
) -> anyhow::Result<()> {
    let pictures_due = |next: Instant| how.keep_rows && (task_ended || Instant::now() >= next);
    if !pictures_due(*next_picture) && how.tap.is_none() {
        return Ok(());
    }
    while let Some(f) = ports
        .frames
        .receive()
        .map_err(|e| recv_error(names.camera_frame(), &e))?
    {
        if f.validate().is_err() {
            seen.invalid += 1;
            continue;
        }
        if pictures_due(*next_picture) {
            *next_picture = Instant::now() + FRAME_EVERY;
            if seen.first_frame.is_none() {
                copy_frame(&mut seen.first_frame, &f);
            }
            copy_frame(&mut seen.last_frame, &f);
        }
        if let Some(tap) = how.tap.as_deref_mut() {
            tap.frame(&f);
        }
    }
    Ok(())
}

/// Subscribes under `names`, logs `ready:`, and records until SIGINT or SIGTERM.
///
/// With `until_task_end` it also stops by itself once `task/status` says the task is done or
/// failed (the newest frame is taken then), so its ports are gone before the supervisor checks
/// that the set left nothing behind. With a tap it also subscribes to `arm/status` and
/// `sim/truth`, and takes every camera frame (the tap decimates them).
pub fn listen(names: &ServiceNames, period_ns: u64, mut how: Listen<'_>) -> anyhow::Result<Seen> {
    let node = proc_shell::node()?;
    // iceoryx2 installs its SIGINT/SIGTERM handler at the first wait: do it before `ready:`, so
    // a stop request that follows the ready line always ends the recording cleanly.
    if node.wait(Duration::ZERO).is_err() {
        return Err(anyhow!("interrupted before recording started"));
    }
    let ports = Ports::open(&node, names, how.tap.is_some())?;
    let heartbeat = if how.heartbeat {
        Some(proc_shell::Heartbeat::open(
            &node,
            names,
            shared_types::ProcessKind::Cli,
        )?)
    } else {
        None
    };
    let extra = if ports.mcap.is_some() {
        format!(", {}, {}", names.arm_status(), names.sim_truth())
    } else {
        String::new()
    };
    eprintln!(
        "ready: rexarm record: {}, {}, {}, {}{extra} into {} (stop with Ctrl-C or SIGTERM)",
        names.arm_state(),
        names.task_status(),
        names.camera_frame(),
        names.vision_blocks(),
        how.into
    );
    let mut seen = Seen {
        recorded: Recorded::new(period_ns),
        first_frame: None,
        last_frame: None,
        last_blocks: None,
        not_kept: 0,
        invalid: 0,
        elapsed: Duration::ZERO,
    };
    let start = Instant::now();
    let mut next_picture = start;
    let mut task_ended = false;
    let mut loops = 0u64;
    while !task_ended && node.wait(POLL).is_ok() {
        loops += 1;
        if let Some(h) = &heartbeat {
            h.tick(loops);
        }
        task_ended = poll_samples(&ports, names, &mut how, &mut seen)?;
        poll_frames(
            &ports,
            names,
            &mut how,
            &mut seen,
            &mut next_picture,
            task_ended,
        )?;
    }
    seen.elapsed = start.elapsed();
    Ok(seen)
}
