//! Unit tests of the motions and the decision.

use super::*;
use crate::motion::MotionPlanner;
use crate::scene::{Scene, Seen};
use crate::task::{Decision, Dest, Purpose, assess};

pub(super) fn seen(color: BlockColor, x: f64, y: f64, z: f64) -> Seen {
    Seen {
        color,
        top_mm: [x, y, z],
        yaw_rad: 0.0,
    }
}

fn first_layer(cfg: &PlannerConfig) -> Dest {
    Dest {
        xy_mm: cfg.stack_xy_mm,
        layer: 1,
        support_z_mm: 0.0,
        yaw_rad: 0.0,
    }
}

pub(super) fn scene(blocks: Vec<Seen>) -> Scene {
    Scene {
        frame_stamp_ns: 1,
        blocks,
    }
}

#[test]
fn pick_follows_eq_13_with_a_vertical_lift() {
    let cfg = cfg();
    let q0 = hold_q(&cfg);
    let block = Seen {
        color: BlockColor::Red,
        top_mm: [120.0, -110.0, 35.0],
        yaw_rad: 0.3,
    };
    let sc = scene(vec![block]);
    let planned = MotionPlanner::new(&cfg, &sc)
        .pick(&q0, &block, &first_layer(&cfg))
        .expect("plannable");
    let knots = planned.plan.knots();
    // Pump on exactly once, at the block; off before.
    let events: Vec<_> = planned.plan.pump_events().collect();
    assert_eq!(events.len(), 1);
    let (t_on, on) = events[0];
    assert!(on);
    let at = knots.iter().find(|k| k.t_s == t_on).expect("knot");
    let cup = cfg.arm.fk(&at.q_rad);
    let p = cup.position_mm();
    assert!((p[0] - 120.0).abs() < 1e-6 && (p[1] + 110.0).abs() < 1e-6);
    assert!((p[2] - 34.5).abs() < 1e-6);
    // The cup points down there, the lift is vertical, and the plan ends at the pre-place
    // pose: h_l above where the block will be set down.
    assert!((cup.rotation * nalgebra::Vector3::z()).z < -0.999);
    let i = knots.iter().position(|k| k.t_s == t_on).expect("knot");
    let lift_top = knots[i..]
        .iter()
        .map(|k| cfg.arm.fk(&k.q_rad).position_mm())
        .take_while(|p| (p[0] - 120.0).hypot(p[1] + 110.0) < 1e-6)
        .map(|p| p[2])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (lift_top - 34.5 - cfg.lift_mm).abs() < 1e-6,
        "lifted straight up to {lift_top}"
    );
    // Sampled every 5 ms, the lift stays on the vertical line within 1 mm.
    let t_top = knots[i..]
        .iter()
        .find(|k| (cfg.arm.fk(&k.q_rad).position_mm()[2] - lift_top).abs() < 1e-6)
        .expect("top")
        .t_s;
    let mut t = t_on;
    while t < t_top {
        let p = cfg.arm.fk(&planned.plan.sample(t).q_rad).position_mm();
        assert!((p[0] - 120.0).hypot(p[1] + 110.0) < 1.0, "{p:?}");
        t += 0.005;
    }
    let end = cfg.arm.fk(&planned.end_q).position_mm();
    let want = [
        cfg.stack_xy_mm[0],
        cfg.stack_xy_mm[1],
        cfg.block_size_mm + cfg.tuning.release_gap_mm + cfg.lift_mm,
    ];
    assert!((0..3).all(|i| (end[i] - want[i]).abs() < 1e-6), "{end:?}");
    assert!(
        planned
            .plan
            .validate_limits(&cfg.limits, &cfg.arm.min_rad(), &cfg.arm.max_rad())
            .is_ok()
    );
    // The base turns toward the block, not the long way round.
    let base = knots
        .iter()
        .map(|k| k.q_rad[0])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(base < 1.8, "base {base}");
}

