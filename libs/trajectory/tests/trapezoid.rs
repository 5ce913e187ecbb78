//! The trapezoidal velocity profile ([`TimeScaling::Trapezoid`]) through the public API: the
//! closed-form timing of `Plan::through`, the ramp carried by the knots and its validation, and
//! the exact peaks against dense sampling.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use approx::assert_relative_eq;
use trajectory::{
    JOINTS, Joints, Knot, Plan, PlanError, PlanOptions, SpeedLimits, TimeScaling, Waypoint,
};

fn wp(q_rad: Joints, pump_on: bool) -> Waypoint {
    Waypoint { q_rad, pump_on }
}

/// `q0` on joint 0, `q1` on joint 1, the rest still.
fn q2(q0: f64, q1: f64) -> Joints {
    [q0, q1, 0.0, 0.0, 0.0, 0.0]
}

fn options(scaling: TimeScaling, accel_rad_s2: f64) -> PlanOptions {
    PlanOptions {
        scaling,
        min_segment_s: 0.05,
        pump_dwell_s: 0.0,
        release_dwell_s: 0.0,
        max_accel_rad_s2: accel_rad_s2,
        max_accel_empty_rad_s2: accel_rad_s2,
    }
}

fn trapezoid(accel_rad_s2: f64) -> PlanOptions {
    options(TimeScaling::Trapezoid, accel_rad_s2)
}

/// A plan of one move from rest at the origin to `goal`.
fn one_move(goal: Joints, max_rad_s: Joints, options: &PlanOptions) -> Plan {
    let limits = SpeedLimits::new(max_rad_s).unwrap();
    Plan::through(
        &wp([0.0; JOINTS], false),
        &[wp(goal, false)],
        &limits,
        options,
    )
    .unwrap()
}

fn max_of(values: &Joints) -> f64 {
    values.iter().copied().fold(0.0, f64::max)
}

#[test]
fn a_long_move_reaches_full_speed_in_d_over_v_plus_v_over_a() {
    // 2 rad at 1 rad/s with 4 rad/s²: 2 s at full speed plus v / a = 0.25 s for the two ramps.
    let plan = one_move(q2(2.0, -0.5), [1.0; JOINTS], &trapezoid(4.0));
    assert_relative_eq!(
        plan.duration_s(),
        2.0 / 1.0 + 1.0 / 4.0,
        max_relative = 1e-15
    );
    let knots = plan.knots();
    assert_relative_eq!(knots[0].ramp_s, 0.25, max_relative = 1e-12);
    assert_eq!(knots[1].ramp_s, 0.0);
    let speed = plan.peak_speed_rad_s(0).unwrap();
    let accel = plan.peak_accel_rad_s2(0).unwrap();
    assert_relative_eq!(speed[0], 1.0, max_relative = 1e-12);
    assert_relative_eq!(speed[1], 0.25, max_relative = 1e-12);
    assert_relative_eq!(accel[0], 4.0, max_relative = 1e-12);
    assert_relative_eq!(accel[1], 1.0, max_relative = 1e-12);
    assert_eq!(speed[2..], [0.0; 4]);
    assert_eq!(accel[2..], [0.0; 4]);
    // Full speed on the whole cruise, from the end of the ramp to the start of the deceleration.
    for t_s in [0.25, 0.5, 1.125, 1.75, 2.0] {
        assert_relative_eq!(plan.sample(t_s).qd_rad_s[0], 1.0, max_relative = 1e-12);
    }
    assert_relative_eq!(plan.sample(0.125).qd_rad_s[0], 0.5, max_relative = 1e-12);
}

