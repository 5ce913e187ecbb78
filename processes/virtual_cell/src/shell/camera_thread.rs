//! The camera thread: at `[camera] rate_hz`, on absolute deadlines, copies the cell's snapshot,
//! builds the scene, renders it in place into a loaned `sim/kinect` sample and publishes the true
//! blocks on `sim/truth` with the same seq and stamp.
//!
//! It runs at normal priority, pinned to a core other than the bus thread's when there are two or
//! more, and never holds the snapshot's lock while it renders (it copies the snapshot out; the
//! bus thread only ever `try_lock`s, so it never waits on the camera either).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, PoisonError, mpsc};

use anyhow::{Context as _, anyhow};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use render::Renderer;
use rt_config::timer::PeriodicTimer;
use shared_types::MAX_BLOCKS;
use shared_types::services::{self, ServiceNames};
use shared_types::{BlockDetectionsV1, BlockV1, CameraFrameV1, FrameSource};

use super::Shared;
use super::time::monotonic_ns;
use super::world_thread::TruthReaders;
use crate::camera::{CameraCore, FrameStats, FrameSummary};
use crate::physics::TruthReader;

/// How often the subscribers of `sim/truth` are listed, in frames (about once a second).
const AUDIT_FRAMES: u64 = 30;

/// How often the thread logs its frame summary, ns.
pub const SUMMARY_NS: u64 = 5_000_000_000;

/// What the camera thread needs.
#[derive(Debug)]
pub struct CameraThread {
    /// The Kinect of the hidden rig.
    pub renderer: Renderer,
    /// Scene assembly.
    pub core: CameraCore,
    /// Where `sim/kinect` and `sim/truth` live.
    pub names: ServiceNames,
    /// Frame period, ns.
    pub period_ns: u64,
    /// Seeds each frame's sensor noise (with the frame's seq).
    pub noise_seed: u64,
    /// The core to pin to (None: leave the thread unpinned).
    pub pin_core: Option<usize>,
    /// Set by SIGINT / SIGTERM.
    pub shutdown: Arc<AtomicBool>,
    /// The cell's state, written by the bus and Arduino threads.
    pub shared: Shared,
    /// Every process seen with a subscriber on `sim/truth` (for the world's summary).
    pub readers: TruthReaders,
    /// Told once the services are open (or why they could not be).
    pub ready: mpsc::Sender<Result<(), String>>,
}

/// The core for the camera: with two or more allowed cores, one that is not the bus thread's,
/// preferring one that is not the servo loop's either; `None` (leave it unpinned) on one core.
pub fn camera_core(allowed: &[usize], bus_core: Option<usize>, servo_core: usize) -> Option<usize> {
    if allowed.len() < 2 {
        return None;
    }
    let not_bus = |c: &&usize| Some(**c) != bus_core;
    allowed
        .iter()
        .filter(not_bus)
        .find(|c| **c != servo_core)
        .or_else(|| allowed.iter().find(not_bus))
        .copied()
}

/// The frame and truth publishers on their node.
struct Ports {
    frames: Publisher<ipc::Service, CameraFrameV1, ()>,
    truth: Publisher<ipc::Service, BlockDetectionsV1, ()>,
    /// The `sim/truth` service, to list its subscribers.
    truth_service: PortFactory<ipc::Service, BlockDetectionsV1, ()>,
    // Dropped last: the ports above belong to it.
    _node: Node<ipc::Service>,
}

impl Ports {
    fn open(names: &ServiceNames) -> anyhow::Result<Self> {
        // iceoryx2's own SIGINT/SIGTERM handler stays off: signal-hook owns both signals for the
        // whole process (the bus and Arduino threads stop on its flag), and iceoryx2's handler,
        // installed lazily at a node's first termination check, would replace signal-hook's.
        let node = proc_shell::node_with_signals(SignalHandlingMode::Disabled)?;
        let kinect = services::SIM_KINECT_QOS;
        let service = kinect
            .apply(
                node.service_builder(names.sim_kinect())
                    .publish_subscribe::<CameraFrameV1>(),
            )
            .open_or_create()
            .map_err(|e| anyhow!("opening {}: {e:?}", names.sim_kinect()))?;
        let frames = kinect
            .apply_publisher(service.publisher_builder())
            .create()
            .map_err(|e| anyhow!("publishing {}: {e:?}", names.sim_kinect()))?;
        let qos = services::SIM_TRUTH_QOS;
        let service = qos
            .apply(
                node.service_builder(names.sim_truth())
                    .publish_subscribe::<BlockDetectionsV1>(),
            )
            .open_or_create()
            .map_err(|e| anyhow!("opening {}: {e:?}", names.sim_truth()))?;
        let truth = qos
            .apply_publisher(service.publisher_builder())
            .create()
            .map_err(|e| anyhow!("publishing {}: {e:?}", names.sim_truth()))?;
        Ok(Self {
            frames,
            truth,
            truth_service: service,
            _node: node,
        })
    }
}