#[test]
fn layers_above_the_third_are_placed_from_the_side() {
    let cfg = cfg();
    let q0 = hold_q(&cfg);
    let s = cfg.block_size_mm;
    for (layer, horizontal) in [(4, true), (8, true), (3, false)] {
        let stack: Vec<_> = (1..layer as usize)
            .map(|k| {
                seen(
                    cfg.colors[k - 1],
                    cfg.stack_xy_mm[0],
                    cfg.stack_xy_mm[1],
                    k as f64 * s,
                )
            })
            .collect();
        // Carried there by a pick, as in a task, from the first of these places the arm can
        // carry a block from hanging safely (from some it cannot: see `relay` in the core).
        let dest = Dest {
            xy_mm: cfg.stack_xy_mm,
            layer,
            support_z_mm: f64::from(layer - 1) * s,
            yaw_rad: 0.0,
        };
        let froms = [
            [4.0, -112.0],
            [76.0, -88.0],
            [120.0, -110.0],
            [119.0, 97.0],
            [53.0, 139.0],
        ];
        let planned = froms
            .iter()
            .find_map(|from| {
                let block = seen(BlockColor::Pink, from[0], from[1], s);
                let mut blocks = stack.clone();
                blocks.push(block);
                let sc = scene(blocks);
                let motion = MotionPlanner::new(&cfg, &sc);
                let carried = motion.pick(&q0, &block, &dest).ok()?;
                motion.place(&carried.end_q, &dest).ok()
            })
            .expect("plannable from some place");
        let (t_off, on) = planned.plan.pump_events().next().expect("release");
        assert!(!on);
        let k = planned
            .plan
            .knots()
            .iter()
            .find(|k| k.t_s == t_off)
            .expect("knot");
        let cup = cfg.arm.fk(&k.q_rad);
        let axis = cup.rotation * nalgebra::Vector3::z();
        if horizontal {
            assert!(axis.z.abs() < 1e-9, "cup horizontal: {axis:?}");
            // The cup face touches the block's face toward the arm, its centre at the layer's.
            let p = cup.position_mm();
            let d = (p[0] - cfg.stack_xy_mm[0]).hypot(p[1] - cfg.stack_xy_mm[1]);
            assert!((d - s / 2.0).abs() < 1e-6, "{p:?}");
            let centre_z = f64::from(layer - 1) * s + s / 2.0 + cfg.tuning.release_gap_mm;
            assert!((p[2] - centre_z).abs() < 1e-6);
        } else {
            assert!(axis.z < -0.999);
        }
    }
}

#[test]
fn a_transit_over_a_tall_input_stack_is_raised() {
    let cfg = cfg();
    let q0 = hold_q(&cfg);
    let s = cfg.block_size_mm;
    let target = seen(BlockColor::Black, 40.0, -180.0, s);
    // Three blocks stacked between the holding pose and the target.
    let mut blocks: Vec<_> = (1..=3)
        .map(|k| seen(BlockColor::Red, 100.0, 60.0, k as f64 * s))
        .collect();
    blocks.push(target);
    let sc = scene(blocks);
    let raised = MotionPlanner::new(&cfg, &sc)
        .pick(&q0, &target, &first_layer(&cfg))
        .expect("plannable");
    let free = MotionPlanner::new(&cfg, &scene(vec![target]))
        .pick(&q0, &target, &first_layer(&cfg))
        .expect("plannable");
    assert!(raised.plan.knots().len() >= free.plan.knots().len());
    // Sampled every 10 ms, the held block and the cup stay above the column's top.
    for i in 0..=(raised.plan.duration_s() * 100.0) as usize {
        let q = raised.plan.sample(i as f64 / 100.0).q_rad;
        let p = cfg.arm.fk(&q).position_mm();
        if (p[0] - 100.0).hypot(p[1] - 60.0) < 45.0 {
            assert!(p[2] > 3.0 * s, "cup at {p:?} inside the column's footprint");
        }
    }
}