#[test]
fn the_slowest_joint_sets_the_cruise_and_the_largest_move_the_ramp() {
    // u = max(2 / 2, 1 / 0.4) = 2.5 s (joint 1); w = 2 rad / 4 = 0.5 s² (joint 0):
    // T = u + w / u = 2.7 s, r = w / u = 0.2 s.
    let plan = one_move(
        q2(2.0, 1.0),
        [2.0, 0.4, 2.0, 2.0, 2.0, 2.0],
        &trapezoid(4.0),
    );
    assert_relative_eq!(plan.duration_s(), 2.7, max_relative = 1e-15);
    assert_relative_eq!(plan.knots()[0].ramp_s, 0.2, max_relative = 1e-12);
    let speed = plan.peak_speed_rad_s(0).unwrap();
    assert_relative_eq!(speed[1], 0.4, max_relative = 1e-12);
    assert!(speed[0] < 2.0);
    assert_relative_eq!(
        plan.peak_accel_rad_s2(0).unwrap()[0],
        4.0,
        max_relative = 1e-12
    );
}

#[test]
fn a_short_move_is_the_triangle_of_two_sqrt_d_over_a() {
    // 0.1 rad at 2 rad/s with 10 rad/s²: u = 0.05 s, w = 0.01 s² > u², so T = 2 √(D / a) = 0.2 s
    // and the speed peaks at D / (T / 2) = 1 rad/s, half the limit.
    let plan = one_move(q2(0.1, 0.0), [2.0; JOINTS], &trapezoid(10.0));
    assert_relative_eq!(
        plan.duration_s(),
        2.0 * (0.1f64 / 10.0).sqrt(),
        max_relative = 1e-15
    );
    assert_relative_eq!(plan.knots()[0].ramp_s, 0.1, max_relative = 1e-12);
    assert!(plan.knots()[0].ramp_s <= 0.5 * plan.duration_s());
    let peak = plan.peak_speed_rad_s(0).unwrap()[0];
    assert_relative_eq!(peak, 1.0, max_relative = 1e-12);
    assert_relative_eq!(plan.sample(0.1).qd_rad_s[0], 1.0, max_relative = 1e-12);
    assert_relative_eq!(
        plan.peak_accel_rad_s2(0).unwrap()[0],
        10.0,
        max_relative = 1e-12
    );
}

#[test]
fn a_tiny_move_is_stretched_to_the_floor_with_the_gentlest_ramp() {
    // Triangle of 0.02 s stretched to the 0.05 s floor: r = min(T / 2, T - u) = T / 2.
    let plan = one_move(q2(0.01, 0.0), [2.0; JOINTS], &trapezoid(100.0));
    assert_eq!(plan.duration_s(), 0.05);
    assert_relative_eq!(plan.knots()[0].ramp_s, 0.025, max_relative = 1e-12);
    // 0.08 rad at 2 rad/s without a bound: u = 0.04 s, stretched to 0.05 s; the ramp keeps the
    // speed at the limit, r = T - u = 0.01 s < T / 2.
    let plan = one_move(q2(0.08, 0.0), [2.0; JOINTS], &trapezoid(f64::INFINITY));
    assert_eq!(plan.duration_s(), 0.05);
    assert_relative_eq!(plan.knots()[0].ramp_s, 0.01, max_relative = 1e-9);
    assert_relative_eq!(
        plan.peak_speed_rad_s(0).unwrap()[0],
        2.0,
        max_relative = 1e-9
    );
    // Within the bound that the floor keeps: 0.08 / (0.01 · 0.04) = 200 rad/s².
    assert_relative_eq!(
        plan.peak_accel_rad_s2(0).unwrap()[0],
        200.0,
        max_relative = 1e-9
    );
}

#[test]
fn without_a_bound_a_long_move_has_no_ramp_and_steps_its_speed() {
    let plan = one_move(q2(1.0, 0.0), [2.0; JOINTS], &trapezoid(f64::INFINITY));
    assert_eq!(plan.duration_s(), 0.5);
    assert_eq!(plan.knots()[0].ramp_s, 0.0);
    assert_eq!(plan.peak_accel_rad_s2(0).unwrap()[0], f64::INFINITY);
    assert_eq!(plan.sample(0.0).qd_rad_s[0], 2.0);
    assert_eq!(plan.sample(0.25).q_rad[0], 0.5);
    // No bound, nothing to violate.
    assert_eq!(plan.validate_accel(&trapezoid(f64::INFINITY)), Ok(()));
}

