//! Hostile plans and commands: any bytes in any field of a `TrajectoryV2` or an `ArmCommandV2`
//! never panic the checker or the core, and a refused plan never moves the arm (the goals the
//! core writes stay where they were).

use proptest::prelude::*;
use shared_types::{ArmCommandV2, KnotV1, MAX_KNOTS, TrajectoryV2, WireText};

use super::tests::{ME, Rig};
use super::*;

/// Any value, the interesting ones often: NaN, infinities, huge, tiny, the limits.
fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(0.0),
        -4.0f64..4.0,
        any::<f64>(),
    ]
}

fn any_knot() -> impl Strategy<Value = KnotV1> {
    (
        prop_oneof![Just(0u64), 0u64..5_000_000_000, any::<u64>()],
        proptest::array::uniform6(any_f64()),
        any::<u8>(),
        prop_oneof![Just(0u32), any::<u32>()],
    )
        .prop_map(|(t_ns, q_rad, pump, ramp_ns)| {
            let mut k = KnotV1::new(t_ns, q_rad, false).with_ramp(ramp_ns);
            k.pump_on = pump;
            k
        })
}

fn any_plan() -> impl Strategy<Value = TrajectoryV2> {
    (
        proptest::collection::vec(any_knot(), 0..12),
        prop_oneof![Just(0u32), 0u32..(MAX_KNOTS as u32 + 3), any::<u32>()],
        any::<u8>(),
        prop_oneof![Just(0u64), Just(ME.0), any::<u64>()],
        prop_oneof![Just(0u64), 1u64..1_000, any::<u64>()],
        any::<i64>(),
    )
        .prop_map(
            |(knots, count, scaling, commander_id, plan_id, stamp_shift)| {
                let mut t = TrajectoryV2 {
                    plan_id,
                    commander_id,
                    scaling,
                    ..TrajectoryV2::default()
                };
                t.knots[..knots.len()].copy_from_slice(&knots);
                t.knot_count = if count % 2 == 0 {
                    knots.len() as u32
                } else {
                    count
                };
                // Stamps around the rig's clock, or anywhere.
                t.stamp_ns = 10_000_000_000u64.wrapping_add_signed(stamp_shift % 20_000_000_000);
                t
            },
        )
}

fn any_command() -> impl Strategy<Value = ArmCommandV2> {
    (
        any::<u8>(),
        prop_oneof![Just(0u64), Just(ME.0), any::<u64>()],
        any::<u32>(),
        any::<[u8; 3]>(),
        proptest::collection::vec(any::<u8>(), 0..24),
    )
        .prop_map(|(command, commander_id, lease_ms, pad, name)| {
            let mut c = ArmCommandV2 {
                seq: 1,
                stamp_ns: 0,
                commander_id,
                lease_ms,
                command,
                pad,
                commander_name: WireText::EMPTY,
            };
            c.commander_name = WireText::new(&String::from_utf8_lossy(&name));
            c
        })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 512,
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6A_4D),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn hostile_plans_never_panic_and_a_refused_plan_never_moves_the_arm(
        plans in proptest::collection::vec(any_plan(), 1..4),
    ) {
        let mut rig = Rig::new().started();
        let mut checker = PlanChecker::new(rig.core.config().limits.clone()).unwrap();
        for plan in &plans {
            let _ = checker.check(plan, rig.now_ns);
            let goals: [u16; JOINTS] = core::array::from_fn(|j| rig.bus.servos[j].goal_ticks);
            let before = rig.core.status.rejected_plans;
            let out = rig.step_with(core::slice::from_ref(plan), &[], &[]);
            if out.status.rejected_plans > before {
                for _ in 0..5 {
                    rig.step();
                }
                let after: [u16; JOINTS] =
                    core::array::from_fn(|j| rig.bus.servos[j].goal_ticks);
                prop_assert_eq!(after, goals, "a refused plan moved the arm");
            }
        }
    }

    #[test]
    fn hostile_commands_never_panic(
        commands in proptest::collection::vec(any_command(), 1..8),
    ) {
        let mut rig = Rig::new().started();
        for command in &commands {
            rig.step_with(&[], core::slice::from_ref(command), &[]);
        }
        for _ in 0..20 {
            rig.step();
        }
    }
}