#[test]
fn assess_takes_a_misplaced_block_off_and_unstacks_buried_ones() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let [x, y] = cfg.stack_xy_mm;
    // Black, red and orange in place (orange 2 mm off, inside the tolerance).
    let sc = scene(vec![
        seen(BlockColor::Black, x, y, s),
        seen(BlockColor::Red, x, y, 2.0 * s),
        seen(BlockColor::Orange, x + 2.0, y, 3.0 * s),
        seen(BlockColor::Yellow, 0.0, -150.0, s),
    ]);
    let a = assess(&crate::Task::Stack.slots(&cfg), true, &sc, &cfg, 0, &[]);
    assert_eq!(a.satisfied, 3);
    // Next slot is yellow (layer 4): the nearest free yellow, set on the measured height.
    match a.decision {
        Decision::Move(m) => {
            assert_eq!(m.block.color, BlockColor::Yellow);
            assert_eq!(m.purpose, Purpose::Place { slot: 3 });
            assert!(
                (m.dest.support_z_mm - 3.0 * s).abs() < 1e-9,
                "Eq. 12 height"
            );
        }
        other => panic!("{other:?}"),
    }
    // Red on black but orange missing underneath: a wrong block on the stack goes aside.
    let sc = scene(vec![
        seen(BlockColor::Black, x, y, s),
        seen(BlockColor::Orange, x, y, 2.0 * s),
        seen(BlockColor::Red, 100.0, 100.0, s),
    ]);
    let a = assess(&crate::Task::Stack.slots(&cfg), true, &sc, &cfg, 0, &[]);
    assert_eq!(a.satisfied, 1);
    let m = sets_aside(a.decision, BlockColor::Orange);
    let b = &cfg.buffer;
    assert!((b.min_x_mm..=b.max_x_mm).contains(&m.dest.xy_mm[0]));
    assert!((b.min_y_mm..=b.max_y_mm).contains(&m.dest.xy_mm[1]));
    // Black buried under pink: pink goes aside first.
    let sc = scene(vec![
        seen(BlockColor::Black, 0.0, -150.0, s),
        seen(BlockColor::Pink, 0.0, -150.0, 2.0 * s),
    ]);
    let a = assess(&crate::Task::Stack.slots(&cfg), true, &sc, &cfg, 0, &[]);
    sets_aside(a.decision, BlockColor::Pink);
}