/// Waypoints, limits and bounds: long and short moves, several joints, the pump switching.
fn scenarios() -> Vec<(Waypoint, Vec<Waypoint>, SpeedLimits, PlanOptions)> {
    let limits = SpeedLimits::new([1.5, 1.2, 2.0, 2.5, 3.0, 3.0]).unwrap();
    let start = wp([0.0, 0.3, -0.6, 0.3, 0.0, 0.0], false);
    let route = vec![
        wp([0.9, -0.4, 1.1, 0.2, 0.45, 0.0], false),
        wp([0.9, -0.4, 1.2, 0.1, 0.45, 0.0], true),
        wp([0.92, -0.38, 1.2, 0.1, 0.45, 0.01], true),
        wp([-0.7, -0.3, 0.9, 0.5, -0.35, 0.0], true),
        wp([-0.7, -0.3, 0.9, 0.5, -0.35, 0.0], false),
        wp([0.0, 0.3, -0.6, 0.3, 0.0, 0.0], false),
    ];
    let mut out = Vec::new();
    for (full, empty) in [
        (f64::INFINITY, f64::INFINITY),
        (30.0, 80.0),
        (2.0, 5.0),
        (0.5, 0.5),
    ] {
        for (pump_dwell_s, min_segment_s) in [(0.0, 0.05), (0.3, 0.02), (0.2, 0.4)] {
            let options = PlanOptions {
                scaling: TimeScaling::Trapezoid,
                min_segment_s,
                pump_dwell_s,
                release_dwell_s: 1.5 * pump_dwell_s,
                max_accel_rad_s2: full,
                max_accel_empty_rad_s2: empty,
            };
            out.push((start, route.clone(), limits, options));
        }
    }
    out
}

#[test]
fn trapezoid_is_never_slower_than_cubic() {
    for (start, route, limits, options) in scenarios() {
        let trapezoid = Plan::through(&start, &route, &limits, &options).unwrap();
        let cubic_options = PlanOptions {
            scaling: TimeScaling::Cubic,
            ..options
        };
        let cubic = Plan::through(&start, &route, &limits, &cubic_options).unwrap();
        assert_eq!(trapezoid.knots().len(), cubic.knots().len());
        // Segment by segment, not only in total.
        for (segment, (a, b)) in trapezoid
            .knots()
            .windows(2)
            .zip(cubic.knots().windows(2))
            .enumerate()
        {
            let (ta, tb) = (a[1].t_s - a[0].t_s, b[1].t_s - b[0].t_s);
            assert!(
                ta <= tb * (1.0 + 1e-12),
                "{options:?} segment {segment}: {ta} > {tb}"
            );
        }
        let ratio = trapezoid.duration_s() / cubic.duration_s();
        assert!(ratio <= 1.0, "{options:?}: ratio {ratio}");
        assert!(ratio > 0.5, "{options:?}: ratio {ratio}");
    }
    // The figures of the doc: at full speed 2/3 of a cubic (D / v against 1.5 D / v), and for an
    // accel-bound move 2 / √6.
    let limits = [1.0; JOINTS];
    let ratio = |goal: Joints, accel: f64| {
        let a = one_move(goal, limits, &trapezoid(accel)).duration_s();
        let b = one_move(goal, limits, &options(TimeScaling::Cubic, accel)).duration_s();
        a / b
    };
    assert_relative_eq!(
        ratio(q2(2.0, 0.0), f64::INFINITY),
        2.0 / 3.0,
        max_relative = 1e-12
    );
    assert_relative_eq!(
        ratio(q2(0.5, 0.0), 1.0),
        2.0 / 6f64.sqrt(),
        max_relative = 1e-12
    );
}

