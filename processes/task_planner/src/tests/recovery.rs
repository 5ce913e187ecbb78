//! Recovery from injected faults, and the stale-detection rule.

use super::*;

fn is_decided(e: &LogEvent) -> bool {
    matches!(e, LogEvent::Decided { .. })
}

#[test]
fn a_failed_grasp_is_grasped_again() {
    let cfg = cfg();
    let mut armed = false;
    let (run, cell) = run_task(
        Task::Stack,
        random_scene(50, false, &cfg),
        50,
        200.0,
        |_, cell, out| {
            // The third move's grasp does not take.
            if !armed && out.events.iter().filter(|e| is_decided(e)).count() == 1 {
                armed = true;
                cell.fail_grasps = 1;
            }
            false
        },
    );
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    assert_eq!(
        run.count(|e| matches!(e, LogEvent::GraspFailed { attempt: 1, .. })),
        1
    );
    assert_stacked(&cell, &cfg.colors, &cfg);
}

#[test]
fn a_grasp_that_never_takes_fails_the_task_with_a_reason() {
    let cfg = cfg();
    let (run, _) = run_task(
        Task::Stack,
        random_scene(51, false, &cfg),
        51,
        100.0,
        |_, cell, _| {
            cell.fail_grasps = 100;
            false
        },
    );
    assert_eq!(run.step, TaskStep::Failed);
    let reason = run.failed_reason().expect("a reason");
    assert!(reason.starts_with("could not grasp black"), "{reason}");
    assert_eq!(run.count(|e| matches!(e, LogEvent::GraspFailed { .. })), 3);
}

#[test]
fn a_placement_off_by_more_than_the_tolerance_is_placed_again() {
    let cfg = cfg();
    let mut plans = 0;
    let (run, cell) = run_task(
        Task::Stack,
        random_scene(52, false, &cfg),
        52,
        200.0,
        |_, cell, out| {
            if out.plan.is_some() {
                plans += 1;
                // Plan 4 is the second place (pick, place, pick, place): it lands 14 mm off.
                if plans == 4 {
                    cell.offset_next_release = Some([14.0, -3.0]);
                }
            }
            false
        },
    );
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    let off = run.events.iter().find_map(|e| match e {
        LogEvent::PlaceFailed {
            offset_mm: Some(o),
            color,
            ..
        } => Some((*color, *o)),
        _ => None,
    });
    let (color, offset) = off.expect("the offset was seen");
    assert_eq!(color, cfg.colors[1]);
    assert!((offset - 14.3).abs() < 3.0, "{offset}");
    assert_eq!(
        run.count(|e| matches!(
            e,
            LogEvent::Decided {
                purpose: crate::task::Purpose::Fix { slot: 1 },
                ..
            }
        )),
        1
    );
    assert_stacked(&cell, &cfg.colors, &cfg);
}

#[test]
fn a_knocked_tower_is_rebuilt() {
    let cfg = cfg();
    let stack = cfg.stack_xy_mm;
    let mut knocked = false;
    let (run, cell) = run_task(
        Task::Stack,
        random_scene(53, false, &cfg),
        53,
        300.0,
        |_, cell, out| {
            if !knocked && out.status.blocks_placed == 5 && !cell.holding() {
                knocked = true;
                assert_eq!(cell.knock_column(stack, 3), 3);
            }
            false
        },
    );
    assert!(knocked);
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    assert_eq!(
        run.count(|e| matches!(e, LogEvent::Rebuilding { had: 5, now: 2 })),
        1,
        "{:#?}",
        run.events
            .iter()
            .filter(|e| e.is_warning())
            .collect::<Vec<_>>()
    );
    assert_stacked(&cell, &cfg.colors, &cfg);
}

