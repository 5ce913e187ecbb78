//! From the flags and the cell file to a ready camera: the hidden rig, the renderer, the block
//! source, the light and the chessboard. Everything here is input: a failure exits 1 before any
//! port is opened.

use std::fmt::Write as _;

use kinematics::Se3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use render::{CellGeometry, Lighting, Renderer, Rig, SceneOptions, random_lighting, random_scene};
use rt_config::CellConfig;

use super::RunError;
use crate::camera::{CameraCore, SceneSource, StaticBlocks, default_layout, load_scene_file};
use crate::cli::Args;
use crate::physics::{SharedView, WorldSource};

/// Mixed into `--seed` for the light, so the rig's and the light's draws are unrelated.
const LIGHT_SEED: u64 = 0x4c49_4748_5453_4545;

/// A camera ready to run.
#[derive(Debug)]
pub struct CameraSetup {
    /// The renderer of the hidden rig.
    pub renderer: Renderer,
    /// Scene assembly.
    pub core: CameraCore,
    /// Frame period, ns.
    pub period_ns: u64,
    /// What `--write-truth` writes: the rig and the scene at start.
    pub truth_text: String,
}

fn input(e: impl std::fmt::Display) -> RunError {
    RunError::Input(anyhow::anyhow!("{e}"))
}

/// The rigid-body world the camera draws: the scene's name and the world thread's view.
#[derive(Debug, Clone)]
pub struct WorldFeed {
    /// The scene's name, for the logs.
    pub name: String,
    /// The world thread's latest view.
    pub view: SharedView,
}

/// The camera of `args` in `cell`, or `None` with `--no-camera`. With `world` it draws the
/// world's blocks; without (`--no-world`) the static blocks of the flags.
pub fn prepare(
    args: &Args,
    cell: &CellConfig,
    world: Option<&WorldFeed>,
) -> Result<Option<CameraSetup>, RunError> {
    if args.no_camera {
        return Ok(None);
    }
    let where_ = cell.path().display().to_string();
    let mut geometry =
        CellGeometry::from_config(cell).map_err(|e| input(format!("{where_}: {e}")))?;
    // The camera sees the true arm.
    geometry.arm = args.true_arm(cell).map_err(input)?;
    let rig =
        Rig::sampled(cell.camera(), args.seed).map_err(|e| input(format!("{where_}: {e}")))?;
    let renderer =
        Renderer::new(rig, geometry.clone()).map_err(|e| input(format!("{where_}: {e}")))?;
    let mut lighting = random_lighting(&mut ChaCha8Rng::seed_from_u64(args.seed ^ LIGHT_SEED));
    let source: Box<dyn SceneSource> = if let Some(feed) = world {
        Box::new(WorldSource::new(
            feed.name.clone(),
            feed.view.clone(),
            geometry.block_size_mm,
            // Each cube's paint: from the scene's seed (the default layout's: the cell's).
            args.scene_seed.unwrap_or(args.seed),
        ))
    } else if let Some(path) = &args.scene {
        let blocks = load_scene_file(path, &geometry).map_err(input)?;
        Box::new(StaticBlocks::new(
            format!("scene file {}", path.display()),
            blocks,
        ))
    } else if let Some(seed) = args.scene_seed {
        let mut options = SceneOptions {
            // The arm in the frames is the cell's own.
            arm_probability: 0.0,
            ..SceneOptions::default()
        };
        if let Some(n) = args.scene_blocks {
            if !(1..=shared_types::MAX_BLOCKS).contains(&n) {
                return Err(input(format!("--scene-blocks {n}: 1..=64 blocks")));
            }
            options.min_blocks = n;
            options.max_blocks = n;
        }
        let scene = random_scene(&mut ChaCha8Rng::seed_from_u64(seed), &options, &geometry)
            .map_err(|e| input(format!("--scene-seed {seed}: {e}")))?;
        // The random scene's own light: the same seed shows the same scene as render_scene.
        lighting = scene.lighting;
        Box::new(StaticBlocks::new(
            format!("random scene {seed}"),
            scene.blocks,
        ))
    } else {
        Box::new(StaticBlocks::new(
            "default layout",
            default_layout(geometry.block_size_mm),
        ))
    };
    lighting.check().map_err(input)?;
    let chessboard = args.chessboard.map(|[x, y, z, roll, pitch, yaw]| {
        Se3::from_position_rpy(
            [x, y, z],
            [roll.to_radians(), pitch.to_radians(), yaw.to_radians()],
        )
    });
    let rate_hz = u64::from(cell.camera().rate_hz.max(1));
    let mut core = CameraCore::new(source, lighting, chessboard);
    let truth_text = truth_text(&renderer, &mut core, lighting, args);
    Ok(Some(CameraSetup {
        renderer,
        core,
        period_ns: 1_000_000_000 / rate_hz,
        truth_text,
    }))
}

