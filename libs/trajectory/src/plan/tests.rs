use super::*;
use approx::assert_relative_eq;

/// Every scaling, Pchip included: the pick path below blends through its "above" poses.
const ALL: [TimeScaling; 5] = TimeScaling::ALL;

fn wp(q_rad: Joints, pump_on: bool) -> Waypoint {
    Waypoint { q_rad, pump_on }
}

/// A waypoint that moves only joint 0.
fn wp0(q0_rad: f64, pump_on: bool) -> Waypoint {
    wp([q0_rad, 0.0, 0.0, 0.0, 0.0, 0.0], pump_on)
}

fn limits(max_rad_s: f64) -> SpeedLimits {
    SpeedLimits::new([max_rad_s; JOINTS]).expect("positive limits")
}

fn options(scaling: TimeScaling) -> PlanOptions {
    PlanOptions {
        scaling,
        ..PlanOptions::default()
    }
}

/// The pick sequence of seed Eq. 13 in joint space, then back home.
fn pick(scaling: TimeScaling, pump_dwell_s: f64) -> Plan {
    let home = wp([0.0, 0.1, 0.2, -0.3, 0.0, 0.0], false);
    let above = wp([0.9, -0.5, 1.1, 0.4, -0.2, 0.3], false);
    let grip = wp([0.9, -0.7, 1.2, 0.5, -0.2, 0.3], true);
    let lifted = wp([0.9, -0.5, 1.1, 0.4, -0.2, 0.3], true);
    let options = PlanOptions {
        scaling,
        min_segment_s: 0.05,
        pump_dwell_s,
        release_dwell_s: pump_dwell_s,
        max_accel_rad_s2: f64::INFINITY,
        max_accel_empty_rad_s2: f64::INFINITY,
    };
    let limits = SpeedLimits::new([2.0, 1.5, 1.5, 3.0, 3.0, 3.0]).expect("positive limits");
    Plan::through(&home, &[above, grip, lifted, home], &limits, &options).expect("valid plan")
}

#[test]
fn default_options() {
    let options = PlanOptions::default();
    assert_eq!(options.scaling, TimeScaling::Cubic);
    assert_eq!(options.min_segment_s, 0.05);
    assert_eq!(options.pump_dwell_s, 0.0);
    assert_eq!(options.release_dwell_s, 0.0);
}

#[test]
fn grip_and_release_have_their_own_dwells() {
    let options = PlanOptions {
        pump_dwell_s: 0.3,
        release_dwell_s: 0.5,
        ..PlanOptions::default()
    };
    let plan = Plan::through(
        &wp0(0.0, false),
        &[wp0(0.0, true), wp0(0.0, false)],
        &limits(1.0),
        &options,
    )
    .expect("valid plan");
    let times: Vec<f64> = plan.knots().iter().map(|k| k.t_s).collect();
    assert_eq!(times.len(), 5);
    assert_relative_eq!(times[2] - times[1], 0.3, max_relative = 1e-12);
    assert_relative_eq!(times[4] - times[3], 0.5, max_relative = 1e-12);
}

#[test]
fn sample_at_every_knot_is_that_knot_exactly() {
    for scaling in ALL {
        let plan = pick(scaling, 0.3);
        for knot in plan.knots() {
            let sample = plan.sample(knot.t_s);
            assert_eq!(sample.q_rad.map(f64::to_bits), knot.q_rad.map(f64::to_bits));
            assert_eq!(sample.pump_on, knot.pump_on);
        }
        let last = plan.knots().last().expect("non-empty");
        let end = plan.sample(plan.duration_s());
        assert_eq!(end.q_rad.map(f64::to_bits), last.q_rad.map(f64::to_bits));
        assert_eq!(end.qd_rad_s, [0.0; JOINTS]);
    }
}