#[test]
fn a_line_clears_a_column_in_a_later_slot_before_it_places_the_first() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let slots = crate::Task::Line.slots(&cfg);
    let [x1, y1] = slots[1].xy_mm;
    // Black free on the board; a column of three (blue on top) 24 mm from the second slot,
    // 69 mm from the first: the arm setting black down beside it brushed it.
    let column = |z: f64, color| seen(color, x1, y1 + 24.0, z);
    let sc = scene(vec![
        seen(BlockColor::Black, 100.0, 100.0, s),
        column(s, BlockColor::Red),
        column(2.0 * s, BlockColor::Violet),
        column(3.0 * s, BlockColor::Blue),
    ]);
    let a = assess(&slots, false, &sc, &cfg, 0, &[]);
    assert_eq!(a.satisfied, 0);
    let m = sets_aside(a.decision, BlockColor::Blue);
    assert!(
        slots
            .iter()
            .all(|sl| crate::scene::dist(m.dest.xy_mm, sl.xy_mm) > 1.15 * s),
        "{m:?}"
    );
    // One block there, not a column: black is placed first, as before.
    let sc = scene(vec![
        seen(BlockColor::Black, 100.0, 100.0, s),
        column(s, BlockColor::Red),
    ]);
    match assess(&slots, false, &sc, &cfg, 0, &[]).decision {
        Decision::Move(m) => {
            assert_eq!(m.block.color, BlockColor::Black);
            assert_eq!(m.purpose, Purpose::Place { slot: 0 });
        }
        other => panic!("{other:?}"),
    }
    // A tower is not a line: the same column beside the stack's first layer is left standing.
    let stack = crate::Task::Stack.slots(&cfg);
    let [sx, sy] = cfg.stack_xy_mm;
    let sc = scene(vec![
        seen(BlockColor::Black, 100.0, 100.0, s),
        seen(BlockColor::Red, sx, sy + 60.0, s),
        seen(BlockColor::Violet, sx, sy + 60.0, 2.0 * s),
    ]);
    match assess(&stack, true, &sc, &cfg, 0, &[]).decision {
        Decision::Move(m) => assert_eq!(m.block.color, BlockColor::Black),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_cli_parses_and_checks_colours() {
    use clap::{CommandFactory, Parser};
    crate::Args::command().debug_assert();
    let cfg = cfg();
    let args = crate::Args::parse_from([
        "task_planner",
        "--task",
        "pick-stack",
        "--colors",
        "blue,red,pink",
    ]);
    assert_eq!(
        args.task(&cfg).expect("valid"),
        Task::PickStack([BlockColor::Blue, BlockColor::Red, BlockColor::Pink])
    );
    let args = crate::Args::parse_from([
        "task_planner",
        "--task",
        "pick-stack",
        "--colors",
        "blue,blue,pink",
    ]);
    assert!(args.task(&cfg).is_err());
    let args = crate::Args::parse_from([
        "task_planner",
        "--task",
        "pick-stack",
        "--colors",
        "blue,purple,pink",
    ]);
    assert!(args.task(&cfg).unwrap_err().to_string().contains("purple"));
    let args = crate::Args::parse_from(["task_planner", "--task", "pick-stack"]);
    assert_eq!(
        args.task(&cfg).expect("valid"),
        Task::PickStack([BlockColor::Black, BlockColor::Red, BlockColor::Orange])
    );
    // place: one colour and a spot, as the operator panel writes them.
    let place = |extra: &[&str]| {
        let mut a = vec!["task_planner", "--task", "place"];
        a.extend_from_slice(extra);
        crate::Args::parse_from(a).task(&cfg)
    };
    assert_eq!(
        place(&["--colors", "yellow", "--place-at", "120.0,-80.5"]).expect("valid"),
        Task::Place {
            color: BlockColor::Yellow,
            xy_mm: [120.0, -80.5]
        }
    );
    // As the panel writes it: one argument, so a negative x is no flag.
    assert_eq!(
        place(&["--colors", "yellow", "--place-at=-150.5,0.3"]).expect("valid"),
        Task::Place {
            color: BlockColor::Yellow,
            xy_mm: [-150.5, 0.3]
        }
    );
    let e = place(&["--colors", "yellow"]).unwrap_err().to_string();
    assert!(e.contains("--place-at X,Y"), "{e}");
    let e = place(&["--colors", "yellow,red", "--place-at", "1,2"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("one colour"), "{e}");
    let e = place(&["--colors", "yellow", "--place-at", "1,2,3"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("--place-at X,Y"), "{e}");
}

#[test]
fn a_pick_beside_a_taller_column_finds_a_route() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let mut q0 = hold_q(&cfg);
    q0[5] = 0.3;
    let black = seen(BlockColor::Black, -87.7, -153.2, 2.0 * s);
    let sc = scene(vec![
        seen(BlockColor::Violet, -87.7, -153.2, s),
        black,
        seen(BlockColor::Pink, -27.0, -140.8, s),
        seen(BlockColor::Yellow, -27.0, -140.8, 2.0 * s),
        seen(BlockColor::Green, -27.0, -140.8, 3.0 * s),
        seen(BlockColor::Red, -126.1, -11.2, s),
    ]);
    let planned = MotionPlanner::new(&cfg, &sc).pick(&q0, &black, &first_layer(&cfg));
    let planned = planned.expect("a route");
    for k in planned.plan.knots() {
        println!("{:.2} {:.0?}", k.t_s, cfg.arm.fk(&k.q_rad).position_mm());
    }
}

#[test]
fn the_last_block_reaches_a_seven_high_tower() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let q0 = hold_q(&cfg);
    let pink = seen(BlockColor::Pink, 76.0, -88.0, s);
    let placed = tops_the_tower(&cfg, &q0, pink, 7);
    assert!(placed.plan.duration_s() > 0.0);
}

#[test]
fn assess_counts_the_layers_hidden_under_the_top_of_the_stack() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let [x, y] = cfg.stack_xy_mm;
    let slots = crate::Task::Stack.slots(&cfg);
    // The camera sees orange on top, three layers up; black and red are under it.
    let only_top = scene(vec![
        seen(BlockColor::Orange, x, y, 3.0 * s),
        seen(BlockColor::Yellow, 0.0, -150.0, s),
    ]);
    // Verified before (or nowhere else in view after a restart): three in place.
    assert_eq!(assess(&slots, true, &only_top, &cfg, 2, &[]).satisfied, 3);
    assert_eq!(assess(&slots, true, &only_top, &cfg, 0, &[]).satisfied, 3);
    // A red elsewhere on the board: after a restart the layer under orange is unknown, so the
    // top comes off (black, nowhere else in view, still counts).
    let red_elsewhere = scene(vec![
        seen(BlockColor::Orange, x, y, 3.0 * s),
        seen(BlockColor::Red, 100.0, 100.0, s),
    ]);
    let a = assess(&slots, true, &red_elsewhere, &cfg, 0, &[]);
    assert_eq!(a.satisfied, 1);
    sets_aside(a.decision, BlockColor::Orange);
    // ... but what the planner verified itself still counts.
    assert_eq!(
        assess(&slots, true, &red_elsewhere, &cfg, 2, &[]).satisfied,
        3
    );
    // Nothing on view of the needed colour, a two-high column elsewhere: its top comes off.
    let buried = scene(vec![seen(BlockColor::Pink, 0.0, -150.0, 2.0 * s)]);
    sets_aside(
        assess(&slots, true, &buried, &cfg, 0, &[]).decision,
        BlockColor::Pink,
    );
}

