//! The camera path of the lockstep cell: the virtual cell's camera core draws the world (blocks
//! where the physics put them, the arm at the world's joints), the hidden rig's renderer renders
//! it with seeded sensor noise, and `block_detector`'s core turns the frame into
//! `BlockDetectionsV1`, with the lab's calibration and the newest arm state for masking.
//!
//! Latency, as the process set has it: a frame captured at `t` reaches the detector one frame
//! period later (the Kinect's transfer and `camera_ingest`), and its detections are published
//! [`DETECT_NS`] after that (the detector's time). The detector masks the arm with the newest
//! `arm/state` at that moment, as the process does.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use block_detector::core::{BlockFinder, joints_of};
use render::{Lighting, Renderer};
use serde::{Deserialize, Serialize};
use shared_types::{ArmStateV1, BlockDetectionsV1, CameraFrameV1, FrameSource};
use virtual_cell::CellSnapshot;
use virtual_cell::camera::CameraCore;
use virtual_cell::physics::{SharedView, WorldDriver, WorldSource, WorldView};
use vision::{Calibration, ColorModel, DetectParams};

use crate::eval::EvalError;

/// The detector's time per frame, ns (the block detector's mean on this machine is well under).
pub const DETECT_NS: u64 = 20_000_000;

/// Counters of the camera path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CameraCounters {
    /// Frames rendered.
    pub frames: u64,
    /// Frames detected and published.
    pub detections: u64,
    /// Frames the detector refused (counted and skipped, as the process does).
    pub rejected: u64,
}

/// Where the detections come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DetectionSource {
    /// Rendered frames of the hidden camera through `block_detector`'s core (the real path).
    #[default]
    Camera,
    /// Diagnosis only: the world's free blocks with seeded noise (+-1 mm across, +-0.5 mm up,
    /// as `task_planner`'s `world_cell` test), at the same times and latency, nothing rendered.
    Truth,
}

/// What the camera path is built from.
#[derive(Debug)]
pub struct CameraParts<'a> {
    /// The renderer of the hidden rig.
    pub renderer: Renderer,
    /// The lab's calibration of that rig.
    pub calibration: &'a Calibration,
    /// The lab's colour model.
    pub colors: &'a ColorModel,
    /// The room's light.
    pub lighting: Lighting,
    /// Seeds each frame's sensor noise (with the frame's seq).
    pub noise_seed: u64,
    /// Seeds each cube's paint (the scene's seed).
    pub paint_seed: u64,
    /// The frame period, ns.
    pub period_ns: u64,
    /// Rendered and detected, or the truth.
    pub source: DetectionSource,
    /// The arm the detector masks out of the picture (FK of the joints it is sent): the
    /// planner's, calibrated or nominal, as `block_detector --arm-calib` takes it.
    pub arm: kinematics::Arm,
}

/// The camera, the ingest and the detector.
#[derive(Debug)]
pub struct CameraPath<'a> {
    renderer: Renderer,
    core: CameraCore,
    view: SharedView,
    finder: BlockFinder,
    calibration: &'a Calibration,
    noise_seed: u64,
    period_ns: u64,
    seq: u64,
    last_stamp_ns: u64,
    in_flight: VecDeque<(u64, Box<CameraFrameV1>)>,
    pool: Vec<Box<CameraFrameV1>>,
    published: VecDeque<BlockDetectionsV1>,
    newest: Option<BlockDetectionsV1>,
    counters: CameraCounters,
    /// With tracing: the truth at each frame in flight, and the lines written.
    trace: Option<Trace>,
    source: DetectionSource,
    /// Truth detections in flight (with [`DetectionSource::Truth`]).
    truth_in_flight: VecDeque<(u64, BlockDetectionsV1)>,
    truth_rng: ChaCha8Rng,
    size_mm: f64,
}

/// What the tracing camera remembers.
#[derive(Debug, Default)]
struct Trace {
    truth: VecDeque<String>,
    lines: Vec<String>,
}

fn describe(color: &str, p: [f64; 3]) -> String {
    format!("{color}@({:.0},{:.0},{:.0})", p[0], p[1], p[2])
}

impl<'a> CameraPath<'a> {
    /// The path for `cell` from `parts`.
    pub fn new(cell: &rt_config::CellConfig, parts: CameraParts<'a>) -> Self {
        let size_mm = cell.blocks().size_mm;
        let view: SharedView = Arc::new(Mutex::new(WorldView::default()));
        let source = WorldSource::new(
            "lockstep world",
            Arc::clone(&view),
            size_mm,
            parts.paint_seed,
        );
        let params = DetectParams::for_block(size_mm, cell.board().size_mm);
        Self {
            renderer: parts.renderer,
            core: CameraCore::new(Box::new(source), parts.lighting, None),
            view,
            finder: BlockFinder::new(parts.colors.clone(), params, parts.arm),
            calibration: parts.calibration,
            noise_seed: parts.noise_seed,
            period_ns: parts.period_ns,
            seq: 0,
            last_stamp_ns: 0,
            in_flight: VecDeque::with_capacity(4),
            pool: Vec::with_capacity(4),
            published: VecDeque::with_capacity(4),
            newest: None,
            counters: CameraCounters::default(),
            trace: None,
            source: parts.source,
            truth_in_flight: VecDeque::with_capacity(4),
            truth_rng: ChaCha8Rng::seed_from_u64(parts.noise_seed ^ 0x5eed),
            size_mm,
        }
    }

    /// Keeps a trace: per detected frame, what was detected and what the world's truth (free
    /// blocks' top faces) was at its capture.
    pub fn with_trace(mut self) -> Self {
        self.trace = Some(Trace::default());
        self
    }