#[test]
fn smooth_scalings_are_at_rest_at_every_knot() {
    for scaling in [TimeScaling::Cubic, TimeScaling::Quintic] {
        let plan = pick(scaling, 0.0);
        for knot in plan.knots() {
            assert_eq!(plan.sample(knot.t_s).qd_rad_s, [0.0; JOINTS], "{scaling:?}");
            // Just before the knot, at the end of the incoming segment, too.
            let before = plan.sample(knot.t_s - 1e-9).qd_rad_s;
            assert!(
                before.iter().all(|v| v.abs() < 1e-6),
                "{scaling:?} {before:?}"
            );
        }
    }
}

#[test]
fn outside_the_plan_it_holds_the_ends() {
    let plan = pick(TimeScaling::Cubic, 0.0);
    let first = plan.knots()[0];
    let last = *plan.knots().last().expect("non-empty");
    for t_s in [-1.0, f64::NEG_INFINITY, f64::NAN] {
        assert_eq!(plan.sample(t_s), at_rest(&first), "t = {t_s}");
    }
    for t_s in [plan.duration_s() + 1e-9, 1e9, f64::INFINITY] {
        assert_eq!(plan.sample(t_s), at_rest(&last), "t = {t_s}");
    }
}

#[test]
fn linear_matches_seed_eq_1_to_3() {
    // Eq. 3 with one speed for all joints: T = max_i |Δq_i| / α_max.
    let start = wp([0.0, 0.5, -0.2, 0.0, 0.0, 0.0], false);
    let goal = wp([1.2, -0.4, 0.4, 0.1, 0.0, -0.3], false);
    let alpha_max = 0.8;
    let plan = Plan::through(
        &start,
        &[goal],
        &limits(alpha_max),
        &options(TimeScaling::Linear),
    )
    .expect("valid plan");
    let duration_s = 1.2 / alpha_max;
    assert_relative_eq!(plan.duration_s(), duration_s, max_relative = 1e-15);
    for i in 0..=20 {
        let t_s = duration_s * f64::from(i) / 20.0;
        let sample = plan.sample(t_s);
        for joint in 0..JOINTS {
            // Eq. 1-2: q = a0 + a1 t, a0 = q0, a1 = Δq / T.
            let a0 = start.q_rad[joint];
            let a1 = (goal.q_rad[joint] - start.q_rad[joint]) / duration_s;
            assert_relative_eq!(sample.q_rad[joint], a0 + a1 * t_s, epsilon = 1e-12);
            if i < 20 {
                assert_relative_eq!(sample.qd_rad_s[joint], a1, epsilon = 1e-12);
            }
        }
    }
}

#[test]
fn cubic_matches_seed_eq_6_to_8_scaled_by_duration() {
    let start = wp([0.3, -1.0, 0.0, 2.0, 0.1, 0.0], false);
    let goal = wp([-0.9, 1.0, 0.7, 2.0, -0.4, 0.2], false);
    let plan = Plan::through(&start, &[goal], &limits(1.3), &options(TimeScaling::Cubic))
        .expect("valid plan");
    let t_end = plan.duration_s();
    for i in 0..=40 {
        let t_s = t_end * f64::from(i) / 40.0;
        let sample = plan.sample(t_s);
        for joint in 0..JOINTS {
            // Eq. 7-8 in real time: a0 = q0, a1 = 0, a2 = 3Δq/T², a3 = -2Δq/T³.
            let dq = goal.q_rad[joint] - start.q_rad[joint];
            let (a0, a2, a3) = (
                start.q_rad[joint],
                3.0 * dq / t_end.powi(2),
                -2.0 * dq / t_end.powi(3),
            );
            let q = a0 + a2 * t_s.powi(2) + a3 * t_s.powi(3);
            let qd = 2.0 * a2 * t_s + 3.0 * a3 * t_s.powi(2);
            assert_relative_eq!(sample.q_rad[joint], q, epsilon = 1e-12);
            if i < 40 {
                assert_relative_eq!(sample.qd_rad_s[joint], qd, epsilon = 1e-12);
            }
        }
    }
}

