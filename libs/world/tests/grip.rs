//! The suction cup: grasp, lift, carry, release, drop; and determinism of the whole.

// Test helpers outside #[test] functions unwrap too: a failed setup is a failed test.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use kinematics::Joints;
use shared_types::BlockColor;
use world::{DropReason, Scene, SceneOptions, World, WorldConfig, WorldEvent};

const BLOCK_XY: [f64; 2] = [160.0, 60.0];
const YAW: f64 = 0.2;

/// A world with one block at `BLOCK_XY` and a neighbour, settled, the cup 50 mm above the block.
fn ready() -> (World, Joints) {
    let blocks = vec![
        block(BlockColor::Yellow, BLOCK_XY[0], BLOCK_XY[1], 0, YAW),
        block(BlockColor::Violet, 100.0, -150.0, 0, 0.0),
    ];
    let mut world = world_with(blocks, [0.0; 6]);
    let above = top_down(
        &world,
        [BLOCK_XY[0], BLOCK_XY[1], SIZE + 50.0],
        YAW,
        &[0.0; 6],
    );
    move_to(&mut world, &above, 1.5, false);
    assert!(world.settle(1.0).unwrap());
    (world, above)
}

fn grasped(events: &[WorldEvent]) -> Option<(usize, f64)> {
    events.iter().find_map(|e| match e {
        WorldEvent::Grasped { id, offset_mm, .. } => Some((*id, *offset_mm)),
        _ => None,
    })
}

/// Down onto the block's top face `dy_mm` off its centre along the cup's y axis, pump on, dwell.
fn grasp_at(world: &mut World, above: &Joints, dy_mm: f64) -> Vec<WorldEvent> {
    let (s, c) = YAW.sin_cos();
    // top_down(yaw) = Rz(yaw) Rx(pi): the cup's y axis is world (sin yaw, -cos yaw, 0), at right
    // angles to the support (cup -x), so the support cannot help an offset along it.
    let p = [BLOCK_XY[0] + s * dy_mm, BLOCK_XY[1] - c * dy_mm, SIZE];
    let down = top_down(world, p, YAW, above);
    let mut events = move_to(world, &down, 0.6, false);
    events.extend(wait(world, 0.3, true));
    events
}

#[test]
fn a_centred_top_grasp_holds_through_a_lift_and_a_move_at_servo_speed() {
    let (mut world, above) = ready();
    let events = grasp_at(&mut world, &above, 0.0);
    let (id, offset) = grasped(&events).expect("no grasp");
    assert_eq!(id, 0);
    assert!(offset < 0.5, "{offset}");
    let mut events = move_to(&mut world, &above, 0.5, true);
    assert_eq!(world.held(), Some(0));
    assert!(world.block(0).unwrap().centre_mm[2] > 60.0);
    // Carry to the other side faster than the joints' planner limit (4.5 rad/s in
    // config/cell.toml).
    let target = [-60.0, 170.0];
    let over = top_down(&world, [target[0], target[1], SIZE + 50.0], 0.0, &above);
    let duration = 1.0;
    assert!(peak_speed(&above, &over, duration) > 4.5);
    events.extend(move_to(&mut world, &over, duration, true));
    assert!(
        !events
            .iter()
            .any(|e| matches!(e, WorldEvent::Dropped { .. })),
        "{events:?}"
    );
    assert_eq!(world.held(), Some(0));
    let load = world.grip_load().unwrap();
    assert!(load.peel_ratio(&world.config().gripper) < 0.5, "{load:?}");
    // Set it down and let go: it stands where it was put.
    let place = top_down(&world, [target[0], target[1], SIZE + 0.5], 0.0, &over);
    move_to(&mut world, &place, 0.6, true);
    // The cup leaks back to ambient: it lets go of the block resting on the board 0.35 s after
    // the pump stopped (rexarm-cell.md: 0.2 to 0.5 s).
    let off_s = world.time_s();
    let events = wait(&mut world, 0.6, false);
    let released = events.iter().find_map(|e| match e {
        WorldEvent::Released { id: 0, time_s } => Some(time_s - off_s),
        _ => None,
    });
    assert!(
        released.is_some_and(|t| (0.2..0.5).contains(&t)),
        "{released:?} {events:?}"
    );
    move_to(&mut world, &over, 0.5, false);
    assert!(world.settle(1.0).unwrap());
    let b = world.block(0).unwrap();
    let off = (b.centre_mm[0] - target[0]).hypot(b.centre_mm[1] - target[1]);
    assert!(off < 2.0 && b.tilt_rad < 0.02, "{b:?}");
    assert_eq!(world.counts().knocked, 0);
    assert_eq!(world.counts().dropped, 0);
}

