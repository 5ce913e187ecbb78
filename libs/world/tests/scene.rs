//! Random scenes: valid, reachable, clear of the task areas, seeded; the config of the cell file.

// Test helpers outside #[test] functions unwrap too: a failed setup is a failed test.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use kinematics::{grasp, ik};
use rt_config::CellConfig;
use shared_types::BlockColor;
use world::{Scene, SceneOptions, World, WorldConfig, WorldError};

fn cell_config() -> WorldConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/cell.toml");
    WorldConfig::from_cell(&CellConfig::load(path).unwrap()).unwrap()
}

fn check_scene(scene: &Scene, config: &WorldConfig, options: &SceneOptions) {
    scene.validate(config).unwrap();
    let size = config.block_size_mm;
    assert_eq!(scene.blocks.len(), 8 + options.distractors);
    for color in BlockColor::ALL {
        let n = scene.blocks.iter().filter(|b| b.color == color).count();
        assert!(n >= 1, "{color:?} missing");
    }
    let [sx, sy] = config.stack_xy_mm;
    let [x0, x1, y0, y1] = config.buffer_mm;
    let mut tallest = 0;
    for b in &scene.blocks {
        let [x, y, z] = b.centre_mm;
        let r = x.hypot(y);
        assert!(
            (config.reach_min_mm..=config.reach_max_mm).contains(&r),
            "{r}"
        );
        assert!(
            (x - sx).hypot(y - sy) > 1.5 * size + size / 2.0,
            "{x} {y} on the stack site"
        );
        // The footprint (half diagonal size / sqrt 2) stays out of the buffer rectangle.
        let g = size / 2f64.sqrt();
        assert!(
            !(x > x0 - g && x < x1 + g && y > y0 - g && y < y1 + g),
            "{x} {y} in the buffer"
        );
        assert!((-std::f64::consts::FRAC_PI_4..std::f64::consts::FRAC_PI_4).contains(&b.yaw_rad));
        let layer = (z / size - 0.5).round() as usize;
        assert!((z - (layer as f64 + 0.5) * size).abs() < 1e-9);
        tallest = tallest.max(layer + 1);
        if layer > 0 {
            // Stacked exactly on a block below.
            assert!(scene.blocks.iter().any(|o| o.centre_mm[0] == x
                && o.centre_mm[1] == y
                && (o.centre_mm[2] - (z - size)).abs() < 1e-9));
        }
        if options.top_down_reachable {
            let top = [x, y, z + size / 2.0];
            assert!(
                grasp::top_down_quarter_turns(top, b.yaw_rad)
                    .iter()
                    .any(|p| ik::solve(&config.arm, p, &[0.0; 6]).is_ok())
            );
            // ... by an arm whose elbow stays off the column (beside it or above its top).
            let elbow_clear = grasp::top_down_quarter_turns(top, b.yaw_rad)
                .iter()
                .filter_map(|p| ik::solve(&config.arm, p, &[0.0; 6]).ok())
                .any(|solutions| {
                    solutions.iter().any(|sol| {
                        let frames = config
                            .arm
                            .fk_frames(kinematics::FrameSet::Upright, &sol.q_rad);
                        let e = frames.frames[2].translation_mm;
                        (e.x - x).hypot(e.y - y) >= 30.0 + size / 2f64.sqrt()
                            || e.z >= top[2] + 30.0
                    })
                });
            assert!(
                elbow_clear,
                "{x} {y} {z}: only a folded elbow reaches its top"
            );
        }
    }
    assert!(tallest <= options.max_stack);
    if options.pre_stacked && options.max_stack >= 2 {
        assert!(tallest >= 2);
    } else {
        assert_eq!(tallest, 1);
    }
}

#[test]
fn random_scenes_are_valid_reachable_and_leave_the_task_areas_free() {
    let config = cell_config();
    for seed in 0..40 {
        for options in [
            SceneOptions::default(),
            SceneOptions {
                pre_stacked: true,
                ..SceneOptions::default()
            },
            SceneOptions {
                pre_stacked: true,
                max_stack: 2,
                distractors: 4,
                ..SceneOptions::default()
            },
            SceneOptions {
                distractors: 3,
                top_down_reachable: false,
                ..SceneOptions::default()
            },
        ] {
            let scene = Scene::random(seed, &options, &config).unwrap();
            check_scene(&scene, &config, &options);
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_scene_and_another_seed_another() {
    let config = WorldConfig::default_cell();
    let options = SceneOptions {
        pre_stacked: true,
        distractors: 2,
        ..SceneOptions::default()
    };
    let a = Scene::random(5, &options, &config).unwrap();
    assert_eq!(a, Scene::random(5, &options, &config).unwrap());
    assert_ne!(a, Scene::random(6, &options, &config).unwrap());
}

#[test]
fn random_pre_stacked_scenes_settle_without_knocks() {
    let config = cell_config();
    let options = SceneOptions {
        pre_stacked: true,
        distractors: 2,
        ..SceneOptions::default()
    };
    for seed in 0..4 {
        let scene = Scene::random(seed, &options, &config).unwrap();
        let mut world = World::new(&config, &scene).unwrap();
        assert!(world.settle(1.0).unwrap(), "seed {seed}");
        assert_eq!(world.counts().knocked, 0);
        for b in world.blocks() {
            let spec = scene.blocks[b.id];
            let d = (0..3)
                .map(|i| (b.centre_mm[i] - spec.centre_mm[i]).powi(2))
                .sum::<f64>();
            assert!(
                d.sqrt() < 0.5,
                "seed {seed} block {} moved {}",
                b.id,
                d.sqrt()
            );
        }
    }
}

#[test]
fn bad_scenes_options_and_inputs_are_refused_by_name() {
    let config = WorldConfig::default_cell();
    let bad = SceneOptions {
        max_stack: 4,
        ..SceneOptions::default()
    };
    assert!(matches!(
        Scene::random(1, &bad, &config),
        Err(WorldError::BadOption {
            what: "max_stack",
            ..
        })
    ));
    let mut scene = Scene::random(1, &SceneOptions::default(), &config).unwrap();
    scene.blocks[3].centre_mm[0] = f64::NAN;
    assert!(matches!(
        World::new(&config, &scene),
        Err(WorldError::BadBlock { index: 3, .. })
    ));
    let mut scene = Scene::random(1, &SceneOptions::default(), &config).unwrap();
    scene.blocks[5].centre_mm = scene.blocks[2].centre_mm;
    assert!(matches!(
        World::new(&config, &scene),
        Err(WorldError::Overlap {
            first: 2,
            second: 5
        })
    ));
    let mut world = World::new(&config, &Scene::default()).unwrap();
    assert!(matches!(
        world.step(0.0, &[0.0; 6], false),
        Err(WorldError::BadInput { what: "dt_s", .. })
    ));
    assert!(matches!(
        world.step(1e-3, &[0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0], false),
        Err(WorldError::BadInput {
            what: "joints_rad",
            ..
        })
    ));
    let mut broken = config.clone();
    broken.block_mass_g = -1.0;
    assert!(matches!(
        World::new(&broken, &Scene::default()),
        Err(WorldError::BadConfig {
            what: "block_mass_g",
            ..
        })
    ));
}
