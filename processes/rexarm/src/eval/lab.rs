//! The lab's calibration of one hidden camera, from rendered frames only (never from the
//! renderer's true parameters): chessboard views for the intrinsics, one frame of the empty
//! board for the automatic calibration (plane, registration, pose from the fiducial discs), the
//! chessboard held flat at several heights for the registration's parallax, and a colour model
//! learned from labelled training scenes (labels from those scenes' truth, as a lab labels
//! samples by hand).

use kinematics::Se3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use render::{Renderer, Scene, SceneOptions};
use shared_types::{FRAME_PIXELS, RGB_BYTES};
use vision::calibration::IntrinsicsSection;
use vision::color::LabelledFeatures;
use vision::labels::LabelledBlock;
use vision::{Calibration, ColorModel, FrameRef};

use super::EvalError;
use super::truth::visible_blocks;

/// How much calibration the lab does per camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabPlan {
    /// Chessboard views rendered for the intrinsics.
    pub chessboard_views: usize,
    /// Chessboard views held flat at several heights for the registration's parallax.
    pub height_views: usize,
    /// Labelled training scenes for the colour model (never the evaluation's scenes).
    pub training_scenes: usize,
}

impl Default for LabPlan {
    fn default() -> Self {
        Self {
            chessboard_views: 14,
            height_views: 12,
            training_scenes: 12,
        }
    }
}

/// What the lab found for one camera.
#[derive(Debug, Clone)]
pub struct LabCalibration {
    /// The calibration the detector uses.
    pub calibration: Calibration,
    /// The colour model learned for this camera.
    pub colors: ColorModel,
    /// Chessboard views in which the whole pattern was found.
    pub chessboard_views_used: u32,
    /// RMS of the intrinsic fit, px.
    pub intrinsic_rms_px: f64,
    /// Reference discs matched by the automatic calibration.
    pub fiducials_matched: usize,
    /// Labelled blocks the colour model was learned from.
    pub training_blocks: usize,
}

/// Frame buffers the lab and the evaluation render into.
#[derive(Debug, Clone)]
pub struct Buffers {
    /// RGB, 640x480x3.
    pub rgb: Vec<u8>,
    /// Raw disparity, 640x480.
    pub depth: Vec<u16>,
}

impl Default for Buffers {
    fn default() -> Self {
        Self::new()
    }
}

impl Buffers {
    /// Zeroed buffers of a frame's size.
    pub fn new() -> Self {
        Self {
            rgb: vec![0; RGB_BYTES],
            depth: vec![0; FRAME_PIXELS],
        }
    }

    /// The frame view (checked).
    pub fn frame(&self) -> Result<FrameRef<'_>, EvalError> {
        Ok(FrameRef::new(&self.rgb, &self.depth)?)
    }
}

/// A chessboard pose for the intrinsic views: anywhere over the board's middle, 60..300 mm up,
/// tilted up to ~30 degrees, turned any way.
fn intrinsic_pose(rng: &mut ChaCha8Rng) -> Se3 {
    let p = [
        rng.gen_range(-140.0..140.0),
        rng.gen_range(-100.0..100.0),
        rng.gen_range(60.0..300.0),
    ];
    let a = [
        rng.gen_range(-0.5..0.5),
        rng.gen_range(-0.5..0.5),
        rng.gen_range(-3.1..3.1),
    ];
    Se3::from_position_rpy(p, a)
}

/// Calibrates the camera of `renderer` as a lab would, with `rng` choosing poses and scenes.
pub fn calibrate_camera(
    renderer: &mut Renderer,
    cell: &rt_config::CellConfig,
    plan: &LabPlan,
    rng: &mut ChaCha8Rng,
    buf: &mut Buffers,
) -> Result<LabCalibration, EvalError> {
    let geometry = calibrate_geometry(renderer, cell, plan, rng, buf)?;
    // 4. The colour model from labelled training scenes.
    let (colors, training_blocks) = learn_colors(renderer, plan, rng, buf)?;
    Ok(LabCalibration {
        calibration: geometry.calibration,
        colors,
        chessboard_views_used: geometry.chessboard_views_used,
        intrinsic_rms_px: geometry.intrinsic_rms_px,
        fiducials_matched: geometry.fiducials_matched,
        training_blocks,
    })
}

/// What the lab's geometric calibration found for one camera.
#[derive(Debug, Clone)]
pub struct LabGeometry {
    /// The calibration the detector uses.
    pub calibration: Calibration,
    /// Chessboard views in which the whole pattern was found.
    pub chessboard_views_used: u32,
    /// RMS of the intrinsic fit, px.
    pub intrinsic_rms_px: f64,
    /// Reference discs matched by the automatic calibration.
    pub fiducials_matched: usize,
}

