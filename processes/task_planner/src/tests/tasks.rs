//! Whole tasks from seeded random scenes.

use super::*;

fn report(name: &str, times: &[f64]) {
    let mut sorted = times.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    println!(
        "{name}: {} runs, task time median {median:.1} s, max {:.1} s",
        times.len(),
        sorted[sorted.len() - 1]
    );
}

#[test]
fn stack_completes_from_random_scenes() {
    let cfg = cfg();
    let mut times = Vec::new();
    for seed in 0..5 {
        let (run, cell) = run_task(
            Task::Stack,
            random_scene(seed, false, &cfg),
            seed,
            200.0,
            |_, _, _| false,
        );
        assert_eq!(
            run.step,
            TaskStep::Done,
            "seed {seed}: {:?}",
            run.failed_reason()
        );
        assert_stacked(&cell, &cfg.colors, &cfg);
        times.push(run.elapsed_s);
    }
    report("stack", &times);
}

#[test]
fn stack_unstacks_pre_stacked_inputs_first() {
    let cfg = cfg();
    let mut times = Vec::new();
    for seed in 10..15 {
        let (run, cell) = run_task(
            Task::Stack,
            random_scene(seed, true, &cfg),
            seed,
            250.0,
            |_, _, _| false,
        );
        assert_eq!(
            run.step,
            TaskStep::Done,
            "seed {seed}: {:?}",
            run.failed_reason()
        );
        assert_stacked(&cell, &cfg.colors, &cfg);
        // Inputs arrive stacked: some block had to be set aside to reach one below it.
        let aside = run.count(|e| {
            matches!(
                e,
                LogEvent::Decided {
                    purpose: crate::task::Purpose::Clear,
                    ..
                }
            )
        });
        let buried = random_scene(seed, true, &cfg)
            .iter()
            .any(|b| b.centre_mm[2] > cfg.block_size_mm);
        assert!(buried);
        println!("seed {seed}: {aside} blocks set aside");
        times.push(run.elapsed_s);
    }
    report("stack, pre-stacked", &times);
}

#[test]
fn line_completes_from_random_scenes() {
    let cfg = cfg();
    let mut times = Vec::new();
    for seed in 20..24 {
        let (run, cell) = run_task(
            Task::Line,
            random_scene(seed, false, &cfg),
            seed,
            250.0,
            |_, _, _| false,
        );
        assert_eq!(
            run.step,
            TaskStep::Done,
            "seed {seed}: {:?}",
            run.failed_reason()
        );
        assert_lined(&cell, &cfg);
        times.push(run.elapsed_s);
    }
    report("line", &times);
}

#[test]
fn pick_stack_stacks_three_given_colours() {
    let cfg = cfg();
    let mut times = Vec::new();
    for seed in 30..34u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut colors = cfg.colors.clone();
        colors.shuffle(&mut rng);
        let three = [colors[0], colors[1], colors[2]];
        let scene = random_scene(seed, seed % 2 == 1, &cfg);
        let (run, cell) = run_task(Task::PickStack(three), scene, seed, 150.0, |_, _, _| false);
        assert_eq!(
            run.step,
            TaskStep::Done,
            "seed {seed}: {:?}",
            run.failed_reason()
        );
        assert_stacked(&cell, &three, &cfg);
        times.push(run.elapsed_s);
    }
    report("pick-stack", &times);
}

#[test]
fn same_scene_same_plans() {
    let cfg = cfg();
    let a = run_task(
        Task::Stack,
        random_scene(3, true, &cfg),
        3,
        60.0,
        |_, _, _| false,
    )
    .0;
    let b = run_task(
        Task::Stack,
        random_scene(3, true, &cfg),
        3,
        60.0,
        |_, _, _| false,
    )
    .0;
    assert!(a.plans.len() > 4);
    assert_eq!(a.plans, b.plans);
    assert_eq!(a.events, b.events);
}