#[test]
fn pump_dwells_hold_still_with_half_their_length_as_ramp() {
    let options = PlanOptions {
        pump_dwell_s: 0.3,
        release_dwell_s: 0.5,
        ..trapezoid(20.0)
    };
    let limits = SpeedLimits::new([2.0; JOINTS]).unwrap();
    let grip = wp(q2(1.0, 0.5), true);
    let release = wp(q2(0.0, 0.5), false);
    let plan = Plan::through(
        &wp([0.0; JOINTS], false),
        &[grip, release],
        &limits,
        &options,
    )
    .unwrap();
    // start, grip, grip held, release, release held.
    let knots = plan.knots();
    assert_eq!(knots.len(), 5);
    for (k, hold_s) in [(1, 0.3), (3, 0.5)] {
        assert_eq!(knots[k].q_rad, knots[k + 1].q_rad);
        assert_relative_eq!(
            knots[k + 1].t_s - knots[k].t_s,
            hold_s,
            max_relative = 1e-12
        );
        assert_eq!(knots[k].ramp_s, 0.5 * hold_s);
        assert_eq!(plan.peak_speed_rad_s(k), Some([0.0; JOINTS]));
        assert_eq!(plan.peak_accel_rad_s2(k), Some([0.0; JOINTS]));
        for i in 0..=20 {
            let t_s = knots[k].t_s + (knots[k + 1].t_s - knots[k].t_s) * f64::from(i) / 20.0;
            let sample = plan.sample(t_s);
            assert_eq!(sample.q_rad, knots[k].q_rad, "t = {t_s}");
            assert_eq!(sample.qd_rad_s, [0.0; JOINTS], "t = {t_s}");
        }
    }
    assert!(knots[1].pump_on && knots[2].pump_on && !knots[3].pump_on);
    assert_eq!(knots[4].ramp_s, 0.0);
    // The moving segments keep their own timing: 1 rad at 2 rad/s with 20 rad/s².
    assert_relative_eq!(knots[1].t_s, 0.5 + 0.1, max_relative = 1e-12);
    assert_relative_eq!(knots[0].ramp_s, 0.1, max_relative = 1e-12);
    assert_eq!(plan.validate_accel(&options), Ok(()));
}

/// A valid two-segment trapezoid knot list: 1 s then 2 s.
fn knots() -> Vec<Knot> {
    let at = |t_s: f64, q0: f64, ramp_s: f64| Knot {
        t_s,
        q_rad: q2(q0, -q0),
        pump_on: false,
        ramp_s,
    };
    vec![at(0.0, 0.0, 0.25), at(1.0, 1.0, 1.0), at(3.0, 0.0, 0.0)]
}

fn bad_ramp(knots: &[Knot], scaling: TimeScaling) -> (usize, f64, f64, TimeScaling, String) {
    match Plan::from_knots(knots, scaling) {
        Err(
            error @ PlanError::BadRamp {
                knot,
                ramp_s,
                half_segment_s,
                scaling,
            },
        ) => (knot, ramp_s, half_segment_s, scaling, error.to_string()),
        other => panic!("expected BadRamp, got {other:?}"),
    }
}

#[test]
fn valid_ramps_are_accepted_up_to_half_the_segment() {
    assert!(Plan::from_knots(&knots(), TimeScaling::Trapezoid).is_ok());
    // Zero ramps (linear-like) are fine; so is a hair over half for rounding on the wire.
    let mut list = knots();
    list[0].ramp_s = 0.0;
    list[1].ramp_s = 1.0 + 5e-9;
    assert!(Plan::from_knots(&list, TimeScaling::Trapezoid).is_ok());
    list[0].ramp_s = -0.0;
    assert!(Plan::from_knots(&list, TimeScaling::Trapezoid).is_ok());
}

#[test]
fn a_negative_or_non_finite_ramp_is_refused_naming_the_knot() {
    for value in [-0.1, -1e-12, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut list = knots();
        list[1].ramp_s = value;
        let (knot, ramp_s, half_s, scaling, message) = bad_ramp(&list, TimeScaling::Trapezoid);
        assert_eq!(knot, 1, "{value}");
        assert_eq!(ramp_s.to_bits(), value.to_bits());
        assert_eq!(half_s, 1.0);
        assert_eq!(scaling, TimeScaling::Trapezoid);
        assert!(message.contains("knot 1"), "{message}");
        assert!(message.contains("trapezoid"), "{message}");
    }
}