/// Steps 1 to 3 of [`calibrate_camera`], the colour model left out: the intrinsics from
/// chessboard views, the automatic calibration on the empty board, the registration's parallax
/// from the chessboard held flat at several heights.
pub fn calibrate_geometry(
    renderer: &mut Renderer,
    cell: &rt_config::CellConfig,
    plan: &LabPlan,
    rng: &mut ChaCha8Rng,
    buf: &mut Buffers,
) -> Result<LabGeometry, EvalError> {
    // 1. Intrinsics from chessboard views.
    let mut views: Vec<Vec<u8>> = Vec::with_capacity(plan.chessboard_views);
    for _ in 0..plan.chessboard_views {
        let scene = Scene {
            chessboard: Some(intrinsic_pose(rng)),
            ..Scene::default()
        };
        renderer.render_into(&scene, &mut buf.rgb, &mut buf.depth, rng.r#gen())?;
        views.push(buf.rgb.clone());
    }
    let refs: Vec<&[u8]> = views.iter().map(Vec::as_slice).collect();
    let intr = vision::intrinsic::calibrate_chessboard_rgb(
        &refs,
        shared_types::FRAME_WIDTH,
        shared_types::FRAME_HEIGHT,
        (
            render::CHESSBOARD_CORNERS_X as u32,
            render::CHESSBOARD_CORNERS_Y as u32,
        ),
        render::CHESSBOARD_SQUARE_MM,
    )?;
    let intrinsics = IntrinsicsSection {
        source: format!(
            "chessboard 8x6 x 25.6 mm: {} of {} rendered views",
            intr.images_used, intr.images_given
        ),
        model: intr.intrinsics(),
        rms_px: Some(intr.rms_px),
        images_used: intr.images_used,
    };
    // 2. The empty board (fiducial discs) under the nominal light.
    renderer.render_into(&Scene::default(), &mut buf.rgb, &mut buf.depth, rng.r#gen())?;
    let inputs = vision::auto::AutoInputs::from_config(
        cell,
        Some(intrinsics),
        None,
        "2026-01-01T00:00:00Z".into(),
        vec!["rendered: the empty board".into()],
    );
    let (calibration, report) = vision::auto::auto_calibrate(buf.frame()?, &inputs)?;
    // 3. The registration's parallax from the chessboard held flat at several heights.
    let calibration = super::parallax::refine(renderer, &calibration, &report, plan, rng, buf)?;
    Ok(LabGeometry {
        calibration,
        chessboard_views_used: intr.images_used,
        intrinsic_rms_px: intr.rms_px,
        fiducials_matched: report.fiducials_matched,
    })
}

/// Renders `plan.training_scenes` random scenes and learns the colour model from every visible
/// block, labelled where the truth puts its top face in the image.
fn learn_colors(
    renderer: &mut Renderer,
    plan: &LabPlan,
    rng: &mut ChaCha8Rng,
    buf: &mut Buffers,
) -> Result<(ColorModel, usize), EvalError> {
    let options = SceneOptions {
        min_blocks: 8,
        max_blocks: 16,
        arm_probability: 0.0,
        ..SceneOptions::default()
    };
    let mut samples: Vec<LabelledFeatures> = Vec::new();
    let mut seen = [false; 8];
    let mut scenes = 0;
    // Enough scenes that every colour has been labelled (a lab labels until it has them all).
    while scenes < plan.training_scenes || (!seen.iter().all(|&s| s) && scenes < 100) {
        scenes += 1;
        let scene = render::random_scene(rng, &options, renderer.cell())?;
        renderer.render_into(&scene, &mut buf.rgb, &mut buf.depth, rng.r#gen())?;
        let frame = buf.frame()?;
        for t in visible_blocks(&scene, renderer.cell().block_size_mm) {
            let z = f64::from(t.layer) * renderer.cell().block_size_mm;
            let Some([u, v]) = renderer
                .truth_rig()
                .rgb
                .project_mm([t.xy_mm[0], t.xy_mm[1], z])
            else {
                continue;
            };
            let label = LabelledBlock {
                color: t.color.name().to_owned(),
                u_px: u,
                v_px: v,
                layer: t.layer,
            };
            samples.push(vision::labels::sample_block(frame, &label)?);
            seen[usize::from(t.color.code())] = true;
        }
    }
    let n = samples.len();
    let model = ColorModel::train(
        &samples,
        "2026-01-01T00:00:00Z".into(),
        vec![format!("{scenes} labelled rendered training scenes")],
    )?;
    Ok((model, n))
}