#[test]
fn quintic_matches_its_real_time_polynomial() {
    let start = wp([0.0; JOINTS], false);
    let goal = wp([1.0, -2.0, 0.5, 0.0, 0.0, 0.25], false);
    let plan = Plan::through(
        &start,
        &[goal],
        &limits(2.0),
        &options(TimeScaling::Quintic),
    )
    .expect("valid plan");
    let t_end = plan.duration_s();
    assert_relative_eq!(t_end, 1.875 * 2.0 / 2.0, max_relative = 1e-15);
    for i in 0..=40 {
        let t_s = t_end * f64::from(i) / 40.0;
        let u = t_s / t_end;
        for joint in 0..JOINTS {
            let dq = goal.q_rad[joint];
            let q = dq * (10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5));
            assert_relative_eq!(plan.sample(t_s).q_rad[joint], q, epsilon = 1e-12);
        }
    }
}

#[test]
fn slowest_joint_sets_the_duration_and_reaches_its_limit() {
    // Joint 2 needs 1.5 · 0.9 / 0.5 = 2.7 s; joint 0 only 1.5 · 2.0 / 4.0 = 0.75 s.
    let max = [4.0, 4.0, 0.5, 4.0, 4.0, 4.0];
    let limits = SpeedLimits::new(max).expect("positive limits");
    let start = wp([0.0; JOINTS], false);
    let goal = wp([2.0, 0.0, 0.9, -0.1, 0.0, 0.0], false);
    let plan =
        Plan::through(&start, &[goal], &limits, &options(TimeScaling::Cubic)).expect("valid plan");
    assert_relative_eq!(plan.duration_s(), 2.7, max_relative = 1e-15);
    let mid = plan.sample(plan.duration_s() / 2.0);
    assert_relative_eq!(mid.qd_rad_s[2], 0.5, max_relative = 1e-12);
    assert!(mid.qd_rad_s[0] < max[0]);
}

#[test]
fn short_moves_take_at_least_min_segment() {
    let options = PlanOptions {
        min_segment_s: 0.2,
        ..PlanOptions::default()
    };
    let plan = Plan::through(
        &wp0(0.0, false),
        &[wp0(0.01, false)],
        &limits(3.0),
        &options,
    )
    .expect("valid plan");
    assert_eq!(plan.duration_s(), 0.2);
}

#[test]
fn a_repeated_waypoint_is_a_dwell_of_min_segment() {
    let options = PlanOptions::default();
    let plan = Plan::through(
        &wp0(0.0, false),
        &[wp0(1.5, false), wp0(1.5, false), wp0(0.0, false)],
        &limits(1.5),
        &options,
    )
    .expect("valid plan");
    let durations: Vec<f64> = plan
        .knots()
        .windows(2)
        .map(|k| k[1].t_s - k[0].t_s)
        .collect();
    assert_eq!(durations.len(), 3);
    for (duration_s, expected_s) in durations.into_iter().zip([1.5, 0.05, 1.5]) {
        assert_relative_eq!(duration_s, expected_s, max_relative = 1e-12);
    }
    let held = plan.sample(1.52);
    assert_eq!(held.q_rad[0], 1.5);
    assert_eq!(held.qd_rad_s, [0.0; JOINTS]);
}

#[test]
fn pump_switches_when_the_waypoint_is_reached() {
    let plan = pick(TimeScaling::Cubic, 0.0);
    let knots = plan.knots();
    // home (off), above (off), grip (on), lifted (on), home (off).
    let flags: Vec<bool> = knots.iter().map(|k| k.pump_on).collect();
    assert_eq!(flags, [false, false, true, true, false]);
    let (grip_s, release_s) = (knots[2].t_s, knots[4].t_s);
    assert!(!plan.sample(grip_s - 1e-9).pump_on);
    assert!(plan.sample(grip_s).pump_on);
    assert!(plan.sample(release_s - 1e-9).pump_on);
    assert!(!plan.sample(release_s).pump_on);
    let events: Vec<(f64, bool)> = plan.pump_events().collect();
    assert_eq!(events, [(grip_s, true), (release_s, false)]);
}