#[test]
fn a_stack_top_read_as_a_colour_seen_twice_is_the_one_that_belongs() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let [x, y] = cfg.stack_xy_mm;
    let slots = crate::Task::Stack.slots(&cfg);
    // Violet (layer 7) read as pink, the real pink still on the board.
    let confused = scene(vec![
        seen(BlockColor::Pink, x, y, 7.0 * s),
        seen(BlockColor::Pink, 0.0, -150.0, s),
    ]);
    let fixed = crate::task::reconcile_stack_top(&slots, confused, &cfg);
    assert_eq!(fixed.blocks[0].color, BlockColor::Violet);
    assert_eq!(fixed.blocks[1].color, BlockColor::Pink);
    // A wrong top whose colour is seen once stays what it is (it goes aside).
    let wrong = scene(vec![
        seen(BlockColor::Pink, x, y, 7.0 * s),
        seen(BlockColor::Violet, 0.0, -150.0, s),
    ]);
    let kept = crate::task::reconcile_stack_top(&slots, wrong.clone(), &cfg);
    assert_eq!(kept, wrong);
}

#[test]
fn a_column_top_near_the_base_is_not_reached_through_the_column() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    // Two high, 100 mm from the base axis: the soonest solution is a folded, elbow-down arm
    // whose elbow sinks into the column (what the planner chose before it probed the upper arm).
    let top = seen(BlockColor::Black, 5.0, 100.0, 2.0 * s);
    let observe = [0.0, 0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_4, 0.0];
    for q0 in [observe, hold_q(&cfg)] {
        let Ok(planned) =
            MotionPlanner::new(&cfg, &scene(vec![top])).pick(&q0, &top, &first_layer(&cfg))
        else {
            // No clear approach is an answer too; running the elbow into the column is not.
            continue;
        };
        let knots = planned.plan.knots();
        let grip = knots.iter().find(|k| k.pump_on).expect("the pump goes on");
        let frames = cfg
            .arm
            .fk_frames(kinematics::FrameSet::Upright, &grip.q_rad);
        let elbow = frames.frames[2].translation_mm;
        let beside = (elbow.x - 5.0).hypot(elbow.y - 100.0) > 0.5 * s + 18.0;
        assert!(
            beside || elbow.z > 2.0 * s + 9.0,
            "the elbow at {elbow:?} is in the column"
        );
    }
}