    /// The trace lines written since the last call.
    pub fn take_trace(&mut self) -> Vec<String> {
        self.trace
            .as_mut()
            .map(|t| std::mem::take(&mut t.lines))
            .unwrap_or_default()
    }

    /// Renders a frame of the world as it is now (the camera thread's frame at `now_ns`).
    pub fn capture(
        &mut self,
        now_ns: u64,
        world: &WorldDriver,
        snapshot: &CellSnapshot,
    ) -> Result<(), EvalError> {
        {
            let mut v = self.view.lock().unwrap_or_else(PoisonError::into_inner);
            world.write_view(&mut v);
            if let Some(t) = &mut self.trace {
                let truth: Vec<String> = v
                    .blocks
                    .iter()
                    .filter(|b| !b.held)
                    .map(|b| describe(b.color.name(), b.top_mm))
                    .collect();
                let cup = world.world().cup_pose().position_mm();
                t.truth
                    .push_back(format!("{}; {}", truth.join(" "), describe("cup", cup)));
            }
        }
        self.seq += 1;
        if self.source == DetectionSource::Truth {
            return self.capture_truth(now_ns);
        }
        self.core.scene_at(now_ns, snapshot);
        let stamp_ns = self.core.stamp_ns().max(self.last_stamp_ns + 1);
        self.last_stamp_ns = stamp_ns;
        let mut frame = match self.pool.pop() {
            Some(f) => f,
            None => CameraFrameV1::new_boxed(self.seq, stamp_ns, FrameSource::VirtualCell),
        };
        frame.seq = self.seq;
        frame.stamp_ns = stamp_ns;
        let noise = self.noise_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ self.seq;
        self.renderer.render_into(
            self.core.scene(),
            &mut frame.rgb,
            &mut frame.depth_raw,
            noise,
        )?;
        self.counters.frames += 1;
        self.in_flight.push_back((now_ns + self.period_ns, frame));
        Ok(())
    }

    /// The truth as detections (diagnosis): the world's view just written.
    fn capture_truth(&mut self, now_ns: u64) -> Result<(), EvalError> {
        let v = self.view.lock().unwrap_or_else(PoisonError::into_inner);
        let stamp_ns = v.time_ns.max(self.last_stamp_ns + 1);
        self.last_stamp_ns = stamp_ns;
        let mut d = BlockDetectionsV1 {
            frame_seq: self.seq,
            frame_stamp_ns: stamp_ns,
            ..BlockDetectionsV1::default()
        };
        for b in v
            .blocks
            .iter()
            .filter(|b| !b.held)
            .take(shared_types::MAX_BLOCKS)
        {
            let mut w = b.to_block_v1(self.size_mm);
            w.x_mm += self.truth_rng.gen_range(-1.0..=1.0);
            w.y_mm += self.truth_rng.gen_range(-1.0..=1.0);
            w.z_mm += self.truth_rng.gen_range(-0.5..=0.5);
            d.push_block(w)?;
        }
        drop(v);
        self.counters.frames += 1;
        self.truth_in_flight.push_back((now_ns + self.period_ns, d));
        Ok(())
    }

    /// Lets time pass to `now_ns`: frames that reached the detector are detected (masked with
    /// `arm`, the newest arm state), detections whose time has come are published.
    pub fn advance(&mut self, now_ns: u64, arm: &ArmStateV1) {
        while let Some((at, _)) = self.truth_in_flight.front() {
            if *at > now_ns {
                break;
            }
            let Some((at, mut d)) = self.truth_in_flight.pop_front() else {
                break;
            };
            self.counters.detections += 1;
            d.seq = self.counters.detections;
            d.stamp_ns = at + DETECT_NS;
            self.published.push_back(d);
        }
        while let Some((at, _)) = self.in_flight.front() {
            if *at > now_ns {
                break;
            }
            let Some((at, frame)) = self.in_flight.pop_front() else {
                break;
            };
            let joints = joints_of(arm);
            let mut out = BlockDetectionsV1::default();
            match self
                .finder
                .detect_into(&frame, self.calibration, joints.as_ref(), &mut out)
            {
                Ok(_) => {
                    self.counters.detections += 1;
                    out.seq = self.counters.detections;
                    out.stamp_ns = at + DETECT_NS;
                    self.published.push_back(out);
                }
                Err(_) => self.counters.rejected += 1,
            }
            if let Some(t) = &mut self.trace {
                let truth = t.truth.pop_front().unwrap_or_default();
                let seen: Vec<String> = out
                    .blocks()
                    .unwrap_or_default()
                    .iter()
                    .map(|b| {
                        let name = b.color().map_or("?", |c| c.name());
                        describe(name, [b.x_mm, b.y_mm, b.z_mm])
                    })
                    .collect();
                t.lines.push(format!(
                    "frame {} (captured {:.3} s): detected {}; truth {truth}",
                    frame.seq,
                    frame.stamp_ns as f64 / 1e9 - 1.0,
                    seen.join(" ")
                ));
            }
            self.pool.push(frame);
        }
        while let Some(d) = self.published.front() {
            if d.stamp_ns > now_ns {
                break;
            }
            self.newest = self.published.pop_front();
        }
    }

    /// The newest published detections (`vision/blocks`), if any.
    pub fn newest(&self) -> Option<&BlockDetectionsV1> {
        self.newest.as_ref()
    }

    /// Counters.
    pub fn counters(&self) -> CameraCounters {
        self.counters
    }
}
