//! The detection evaluation's pure core: hidden cameras, the lab's calibration of each, random
//! scenes rendered, detected and scored against their truth. No clock and no I/O: progress goes
//! to a callback, the result is a value.

use std::fmt::Write as _;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use render::{CellGeometry, Renderer, Rig, Scene, SceneOptions};
use serde::Serialize;
use shared_types::BlockColor;
use vision::{ArmState, Calibration, DetectParams, Detector, FrameRef};

use super::EvalError;
use super::lab::{Buffers, LabCalibration, LabPlan, calibrate_camera};
use super::score::{Detection, FrameScore, Metrics, Totals, TruthBlock, score_frame};
use super::truth::visible_blocks;

/// What to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectEvalOptions {
    /// Evaluation scenes in all.
    pub scenes: usize,
    /// Seed of everything (cameras, calibration views, training and evaluation scenes, noise).
    pub seed: u64,
    /// Scenes per hidden camera: a new camera (and a new lab calibration) every this many.
    pub scenes_per_rig: usize,
    /// The lab's calibration of each camera.
    pub lab: LabPlan,
    /// What the evaluation scenes hold.
    pub scene_options: SceneOptions,
}

impl DetectEvalOptions {
    /// The defaults for `scenes` scenes from `seed`: one camera per 50 scenes, the default
    /// lab plan, the renderer's default scenes (1..16 blocks, stacks up to 8, the arm in ~30 %).
    pub fn new(scenes: usize, seed: u64) -> Self {
        Self {
            scenes,
            seed,
            scenes_per_rig: 50,
            lab: LabPlan::default(),
            scene_options: SceneOptions::default(),
        }
    }

    fn check(&self) -> Result<(), EvalError> {
        let bad = |what: &'static str, value: usize, reason: &'static str| {
            Err(EvalError::BadOption {
                what,
                value: value.to_string(),
                reason,
            })
        };
        if self.scenes == 0 || self.scenes > 1_000_000 {
            return bad("scenes", self.scenes, "must be 1 ..= 1000000");
        }
        if self.scenes_per_rig == 0 {
            return bad("scenes_per_rig", self.scenes_per_rig, "must be at least 1");
        }
        if self.lab.chessboard_views < 3 {
            return bad(
                "chessboard_views",
                self.lab.chessboard_views,
                "the intrinsic fit needs at least 3 views",
            );
        }
        Ok(())
    }
}

/// One hidden camera's share of the evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RigReport {
    /// Index of the camera in the run.
    pub rig: usize,
    /// The seed `Rig::sampled` drew it from.
    pub rig_seed: u64,
    /// Evaluation scenes seen by it.
    pub scenes: usize,
    /// Chessboard views in which the pattern was found (intrinsics).
    pub chessboard_views_used: u32,
    /// RMS of the intrinsic fit, px.
    pub intrinsic_rms_px: f64,
    /// Reference discs the automatic calibration matched.
    pub fiducials_matched: usize,
    /// Labelled training blocks of its colour model (from its own training scenes).
    pub training_blocks: usize,
    /// The registration's disparity term (u, v), px per raw unit.
    pub parallax_px_per_raw: [f64; 2],
    /// This camera's metrics.
    pub metrics: Metrics,
    /// This camera's colour confusion.
    pub confusion: Confusion,
}

/// Colour confusion of the matched blocks: `counts[truth][detected]`, colours in
/// [`BlockColor::ALL`] order (black .. pink).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Confusion {
    /// Matched blocks by true colour (rows) and detected colour (columns).
    pub counts: [[usize; 8]; 8],
}

impl Confusion {
    /// Counts the matched pairs of one frame.
    pub fn add_frame(
        &mut self,
        detections: &[Detection],
        truth: &[TruthBlock],
        score: &FrameScore,
    ) {
        for m in &score.matches {
            let t = usize::from(truth[m.truth].color.code());
            let d = usize::from(detections[m.detection].color.code());
            self.counts[t][d] += 1;
        }
    }

    /// Adds another confusion.
    pub fn merge(&mut self, other: &Confusion) {
        for (row, o) in self.counts.iter_mut().zip(&other.counts) {
            for (c, x) in row.iter_mut().zip(o) {
                *c += x;
            }
        }
    }