/// The moving segments of `plan` that start with the pump on: each one's index, its hardest
/// joint's peak acceleration (rad/s²) and the cup's position at its two ends (mm).
fn loaded_segments(
    cfg: &PlannerConfig,
    plan: &trajectory::Plan,
) -> Vec<(usize, f64, nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)> {
    plan.knots()
        .windows(2)
        .enumerate()
        .filter(|(_, pair)| pair[0].pump_on && pair[0].q_rad != pair[1].q_rad)
        .map(|(segment, pair)| {
            let accel = plan.peak_accel_rad_s2(segment).expect("a segment");
            (
                segment,
                accel.iter().copied().fold(0.0, f64::max),
                cfg.arm.fk(&pair[0].q_rad).translation_mm,
                cfg.arm.fk(&pair[1].q_rad).translation_mm,
            )
        })
        .collect()
}

#[test]
fn a_top_grip_is_lifted_straight_up_harder_than_it_is_carried() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let block = seen(BlockColor::Black, 40.0, -170.0, s);
    let planned = MotionPlanner::new(&cfg, &scene(vec![block]))
        .pick(&hold_q(&cfg), &block, &first_layer(&cfg))
        .expect("a route");
    let plan = &planned.plan;
    let loaded = cfg.plan_options.max_accel_rad_s2;
    let lift = crate::motion::LIFT_MAX_ACCEL_RAD_S2;
    assert!(lift > loaded && lift <= cfg.plan_options.max_accel_empty_rad_s2);
    let (mut lifts, mut carries) = (0, 0);
    for (segment, hardest, a, b) in loaded_segments(&cfg, plan) {
        // Straight up off the board: the lift, at most its own bound, above the carry's.
        if (a.x - b.x).hypot(a.y - b.y) < 1.5 && b.z > a.z && a.z < 3.0 * s {
            lifts += 1;
            assert!(
                hardest <= lift * (1.0 + 1e-9),
                "segment {segment}: {hardest}"
            );
            assert!(
                hardest > loaded,
                "segment {segment} lifts at only {hardest} rad/s^2"
            );
        } else {
            carries += 1;
            assert!(
                hardest <= loaded * (1.0 + 1e-9),
                "segment {segment}: {hardest}"
            );
        }
    }
    assert!(
        lifts >= 1 && carries >= 1,
        "{lifts} lifts, {carries} carries"
    );
}

#[test]
fn a_top_grip_is_lowered_onto_its_layer_at_the_lift_bound() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let block = seen(BlockColor::Black, 40.0, -170.0, s);
    let motion = MotionPlanner::new(&cfg, &scene(vec![block]));
    let dest = first_layer(&cfg);
    let picked = motion.pick(&hold_q(&cfg), &block, &dest).expect("a route");
    let plan = motion
        .place(&picked.end_q, &dest)
        .expect("a placement")
        .plan;
    let loaded = cfg.plan_options.max_accel_rad_s2;
    let lift = crate::motion::LIFT_MAX_ACCEL_RAD_S2;
    let (mut lowerings, mut carries) = (0, 0);
    for (segment, hardest, a, b) in loaded_segments(&cfg, &plan) {
        // Straight down onto the layer: along the seal's axis, at the lift's bound.
        if (a.x - b.x).hypot(a.y - b.y) < 1.5 && b.z < a.z {
            lowerings += 1;
            assert!(
                hardest <= lift * (1.0 + 1e-9) && hardest > loaded,
                "segment {segment} lowers at {hardest} rad/s^2"
            );
        } else {
            carries += 1;
            assert!(
                hardest <= loaded * (1.0 + 1e-9),
                "segment {segment}: {hardest}"
            );
        }
    }
    assert!(lowerings >= 1, "{lowerings} lowerings, {carries} carries");
}