#[test]
fn dwell_is_inserted_where_the_pump_changes() {
    let without = pick(TimeScaling::Cubic, 0.0);
    let with = pick(TimeScaling::Cubic, 0.4);
    assert_eq!(with.knots().len(), without.knots().len() + 2);
    // grip (knot 2) is followed by a hold at the grip pose, pump already on.
    let (grip, hold) = (with.knots()[2], with.knots()[3]);
    assert_eq!((grip.q_rad, grip.pump_on), (hold.q_rad, hold.pump_on));
    assert_relative_eq!(hold.t_s - grip.t_s, 0.4, max_relative = 1e-12);
    let during = with.sample(grip.t_s + 0.2);
    assert_eq!(
        (during.q_rad, during.qd_rad_s, during.pump_on),
        (grip.q_rad, [0.0; JOINTS], true)
    );
    // The final waypoint switches the pump off and is held too.
    let knots = with.knots();
    let (release, last) = (knots[knots.len() - 2], knots[knots.len() - 1]);
    assert_eq!((release.q_rad, release.pump_on), (last.q_rad, false));
    assert_relative_eq!(
        with.duration_s(),
        without.duration_s() + 0.8,
        max_relative = 1e-12
    );
    // Pump events are where the arm arrives, not where the dwell ends.
    let events: Vec<(f64, bool)> = with.pump_events().collect();
    assert_eq!(events, [(grip.t_s, true), (release.t_s, false)]);
}

#[test]
fn a_pump_change_at_the_first_waypoint_is_measured_from_the_start() {
    let options = PlanOptions {
        release_dwell_s: 0.25,
        ..PlanOptions::default()
    };
    let plan = Plan::through(&wp0(0.0, true), &[wp0(0.0, false)], &limits(1.0), &options)
        .expect("valid plan");
    let times: Vec<f64> = plan.knots().iter().map(|k| k.t_s).collect();
    assert_eq!(times, [0.0, 0.05, 0.3]);
    assert!(plan.sample(0.0).pump_on);
    assert!(!plan.sample(0.05).pump_on);
}

#[test]
fn a_dwell_shorter_than_min_segment_is_raised_to_it() {
    let options = PlanOptions {
        min_segment_s: 0.1,
        pump_dwell_s: 0.02,
        ..PlanOptions::default()
    };
    let plan = Plan::through(&wp0(0.0, false), &[wp0(1.0, true)], &limits(1.5), &options)
        .expect("valid plan");
    let knots = plan.knots();
    assert_relative_eq!(knots[2].t_s - knots[1].t_s, 0.1, max_relative = 1e-12);
}

#[test]
fn from_knots_round_trips_exactly() {
    for scaling in ALL {
        let plan = pick(scaling, 0.3);
        let rebuilt = Plan::from_knots(plan.knots(), plan.scaling()).expect("valid knots");
        assert_eq!(rebuilt, plan);
        for i in 0..=1000 {
            let t_s = plan.duration_s() * f64::from(i) / 1000.0;
            let (a, b) = (plan.sample(t_s), rebuilt.sample(t_s));
            assert_eq!(a.q_rad.map(f64::to_bits), b.q_rad.map(f64::to_bits));
            assert_eq!(a.qd_rad_s.map(f64::to_bits), b.qd_rad_s.map(f64::to_bits));
        }
    }
}

#[test]
fn a_single_knot_plan_holds_still() {
    let knot = Knot {
        t_s: 0.0,
        q_rad: [0.4; JOINTS],
        pump_on: true,
        ramp_s: 0.0,
    };
    let plan = Plan::from_knots(&[knot], TimeScaling::Cubic).expect("valid knot");
    assert_eq!(plan.duration_s(), 0.0);
    assert_eq!(plan.sample(0.5), at_rest(&knot));
    assert_eq!(plan.pump_events().count(), 0);
    assert_eq!(
        plan.validate_limits(&limits(1.0), &[-1.0; JOINTS], &[1.0; JOINTS]),
        Ok(())
    );
}