#[test]
fn a_stale_picture_is_never_used() {
    let cfg = cfg();
    let mut cell = FakeCell::new(&cfg, random_scene(54, false, &cfg), hold_q(&cfg), 54);
    let mut planner = Planner::new(cfg.clone(), Task::Stack, 1);
    // Run until the first pick plan is sent, then freeze the camera.
    let mut picks = 0;
    let (run, t) = drive(&mut planner, &mut cell, 0, 30.0, |_, cell, out| {
        if out.plan.is_some() {
            picks += 1;
            cell.camera_frozen = true;
        }
        false
    });
    assert!(!planner.finished());
    // Frozen: the newest picture predates the pick's end; 25 s pass and nothing more is sent.
    assert_eq!(picks, 1, "no second plan while the camera is frozen");
    let waits: Vec<_> = run
        .events
        .iter()
        .filter_map(|e| match e {
            LogEvent::Waiting { why } => Some(why.as_str()),
            _ => None,
        })
        .collect();
    assert!(
        waits.iter().any(|w| w.starts_with("no fresh picture for")),
        "{waits:?}"
    );
    cell.camera_frozen = false;
    let (run, _) = drive(&mut planner, &mut cell, t, 200.0, |_, _, _| false);
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    assert_stacked(&cell, &cfg.colors, &cfg);
}

#[test]
fn a_restarted_planner_rebuilds_its_picture_and_finishes() {
    let cfg = cfg();
    let mut cell = FakeCell::new(&cfg, random_scene(55, true, &cfg), hold_q(&cfg), 55);
    let mut first = Planner::new(cfg.clone(), Task::Stack, 1);
    let (_, t) = drive(&mut first, &mut cell, 0, 200.0, |_, cell, out| {
        // Killed mid-task, right after sending a pick (the plan runs on without it).
        out.status.blocks_placed >= 4 && out.plan.is_some() && !cell.holding()
    });
    assert!(!first.finished());
    drop(first);
    let mut second = Planner::new(cfg.clone(), Task::Stack, 10_000);
    let (run, _) = drive(&mut second, &mut cell, t, 200.0, |_, _, _| false);
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    assert_stacked(&cell, &cfg.colors, &cfg);
    assert!(run.plans.iter().all(|p| p.plan_id >= 10_000));
}

#[test]
fn a_missing_colour_fails_with_its_name() {
    let cfg = cfg();
    let scene: Vec<_> = random_scene(56, false, &cfg)
        .into_iter()
        .filter(|b| b.color != BlockColor::Orange)
        .collect();
    let (run, cell) = run_task(Task::Stack, scene, 56, 100.0, |_, _, _| false);
    assert_eq!(run.step, TaskStep::Failed);
    assert_eq!(run.failed_reason(), Some("no orange block in view"));
    // Black and red were stacked before it gave up.
    let (col, _) = column_at(&cell, cfg.stack_xy_mm, cfg.block_size_mm);
    assert_eq!(col, [BlockColor::Black, BlockColor::Red]);
}