#[test]
fn a_held_block_is_carried_no_faster_than_the_holding_cap() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let q0 = hold_q(&cfg);
    let block = seen(BlockColor::Black, 40.0, -170.0, s);
    let planned = MotionPlanner::new(&cfg, &scene(vec![block]))
        .pick(&q0, &block, &first_layer(&cfg))
        .expect("a route");
    let plan = &planned.plan;
    let mut fast_empty = 0.0_f64;
    for (segment, pair) in plan.knots().windows(2).enumerate() {
        let peak = plan.peak_speed_rad_s(segment).expect("a segment");
        let fastest = peak.iter().copied().fold(0.0, f64::max);
        if pair[0].pump_on {
            assert!(
                fastest <= cfg.tuning.holding_max_rad_s * (1.0 + 1e-9),
                "segment {segment} carries at {fastest} rad/s"
            );
        } else {
            fast_empty = fast_empty.max(fastest);
        }
    }
    // With the cup empty the arm goes faster than it may carry.
    assert!(fast_empty > cfg.tuning.holding_max_rad_s, "{fast_empty}");
}

#[test]
fn the_seventh_layer_is_placed_from_beside_the_base() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let q0 = [0.0, 0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_4, 0.0];
    // A block whose soonest carry ends on a side pose near the base's stop: the placement's
    // straight moves must exist on the branch it arrives on.
    let violet = seen(BlockColor::Violet, -31.0, -164.0, s);
    tops_the_tower(&cfg, &q0, violet, 6);
}

#[test]
fn a_column_standing_in_a_later_slot_of_the_line_is_dug_into_for_a_hidden_colour() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let slots = crate::Task::Line.slots(&cfg);
    // Black in its slot; red hidden under orange, on the last slot's site.
    let last = slots[7].xy_mm;
    let sc = scene(vec![
        seen(BlockColor::Black, slots[0].xy_mm[0], slots[0].xy_mm[1], s),
        seen(BlockColor::Orange, last[0] + 5.0, last[1], 2.0 * s),
        seen(BlockColor::Green, 150.0, 100.0, s),
    ]);
    let a = assess(&slots, false, &sc, &cfg, 0, &[]);
    assert_eq!(a.satisfied, 1);
    sets_aside(a.decision, BlockColor::Orange);
}

/// A tower of `layers` at the stack location and `block` beside it: the pick carries it to the
/// next layer's pre-place pose and the placement sets it down from there.
fn tops_the_tower(
    cfg: &PlannerConfig,
    q0: &Joints,
    block: Seen,
    layers: usize,
) -> crate::motion::Planned {
    let s = cfg.block_size_mm;
    let [x, y] = cfg.stack_xy_mm;
    let mut blocks: Vec<_> = (1..=layers)
        .map(|k| seen(cfg.colors[k - 1], x, y, k as f64 * s))
        .collect();
    blocks.push(block);
    let sc = scene(blocks);
    let dest = Dest {
        xy_mm: cfg.stack_xy_mm,
        layer: layers as u32 + 1,
        support_z_mm: layers as f64 * s,
        yaw_rad: 0.0,
    };
    let planned = MotionPlanner::new(cfg, &sc)
        .pick(q0, &block, &dest)
        .expect("a route to the pre-place pose");
    MotionPlanner::new(cfg, &sc)
        .place(&planned.end_q, &dest)
        .expect("the placement from there")
}