    /// Per true colour, the blocks read right and every wrong reading (`violet 96/100 (pink 4)`),
    /// one colour a line.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        for (t, row) in self.counts.iter().enumerate() {
            let total: usize = row.iter().sum();
            let _ = write!(
                s,
                "{:<7}{:>5}/{:<5}",
                BlockColor::ALL[t].name(),
                row[t],
                total
            );
            let wrong: Vec<String> = row
                .iter()
                .enumerate()
                .filter(|&(d, &n)| d != t && n > 0)
                .map(|(d, n)| format!("{} {n}", BlockColor::ALL[d].name()))
                .collect();
            if !wrong.is_empty() {
                let _ = write!(s, " ({})", wrong.join(", "));
            }
            s.push('\n');
        }
        s
    }
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectEvalReport {
    /// Over every scene and camera.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Colour confusion over every scene and camera.
    pub confusion: Confusion,
    /// The seed.
    pub seed: u64,
    /// Per camera.
    pub rigs: Vec<RigReport>,
    /// How the colour models were learned, and that the scored scenes are other scenes.
    pub training: String,
}

/// Where a run is, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Calibrating camera `rig` of `rigs`.
    Calibrating {
        /// 0-based.
        rig: usize,
        /// Cameras in the run.
        rigs: usize,
    },
    /// `done` of `total` scenes scored.
    Scene {
        /// Scenes done.
        done: usize,
        /// Scenes in the run.
        total: usize,
    },
}

/// Detects the blocks of one frame and scores them against the visible truth, setting aside
/// the blocks flagged `hidden`. The frame is checked (size; a depth image without a valid
/// reading is an error, never a panic).
#[allow(clippy::too_many_arguments)]
pub fn detect_and_score(
    detector: &mut Detector,
    rgb: &[u8],
    depth_raw: &[u16],
    calibration: &Calibration,
    arm: Option<ArmState<'_>>,
    params: &DetectParams,
    truth: &[TruthBlock],
    hidden: &[bool],
) -> Result<(Vec<Detection>, FrameScore), EvalError> {
    let frame = FrameRef::new(rgb, depth_raw)?;
    let blocks = detector.detect(frame, calibration, arm, params)?;
    let detections: Vec<Detection> = blocks.iter().map(Detection::from).collect();
    let score = score_frame(&detections, truth, hidden, params.block_mm / 2.0);
    Ok((detections, score))
}

/// Which of `truth` (stack tops of `scene`) are hidden, even in part: a point of a 3x3 grid
/// over the top face that the RGB camera, the IR camera or the IR projector cannot see past the
/// arm or another stack (a tall stack leans over its neighbours in the image), or that falls
/// outside either image (a tall stack at the board's edge leans out of the depth image).
/// Scored from the true rig: this is the truth, not the code under test.
pub fn hidden_tops(renderer: &Renderer, scene: &Scene, truth: &[TruthBlock]) -> Vec<bool> {
    let rig = renderer.truth_rig();
    let eyes = [
        rig.rgb.centre_mm(),
        rig.depth.centre_mm(),
        rig.projector_world_mm(),
    ];
    let size = renderer.cell().block_size_mm;
    let mut points = Vec::with_capacity(9 * truth.len());
    for t in truth {
        let z = f64::from(t.layer) * size;
        let (s, c) = t.yaw_rad.sin_cos();
        for i in -1..=1 {
            for j in -1..=1 {
                let (a, b) = (0.45 * size * f64::from(i), 0.45 * size * f64::from(j));
                points.push([t.xy_mm[0] + a * c - b * s, t.xy_mm[1] + a * s + b * c, z]);
            }
        }
    }
    let mut hidden = vec![false; truth.len()];
    let depth_width = (shared_types::FRAME_WIDTH - render::DEPTH_DEAD_COLUMNS) as f64;
    let inside = |p: Option<[f64; 2]>, width: f64| {
        p.is_some_and(|[u, v]| {
            (1.0..width - 1.0).contains(&u)
                && (1.0..shared_types::FRAME_HEIGHT as f64 - 1.0).contains(&v)
        })
    };
    for (k, p) in points.iter().enumerate() {
        if !inside(rig.rgb.project_mm(*p), shared_types::FRAME_WIDTH as f64)
            || !inside(rig.depth.project_mm(*p), depth_width)
        {
            hidden[k / 9] = true;
        }
    }
    for eye in eyes {
        for (k, h) in renderer
            .hidden_from(scene, eye, &points)
            .into_iter()
            .enumerate()
        {
            hidden[k / 9] |= h;
        }
    }
    hidden
}