#[test]
fn a_block_the_upright_arm_hides_is_found_by_leaning_and_the_tower_finished() {
    let cfg = cfg();
    let scene = random_scene(57, false, &cfg);
    let black = scene
        .iter()
        .position(|b| b.color == BlockColor::Black)
        .expect("a black block");
    let mut cell = FakeCell::new(&cfg, scene, hold_q(&cfg), 57);
    // Seen from nowhere but a lean: the planner starts at the observing pose, straight up.
    cell.hidden_by_upright_arm.push(black);
    let mut planner = Planner::new(cfg.clone(), Task::Stack, 1);
    let (run, _) = drive(&mut planner, &mut cell, 0, 200.0, |_, _, _| false);
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    assert_stacked(&cell, &cfg.colors, &cfg);
    // Before black was picked, the planner leaned the arm off the vertical, the pump off, its
    // base a quarter turn round from where it stood.
    let [shoulder, elbow, wrist1, wrist2] = cfg.tuning.observe_rad;
    let look = run
        .plans
        .iter()
        .position(|p| {
            let q = p.plan.knots().last().map(|k| k.q_rad).unwrap_or_default();
            (q[1] - shoulder - 0.45).abs() < 1e-9 && [q[2], q[3], q[4]] == [elbow, wrist1, wrist2]
        })
        .expect("a plan to a leaning pose");
    let knots = run.plans[look].plan.knots();
    assert!(knots.iter().all(|k| !k.pump_on));
    let turn = knots.last().map_or(0.0, |k| k.q_rad[0]) - knots[0].q_rad[0];
    assert!(
        (turn.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9
            || (turn.abs() - 3.0 * std::f64::consts::FRAC_PI_2).abs() < 1e-9,
        "{turn}"
    );
    assert_eq!(
        look, 1,
        "the look-around follows the move to the observing pose"
    );
}

#[test]
fn refused_plans_are_retried_then_fail() {
    let cfg = cfg();
    let mut planner = Planner::new(cfg.clone(), Task::Stack, 1);
    let state = shared_types::ArmStateV1 {
        position_rad: [0.0, 0.3, -0.4, 0.2, 0.0, 0.0],
        mode: shared_types::ArmMode::Holding.code(),
        ..Default::default()
    };
    let mut status = shared_types::ArmStatusV2::default();
    let mut t = 0;
    let mut refused = 0;
    for _ in 0..10 {
        t += 1_000_000;
        let out = planner.step(
            t,
            &Inputs {
                arm_state: Some(&state),
                arm_status: Some(&status),
                detections: None,
            },
        );
        if let Some(p) = out.plan {
            status.record_reject(
                p.plan_id,
                shared_types::RejectCode::JointLimit,
                "knot 1: joint 2 at 2.31 rad > 2.18",
            );
            refused += 1;
        }
        if planner.finished() {
            break;
        }
    }
    assert_eq!(refused, 3);
    assert_eq!(planner.task_step(), TaskStep::Failed);
}

/// Killed right after sending the pick of the `k`-th block, a planner leaves the arm to finish
/// that pick: it stops holding the block at the pre-place pose over the stack (or beside it),
/// as close above the hidden tower as a placement goes. The restarted planner must lift it
/// clear, set it down and finish.
#[test]
fn a_planner_restarted_with_a_block_in_the_cup_over_the_stack_sets_it_down_and_finishes() {
    let cfg = cfg();
    for (seed, k) in [(55, 2), (56, 2), (57, 1), (57, 4), (59, 2), (60, 2)] {
        let mut cell = FakeCell::new(
            &cfg,
            random_scene(seed, seed % 2 == 0, &cfg),
            hold_q(&cfg),
            seed,
        );
        let mut first = Planner::new(cfg.clone(), Task::Stack, 1);
        let (_, t) = drive(&mut first, &mut cell, 0, 200.0, |_, cell, out| {
            usize::from(out.status.blocks_placed) >= k && out.plan.is_some() && !cell.holding()
        });
        drop(first);
        let mut second = Planner::new(cfg.clone(), Task::Stack, 10_000);
        let (run, _) = drive(&mut second, &mut cell, t, 200.0, |_, _, _| false);
        assert_eq!(
            run.step,
            TaskStep::Done,
            "seed {seed}, killed after the pick of block {k}: {:?}",
            run.failed_reason()
        );
        assert_stacked(&cell, &cfg.colors, &cfg);
        // Its first plan carries the block it found in the cup.
        let first_plan = run.plans.first().expect("the restarted planner planned");
        assert!(
            first_plan.plan.knots()[0].pump_on,
            "seed {seed}: no block in the cup"
        );
    }
}

#[test]
fn the_sky_leaves_a_block_it_cannot_grasp_and_takes_another() {
    let cfg = cfg();
    let mut armed = false;
    let (run, cell) = run_task(
        Task::Sky,
        crate::tests::random_scene_with(53, false, 4, &cfg),
        53,
        400.0,
        |_, cell, _| {
            // The first block's three grasps all fail.
            if !armed {
                armed = true;
                cell.fail_grasps = 3;
            }
            false
        },
    );
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    assert_eq!(run.count(|e| matches!(e, LogEvent::GraspFailed { .. })), 3);
    assert_eq!(
        run.count(|e| matches!(e, LogEvent::Unplannable { reason, .. }
            if reason.contains("the sky takes another block"))),
        1
    );
    let (col, _) = column_at(&cell, cfg.stack_xy_mm, cfg.block_size_mm);
    assert_eq!(col.len(), 8, "{col:?}");
}