/// The hidden rig and the scene at start, as text (Rust debug notation).
fn truth_text(
    renderer: &Renderer,
    core: &mut CameraCore,
    lighting: Lighting,
    args: &Args,
) -> String {
    let mut text = format!(
        "# virtual_cell --write-truth: the hidden camera and the scene at start (--seed {};\n\
         # with the world: after it settled).\n\
         # For evaluation debugging only; nothing under test may read this file.\n\
         source: {}\nlighting: {lighting:?}\nchessboard: {:?}\n",
        args.seed,
        core.source_name(),
        args.chessboard
    );
    let scene = core.scene_at(0, &super::CellSnapshot::default());
    for b in &scene.blocks {
        let _ = writeln!(
            text,
            "block {} stack {} layer {} centre_mm {:.3} {:.3} {:.3} yaw_deg {:.3}",
            b.color.name(),
            b.stack,
            b.layer,
            b.centre_mm[0],
            b.centre_mm[1],
            b.centre_mm[2],
            b.yaw_rad.to_degrees()
        );
    }
    let _ = writeln!(text, "rig: {:#?}", renderer.truth_rig());
    let arm = args.arm_seed().map(world::hidden_arm_errors);
    let _ = writeln!(text, "arm errors (None: no --hidden-arm): {arm:#?}");
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn cell() -> CellConfig {
        CellConfig::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/cell.toml"
        ))
        .unwrap()
    }

    fn args(extra: &[&str]) -> Args {
        let mut v = vec!["virtual_cell", "--run-dir", "/tmp/unused"];
        v.extend_from_slice(extra);
        Args::try_parse_from(v).unwrap()
    }

    #[test]
    fn the_sources_follow_the_flags() {
        let cell = cell();
        assert!(
            prepare(&args(&["--no-camera"]), &cell, None)
                .unwrap()
                .is_none()
        );
        let s = prepare(&args(&[]), &cell, None).unwrap().unwrap();
        assert_eq!(s.core.source_name(), "default layout");
        assert_eq!(s.period_ns, 1_000_000_000 / 30);
        assert!(s.truth_text.contains("block black") && s.truth_text.contains("rig: Rig"));
        let mut s = prepare(
            &args(&["--no-world", "--scene-seed", "3", "--scene-blocks", "5"]),
            &cell,
            None,
        )
        .unwrap()
        .unwrap();
        assert_eq!(s.core.source_name(), "random scene 3");
        let snap = crate::shell::CellSnapshot::default();
        assert_eq!(s.core.scene_at(0, &snap).blocks.len(), 5);
        let s = prepare(&args(&["--chessboard", "0,0,100,0,0,0"]), &cell, None)
            .unwrap()
            .unwrap();
        assert!(s.truth_text.contains("chessboard: Some"));
        // The rig comes from --seed.
        // With the world: its view, named by the world's scene.
        let feed = WorldFeed {
            name: "world scene 4".into(),
            view: std::sync::Arc::new(std::sync::Mutex::new(crate::physics::WorldView {
                time_ns: 77,
                ..Default::default()
            })),
        };
        let mut w = prepare(&args(&[]), &cell, Some(&feed)).unwrap().unwrap();
        assert_eq!(w.core.source_name(), "world scene 4");
        w.core
            .scene_at(1_000, &crate::shell::CellSnapshot::default());
        assert_eq!(w.core.stamp_ns(), 77);
        let a = prepare(&args(&["--seed", "1"]), &cell, None)
            .unwrap()
            .unwrap();
        let b = prepare(&args(&["--seed", "2"]), &cell, None)
            .unwrap()
            .unwrap();
        assert_ne!(a.renderer.truth_rig(), b.renderer.truth_rig());
    }

    #[test]
    fn bad_scene_input_is_an_input_error() {
        let cell = cell();
        let e = prepare(&args(&["--scene", "/nonexistent/s.toml"]), &cell, None).unwrap_err();
        assert_eq!(e.exit_code(), 1);
        assert!(e.to_string().contains("/nonexistent/s.toml"), "{e}");
        let e = prepare(
            &args(&["--no-world", "--scene-seed", "1", "--scene-blocks", "0"]),
            &cell,
            None,
        )
        .unwrap_err();
        assert!(e.to_string().contains("--scene-blocks 0"), "{e}");
    }
}
