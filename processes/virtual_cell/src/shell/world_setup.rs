//! From the flags and the cell file to a settled world. Everything here is input: a failure
//! exits 1 before any port is opened.

use kinematics::JOINTS;
use render::CellGeometry;
use rt_config::CellConfig;
use world::{World, WorldConfig};

use super::RunError;
use crate::cli::Args;
use crate::physics::{SceneChoice, WorldDriver, WorldView, world_scene};

/// How long the blocks may take to come to rest before the cell starts, s of world time.
const SETTLE_S: f64 = 3.0;

/// A world ready to run.
#[derive(Debug)]
pub struct WorldSetup {
    /// The world, settled, on its driver.
    pub driver: WorldDriver,
    /// The scene's name.
    pub name: String,
    /// Its view after settling.
    pub view: WorldView,
    /// `[task] stack_x_mm, stack_y_mm`.
    pub stack_xy_mm: [f64; 2],
}

fn input(e: impl std::fmt::Display) -> RunError {
    RunError::Input(anyhow::anyhow!("{e}"))
}

/// The world of `args` in `cell`, or `None` with `--no-world`: the scene of the flags, the arm
/// at `--start-deg`, settled (blocks at rest; a pre-stacked tower may take a moment).
pub fn prepare(args: &Args, cell: &CellConfig) -> Result<Option<WorldSetup>, RunError> {
    if args.no_world {
        return Ok(None);
    }
    let where_ = cell.path().display().to_string();
    let mut config = WorldConfig::from_cell(cell).map_err(|e| input(format!("{where_}: {e}")))?;
    let start_deg = args.start_deg.unwrap_or([0.0; JOINTS]);
    config.start_joints_rad = start_deg.map(f64::to_radians);
    config.arm = args.true_arm(cell).map_err(input)?;
    let mut geometry =
        CellGeometry::from_config(cell).map_err(|e| input(format!("{where_}: {e}")))?;
    geometry.arm = config.arm.clone();
    let choice = match (&args.scene, args.scene_seed) {
        (Some(path), _) => SceneChoice::File(path),
        (None, Some(seed)) => SceneChoice::Random {
            seed,
            pre_stacked: args.pre_stacked,
            distractors: args.distractors.unwrap_or(0),
        },
        (None, None) => SceneChoice::Default,
    };
    let scene = world_scene(choice, &config, &geometry).map_err(input)?;
    let mut world =
        World::new(&config, &scene.scene).map_err(|e| input(format!("{}: {e}", scene.name)))?;
    let settled = world
        .settle(SETTLE_S)
        .map_err(|e| input(format!("{}: {e}", scene.name)))?;
    if !settled {
        tracing::warn!(scene = %scene.name, "world: not every block came to rest in {SETTLE_S} s");
    }
    let start = world.time_s();
    let driver = WorldDriver::new(world);
    let mut view = WorldView::default();
    driver.write_view(&mut view);
    tracing::info!(
        scene = %scene.name,
        blocks = view.blocks.len(),
        settled_in_s = format!("{start:.3}"),
        "world: built"
    );
    Ok(Some(WorldSetup {
        driver,
        name: scene.name,
        view,
        stack_xy_mm: [cell.task().stack_x_mm, cell.task().stack_y_mm],
    }))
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
    fn the_flags_choose_the_scene_and_the_world_starts_settled() {
        let cell = cell();
        assert!(prepare(&args(&["--no-world"]), &cell).unwrap().is_none());
        let w = prepare(&args(&[]), &cell).unwrap().unwrap();
        assert_eq!(w.name, "default layout");
        assert_eq!(w.view.blocks.len(), 8);
        assert!(w.view.blocks.iter().all(|b| b.at_rest));
        // The stack the world reports is the cell's.
        let task = cell.task();
        assert_eq!(w.stack_xy_mm, [task.stack_x_mm, task.stack_y_mm]);
        let w = prepare(
            &args(&["--scene-seed", "11", "--pre-stacked", "--distractors", "2"]),
            &cell,
        )
        .unwrap()
        .unwrap();
        assert_eq!(w.view.blocks.len(), 10);
        assert!(w.view.blocks.iter().any(|b| b.centre_mm[2] > 40.0));
        assert!(w.view.blocks.iter().all(|b| b.tilt_rad < 0.05));
        let e = prepare(&args(&["--scene-seed", "1", "--distractors", "30"]), &cell).unwrap_err();
        assert_eq!(e.exit_code(), 1);
        assert!(e.to_string().contains("--scene-seed 1"), "{e}");
        let e = prepare(&args(&["--scene", "/nonexistent/s.toml"]), &cell).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/s.toml"), "{e}");
    }
}