#[test]
fn a_grasp_far_off_centre_drops() {
    let (mut world, above) = ready();
    // At the pump's steady vacuum (15.9 kPa) a grip 14 mm off centre holds; 16 mm peels.
    let mut events = grasp_at(&mut world, &above, 16.0);
    events.extend(move_to(&mut world, &above, 0.5, true));
    assert!(grasped(&events).is_some(), "{events:?}");
    assert!(
        events.iter().any(|e| matches!(
            e,
            WorldEvent::Dropped {
                id: 0,
                reason: DropReason::Peeled,
                ..
            }
        )),
        "{events:?}"
    );
    assert_eq!(world.held(), None);
    assert!(world.settle(1.0).unwrap());
    assert!(world.block(0).unwrap().centre_mm[2] < SIZE);
    // A moderate offset holds.
    let (mut world, above) = ready();
    grasp_at(&mut world, &above, 12.0);
    move_to(&mut world, &above, 0.5, true);
    assert_eq!(world.held(), Some(0));
}

#[test]
fn pump_off_releases_after_the_leak_and_the_block_falls() {
    let (mut world, above) = ready();
    grasp_at(&mut world, &above, 0.0);
    move_to(&mut world, &above, 0.5, true);
    assert_eq!(world.held(), Some(0));
    let lifted = world.block(0).unwrap().centre_mm[2];
    assert!(lifted > SIZE / 2.0 + 45.0, "{lifted}");
    // The grip builds up with the pump and leaks away after it: still held 0.2 s after the pump
    // stopped, let go by 0.5 s (rexarm-cell.md's 0.2 to 0.5 s; 0.35 s in the model).
    let at_steady = world.cup_vacuum_kpa();
    assert!((15.0..17.0).contains(&at_steady), "{at_steady} kPa");
    let off_s = world.time_s();
    let events = wait(&mut world, 0.2, false);
    assert!(events.is_empty() && world.held() == Some(0), "{events:?}");
    let events = wait(&mut world, 0.3, false);
    assert!(
        matches!(events[..], [WorldEvent::Released { id: 0, time_s }] if time_s - off_s > 0.3),
        "{events:?}"
    );
    assert_eq!(world.held(), None);
    assert_eq!(world.cup_vacuum_kpa(), 0.0);
    assert!(world.settle(2.0).unwrap());
    let b = world.block(0).unwrap();
    assert!((b.centre_mm[2] - SIZE / 2.0).abs() < 0.3, "{b:?}");
    assert_eq!(world.counts().dropped, 0);
}

#[test]
fn the_same_scene_and_inputs_give_bit_identical_truth() {
    let config = WorldConfig::default_cell();
    let options = SceneOptions {
        pre_stacked: true,
        distractors: 2,
        ..SceneOptions::default()
    };
    let scene = Scene::random(11, &options, &config).unwrap();
    let run = || {
        let mut world = World::new(&config, &scene).unwrap();
        let mut trace = Vec::new();
        // Sweep the arm low through the board at speed, pump on and off.
        let low = [1.0, 1.4, 1.0, 0.0, 0.4, 0.0];
        for k in 0..1500 {
            let t = k as f64 * 1e-3;
            let q: Joints = std::array::from_fn(|i| {
                low[i] * (t * 1.3).sin() + 0.3 * (t * 2.0 * i as f64).cos()
            });
            let events = world.step(1e-3, &q, (k / 300) % 2 == 1).unwrap().to_vec();
            trace.extend(events.iter().map(|e| format!("{e:?}")));
            if k % 50 == 0 {
                for b in world.blocks() {
                    trace.extend(b.centre_mm.iter().map(|v| format!("{:016x}", v.to_bits())));
                    trace.extend(
                        b.rotation
                            .iter()
                            .flatten()
                            .map(|v| format!("{:016x}", v.to_bits())),
                    );
                }
            }
        }
        (trace, world.counts())
    };
    let (a, counts) = run();
    let (b, _) = run();
    assert_eq!(a, b);
    assert!(a.len() > 1000);
    assert!(
        counts.knocked > 0,
        "the sweep should have hit something: {counts:?}"
    );
    assert!(
        counts.crashes > 0,
        "the sweep goes through the board: {counts:?}"
    );
}

