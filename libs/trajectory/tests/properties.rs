//! Property tests: random waypoint lists inside ±2.5 rad, random limits in [0.5, 6] rad/s and,
//! half the time, random acceleration bounds in [2, 100] rad/s², for every scaling.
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
        Just(TimeScaling::Quintic),
        Just(TimeScaling::Pchip),
        Just(TimeScaling::Trapezoid)
    ]
}

fn accel_bound() -> impl Strategy<Value = f64> {
    prop_oneof![Just(f64::INFINITY), 2.0..=100.0]
}

/// A plan with its inputs.
#[derive(Debug)]
struct Case {
    start: Waypoint,
    waypoints: Vec<Waypoint>,
    limits: SpeedLimits,
    options: PlanOptions,
    plan: Plan,
}

fn case() -> impl Strategy<Value = Case> {
    case_of(scaling())
}

/// Cases planned with [`TimeScaling::Pchip`] only.
fn pchip_case() -> impl Strategy<Value = Case> {
    case_of(Just(TimeScaling::Pchip))
}

/// Cases planned with [`TimeScaling::Trapezoid`] only, bounds as for every case.
fn trapezoid_case() -> impl Strategy<Value = Case> {
    case_of(Just(TimeScaling::Trapezoid))
}

/// Trapezoid cases with finite acceleration bounds, so that every ramp is longer than 0.
fn bounded_trapezoid_case() -> impl Strategy<Value = Case> {
    case_with(Just(TimeScaling::Trapezoid), || 2.0..=100.0)
}

fn case_of(scaling: impl Strategy<Value = TimeScaling>) -> impl Strategy<Value = Case> {
    case_with(scaling, accel_bound)
}

