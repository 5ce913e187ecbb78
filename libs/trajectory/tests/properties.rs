//! Property tests: random waypoint lists inside ±2.5 rad and random limits in [0.5, 6] rad/s.
//!
//! The runner is seeded so that every run explores the same cases.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use trajectory::{
    JOINTS, Joints, Lookahead, Plan, PlanOptions, SpeedLimits, TimeScaling, Waypoint,
};

/// Sampling step of the fine checks, like the 1 kHz servo loop.
const STEP_S: f64 = 1e-3;
/// Relative slack on speed checks, for float rounding.
const TOLERANCE: f64 = 1e-9;

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x7265_7861_726d),
        ..Config::default()
    }
}

fn joints(range: std::ops::RangeInclusive<f64>) -> impl Strategy<Value = Joints> {
    proptest::array::uniform6(range)
}

fn waypoint() -> impl Strategy<Value = Waypoint> {
    (joints(-2.5..=2.5), any::<bool>()).prop_map(|(q_rad, pump_on)| Waypoint { q_rad, pump_on })
}

fn scaling() -> impl Strategy<Value = TimeScaling> {
    prop_oneof![
        Just(TimeScaling::Linear),
        Just(TimeScaling::Cubic),
        Just(TimeScaling::Quintic)
    ]
}

/// A plan with its inputs.
#[derive(Debug)]
struct Case {
    start: Waypoint,
    waypoints: Vec<Waypoint>,
    limits: SpeedLimits,
    plan: Plan,
}

fn case() -> impl Strategy<Value = Case> {
    let options = (scaling(), 0.01..=0.2, prop_oneof![Just(0.0), 0.0..=0.5]).prop_map(
        |(scaling, min_segment_s, pump_dwell_s)| PlanOptions {
            scaling,
            min_segment_s,
            pump_dwell_s,
            release_dwell_s: pump_dwell_s * 1.5,
            max_accel_rad_s2: f64::INFINITY,
        },
    );
    // Repeating a waypoint now and then exercises zero-motion segments.
    let waypoints = proptest::collection::vec((waypoint(), proptest::bool::weighted(0.1)), 1..=5)
        .prop_map(|list| {
            let mut out: Vec<Waypoint> = Vec::with_capacity(list.len());
            for (waypoint, repeat) in list {
                out.push(match out.last() {
                    Some(previous) if repeat => *previous,
                    _ => waypoint,
                });
            }
            out
        });
    (waypoint(), waypoints, joints(0.5..=6.0), options).prop_map(
        |(start, waypoints, max_rad_s, options)| {
            let limits = SpeedLimits::new(max_rad_s).unwrap();
            let plan = Plan::through(&start, &waypoints, &limits, &options).unwrap();
            Case {
                start,
                waypoints,
                limits,
                plan,
            }
        },
    )
}

/// Sample times every `STEP_S` from just before the start to just after the end.
fn times(plan: &Plan) -> impl Iterator<Item = f64> + '_ {
    let steps = (plan.duration_s() / STEP_S).ceil() as u32 + 2;
    (0..=steps).map(|i| f64::from(i) * STEP_S - STEP_S)
}

fn within(speed_rad_s: f64, max_rad_s: f64) -> bool {
    speed_rad_s <= max_rad_s * (1.0 + TOLERANCE)
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn sampled_speed_never_exceeds_the_limit(case in case()) {
        let max = case.limits.max_rad_s;
        let mut previous = case.plan.sample(-STEP_S).q_rad;
        for t_s in times(&case.plan).skip(1) {
            let sample = case.plan.sample(t_s);
            for joint in 0..JOINTS {
                let qd = sample.qd_rad_s[joint].abs();
                prop_assert!(within(qd, max[joint]), "t {t_s} joint {joint}: |qd| {qd} > {}", max[joint]);
                let finite_difference = (sample.q_rad[joint] - previous[joint]).abs() / STEP_S;
                prop_assert!(
                    within(finite_difference, max[joint]),
                    "t {t_s} joint {joint}: |Δq/Δt| {finite_difference} > {}", max[joint]
                );
            }
            previous = sample.q_rad;
        }
    }

    #[test]
    fn plans_pass_through_every_waypoint_exactly(case in case()) {
        let plan = &case.plan;
        prop_assert_eq!(plan.sample(0.0).q_rad, case.start.q_rad);
        prop_assert_eq!(plan.sample(0.0).pump_on, case.start.pump_on);
        // Each waypoint is a knot, in order (pump dwells add a copy right after it).
        let mut knots = plan.knots().iter().skip(1);
        for waypoint in &case.waypoints {
            let knot = knots.find(|k| k.q_rad == waypoint.q_rad && k.pump_on == waypoint.pump_on);
            let knot = knot.ok_or_else(|| TestCaseError::fail(format!("{waypoint:?} is not a knot")))?;
            prop_assert_eq!(plan.sample(knot.t_s).q_rad, waypoint.q_rad);
            prop_assert_eq!(plan.sample(knot.t_s).pump_on, waypoint.pump_on);
        }
        let last = case.waypoints.last().unwrap();
        let end = plan.sample(plan.duration_s());
        prop_assert_eq!(end.q_rad.map(f64::to_bits), last.q_rad.map(f64::to_bits));
        prop_assert_eq!(end.qd_rad_s, [0.0; JOINTS]);
        prop_assert_eq!(end.pump_on, last.pump_on);
    }

    #[test]
    fn validate_limits_accepts_what_through_makes(case in case()) {
        let result = case.plan.validate_limits(&case.limits, &[-2.5; JOINTS], &[2.5; JOINTS]);
        prop_assert_eq!(result, Ok(()));
    }

    #[test]
    fn knots_round_trip_exactly(case in case()) {
        let rebuilt = Plan::from_knots(case.plan.knots(), case.plan.scaling()).unwrap();
        prop_assert_eq!(&rebuilt, &case.plan);
    }

    #[test]
    fn pump_events_are_the_flag_changes_of_the_samples(case in case()) {
        for (t_s, pump_on) in case.plan.pump_events() {
            prop_assert_eq!(case.plan.sample(t_s).pump_on, pump_on);
            prop_assert_eq!(case.plan.sample(t_s - 1e-9).pump_on, !pump_on);
        }
    }

    #[test]
    fn lookahead_speed_is_within_bounds_and_the_goal_is_on_the_plan(
        case in case(),
        lookahead_s in 0.0..=0.5,
        min_rad_s in joints(1e-3..=0.5),
        span_rad_s in joints(0.0..=5.0),
    ) {
        let max_rad_s: Joints = std::array::from_fn(|j| min_rad_s[j] + span_rad_s[j]);
        let sampler = Lookahead::new(lookahead_s, min_rad_s, max_rad_s).unwrap();
        // Every 7th step keeps the case fast; the speed property above already covers every step.
        for t_s in times(&case.plan).step_by(7) {
            let command = sampler.command(&case.plan, t_s);
            prop_assert_eq!(command.goal_rad, case.plan.sample(t_s + lookahead_s).q_rad);
            prop_assert_eq!(command.pump_on, case.plan.sample(t_s).pump_on);
            for joint in 0..JOINTS {
                let speed = command.speed_rad_s[joint];
                prop_assert!(speed > 0.0, "t {t_s} joint {joint}: speed {speed}");
                prop_assert!(
                    (min_rad_s[joint]..=max_rad_s[joint]).contains(&speed),
                    "t {t_s} joint {joint}: speed {speed} outside [{}, {}]", min_rad_s[joint], max_rad_s[joint]
                );
            }
        }
    }
}