#[test]
fn starts_from_anywhere_and_from_a_half_built_tower() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let mut blocks = random_scene(41, false, &cfg);
    // Black, red and orange already stacked at the stack location.
    for (k, color) in cfg.colors.iter().take(3).enumerate() {
        let b = blocks
            .iter_mut()
            .find(|b| b.color == *color)
            .expect("colour");
        b.centre_mm = [cfg.stack_xy_mm[0], cfg.stack_xy_mm[1], (k as f64 + 0.5) * s];
        b.yaw_rad = 0.0;
    }
    // The arm somewhere else entirely: upright.
    let mut cell = FakeCell::new(&cfg, blocks, [0.0, 0.3, -0.4, 0.2, 0.0, 0.0], 41);
    let mut planner = Planner::new(cfg.clone(), Task::Stack, 1);
    let (run, _) = drive(&mut planner, &mut cell, 0, 200.0, |_, _, _| false);
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    assert_stacked(&cell, &cfg.colors, &cfg);
    // The three in place were recognised: never moved.
    let moved_early = run
        .count(|e| matches!(e, LogEvent::Decided { color, .. } if cfg.colors[..3].contains(color)));
    assert_eq!(moved_early, 0);
    assert!(matches!(
        run.events
            .iter()
            .find(|e| matches!(e, LogEvent::PlanSent { .. })),
        Some(LogEvent::PlanSent {
            what: "to an observing pose",
            ..
        })
    ));
}

#[test]
#[ignore = "debugging aid: prints one run's events"]
fn print_one_run() {
    let cfg = cfg();
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let pre = std::env::var("PRE").is_ok();
    let task = match std::env::var("TASK").as_deref() {
        Ok("line") => Task::Line,
        _ => Task::Stack,
    };
    let (run, cell) = run_task(
        task,
        random_scene(seed, pre, &cfg),
        seed,
        200.0,
        |_, _, _| false,
    );
    for e in &run.events {
        if !matches!(e, LogEvent::Waiting { .. }) {
            println!("{e}");
        }
    }
    let only: Option<u64> = std::env::var("PLAN").ok().and_then(|s| s.parse().ok());
    for p in run
        .plans
        .iter()
        .filter(|p| only.is_none_or(|id| p.plan_id == id))
        .take(4)
    {
        println!("plan {}", p.plan_id);
        for k in p.plan.knots() {
            let c = cfg.arm.fk(&k.q_rad).position_mm();
            println!(
                "  t {:.2} pump {} cup {:.0?} q {:.2?}",
                k.t_s, k.pump_on, c, k.q_rad
            );
        }
    }
    println!(
        "{:?} {:.1} s knocks {} rejects {} first {:?}",
        run.step, run.elapsed_s, cell.knocks, cell.rejects, cell.first_knock
    );
    for b in &cell.blocks {
        println!("{:?} {:.1?}", b.color, b.centre_mm);
    }
}

#[test]
fn the_summary_gives_the_tower_bottom_to_top() {
    let cfg = cfg();
    let mut cell = FakeCell::new(&cfg, random_scene(2, false, &cfg), hold_q(&cfg), 2);
    let mut planner = Planner::new(cfg.clone(), Task::Stack, 1);
    let (run, end_ns) = drive(&mut planner, &mut cell, 0, 200.0, |_, _, _| false);
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    let s = planner.summary(end_ns + 5_000_000_000);
    assert!(s.success);
    assert_eq!(s.task, "stack");
    let names: Vec<String> = cfg.colors.iter().map(|c| c.name().to_owned()).collect();
    assert_eq!(s.order, names);
    assert_eq!(s.blocks_placed, 8);
    assert!(
        (s.duration_s - run.elapsed_s).abs() < 0.05,
        "{} vs {}",
        s.duration_s,
        run.elapsed_s
    );
    assert!(s.max_misalignment_mm > 0.0 && s.max_misalignment_mm <= 8.0);
    assert_eq!(s.dropped, 0);
    let json: serde_json::Value = serde_json::from_str(&s.to_json()).expect("json");
    for key in [
        "task",
        "success",
        "order",
        "duration_s",
        "blocks_placed",
        "max_misalignment_mm",
        "dropped",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
}

/// The task's lower bound is below what the planner takes on the same scene (the fake cell
/// follows each plan exactly, so the planner's time is its plans' time, vision aside) and above
/// the dwells alone.
#[test]
fn the_lower_bound_is_below_every_planned_run() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    for (seed, task) in [(0, Task::Stack), (1, Task::Stack), (2, Task::Line)] {
        let blocks = random_scene(seed, false, &cfg);
        let seen: Vec<crate::scene::Seen> = blocks
            .iter()
            .map(|b| crate::scene::Seen {
                color: b.color,
                top_mm: [b.centre_mm[0], b.centre_mm[1], b.centre_mm[2] + 0.5 * s],
                yaw_rad: b.yaw_rad,
            })
            .collect();
        let bound = crate::bound::task_bound(&cfg, task, &seen, &hold_q(&cfg)).unwrap();
        let (run, _) = run_task(task, blocks, seed, 200.0, |_, _, _| false);
        assert_eq!(run.step, TaskStep::Done, "seed {seed}");
        println!(
            "seed {seed} {task:?}: bound {:.1} s ({:.1} moving), planner {:.1} s",
            bound.total_s, bound.moving_s, run.elapsed_s
        );
        assert_eq!(bound.transfers, 8);
        assert!(bound.moving_s > 0.0 && bound.total_s > bound.dwell_s);
        assert!(bound.total_s < run.elapsed_s, "seed {seed}: {bound:?}");
    }
}