#[test]
fn segments_late_in_a_long_plan_still_respect_the_limit() {
    // Far from t = 0 the sum t + T rounds; `advance` rounds it up, never down.
    for t_s in [1e3, 12_345.678_9, 1e6] {
        for duration_s in [0.05, 0.1, 0.3, 1.0 / 3.0] {
            let end_s = advance(t_s, duration_s);
            assert!(end_s - t_s >= duration_s, "{t_s} + {duration_s}");
            assert!(
                end_s - t_s <= duration_s * (1.0 + 1e-9),
                "{t_s} + {duration_s}"
            );
        }
    }
}

#[test]
fn through_rejects_bad_input() {
    let (start, goal, ok) = (wp0(0.0, false), wp0(1.0, false), limits(1.0));
    let opts = PlanOptions::default();
    assert_eq!(
        Plan::through(&start, &[], &ok, &opts),
        Err(PlanError::NoWaypoints)
    );

    let nan_start = wp([0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0], false);
    let error = Plan::through(&nan_start, &[goal], &ok, &opts);
    assert!(matches!(error, Err(PlanError::NonFiniteStart { joint: 2, value }) if value.is_nan()));

    let inf_goal = wp([0.0, 0.0, 0.0, 0.0, f64::INFINITY, 0.0], false);
    assert_eq!(
        Plan::through(&start, &[goal, inf_goal], &ok, &opts),
        Err(PlanError::NonFiniteWaypoint {
            waypoint: 1,
            joint: 4,
            value: f64::INFINITY
        })
    );

    for value in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut bad = ok;
        bad.max_rad_s[5] = value;
        let error = Plan::through(&start, &[goal], &bad, &opts);
        assert!(
            matches!(error, Err(PlanError::BadSpeedLimit { joint: 5, .. })),
            "{error:?}"
        );
    }

    for value_s in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let bad = PlanOptions {
            min_segment_s: value_s,
            ..opts
        };
        let error = Plan::through(&start, &[goal], &ok, &bad);
        assert!(
            matches!(error, Err(PlanError::BadMinSegment { .. })),
            "{error:?}"
        );
    }

    for value_s in [-0.1, f64::NAN, f64::INFINITY] {
        let bad = PlanOptions {
            pump_dwell_s: value_s,
            ..opts
        };
        let error = Plan::through(&start, &[goal], &ok, &bad);
        assert!(
            matches!(error, Err(PlanError::BadPumpDwell { .. })),
            "{error:?}"
        );
    }
}

#[test]
fn through_reports_an_overflowing_duration() {
    let (far, back) = (wp0(1e300, false), wp0(-1e300, false));
    let error = Plan::through(&back, &[far], &limits(1e-10), &PlanOptions::default());
    assert!(
        matches!(error, Err(PlanError::NonFiniteTime { knot: 1, .. })),
        "{error:?}"
    );
}

#[test]
fn speed_limits_new_names_the_bad_joint() {
    let mut max = [1.0; JOINTS];
    max[1] = -2.0;
    assert_eq!(
        SpeedLimits::new(max),
        Err(SpeedLimitError {
            joint: 1,
            value: -2.0
        })
    );
    assert_eq!(
        SpeedLimits::new([1.0; JOINTS]).map(|l| l.max_rad_s),
        Ok([1.0; JOINTS])
    );
}

fn knot(t_s: f64, q0_rad: f64) -> Knot {
    Knot {
        t_s,
        q_rad: [q0_rad, 0.0, 0.0, 0.0, 0.0, 0.0],
        pump_on: false,
        ramp_s: 0.0,
    }
}

