//! Planner time per decision: one `Planner::step` that reads a fresh picture, decides the next
//! move and builds its pick plan (IK of every pose, collision checks, timing); and the parts.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use shared_types::{ArmMode, ArmStateV1, BlockColor, BlockDetectionsV1, BlockV1};
use task_planner::motion::MotionPlanner;
use task_planner::scene::Scene;
use task_planner::task::{Dest, assess};
use task_planner::{Inputs, Planner, PlannerConfig, Task, Tuning};

fn cfg() -> PlannerConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    let cell = rt_config::CellConfig::load(path).unwrap();
    PlannerConfig::from_cell(&cell, Tuning::default()).unwrap()
}

/// Eight blocks around the board, two of them stacked.
fn detections(frame_stamp_ns: u64) -> BlockDetectionsV1 {
    let spots = [
        (BlockColor::Black, 120.0, 150.0, 35.0),
        (BlockColor::Red, 140.0, -84.0, 35.0),
        (BlockColor::Orange, -24.0, 160.0, 35.0),
        (BlockColor::Yellow, 40.0, -150.0, 35.0),
        (BlockColor::Green, -130.0, -130.0, 35.0),
        (BlockColor::Blue, -130.0, -130.0, 70.0),
        (BlockColor::Violet, 60.0, 170.0, 35.0),
        (BlockColor::Pink, -150.0, 120.0, 35.0),
    ];
    let mut d = BlockDetectionsV1 {
        seq: 1,
        stamp_ns: frame_stamp_ns,
        frame_seq: 1,
        frame_stamp_ns,
        ..BlockDetectionsV1::default()
    };
    for (color, x, y, z) in spots {
        d.push_block(BlockV1 {
            color: color.code(),
            layer: (z / 35.0) as u8,
            x_mm: x,
            y_mm: y,
            z_mm: z,
            yaw_rad: 0.2,
            confidence: 1.0,
            ..BlockV1::default()
        })
        .unwrap();
    }
    d
}

fn bench(c: &mut Criterion) {
    let cfg = cfg();
    // The arm at the observing pose (straight up over its base), where every decision starts.
    let [shoulder, elbow, wrist1, wrist2] = cfg.tuning.observe_rad;
    let q = [0.0, shoulder, elbow, wrist1, wrist2, 0.0];
    let state = ArmStateV1 {
        position_rad: q,
        mode: ArmMode::Holding.code(),
        ..ArmStateV1::default()
    };
    let mut observing = Planner::new(cfg.clone(), Task::Stack, 1);
    let idle = Inputs {
        arm_state: Some(&state),
        ..Inputs::default()
    };
    observing.step(1_000, &idle);
    let fresh = detections(1_000_000_000);
    let inputs = Inputs {
        arm_state: Some(&state),
        arm_status: None,
        detections: Some(&fresh),
    };
    c.bench_function("planner step: decide and build a pick plan", |b| {
        b.iter_batched(
            || observing.clone(),
            |mut planner| {
                let out = planner.step(1_200_000_000, black_box(&inputs));
                assert!(out.plan.is_some(), "{:?}", out.events);
                out
            },
            BatchSize::SmallInput,
        );
    });
    c.bench_function("planner step: idle (waiting for a picture)", |b| {
        let mut planner = observing.clone();
        b.iter(|| planner.step(black_box(2_000), &idle));
    });

    let scene = Scene::from_detections(&fresh, 0.5).unwrap();
    let slots = Task::Stack.slots(&cfg);
    c.bench_function("assess: 8 slots, 8 blocks", |b| {
        b.iter(|| assess(black_box(&slots), true, &scene, &cfg, 0, &[]));
    });
    let motion = MotionPlanner::new(&cfg, &scene);
    let block = scene.blocks[0];
    let dest = Dest {
        xy_mm: cfg.stack_xy_mm,
        layer: 1,
        support_z_mm: 0.0,
        yaw_rad: 0.0,
    };
    c.bench_function("pick plan (Eq. 13), 8 obstacles", |b| {
        b.iter(|| motion.pick(black_box(&q), &block, &dest).unwrap());
    });
    let side = Dest {
        layer: 6,
        support_z_mm: 5.0 * 35.0,
        ..dest
    };
    c.bench_function("pick plan (Eq. 13) to a side placement, layer 6", |b| {
        b.iter(|| motion.pick(black_box(&q), &block, &side).unwrap());
    });
    // From where that pick leaves the arm (the pre-place pose).
    let at_pre = motion.pick(&q, &block, &side).unwrap().end_q;
    c.bench_function("place plan (Eq. 14), side placement, layer 6", |b| {
        b.iter(|| motion.place(black_box(&at_pre), &side).unwrap());
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
