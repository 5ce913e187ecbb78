//! Blocks on the board: resting, stacking, toppling, falling, knocked by the arm.

// Test helpers outside #[test] functions unwrap too: a failed setup is a failed test.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use shared_types::BlockColor;
use world::{KnockCause, Scene, SceneOptions, World, WorldConfig, WorldEvent};

#[test]
fn blocks_rest_on_the_board_without_drift() {
    let config = WorldConfig::default_cell();
    let scene = Scene::random(3, &SceneOptions::default(), &config).unwrap();
    let mut world = World::new(&config, &scene).unwrap();
    assert!(world.settle(1.0).unwrap(), "the scene never settled");
    let before: Vec<_> = world.blocks().collect();
    let events = wait(&mut world, 1.0, false);
    assert!(events.is_empty(), "{events:?}");
    for (a, b) in before.iter().zip(world.blocks()) {
        let d = (0..3)
            .map(|i| (a.centre_mm[i] - b.centre_mm[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(d < 0.1, "block {} drifted {d} mm", a.id);
        assert!(
            (b.centre_mm[2] - SIZE / 2.0).abs() < 0.2,
            "{:?}",
            b.centre_mm
        );
        assert!(b.at_rest && b.tilt_rad < 1e-3);
    }
}

#[test]
fn a_stack_of_eight_aligned_blocks_stands() {
    let blocks = BlockColor::ALL
        .iter()
        .enumerate()
        .map(|(layer, &c)| block(c, 150.0, 0.0, layer, 0.1))
        .collect();
    let mut world = world_with(blocks, [0.0; 6]);
    assert!(world.settle(1.0).unwrap());
    let events = wait(&mut world, 2.0, false);
    assert!(knocked(&events).is_empty(), "{events:?}");
    let stack = world.stack_at(150.0, 0.0);
    assert_eq!(stack.colors(), BlockColor::ALL.to_vec());
    assert!(stack.max_misalignment_mm() < 0.5, "{stack:?}");
    let top = world.block(7).unwrap();
    assert!((top.top_mm[2] - 8.0 * SIZE).abs() < 1.0, "{:?}", top.top_mm);
}

#[test]
fn a_block_offset_by_sixty_percent_topples_and_thirty_percent_stands() {
    for (offset, stands) in [(0.6 * SIZE, false), (0.3 * SIZE, true)] {
        let blocks = vec![
            block(BlockColor::Black, 150.0, 0.0, 0, 0.0),
            block(BlockColor::Red, 150.0, 0.0, 1, 0.0),
            block(BlockColor::Orange, 150.0 + offset, 0.0, 2, 0.0),
        ];
        let mut world = world_with(blocks, [0.0; 6]);
        wait(&mut world, 1.5, false);
        let stack = world.stack_at(150.0, 0.0);
        assert_eq!(
            stack.layers.len() == 3,
            stands,
            "offset {offset}: {stack:?}"
        );
        let top = world.block(2).unwrap();
        if stands {
            assert!((top.centre_mm[2] - 2.5 * SIZE).abs() < 0.5);
            assert!(
                (stack.layers[2].offset_mm - offset).abs() < 1.0,
                "{stack:?}"
            );
            assert!((stack.max_misalignment_mm() - offset).abs() < 1.0);
        } else {
            assert!(top.centre_mm[2] < 2.0 * SIZE, "{:?}", top.centre_mm);
        }
    }
}

#[test]
fn a_block_released_above_the_board_falls_and_lands() {
    let mut spec = block(BlockColor::Green, 120.0, -80.0, 0, 0.3);
    spec.centre_mm[2] += 50.0;
    let mut world =
        World::new(&WorldConfig::default_cell(), &Scene { blocks: vec![spec] }).unwrap();
    // Free fall of 50 mm takes 0.1 s.
    wait(&mut world, 0.08, false);
    assert!(world.block(0).unwrap().centre_mm[2] > SIZE / 2.0 + 5.0);
    assert!(world.settle(2.0).unwrap());
    let b = world.block(0).unwrap();
    assert!(
        (b.centre_mm[2] - SIZE / 2.0).abs() < 0.2,
        "{:?}",
        b.centre_mm
    );
    assert!((b.centre_mm[0] - 120.0).abs() < 1.0 && (b.centre_mm[1] + 80.0).abs() < 1.0);
    assert!(b.tilt_rad < 0.01);
}

#[test]
fn the_arm_sweeping_through_a_block_knocks_it() {
    let blocks = vec![
        block(BlockColor::Blue, 170.0, 0.0, 0, 0.0),
        block(BlockColor::Pink, -150.0, 100.0, 0, 0.0),
    ];
    let mut world = world_with(blocks, [0.0; 6]);
    let r = 170.0;
    let start = top_down(
        &world,
        [r * (-0.6f64).cos(), r * (-0.6f64).sin(), 15.0],
        -0.6,
        &[0.0; 6],
    );
    move_to(&mut world, &start, 1.0, false);
    assert!(world.settle(1.0).unwrap());
    assert_eq!(world.counts().knocked, 0);
    let mut end = start;
    end[0] += 1.2;
    let events = move_to(&mut world, &end, 0.8, false);
    let hits: Vec<_> = events
        .iter()
        .filter(|e| {
            matches!(
                e,
                WorldEvent::Knocked {
                    id: 0,
                    cause: KnockCause::Arm,
                    ..
                }
            )
        })
        .collect();
    assert_eq!(hits.len(), 1, "{events:?}");
    assert_eq!(knocked(&events), vec![0], "only the block in the way");
    let b = world.block(0).unwrap();
    let moved = (b.centre_mm[0] - 170.0).hypot(b.centre_mm[1]);
    assert!(moved > 10.0, "{:?}", b.centre_mm);
}

#[test]
fn the_cup_coming_down_low_on_a_face_nudges_that_block_and_knocks_nothing() {
    let blocks = vec![block(BlockColor::Green, 170.0, 0.0, 0, 0.0)];
    let mut world = world_with(blocks, [0.0; 6]);
    let above = top_down(&world, [170.0, 0.0, SIZE + 4.0], 0.0, &[0.0; 6]);
    move_to(&mut world, &above, 1.0, false);
    assert!(world.settle(1.0).unwrap());
    // Pressed past the lip into the top face, then dragged along it (an arm off its table
    // comes down low and askew): the cup's rim tips the block.
    let pressed = top_down(&world, [170.0, 0.0, SIZE - 4.0], 0.0, &above);
    let mut events = move_to(&mut world, &pressed, 0.5, false);
    let dragged = top_down(&world, [178.0, 0.0, SIZE - 4.0], 0.0, &pressed);
    events.extend(move_to(&mut world, &dragged, 1.0, false));
    let b = world.block(0).unwrap();
    assert!(
        b.tilt_rad > 0.09,
        "the block was pushed over a little: {b:?}"
    );
    assert!(
        events.iter().any(|e| matches!(
            e,
            WorldEvent::Knocked {
                id: 0,
                cause: KnockCause::Picking,
                ..
            }
        )),
        "{events:?}"
    );
    assert_eq!(world.counts().knocked, 0, "{events:?}");
    assert!(world.counts().nudged >= 1);
}

#[test]
fn a_block_pushed_off_a_tower_by_the_arm_knocks_the_one_below() {
    let blocks = vec![
        block(BlockColor::Black, 170.0, 0.0, 0, 0.0),
        block(BlockColor::Red, 170.0, 0.0, 1, 0.0),
        block(BlockColor::Orange, 170.0, 0.0, 2, 0.0),
        block(BlockColor::Yellow, 170.0, 45.0, 0, 0.0),
    ];
    let mut world = world_with(blocks, [0.0; 6]);
    // The cup at the top block's height, beside it on the -y side, sweeping slowly towards +y.
    let r = 170.0;
    let a = -0.45f64;
    let start = top_down(
        &world,
        [r * a.cos(), r * a.sin(), 2.0 * SIZE + 12.0],
        a,
        &[0.0; 6],
    );
    move_to(&mut world, &start, 1.0, false);
    assert!(world.settle(1.0).unwrap());
    let mut end = start;
    end[0] += 0.6;
    let mut events = move_to(&mut world, &end, 2.0, false);
    events.extend(wait(&mut world, 1.0, false));
    let cause = |id: usize| {
        events.iter().find_map(|e| match e {
            WorldEvent::Knocked { id: i, cause, .. } if *i == id => Some(*cause),
            _ => None,
        })
    };
    assert_eq!(cause(2), Some(KnockCause::Arm), "{events:?}");
    // The block pushed off drags the one below with it: knocked by a block, not by the arm.
    assert_eq!(cause(1), Some(KnockCause::Block(2)), "{events:?}");
    assert!(world.stack_at(170.0, 0.0).layers.len() < 3);
}