#[test]
fn a_ramp_longer_than_half_its_segment_is_refused() {
    let mut list = knots();
    list[0].ramp_s = 0.5 + 2e-8;
    let (knot, ramp_s, half_s, _, message) = bad_ramp(&list, TimeScaling::Trapezoid);
    assert_eq!((knot, ramp_s, half_s), (0, 0.5 + 2e-8, 0.5));
    assert!(message.contains("knot 0"), "{message}");
    assert!(message.contains("0.5 s"), "{message}");
}

#[test]
fn a_ramp_on_the_last_knot_is_refused() {
    let mut list = knots();
    list[2].ramp_s = 0.1;
    let (knot, ramp_s, half_s, _, message) = bad_ramp(&list, TimeScaling::Trapezoid);
    assert_eq!((knot, ramp_s, half_s), (2, 0.1, 0.0));
    assert!(message.contains("knot 2"), "{message}");
    // A single knot, too.
    let single = Knot {
        t_s: 0.0,
        ..list[2]
    };
    let (knot, ramp_s, half_s, ..) = bad_ramp(&[single], TimeScaling::Trapezoid);
    assert_eq!((knot, ramp_s, half_s), (0, 0.1, 0.0));
}

#[test]
fn a_ramp_on_a_plan_of_another_scaling_is_refused() {
    for scaling in TimeScaling::ALL {
        if scaling == TimeScaling::Trapezoid {
            continue;
        }
        let (knot, ramp_s, half_s, named, message) = bad_ramp(&knots(), scaling);
        assert_eq!((knot, ramp_s, half_s, named), (0, 0.25, 0.5, scaling));
        assert!(message.contains(scaling.name()), "{message}");
        // With every ramp 0 the same knots are fine.
        let mut list = knots();
        for k in &mut list {
            k.ramp_s = 0.0;
        }
        assert!(Plan::from_knots(&list, scaling).is_ok(), "{scaling}");
    }
}

#[test]
fn replace_knots_and_with_capacity_check_the_ramps_too() {
    let mut plan = Plan::with_capacity(&knots(), TimeScaling::Trapezoid, 8).unwrap();
    let before = plan.clone();
    let mut list = knots();
    list[1].ramp_s = 1.5;
    let error = plan.replace_knots(&list, TimeScaling::Trapezoid);
    assert!(
        matches!(error, Err(PlanError::BadRamp { knot: 1, .. })),
        "{error:?}"
    );
    assert_eq!(plan, before);
    let error = plan.replace_knots(&knots(), TimeScaling::Quintic);
    assert!(
        matches!(error, Err(PlanError::BadRamp { knot: 0, .. })),
        "{error:?}"
    );
    assert_eq!(plan, before);
    let error = Plan::with_capacity(&list, TimeScaling::Trapezoid, 8);
    assert!(
        matches!(error, Err(PlanError::BadRamp { knot: 1, .. })),
        "{error:?}"
    );
}

#[test]
fn a_bad_time_is_reported_as_a_bad_time_not_as_a_bad_ramp() {
    // The ramp check reads the next knot's time: a NaN or decreasing one must still be named as
    // such, on the knot that has it.
    let mut list = knots();
    list[1].t_s = f64::NAN;
    let error = Plan::from_knots(&list, TimeScaling::Trapezoid);
    assert!(
        matches!(error, Err(PlanError::NonFiniteTime { knot: 1, .. })),
        "{error:?}"
    );
    let mut list = knots();
    list[2].t_s = 0.5;
    let error = Plan::from_knots(&list, TimeScaling::Trapezoid);
    assert!(
        matches!(error, Err(PlanError::TimeNotIncreasing { knot: 2, .. })),
        "{error:?}"
    );
}