#[test]
fn from_knots_rejects_bad_knots() {
    let cubic = TimeScaling::Cubic;
    assert_eq!(Plan::from_knots(&[], cubic), Err(PlanError::NoKnots));
    assert_eq!(
        Plan::from_knots(&[knot(0.1, 0.0), knot(1.0, 0.0)], cubic),
        Err(PlanError::FirstKnotNotAtZero { t_s: 0.1 })
    );
    assert_eq!(
        Plan::from_knots(&[knot(0.0, 0.0), knot(1.0, 0.0), knot(1.0, 1.0)], cubic),
        Err(PlanError::TimeNotIncreasing {
            knot: 2,
            t_s: 1.0,
            previous_s: 1.0
        })
    );
    assert_eq!(
        Plan::from_knots(&[knot(0.0, 0.0), knot(1.0, 0.0), knot(0.5, 1.0)], cubic),
        Err(PlanError::TimeNotIncreasing {
            knot: 2,
            t_s: 0.5,
            previous_s: 1.0
        })
    );
    let error = Plan::from_knots(&[knot(0.0, 0.0), knot(1.0, f64::NAN)], cubic);
    assert!(
        matches!(
            error,
            Err(PlanError::NonFinite {
                knot: 1,
                joint: 0,
                ..
            })
        ),
        "{error:?}"
    );
    for t_s in [f64::NAN, f64::INFINITY] {
        let error = Plan::from_knots(&[knot(0.0, 0.0), knot(t_s, 1.0)], cubic);
        assert!(
            matches!(error, Err(PlanError::NonFiniteTime { knot: 1, .. })),
            "{error:?}"
        );
    }
    // A NaN first time is reported as non-finite, not as "not at zero".
    let error = Plan::from_knots(&[knot(f64::NAN, 0.0)], cubic);
    assert!(
        matches!(error, Err(PlanError::NonFiniteTime { knot: 0, .. })),
        "{error:?}"
    );
}

#[test]
fn validate_limits_accepts_what_through_makes() {
    for scaling in ALL {
        let plan = pick(scaling, 0.3);
        let limits = SpeedLimits::new([2.0, 1.5, 1.5, 3.0, 3.0, 3.0]).expect("positive limits");
        assert_eq!(
            plan.validate_limits(&limits, &[-2.0; JOINTS], &[2.0; JOINTS]),
            Ok(())
        );
    }
}

#[test]
fn validate_limits_rejects_a_knot_outside_the_range() {
    let plan = pick(TimeScaling::Cubic, 0.0);
    let mut max = [2.0; JOINTS];
    max[2] = 1.15; // the grip pose has joint 2 at 1.2 rad
    assert_eq!(
        plan.validate_limits(&limits(5.0), &[-2.0; JOINTS], &max),
        Err(PlanError::JointLimit {
            knot: 2,
            joint: 2,
            value_rad: 1.2,
            min_rad: -2.0,
            max_rad: 1.15
        })
    );
}

#[test]
fn validate_limits_rejects_a_segment_too_fast() {
    let knots = [knot(0.0, 0.0), knot(1.0, 0.5), knot(1.5, 1.5)];
    let plan = Plan::from_knots(&knots, TimeScaling::Cubic).expect("valid knots");
    // Segment 1 moves joint 0 by 1 rad in 0.5 s: peak 1.5 · 1 / 0.5 = 3 rad/s.
    assert_eq!(
        plan.validate_limits(&limits(2.9), &[-2.0; JOINTS], &[2.0; JOINTS]),
        Err(PlanError::SpeedLimit {
            segment: 1,
            joint: 0,
            speed_rad_s: 3.0,
            max_rad_s: 2.9
        })
    );
    assert_eq!(
        plan.validate_limits(&limits(3.0), &[-2.0; JOINTS], &[2.0; JOINTS]),
        Ok(())
    );
}