/// Runs the evaluation. `progress` is told where the run is (the shell prints it or not).
pub fn evaluate_detection(
    cell: &rt_config::CellConfig,
    options: &DetectEvalOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<DetectEvalReport, EvalError> {
    options.check()?;
    let geometry = CellGeometry::from_config(cell)?;
    let params = DetectParams::for_block(cell.blocks().size_mm, cell.board().size_mm);
    let rigs = options.scenes.div_ceil(options.scenes_per_rig);
    let mut master = ChaCha8Rng::seed_from_u64(options.seed);
    let mut buf = Buffers::new();
    let mut totals = Totals::default();
    let mut confusion = Confusion::default();
    let mut reports = Vec::with_capacity(rigs);
    let mut done = 0;
    for rig_index in 0..rigs {
        progress(Progress::Calibrating {
            rig: rig_index,
            rigs,
        });
        let rig_seed: u64 = master.r#gen();
        // Separate streams: the lab's views and training scenes never share a draw with the
        // evaluation's scenes.
        let mut lab_rng = ChaCha8Rng::seed_from_u64(master.r#gen());
        let mut scene_rng = ChaCha8Rng::seed_from_u64(master.r#gen());
        let mut renderer = Renderer::new(Rig::sampled(cell.camera(), rig_seed)?, geometry.clone())?;
        let lab: LabCalibration =
            calibrate_camera(&mut renderer, cell, &options.lab, &mut lab_rng, &mut buf)?;
        let mut detector = Detector::new(lab.colors.clone());
        let scenes = options.scenes_per_rig.min(options.scenes - done);
        let mut rig_totals = Totals::default();
        let mut rig_confusion = Confusion::default();
        for _ in 0..scenes {
            let scene: Scene =
                render::random_scene(&mut scene_rng, &options.scene_options, &geometry)?;
            renderer.render_into(&scene, &mut buf.rgb, &mut buf.depth, scene_rng.r#gen())?;
            let truth = visible_blocks(&scene, geometry.block_size_mm);
            let arm = scene.arm_q_rad.as_ref().map(|q| ArmState {
                arm: cell.arm(),
                q_rad: q,
            });
            let hidden = hidden_tops(&renderer, &scene, &truth);
            let (detections, score) = detect_and_score(
                &mut detector,
                &buf.rgb,
                &buf.depth,
                &lab.calibration,
                arm,
                &params,
                &truth,
                &hidden,
            )?;
            rig_totals.add_scored(&score);
            rig_confusion.add_frame(&detections, &truth, &score);
            done += 1;
            progress(Progress::Scene {
                done,
                total: options.scenes,
            });
        }
        totals.merge(&rig_totals);
        confusion.merge(&rig_confusion);
        let m = lab.calibration.file().registration.m;
        reports.push(RigReport {
            rig: rig_index,
            rig_seed,
            scenes,
            chessboard_views_used: lab.chessboard_views_used,
            intrinsic_rms_px: lab.intrinsic_rms_px,
            fiducials_matched: lab.fiducials_matched,
            training_blocks: lab.training_blocks,
            parallax_px_per_raw: [m[0][2], m[1][2]],
            metrics: rig_totals.metrics(),
            confusion: rig_confusion,
        });
    }
    Ok(DetectEvalReport {
        metrics: totals.metrics(),
        confusion,
        seed: options.seed,
        rigs: reports,
        training: format!(
            "each camera's colour model is learned from {} or more labelled training scenes of its own, drawn apart from the {} scored scenes",
            options.lab.training_scenes, options.scenes
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use render::Block;
    use shared_types::{BlockColor, FRAME_PIXELS, RGB_BYTES};
    use vision::calibration::{
        CALIBRATION_VERSION, CalibrationFile, DepthSection, ExtrinsicSection, HeightModel,
        IntrinsicsSection, RegistrationSection,
    };

    /// A plausible calibration written by hand (camera 940 mm above the board).
    fn calibration() -> Calibration {
        let file = CalibrationFile {
            version: CALIBRATION_VERSION,
            created_utc: "2026-01-01T00:00:00Z".into(),
            method: "test".into(),
            sources: vec![],
            intrinsics: IntrinsicsSection {
                source: "test".into(),
                model: vision::Intrinsics {
                    fx: 523.0,
                    fy: 523.0,
                    cx: 320.0,
                    cy: 240.0,
                    dist: [0.0; 5],
                },
                rms_px: None,
                images_used: 0,
            },
            registration: RegistrationSection {
                source: "test".into(),
                m: [[0.9, 0.0, 0.0, 30.0], [0.0, 0.9, 0.0, 25.0]],
                rms_px: 0.0,
                pairs: 0,
            },
            depth: DepthSection {
                source: "test".into(),
                plane_raw: [0.0, 0.0, 720.0],
                plane_rms_raw: 0.5,
                plane_pixels: 1000,
                height: HeightModel::Tan {
                    a_m: 0.1236,
                    b_raw: 2842.5,
                    c_rad: 1.1863,
                },
                level_rms_mm: None,
            },
            extrinsic: ExtrinsicSection {
                source: "test".into(),
                rvec: [std::f64::consts::PI, 0.0, 0.0],
                tvec_mm: [0.0, 0.0, 940.0],
                rms_px: 0.0,
                rms_mm: 0.0,
                points: 4,
            },
        };
        Calibration::new(file).expect("valid calibration")
    }

    fn detector() -> Detector {
        let samples: Vec<vision::color::LabelledFeatures> = BlockColor::ALL
            .iter()
            .enumerate()
            .map(|(k, &color)| vision::color::LabelledFeatures {
                color,
                rgb: vec![[(k * 30) as u8, 100, 200 - (k * 20) as u8]],
                white: vision::white::NO_WHITE,
            })
            .collect();
        let model = vision::ColorModel::train(&samples, "t".into(), vec![]).expect("model");
        Detector::new(model)
    }

    #[test]
    fn bad_frames_are_typed_errors_not_panics() {
        let cal = calibration();
        let params = DetectParams::for_block(35.0, 608.0);
        let mut det = detector();
        // Wrong sizes.
        let short = detect_and_score(
            &mut det,
            &[0; 10],
            &vec![720; FRAME_PIXELS],
            &cal,
            None,
            &params,
            &[],
            &[],
        );
        assert!(
            matches!(
                short,
                Err(EvalError::Vision(vision::VisionError::ImageFormat { .. }))
            ),
            "{short:?}"
        );
        let short_depth = detect_and_score(
            &mut det,
            &vec![0; RGB_BYTES],
            &[720; 7],
            &cal,
            None,
            &params,
            &[],
            &[],
        );
        assert!(matches!(short_depth, Err(EvalError::Vision(_))));
        // Every depth pixel invalid.
        let blind = detect_and_score(
            &mut det,
            &vec![128; RGB_BYTES],
            &vec![2047; FRAME_PIXELS],
            &cal,
            None,
            &params,
            &[],
            &[],
        );
        let err = blind.expect_err("no depth");
        assert!(err.to_string().contains("no valid depth"), "{err}");
        // A flat empty board: nothing found, nothing wrong.
        let (dets, score) = detect_and_score(
            &mut det,
            &vec![200; RGB_BYTES],
            &vec![720; FRAME_PIXELS],
            &cal,
            None,
            &params,
            &[],
            &[],
        )
        .expect("a valid frame");
        assert!(dets.is_empty());
        assert_eq!((score.detections, score.blocks), (0, 0));
    }

    #[test]
    fn a_tall_stack_hides_its_neighbour_and_lone_blocks_are_seen() {
        let rig = Rig::sampled(&rt_config::CameraConfig::default(), 3).expect("rig");
        let renderer = Renderer::new(rig, CellGeometry::default_cell()).expect("renderer");
        let mut scene = Scene::default();
        // An eight-stack at (200, 200) leans outward in the image over the block just beyond it.
        for layer in 0..8u8 {
            let mut b = Block::resting(
                BlockColor::ALL[usize::from(layer)],
                [200.0, 200.0],
                0.0,
                layer,
                35.0,
            );
            b.stack = 0;
            scene.blocks.push(b);
        }
        let mut near = Block::resting(BlockColor::Red, [245.0, 245.0], 0.0, 0, 35.0);
        near.stack = 1;
        scene.blocks.push(near);
        let mut lone = Block::resting(BlockColor::Blue, [-150.0, -100.0], 0.3, 0, 35.0);
        lone.stack = 2;
        scene.blocks.push(lone);
        let truth = visible_blocks(&scene, 35.0);
        assert_eq!(truth.len(), 3);
        let hidden = hidden_tops(&renderer, &scene, &truth);
        assert_eq!(hidden, vec![false, true, false]);
    }

    #[test]
    fn options_out_of_range_are_refused() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/cell.toml");
        let cell = rt_config::CellConfig::load(&path).expect("the cell config");
        let mut o = DetectEvalOptions::new(0, 1);
        let err = evaluate_detection(&cell, &o, &mut |_| {}).expect_err("0 scenes");
        assert!(err.to_string().contains("scenes = 0"), "{err}");
        o.scenes = 5;
        o.scenes_per_rig = 0;
        assert!(evaluate_detection(&cell, &o, &mut |_| {}).is_err());
    }
}
