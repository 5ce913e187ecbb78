//! The shell of `rexarm record`: the iceoryx2 subscriptions and the polling loop that runs until
//! SIGINT or SIGTERM.

use std::time::{Duration, Instant};

use anyhow::anyhow;
use iceoryx2::prelude::*;
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmStateV1, BlockDetectionsV1, CameraFrameV1, FrameSource, TaskStatusV1, TaskStep,
};

use super::data::Recorded;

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

/// Subscribes under `names`, logs `ready:`, and records until SIGINT or SIGTERM.
///
/// With `until_task_end` it also stops by itself once `task/status` says the task is done or
/// failed (the newest frame is taken then), so its ports are gone before the supervisor checks
/// that the set left nothing behind.
pub fn listen(
    names: &ServiceNames,
    period_ns: u64,
    out: &str,
    until_task_end: bool,
) -> anyhow::Result<Seen> {
    let node = proc_shell::node()?;
    // iceoryx2 installs its SIGINT/SIGTERM handler at the first wait: do it before `ready:`, so
    // a stop request that follows the ready line always ends the recording cleanly.
    if node.wait(Duration::ZERO).is_err() {
        return Err(anyhow!("interrupted before recording started"));
    }
    let state = subscribe!(
        node,
        names.arm_state(),
        ArmStateV1,
        services::ARM_STATE_QOS,
        keep_all
    );
    let task = subscribe!(
        node,
        names.task_status(),
        TaskStatusV1,
        services::TASK_STATUS_QOS,
        keep_all
    );
    let frames = subscribe!(
        node,
        names.camera_frame(),
        CameraFrameV1,
        services::CAMERA_FRAME_QOS
    );
    let blocks = subscribe!(
        node,
        names.vision_blocks(),
        BlockDetectionsV1,
        services::VISION_BLOCKS_QOS
    );
    eprintln!(
        "ready: rexarm record: {}, {}, {}, {} into {out} (stop with Ctrl-C or SIGTERM)",
        names.arm_state(),
        names.task_status(),
        names.camera_frame(),
        names.vision_blocks()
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
    let mut next_frame = start;
    let recv = |what: &ServiceName, e: &dyn core::fmt::Debug| anyhow!("receiving {what}: {e:?}");
    let mut task_ended = false;
    while !task_ended && node.wait(POLL).is_ok() {
        while let Some(s) = state.receive().map_err(|e| recv(names.arm_state(), &e))? {
            if s.validate().is_err() {
                seen.invalid += 1;
            } else if seen.recorded.joints.len() < MAX_JOINT_ROWS {
                seen.recorded.push_state(&s);
            } else {
                seen.not_kept += 1;
            }
        }
        while let Some(s) = task.receive().map_err(|e| recv(names.task_status(), &e))? {
            if s.validate().is_err() {
                seen.invalid += 1;
            } else {
                seen.recorded.push_task(&s);
                task_ended |=
                    until_task_end && matches!(s.step(), Ok(TaskStep::Done | TaskStep::Failed));
            }
        }
        while let Some(s) = blocks
            .receive()
            .map_err(|e| recv(names.vision_blocks(), &e))?
        {
            if s.validate().is_err() {
                seen.invalid += 1;
            } else {
                seen.last_blocks = Some(*s);
            }
        }
        if (task_ended || Instant::now() >= next_frame)
            && let Some(f) = frames
                .receive()
                .map_err(|e| recv(names.camera_frame(), &e))?
        {
            next_frame = Instant::now() + FRAME_EVERY;
            if f.validate().is_err() {
                seen.invalid += 1;
            } else {
                if seen.first_frame.is_none() {
                    copy_frame(&mut seen.first_frame, &f);
                }
                copy_frame(&mut seen.last_frame, &f);
            }
        }
    }
    seen.elapsed = start.elapsed();
    Ok(seen)
}