impl CameraThread {
    /// Runs until shutdown.
    pub fn run(self) -> anyhow::Result<()> {
        let Self {
            mut renderer,
            mut core,
            names,
            period_ns,
            noise_seed,
            pin_core,
            shutdown,
            shared,
            readers,
            ready,
        } = self;
        if let Some(id) = pin_core {
            if core_affinity::set_for_current(core_affinity::CoreId { id }) {
                tracing::info!(core = id, "camera thread: pinned, normal priority");
            } else {
                tracing::warn!(core = id, "camera thread: could not pin; runs on any core");
            }
        }
        let ports = match Ports::open(&names) {
            Ok(p) => p,
            Err(e) => {
                let _ = ready.send(Err(format!("{e:#}")));
                return Err(e);
            }
        };
        let mut timer = PeriodicTimer::new(period_ns).context("the camera's frame timer")?;
        let _ = ready.send(Ok(()));
        tracing::info!(
            kinect = %names.sim_kinect(),
            truth = %names.sim_truth(),
            period_ms = period_ns as f64 / 1e6,
            scene = core.source_name(),
            "camera thread: rendering"
        );
        let size_mm = renderer.cell().block_size_mm;
        let mut stats = FrameStats::new(period_ns);
        let mut truth_buf: Vec<BlockV1> = Vec::with_capacity(MAX_BLOCKS);
        let mut next_summary = monotonic_ns() + SUMMARY_NS;
        let mut seq = 0u64;
        let mut last_stamp = 0u64;
        let mut failures_logged = 0u32;
        while !shutdown.load(Ordering::Relaxed) {
            let tick = timer.wait();
            if shutdown.load(Ordering::Relaxed) {
                break;
            }
            seq += 1;
            let start = monotonic_ns();
            // Copy out: the lock is held for the copy only, never while rendering.
            let snapshot = *shared.lock().unwrap_or_else(PoisonError::into_inner);
            core.scene_at(start, &snapshot);
            core.truth(size_mm, &renderer.truth_rig().rgb, &mut truth_buf);
            // The moment the scene shows (the world's, a ms or two back; else now), strictly
            // after the last frame's even if the world thread stalled.
            let stamp = core.stamp_ns().max(last_stamp + 1);
            last_stamp = stamp;
            let scene = core.scene();
            let noise = noise_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ seq;
            let frame = (|| -> anyhow::Result<()> {
                let loaned = ports
                    .frames
                    .loan_uninit()
                    .map_err(|e| anyhow!("loaning a frame: {e:?}"))?;
                let mut sample =
                    CameraFrameV1::init_sample(loaned, seq, stamp, FrameSource::VirtualCell);
                let f = sample.payload_mut();
                renderer
                    .render_into(scene, &mut f.rgb, &mut f.depth_raw, noise)
                    .context("rendering")?;
                sample
                    .send()
                    .map_err(|e| anyhow!("sending a frame: {e:?}"))?;
                let mut t = ports
                    .truth
                    .loan()
                    .map_err(|e| anyhow!("loaning a truth sample: {e:?}"))?;
                let d = t.payload_mut();
                d.seq = seq;
                d.stamp_ns = stamp;
                d.frame_seq = seq;
                d.frame_stamp_ns = stamp;
                d.calibration_id = 0;
                d.set_blocks(&truth_buf).context("filling the truth")?;
                t.send().map_err(|e| anyhow!("sending the truth: {e:?}"))?;
                Ok(())
            })();
            match frame {
                Ok(()) => stats.record(
                    tick.deadline_ns,
                    tick.woke_ns,
                    tick.missed,
                    start,
                    monotonic_ns(),
                ),
                Err(e) => {
                    stats.failed();
                    if failures_logged < 10 {
                        failures_logged += 1;
                        tracing::warn!(seq, "camera frame lost: {e:#}");
                    }
                }
            }
            if seq % AUDIT_FRAMES == 1 {
                audit_readers(&ports.truth_service, &readers);
            }
            let now = monotonic_ns();
            if now >= next_summary {
                next_summary = now + SUMMARY_NS;
                log_summary(&stats.take());
            }
        }
        audit_readers(&ports.truth_service, &readers);
        tracing::info!(frames = stats.total_frames(), "camera thread: stopped");
        drop(ports);
        Ok(())
    }
}

/// Adds every process with a subscriber on `sim/truth` to `readers` (logging each new one):
/// the evaluation may read the truth, a planner must not, and the summary says who did.
fn audit_readers(
    service: &PortFactory<ipc::Service, BlockDetectionsV1, ()>,
    readers: &TruthReaders,
) {
    let mut pids = Vec::new();
    service.dynamic_config().list_subscribers(|s| {
        if let Ok(pid) = s.node_id.pid::<ipc::Service>() {
            pids.push(pid.value());
        }
        CallbackProgression::Continue
    });
    let mut known = readers.lock().unwrap_or_else(PoisonError::into_inner);
    for pid in pids {
        if known.iter().any(|r| r.pid == pid) {
            continue;
        }
        let process = std::fs::read_to_string(format!("/proc/{pid}/comm"))
            .map(|s| s.trim().to_owned())
            .unwrap_or_default();
        tracing::info!(pid, process = %process, "sim/truth: a reader subscribed");
        known.push(TruthReader { pid, process });
    }
}

fn log_summary(s: &FrameSummary) {
    tracing::info!(
        frames = s.frames,
        render_mean_ms = format!("{:.2}", s.render_mean_ms),
        render_max_ms = format!("{:.2}", s.render_max_ms),
        late = s.late,
        missed = s.missed,
        wake_late_max_ms = format!("{:.2}", s.wake_late_max_ms),
        period_jitter_max_ms = format!("{:.2}", s.period_jitter_max_ms),
        failed = s.failed,
        "camera: last 5 s"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_avoids_the_bus_core_and_prefers_a_free_one() {
        // Two cores, servo loop on 1, bus on 0: the camera shares the servo loop's core (which
        // preempts it at SCHED_FIFO), never the bus's.
        assert_eq!(camera_core(&[0, 1], Some(0), 1), Some(1));
        assert_eq!(camera_core(&[0, 1, 2, 3], Some(0), 1), Some(2));
        assert_eq!(camera_core(&[0, 1], None, 1), Some(0));
        assert_eq!(camera_core(&[3], Some(3), 1), None);
    }
}
