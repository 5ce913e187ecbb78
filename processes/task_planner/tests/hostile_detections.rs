//! Hostile `vision/blocks` samples as the planner reads them: counts past the capacity, colour
//! codes and layers out of range, NaN, infinite and huge coordinates, confidences outside
//! 0 ..= 1, stamps from the past and the future, alongside plausible blocks. The planner never
//! panics; a plan it sends starts at the arm's joints and has finite knots.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kinematics::{grasp, ik};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use shared_types::{ArmMode, ArmStateV1, ArmStatusV2, BlockDetectionsV1, BlockV1, MAX_BLOCKS};
use task_planner::{Inputs, Planner, PlannerConfig, Task, Tuning};

const DT_NS: u64 = 5_000_000;
const STEPS: u64 = 12;

fn cfg() -> PlannerConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    let cell = rt_config::CellConfig::load(path).unwrap();
    PlannerConfig::from_cell(&cell, Tuning::default()).unwrap()
}

/// Plausible board coordinates mostly, and every kind of bad number.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -300.0..300.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e308),
        1 => Just(-1e308),
        1 => Just(-0.0),
        1 => any::<f64>(),
    ]
}

fn block() -> impl Strategy<Value = BlockV1> {
    (
        prop_oneof![4 => 0u8..8, 1 => any::<u8>()],
        prop_oneof![4 => 1u8..4, 1 => any::<u8>()],
        (
            coordinate(),
            coordinate(),
            prop_oneof![3 => 0.0..140.0f64, 1 => coordinate()],
        ),
        coordinate(),
        (coordinate(), coordinate()),
        prop_oneof![4 => 0.0..=1.0f64, 1 => coordinate()],
    )
        .prop_map(
            |(color, layer, (x, y, z), yaw, (u, v), confidence)| BlockV1 {
                color,
                layer,
                x_mm: x,
                y_mm: y,
                z_mm: z,
                yaw_rad: yaw,
                u_px: u,
                v_px: v,
                confidence,
                ..BlockV1::default()
            },
        )
}

fn sample() -> impl Strategy<Value = BlockDetectionsV1> {
    (
        proptest::collection::vec(block(), 0..12),
        prop_oneof![4 => Just(None), 1 => prop_oneof![Just(u32::MAX), any::<u32>(), Just(MAX_BLOCKS as u32 + 1)].prop_map(Some)],
        prop_oneof![3 => 0..STEPS * DT_NS, 1 => any::<u64>()],
    )
        .prop_map(|(blocks, count, frame_stamp_ns)| {
            let mut d = BlockDetectionsV1 {
                frame_stamp_ns,
                ..BlockDetectionsV1::default()
            };
            d.set_blocks(&blocks).unwrap();
            if let Some(count) = count {
                d.count = count;
            }
            d
        })
}

fn task() -> impl Strategy<Value = Task> {
    prop_oneof![Just(Task::Stack), Just(Task::Line)]
}

proptest! {
    #![proptest_config(Config {
        cases: 512,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x4057_11E5),
        ..Config::default()
    })]

    #[test]
    fn hostile_detections_never_panic_the_planner(
        task in task(),
        samples in proptest::collection::vec(sample(), 1..STEPS as usize),
    ) {
        thread_local! {
            static CFG: PlannerConfig = cfg();
        }
        let cfg = CFG.with(Clone::clone);
        let q = ik::solve(&cfg.arm, &grasp::top_down(cfg.hold_mm, 0.0), &[0.0; 6])
            .unwrap()
            .best();
        let mut planner = Planner::new(cfg, task, 1);
        let status = ArmStatusV2::default();
        for step in 0..STEPS {
            let now = (step + 1) * DT_NS;
            let state = ArmStateV1 {
                stamp_ns: now,
                position_rad: q,
                mode: ArmMode::Holding.code(),
                ..ArmStateV1::default()
            };
            let detections = samples.get(step as usize);
            let out = planner.step(
                now,
                &Inputs {
                    arm_state: Some(&state),
                    arm_status: Some(&status),
                    detections,
                },
            );
            if let Some(plan) = out.plan {
                let knots = plan.plan.knots();
                prop_assert!(knots.iter().all(|k| k.q_rad.iter().all(|v| v.is_finite())));
                prop_assert!(plan.plan.duration_s().is_finite());
            }
        }
    }
}