#[test]
fn the_sky_stacks_twelve_blocks_as_high_as_the_arm_reaches() {
    let cfg = cfg();
    let max = crate::reachable_layers(&cfg);
    // The seed's arm at the cell's stack location: eight layers, the last from the side.
    assert_eq!(max, 8);
    for seed in 0..3 {
        let (run, cell) = run_task(
            Task::Sky,
            random_scene_with(seed, false, 4, &cfg),
            seed,
            400.0,
            |_, _, _| false,
        );
        assert_eq!(
            run.step,
            TaskStep::Done,
            "seed {seed}: {:?}",
            run.failed_reason()
        );
        let (col, worst) = column_at(&cell, cfg.stack_xy_mm, cfg.block_size_mm);
        assert_eq!(col.len(), max as usize, "seed {seed}: {col:?}");
        assert!(worst <= 0.45 * cfg.block_size_mm, "offset {worst:.1} mm");
        assert!(
            run.message.contains("8 layers, stopped by reach"),
            "{}",
            run.message
        );
        assert_eq!(cell.knocks, 0, "{:?}", cell.first_knock);
    }
}

#[test]
fn the_sky_with_few_blocks_stops_when_none_is_left() {
    let cfg = cfg();
    let mut blocks = random_scene(7, false, &cfg);
    blocks.truncate(5);
    let (run, cell) = run_task(Task::Sky, blocks, 7, 300.0, |_, _, _| false);
    assert_eq!(run.step, TaskStep::Done, "{:?}", run.failed_reason());
    let (col, _) = column_at(&cell, cfg.stack_xy_mm, cfg.block_size_mm);
    assert_eq!(col.len(), 5, "{col:?}");
    assert!(
        run.message.contains("5 layers, stopped by blocks"),
        "{}",
        run.message
    );
}

#[test]
fn sort_puts_every_block_on_a_spot_of_its_zone() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    for seed in 0..3 {
        let pre_stacked = seed == 2;
        let (run, cell) = run_task(
            Task::Sort,
            random_scene_with(seed, pre_stacked, 4, &cfg),
            seed,
            600.0,
            |_, _, _| false,
        );
        assert_eq!(
            run.step,
            TaskStep::Done,
            "seed {seed}: {:?}",
            run.failed_reason()
        );
        assert_eq!(cell.blocks.len(), 12);
        for b in &cell.blocks {
            let spots = cfg.sort.spots_of(b.color);
            let off = spots
                .iter()
                .map(|p| (b.centre_mm[0] - p[0]).hypot(b.centre_mm[1] - p[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(
                off <= cfg.tuning.place_tolerance_mm + 3.0,
                "seed {seed}: {} {off:.1} mm from its zone's nearest spot",
                b.color
            );
            assert!(
                (b.centre_mm[2] - s / 2.0).abs() < 1.0,
                "{} on the board",
                b.color
            );
            let quarter = std::f64::consts::FRAC_PI_2;
            let square = (b.yaw_rad / quarter - (b.yaw_rad / quarter).round()).abs() * quarter;
            assert!(
                square.to_degrees() <= 5.0,
                "seed {seed}: {} at ({:.0}, {:.0}) yaw {:.1} deg; {:?}",
                b.color,
                b.centre_mm[0],
                b.centre_mm[1],
                b.yaw_rad.to_degrees(),
                run.events
                    .iter()
                    .filter(|e| matches!(
                        e,
                        LogEvent::Placed { .. } | LogEvent::PickVerified { .. }
                    ))
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
            );
        }
        assert_eq!(cell.knocks, 0, "{:?}", cell.first_knock);
        times_note(seed, run.elapsed_s);
    }
}

fn times_note(seed: u64, elapsed_s: f64) {
    eprintln!("sort, fake cell, seed {seed}: {elapsed_s:.1} s");
}