#[test]
fn knots_round_trip_with_their_ramps() {
    for (start, route, limits, options) in scenarios() {
        let plan = Plan::through(&start, &route, &limits, &options).unwrap();
        let rebuilt = Plan::from_knots(plan.knots(), TimeScaling::Trapezoid).unwrap();
        assert_eq!(rebuilt, plan);
        let end = plan.duration_s();
        for i in 0..=500 {
            let t_s = end * f64::from(i) / 500.0;
            let (a, b) = (plan.sample(t_s), rebuilt.sample(t_s));
            assert_eq!(a.q_rad.map(f64::to_bits), b.q_rad.map(f64::to_bits));
            assert_eq!(a.qd_rad_s.map(f64::to_bits), b.qd_rad_s.map(f64::to_bits));
        }
        // The ramps belong to the trapezoid: another scaling refuses these knots.
        let moving = plan.knots().iter().position(|k| k.ramp_s > 0.0).unwrap();
        let error = Plan::from_knots(plan.knots(), TimeScaling::Cubic);
        assert!(
            matches!(error, Err(PlanError::BadRamp { knot, .. }) if knot == moving),
            "{error:?}"
        );
    }
}

#[test]
fn every_joint_follows_the_same_shape_on_the_straight_line() {
    let plan = one_move(
        [1.0, -0.5, 0.25, 2.0, 0.0, -1.0],
        [1.0; JOINTS],
        &trapezoid(3.0),
    );
    let (from, to) = (plan.knots()[0].q_rad, plan.knots()[1].q_rad);
    for i in 0..=400 {
        let t_s = plan.duration_s() * f64::from(i) / 400.0;
        let sample = plan.sample(t_s);
        let s = (sample.q_rad[3] - from[3]) / (to[3] - from[3]);
        for joint in 0..JOINTS {
            let expected = from[joint] + s * (to[joint] - from[joint]);
            assert!(
                (sample.q_rad[joint] - expected).abs() < 1e-12,
                "t {t_s} joint {joint}"
            );
        }
    }
}

/// The largest `|qd|` and the largest `|Δqd / Δt|` of each joint over a segment sampled every
/// `step_s`, the ramp ends included.
fn sampled_peaks(plan: &Plan, segment: usize, step_s: f64) -> (Joints, Joints) {
    let (from, to) = (plan.knots()[segment], plan.knots()[segment + 1]);
    let mut times: Vec<f64> = Vec::new();
    let mut t_s = from.t_s;
    while t_s < to.t_s {
        times.push(t_s);
        t_s += step_s;
    }
    times.extend([from.t_s + from.ramp_s, to.t_s - from.ramp_s]);
    times.sort_by(f64::total_cmp);
    let mut speed = [0.0; JOINTS];
    let mut accel = [0.0; JOINTS];
    let mut previous: Option<(f64, Joints)> = None;
    for &t_s in &times {
        let qd = plan.sample(t_s).qd_rad_s;
        for joint in 0..JOINTS {
            speed[joint] = f64::max(speed[joint], qd[joint].abs());
        }
        if let Some((t0, qd0)) = previous {
            // Long enough that rounding in the velocities stays far below the tolerance; the
            // piece of the ramp before the first grid step always passes.
            if t_s - t0 > 1e-7 {
                for joint in 0..JOINTS {
                    let rate = ((qd[joint] - qd0[joint]) / (t_s - t0)).abs();
                    accel[joint] = f64::max(accel[joint], rate);
                }
            }
        }
        previous = Some((t_s, qd));
    }
    (speed, accel)
}