#[test]
fn a_top_grip_is_turned_into_a_side_grip_on_the_way_tipping_toward_its_support() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let q0 = hold_q(&cfg);
    // Blocks that `eval stack --seed 1` set aside and picked again before their side layer
    // (no straight joint path from their top grip kept them hanging safely): each is carried
    // there in one pick now, never tipped off its support.
    for (x, y, layers) in [(18.0, -197.0, 5), (-50.0, -182.0, 6), (-94.0, 89.0, 3)] {
        let block = seen(BlockColor::Pink, x, y, s);
        let [sx, sy] = cfg.stack_xy_mm;
        let sc = scene(vec![
            block,
            seen(BlockColor::Black, sx, sy, f64::from(layers) * s),
        ]);
        let dest = Dest {
            xy_mm: cfg.stack_xy_mm,
            layer: layers + 1,
            support_z_mm: f64::from(layers) * s,
            yaw_rad: 0.0,
        };
        let motion = MotionPlanner::new(&cfg, &sc);
        let carried = motion
            .pick(&q0, &block, &dest)
            .unwrap_or_else(|e| panic!("from ({x}, {y}) to layer {}: {e}", layers + 1));
        let plan = &carried.plan;
        let (t_on, on) = plan.pump_events().next().expect("pump on");
        assert!(on);
        // Every 5 ms of the carry: the cup never points up, and once tipped past 18 degrees it
        // tips toward its support (cup frame -x, which then bears the block).
        let mut t_s = t_on;
        let mut most_tipped: f64 = 0.0;
        while t_s <= plan.duration_s() {
            let cup = cfg.arm.fk(&plan.sample(t_s).q_rad);
            let axis = cup.rotation * nalgebra::Vector3::z();
            let x_up = (cup.rotation * nalgebra::Vector3::x()).z;
            let tilt_sin = (1.0 - axis.z * axis.z).max(0.0).sqrt();
            assert!(
                axis.z <= 0.1,
                "({x}, {y}): the cup points up at {t_s:.3} s: {axis:?}"
            );
            assert!(
                axis.z <= -0.95 || x_up >= 0.8 * tilt_sin,
                "({x}, {y}): tipped off its support at {t_s:.3} s: axis {axis:?}, x up {x_up:.3}"
            );
            most_tipped = most_tipped.max(tilt_sin);
            t_s += 0.005;
        }
        assert!(
            most_tipped > 0.99,
            "({x}, {y}) ends horizontal: {most_tipped}"
        );
        motion
            .place(&carried.end_q, &dest)
            .unwrap_or_else(|e| panic!("({x}, {y}): the placement from there: {e}"));
    }
}

/// The move `decision` names, which must set a block of `color` aside.
fn sets_aside(decision: Decision, color: BlockColor) -> crate::task::Move {
    match decision {
        Decision::Move(m) => {
            assert_eq!(m.block.color, color);
            assert_eq!(m.purpose, Purpose::Clear);
            m
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_plan_the_servo_loops_guard_would_refuse_is_not_sent() {
    let cfg = cfg();
    let sc = scene(vec![]);
    let planner = MotionPlanner::new(&cfg, &sc);
    let start = hold_q(&cfg);
    // Shoulder back and elbow folded: the forearm comes down onto the turret (the servo loop's
    // own refusal test).
    let folded = [0.0, -1.738, -2.094, 0.0, -2.0, 0.0];
    let knot = |t_s: f64, q_rad| trajectory::Knot {
        t_s,
        q_rad,
        pump_on: false,
        ramp_s: 0.0,
    };
    let plan = trajectory::Plan::from_knots(
        &[knot(0.0, start), knot(3.0, folded), knot(6.0, start)],
        cfg.plan_options.scaling,
    )
    .unwrap();
    let text = planner.guarded(&plan).expect_err("refused").to_string();
    assert!(text.contains("servo loop would refuse"), "{text}");
    assert!(text.contains(" s "), "names the time: {text}");
    let clear =
        trajectory::Plan::from_knots(&[knot(0.0, start)], cfg.plan_options.scaling).unwrap();
    assert!(planner.guarded(&clear).is_ok());
}