/// A side grip of the -y face of a block at (120, 0) (approaching along +y: the arm reaches few
/// side grips), cup rolled by `roll`; lifts 40 mm.
fn side_grip(roll: f64, support: bool) -> (World, Vec<WorldEvent>) {
    let mut config = WorldConfig::default_cell();
    if !support {
        config.gripper.support_offset_mm = None;
    }
    let scene = Scene {
        blocks: vec![block(BlockColor::Orange, 120.0, 0.0, 0, 0.0)],
    };
    let mut world = World::new(&config, &scene).unwrap();
    let z = SIZE / 2.0;
    let solve = |world: &World, y: f64, z: f64, from: &Joints| {
        let pose = kinematics::grasp::side([120.0, y, z], std::f64::consts::FRAC_PI_2, roll);
        kinematics::ik::solve(&world.config().arm, &pose, from)
            .unwrap()
            .best()
    };
    let back = solve(&world, -SIZE / 2.0 - 30.0, z, &[0.0; 6]);
    move_to(&mut world, &back, 1.5, false);
    assert!(world.settle(1.0).unwrap());
    let on = solve(&world, -SIZE / 2.0, z, &back);
    let mut events = move_to(&mut world, &on, 0.6, false);
    events.extend(wait(&mut world, 0.3, true));
    assert!(grasped(&events).is_some(), "roll {roll}: {events:?}");
    let up = solve(&world, -SIZE / 2.0, z + 40.0, &on);
    events.extend(move_to(&mut world, &up, 0.6, true));
    events.extend(wait(&mut world, 0.3, true));
    (world, events)
}

/// With the support below a side grip uses ~11 % of the grip; without it, ~67 %: at the pump's
/// steady vacuum it survives a gentle lift, where the seed's cup peeled (II-D, Fig. 2a; see the
/// README's limits), and peels under a brisk one (`grip` unit tests: 6 m/s^2).
#[test]
fn a_side_grip_uses_little_of_the_grip_with_the_support_below_and_most_without_it() {
    let (world, events) = side_grip(0.0, true);
    assert_eq!(world.held(), Some(0), "{events:?}");
    assert!(world.block(0).unwrap().centre_mm[2] > SIZE / 2.0 + 35.0);
    let load = world.grip_load().unwrap();
    assert!(load.supported);
    assert!(load.peel_ratio(&world.config().gripper) < 0.2, "{load:?}");
    let (world, events) = side_grip(0.0, false);
    assert_eq!(world.held(), Some(0), "{events:?}");
    let load = world.grip_load().unwrap();
    assert!(load.peel_ratio(&world.config().gripper) > 0.6, "{load:?}");
}

#[test]
fn the_world_can_move_to_another_thread() {
    fn send<T: Send>(_: &T) {}
    let (world, _) = ready();
    send(&world);
}

#[test]
fn the_face_under_the_cup_or_under_the_held_block_is_the_arms_support() {
    let (mut world, above) = ready();
    assert!(world.support().is_none(), "50 mm above: no face yet");
    let near = top_down(&world, [BLOCK_XY[0], BLOCK_XY[1], SIZE + 5.0], YAW, &above);
    move_to(&mut world, &near, 0.5, false);
    let s = world.support().expect("5 mm above the top face");
    assert!((s.face_point_mm[2] - SIZE).abs() < 0.1, "{s:?}");
    assert!((s.normal[2] - 1.0).abs() < 1e-3, "{s:?}");
    assert_eq!(s.soft_mm, world.config().gripper.lip_mm);
    let depth = s.depth_mm(&world.cup_pose());
    assert!((depth + 5.0).abs() < 0.2, "{depth}");
    // Gripped and lifted 8 mm: the held block's bottom bears on the board, wood on wood.
    let events = grasp_at(&mut world, &near, 0.0);
    assert!(grasped(&events).is_some(), "{events:?}");
    let lifted = top_down(&world, [BLOCK_XY[0], BLOCK_XY[1], SIZE + 8.0], YAW, &near);
    move_to(&mut world, &lifted, 0.5, true);
    let s = world.support().expect("8 mm above the board");
    assert_eq!(s.soft_mm, 0.0);
    assert!(s.face_point_mm[2].abs() < 1e-9, "{s:?}");
    let depth = s.depth_mm(&world.cup_pose());
    assert!((depth + 8.0).abs() < 0.5, "{depth}");
}