#[test]
fn exact_peaks_match_dense_sampling() {
    for (start, route, limits, options) in scenarios() {
        // Finite bounds only: without one a ramp may be 0 and the acceleration infinite.
        if !options.max_accel_rad_s2.is_finite() {
            continue;
        }
        let plan = Plan::through(&start, &route, &limits, &options).unwrap();
        for segment in 0..plan.knots().len() - 1 {
            let step_s = (plan.knots()[segment + 1].t_s - plan.knots()[segment].t_s) / 2000.0;
            let (speed, accel) = sampled_peaks(&plan, segment, step_s);
            let peak_speed = plan.peak_speed_rad_s(segment).unwrap();
            let peak_accel = plan.peak_accel_rad_s2(segment).unwrap();
            for joint in 0..JOINTS {
                let (exact, seen) = (peak_speed[joint], speed[joint]);
                assert!(
                    (exact - seen).abs() <= 1e-12 * exact.max(1e-300),
                    "segment {segment} joint {joint}: speed {exact} vs sampled {seen}"
                );
                let (exact, seen) = (peak_accel[joint], accel[joint]);
                assert!(
                    seen <= exact * (1.0 + 1e-6) + 1e-9,
                    "segment {segment} joint {joint}: accel {exact} below sampled {seen}"
                );
                assert!(
                    seen >= exact * (1.0 - 1e-6) - 1e-9,
                    "segment {segment} joint {joint}: accel {exact} above sampled {seen}"
                );
            }
        }
    }
}

#[test]
fn validate_accel_accepts_what_through_makes_and_rejects_a_tighter_bound() {
    for (start, route, limits, options) in scenarios() {
        let plan = Plan::through(&start, &route, &limits, &options).unwrap();
        assert_eq!(plan.validate_accel(&options), Ok(()), "{options:?}");
        assert_eq!(
            plan.validate_limits(&limits, &[-3.0; JOINTS], &[3.0; JOINTS]),
            Ok(())
        );
        if !options.max_accel_rad_s2.is_finite() {
            continue;
        }
        // The timing is tight: some segment reaches its bound (to the rounding).
        let bound = |segment: usize| options.accel_bound_rad_s2(plan.knots()[segment].pump_on);
        let peak = |segment: usize| max_of(&plan.peak_accel_rad_s2(segment).unwrap());
        let segments = plan.knots().len() - 1;
        assert!(
            (0..segments).any(|segment| peak(segment) >= bound(segment) * (1.0 - 1e-9)),
            "{options:?}"
        );
        // 1% less fails, naming the first segment above it.
        let first = (0..segments)
            .find(|&segment| peak(segment) > 0.99 * bound(segment) * (1.0 + 1e-9))
            .unwrap();
        let tighter = PlanOptions {
            max_accel_rad_s2: options.max_accel_rad_s2 * 0.99,
            max_accel_empty_rad_s2: options.max_accel_empty_rad_s2 * 0.99,
            ..options
        };
        let error = plan.validate_accel(&tighter);
        assert!(
            matches!(error, Err(PlanError::AccelLimit { segment, .. }) if segment == first),
            "{options:?}: {error:?}"
        );
    }
}

#[test]
fn segments_that_reach_full_speed_fail_slower_limits() {
    for (start, route, limits, options) in scenarios() {
        let plan = Plan::through(&start, &route, &limits, &options).unwrap();
        let above = |fraction: f64| {
            (0..plan.knots().len() - 1).any(|segment| {
                let peak = plan.peak_speed_rad_s(segment).unwrap();
                (0..JOINTS).any(|joint| peak[joint] > fraction * limits.max_rad_s[joint])
            })
        };
        // With a loose bound (or none) the long moves cruise at the limit.
        if options.max_accel_rad_s2 >= 30.0 {
            assert!(above(1.0 - 1e-9), "{options:?}");
        }
        let slower = SpeedLimits::new(limits.max_rad_s.map(|v| 0.99 * v)).unwrap();
        let result = plan.validate_limits(&slower, &[-3.0; JOINTS], &[3.0; JOINTS]);
        let expected = above(0.99 * (1.0 + 1e-9));
        assert_eq!(result.is_err(), expected, "{options:?}: {result:?}");
        if expected {
            assert!(
                matches!(result, Err(PlanError::SpeedLimit { .. })),
                "{result:?}"
            );
        }
    }
}