#[test]
fn validate_limits_rejects_bad_limits() {
    let plan = pick(TimeScaling::Cubic, 0.0);
    let mut bad = limits(1.0);
    bad.max_rad_s[0] = 0.0;
    assert_eq!(
        plan.validate_limits(&bad, &[-2.0; JOINTS], &[2.0; JOINTS]),
        Err(PlanError::BadSpeedLimit {
            joint: 0,
            value: 0.0
        })
    );
    let mut min = [-2.0; JOINTS];
    min[4] = 3.0;
    assert_eq!(
        plan.validate_limits(&limits(5.0), &min, &[2.0; JOINTS]),
        Err(PlanError::BadJointRange {
            joint: 4,
            min_rad: 3.0,
            max_rad: 2.0
        })
    );
    min[4] = f64::NAN;
    let error = plan.validate_limits(&limits(5.0), &min, &[2.0; JOINTS]);
    assert!(
        matches!(error, Err(PlanError::BadJointRange { joint: 4, .. })),
        "{error:?}"
    );
}

#[test]
fn error_messages_name_what_and_where() {
    let cases = [
        (
            PlanError::JointLimit {
                knot: 3,
                joint: 1,
                value_rad: 2.5,
                min_rad: -2.0,
                max_rad: 2.0,
            },
            ["knot 3", "joint 1", "2.5"],
        ),
        (
            PlanError::SpeedLimit {
                segment: 4,
                joint: 5,
                speed_rad_s: 3.5,
                max_rad_s: 3.0,
            },
            ["segment 4", "joint 5", "3.5"],
        ),
        (
            PlanError::TimeNotIncreasing {
                knot: 7,
                t_s: 1.25,
                previous_s: 1.5,
            },
            ["knot 7", "1.25", "1.5"],
        ),
        (
            PlanError::NonFiniteWaypoint {
                waypoint: 2,
                joint: 0,
                value: f64::NAN,
            },
            ["waypoint 2", "joint 0", "NaN"],
        ),
    ];
    for (error, needles) in cases {
        let message = error.to_string();
        for needle in needles {
            assert!(message.contains(needle), "{message:?} lacks {needle:?}");
        }
    }
}

#[test]
fn the_acceleration_bound_stretches_short_moves_and_is_kept() {
    let start = wp([0.0; 6], false);
    let near = wp([0.1, 0.0, 0.0, 0.0, 0.0, 0.0], false);
    let limits = SpeedLimits::new([2.5; 6]).expect("positive limits");
    let free = PlanOptions {
        min_segment_s: 0.01,
        ..PlanOptions::default()
    };
    // The move starts with the pump off: the empty-cup bound is the one that applies.
    let bounded = PlanOptions {
        max_accel_empty_rad_s2: 10.0,
        ..free
    };
    let fast = Plan::through(&start, &[near], &limits, &free).expect("plan");
    let slow = Plan::through(&start, &[near], &limits, &bounded).expect("plan");
    // Speed alone: 1.5 * 0.1 / 2.5 = 0.06 s; the bound: sqrt(6 * 0.1 / 10) = 0.245 s.
    assert!(
        (fast.duration_s() - 0.06).abs() < 1e-9,
        "{}",
        fast.duration_s()
    );
    assert!((slow.duration_s() - 0.6f64.sqrt() / 10f64.sqrt()).abs() < 1e-9);
    // Sampled acceleration stays within the bound (finite differences of the speed).
    let dt = 1e-4;
    let mut t = 0.0;
    while t + dt < slow.duration_s() {
        let a = (slow.sample(t + dt).qd_rad_s[0] - slow.sample(t).qd_rad_s[0]) / dt;
        assert!(a.abs() <= 10.0 + 1e-3, "{a} at {t}");
        t += dt;
    }
    let bad = PlanOptions {
        max_accel_rad_s2: 0.0,
        ..free
    };
    assert!(matches!(
        Plan::through(&start, &[near], &limits, &bad),
        Err(PlanError::BadMaxAccel { .. })
    ));
}