/// Cases of `scaling`, each of the two acceleration bounds drawn from `accel_bound()`.
fn case_with<B: Strategy<Value = f64>>(
    scaling: impl Strategy<Value = TimeScaling>,
    accel_bound: impl Fn() -> B,
) -> impl Strategy<Value = Case> {
    let options = (
        scaling,
        0.01..=0.2,
        prop_oneof![Just(0.0), 0.0..=0.5],
        accel_bound(),
        accel_bound(),
    )
        .prop_map(
            |(scaling, min_segment_s, pump_dwell_s, max_accel_rad_s2, max_accel_empty_rad_s2)| {
                PlanOptions {
                    scaling,
                    min_segment_s,
                    pump_dwell_s,
                    release_dwell_s: pump_dwell_s * 1.5,
                    max_accel_rad_s2,
                    max_accel_empty_rad_s2,
                }
            },
        );
    // Repeating a waypoint now and then exercises zero-motion segments.
    let waypoints = proptest::collection::vec((waypoint(), proptest::bool::weighted(0.1)), 1..=8)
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
                options,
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

/// Every joint, sampled 200 times a segment, stays between the segment's end knots and never
/// turns back.
fn monotone_between_knots(plan: &Plan) -> Result<(), TestCaseError> {
    for pair in plan.knots().windows(2) {
        let mut previous = pair[0].q_rad;
        for i in 1..=200 {
            let t_s = pair[0].t_s + (pair[1].t_s - pair[0].t_s) * f64::from(i) / 200.0;
            let q = plan.sample(t_s).q_rad;
            for joint in 0..JOINTS {
                let (a, b) = (pair[0].q_rad[joint], pair[1].q_rad[joint]);
                prop_assert!(
                    q[joint] >= a.min(b) - 1e-12 && q[joint] <= a.max(b) + 1e-12,
                    "joint {joint} leaves [{a}, {b}] at {t_s}: {}",
                    q[joint]
                );
                prop_assert!(
                    (q[joint] - previous[joint]) * (b - a) >= -1e-24,
                    "joint {joint} turns back at {t_s}"
                );
            }
            previous = q;
        }
    }
    Ok(())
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

    #[test]
    fn pchip_plans_keep_the_speed_limits_and_round_trip(case in pchip_case()) {
        let plan = &case.plan;
        prop_assert_eq!(plan.validate_limits(&case.limits, &[-2.5; JOINTS], &[2.5; JOINTS]), Ok(()));
        prop_assert_eq!(plan.validate_accel(&case.options), Ok(()));
        let rebuilt = Plan::from_knots(plan.knots(), plan.scaling()).unwrap();
        for t_s in times(plan).step_by(3) {
            let (a, b) = (plan.sample(t_s), rebuilt.sample(t_s));
            prop_assert_eq!(a.q_rad.map(f64::to_bits), b.q_rad.map(f64::to_bits));
            prop_assert_eq!(a.qd_rad_s.map(f64::to_bits), b.qd_rad_s.map(f64::to_bits));
            for joint in 0..JOINTS {
                prop_assert!(within(a.qd_rad_s[joint].abs(), case.limits.max_rad_s[joint]));
            }
        }
    }

    #[test]
    fn accelerations_stay_within_the_bounds(case in case()) {
        let (plan, options) = (&case.plan, &case.options);
        prop_assume!(plan.scaling() != TimeScaling::Linear);
        prop_assert_eq!(plan.validate_accel(options), Ok(()));
        // Finite differences of the sampled velocity inside each segment: the mean acceleration over
        // each step, never above the segment's peak.
        for (segment, pair) in plan.knots().windows(2).enumerate() {
            let bound = options.accel_bound_rad_s2(pair[0].pump_on);
            let peak = plan.peak_accel_rad_s2(segment).unwrap();
            let mut t_s = pair[0].t_s;
            let mut previous = plan.sample(t_s).qd_rad_s;
            while t_s + STEP_S < pair[1].t_s {
                t_s += STEP_S;
                let qd = plan.sample(t_s).qd_rad_s;
                for joint in 0..JOINTS {
                    let accel = ((qd[joint] - previous[joint]) / STEP_S).abs();
                    let slack = 1e-6 * peak[joint] + 1e-9;
                    prop_assert!(accel <= peak[joint] + slack, "segment {segment} joint {joint}: {accel} > peak {}", peak[joint]);
                    prop_assert!(accel <= bound * (1.0 + 1e-6), "segment {segment} joint {joint}: {accel} > bound {bound}");
                }
                previous = qd;
            }
        }
    }

    #[test]
    fn pchip_knot_velocities_follow_the_definition(case in pchip_case()) {
        let plan = &case.plan;
        let knots = plan.knots();
        let last = knots.len() - 1;
        prop_assert_eq!(plan.knot_velocity_rad_s(0), Some([0.0; JOINTS]));
        prop_assert_eq!(plan.knot_velocity_rad_s(last), Some([0.0; JOINTS]));
        for k in 1..last {
            let d = plan.knot_velocity_rad_s(k).unwrap();
            if knots[k].pump_on != knots[k - 1].pump_on {
                prop_assert_eq!(d, [0.0; JOINTS], "pump switch at knot {}", k);
                continue;
            }
            for (joint, &velocity) in d.iter().enumerate() {
                let before = (knots[k].q_rad[joint] - knots[k - 1].q_rad[joint]) / (knots[k].t_s - knots[k - 1].t_s);
                let after = (knots[k + 1].q_rad[joint] - knots[k].q_rad[joint]) / (knots[k + 1].t_s - knots[k].t_s);
                if (before > 0.0 && after > 0.0) || (before < 0.0 && after < 0.0) {
                    // Same sign as both secants, at most three times the smaller one.
                    prop_assert!(velocity * before > 0.0, "knot {k} joint {joint}");
                    prop_assert!(velocity.abs() <= 3.0 * before.abs().min(after.abs()) * (1.0 + 1e-12));
                } else {
                    prop_assert_eq!(velocity, 0.0, "knot {} joint {} reverses or rests", k, joint);
                }
            }
        }
    }

    #[test]
    fn pchip_velocity_is_continuous_and_joints_monotone(case in pchip_case()) {
        let plan = &case.plan;
        let knots = plan.knots();
        for (k, knot) in knots.iter().enumerate().skip(1) {
            let epsilon_s = 1e-9 * knot.t_s.max(1.0);
            let before = plan.sample(knot.t_s - epsilon_s).qd_rad_s;
            let d = plan.knot_velocity_rad_s(k).unwrap();
            let accel = plan.peak_accel_rad_s2(k - 1).unwrap();
            for joint in 0..JOINTS {
                let gap = (before[joint] - d[joint]).abs();
                prop_assert!(gap <= 2.0 * accel[joint] * epsilon_s + 1e-9, "knot {k} joint {joint}: {gap}");
            }
        }
        monotone_between_knots(plan)?;
    }

    #[test]
    fn trapezoid_velocity_is_continuous(case in bounded_trapezoid_case()) {
        let (plan, options) = (&case.plan, &case.options);
        let bound = options.max_accel_rad_s2.max(options.max_accel_empty_rad_s2);
        // Every ramp is longer than 0, so the arm is at rest at every knot, on both sides.
        let last = plan.knots().len() - 1;
        for (k, knot) in plan.knots().iter().enumerate() {
            prop_assert!(knot.ramp_s > 0.0 || k == last, "knot {} has no ramp", k);
            prop_assert_eq!(plan.sample(knot.t_s).qd_rad_s, [0.0; JOINTS]);
        }
        let mut previous = plan.sample(-STEP_S).qd_rad_s;
        for t_s in times(plan).skip(1) {
            let qd = plan.sample(t_s).qd_rad_s;
            for joint in 0..JOINTS {
                let jump = (qd[joint] - previous[joint]).abs();
                prop_assert!(
                    jump <= bound * STEP_S * (1.0 + 1e-9) + 1e-9,
                    "t {t_s} joint {joint}: velocity jumps {jump} in {STEP_S} s (bound {bound})"
                );
            }
            previous = qd;
        }
    }

    #[test]
    fn trapezoid_joints_stay_between_segment_ends(case in trapezoid_case()) {
        monotone_between_knots(&case.plan)?;
    }

    #[test]
    fn trapezoid_plans_are_never_slower_than_cubic(case in trapezoid_case()) {
        let cubic_options = PlanOptions { scaling: TimeScaling::Cubic, ..case.options };
        let cubic = Plan::through(&case.start, &case.waypoints, &case.limits, &cubic_options).unwrap();
        let trapezoid = &case.plan;
        prop_assert_eq!(trapezoid.knots().len(), cubic.knots().len());
        for (segment, (a, b)) in trapezoid.knots().windows(2).zip(cubic.knots().windows(2)).enumerate() {
            let (ta, tb) = (a[1].t_s - a[0].t_s, b[1].t_s - b[0].t_s);
            prop_assert!(ta <= tb * (1.0 + 1e-12) + 1e-12, "segment {segment}: {ta} > cubic {tb}");
        }
        prop_assert!(
            trapezoid.duration_s() <= cubic.duration_s() * (1.0 + 1e-12),
            "{} > cubic {}", trapezoid.duration_s(), cubic.duration_s()
        );
    }

    #[test]
    fn trapezoid_ramps_fit_their_segments_and_keep_the_bounds(case in trapezoid_case()) {
        let (plan, options) = (&case.plan, &case.options);
        prop_assert_eq!(plan.validate_accel(options), Ok(()));
        let knots = plan.knots();
        prop_assert_eq!(knots.last().unwrap().ramp_s, 0.0);
        for pair in knots.windows(2) {
            prop_assert!(pair[0].ramp_s >= 0.0 && pair[0].ramp_s <= 0.5 * (pair[1].t_s - pair[0].t_s));
        }
    }
}
