//! Blended via-points ([`TimeScaling::Pchip`]) through the public API: the definition of the knot
//! velocities, the properties it promises, and the timing of `Plan::through`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use trajectory::{
    JOINTS, Joints, Knot, Plan, PlanError, PlanOptions, SpeedLimits, TimeScaling, Waypoint,
};

fn wp(q_rad: Joints, pump_on: bool) -> Waypoint {
    Waypoint { q_rad, pump_on }
}

fn knot(t_s: f64, q_rad: Joints, pump_on: bool) -> Knot {
    Knot {
        t_s,
        q_rad,
        pump_on,
        ramp_s: 0.0,
    }
}

/// `q0` on joint 0, `q1` on joint 1, the rest still.
fn q2(q0: f64, q1: f64) -> Joints {
    [q0, q1, 0.0, 0.0, 0.0, 0.0]
}

fn options(scaling: TimeScaling) -> PlanOptions {
    PlanOptions {
        scaling,
        min_segment_s: 0.05,
        pump_dwell_s: 0.3,
        release_dwell_s: 0.5,
        max_accel_rad_s2: 30.0,
        max_accel_empty_rad_s2: 80.0,
    }
}

/// A block-stacking cycle in joint space, 16 waypoints after home: for each of two blocks, over
/// it, down, grip, up, over the tower, down, release, up; then home. The pump switches at the grip
/// and release poses, so the arm stops there, and passes through the "over" poses.
fn stacking_cycle() -> (Waypoint, Vec<Waypoint>) {
    let home = wp([0.0, 0.3, -0.6, 0.3, 0.0, 0.0], false);
    let pose = |base: f64, reach: f64, height: f64, pump_on| {
        // A crude but consistent shoulder/elbow/wrist pattern: lower = shoulder and elbow bend more.
        let shoulder = -0.2 - 0.5 * reach + 0.4 * height;
        let elbow = 0.9 + 0.6 * reach - 0.8 * height;
        let wrist = 0.5 - 0.2 * reach + 0.3 * height;
        wp([base, shoulder, elbow, wrist, base * 0.5, 0.0], pump_on)
    };
    let mut waypoints = Vec::new();
    for (block, (base, reach)) in [(0.9, 0.8), (1.3, 0.5)].into_iter().enumerate() {
        let tower = (-0.7, 0.6);
        let stack_height = 0.1 * block as f64;
        waypoints.push(pose(base, reach, 0.5, false)); // over the block
        waypoints.push(pose(base, reach, 0.0, true)); // grip
        waypoints.push(pose(base, reach, 0.5, true)); // up
        waypoints.push(pose(0.5 * (base + tower.0), 0.7, 0.7, true)); // transit, high
        waypoints.push(pose(tower.0, tower.1, 0.5 + stack_height, true)); // over the tower
        waypoints.push(pose(tower.0, tower.1, stack_height, false)); // release
        waypoints.push(pose(tower.0, tower.1, 0.5 + stack_height, false)); // up
    }
    waypoints.push(pose(0.0, 0.5, 0.8, false));
    waypoints.push(home);
    (home, waypoints)
}

fn cell_limits() -> SpeedLimits {
    SpeedLimits::new([4.5; JOINTS]).unwrap()
}

/// Velocity just before `t_s` (the end of the segment that arrives there).
fn velocity_before(plan: &Plan, t_s: f64) -> Joints {
    plan.sample(t_s - 1e-9 * t_s.max(1.0)).qd_rad_s
}

#[test]
fn knot_velocities_follow_fritsch_butland() {
    // h0 = 1, h1 = 2; joint 0 moves 1 then 4 rad: δ0 = 1, δ1 = 2, w1 = 2h1 + h0 = 5, w2 = h1 + 2h0 = 4,
    // d = (5 + 4) / (5/1 + 4/2) = 9/7 (what SciPy's PchipInterpolator gives inside the data).
    // Joint 1 moves -0.5 then -0.5: δ0 = -0.5, δ1 = -0.25, d = 9 / (5/-0.5 + 4/-0.25) = -9/26.
    let knots = [
        knot(0.0, q2(0.0, 1.0), false),
        knot(1.0, q2(1.0, 0.5), false),
        knot(3.0, q2(5.0, 0.0), false),
    ];
    let plan = Plan::from_knots(&knots, TimeScaling::Pchip).unwrap();
    let d = plan.knot_velocity_rad_s(1).unwrap();
    assert!((d[0] - 9.0 / 7.0).abs() < 1e-15, "{d:?}");
    assert!((d[1] + 9.0 / 26.0).abs() < 1e-15, "{d:?}");
    // Joints that do not move have no velocity; the ends are stops.
    assert_eq!(&d[2..], &[0.0; 4]);
    assert_eq!(plan.knot_velocity_rad_s(0), Some([0.0; JOINTS]));
    assert_eq!(plan.knot_velocity_rad_s(2), Some([0.0; JOINTS]));
    // The sampler uses the same velocities, from both sides of the knot.
    let at = plan.sample(1.0).qd_rad_s;
    assert_eq!(at, d);
    let before = velocity_before(&plan, 1.0);
    for joint in 0..JOINTS {
        assert!((before[joint] - d[joint]).abs() < 1e-7, "{before:?} {d:?}");
    }
}

#[test]
fn a_reversing_joint_stops_and_the_others_pass_through() {
    // Joint 0 goes out and back (a corner); joint 1 keeps moving the same way.
    let knots = [
        knot(0.0, q2(0.0, 0.0), false),
        knot(1.0, q2(1.0, 0.5), false),
        knot(2.0, q2(0.0, 1.0), false),
    ];
    let plan = Plan::from_knots(&knots, TimeScaling::Pchip).unwrap();
    let d = plan.knot_velocity_rad_s(1).unwrap();
    assert_eq!(d[0], 0.0);
    assert_eq!(d[1], 0.5);
    assert_eq!(plan.sample(1.0).qd_rad_s[0], 0.0);
    // Joint 0 then peaks like the cubic, joint 1 less than the cubic's 1.5 · 0.5.
    let peak = plan.peak_speed_rad_s(0).unwrap();
    assert_eq!(peak[0], 1.5);
    assert!(peak[1] < 0.75 && peak[1] > 0.5, "{peak:?}");
}

#[test]
fn a_pump_switch_stops_the_arm_even_without_a_dwell() {
    let knots = [
        knot(0.0, q2(0.0, 0.0), false),
        knot(1.0, q2(1.0, 1.0), false),
        knot(2.0, q2(2.0, 2.0), true),
        knot(3.0, q2(3.0, 3.0), true),
    ];
    let plan = Plan::from_knots(&knots, TimeScaling::Pchip).unwrap();
    assert_eq!(plan.knot_velocity_rad_s(1), Some(q2(1.0, 1.0)));
    assert_eq!(plan.knot_velocity_rad_s(2), Some([0.0; JOINTS]));
    assert_eq!(plan.sample(2.0).qd_rad_s, [0.0; JOINTS]);
    assert!(velocity_before(&plan, 2.0).iter().all(|v| v.abs() < 1e-7));
}

#[test]
fn stops_at_every_knot_sample_exactly_like_cubic() {
    // Every interior knot reverses every moving joint or switches the pump.
    let knots = [
        knot(0.0, q2(0.0, 0.0), false),
        knot(0.7, q2(1.0, -0.5), false),
        knot(1.5, q2(0.2, 0.3), false),
        knot(2.1, q2(0.9, 0.1), true),
        knot(2.6, q2(1.4, 1.1), false),
    ];
    let pchip = Plan::from_knots(&knots, TimeScaling::Pchip).unwrap();
    let cubic = Plan::from_knots(&knots, TimeScaling::Cubic).unwrap();
    for k in 0..knots.len() {
        assert_eq!(pchip.knot_velocity_rad_s(k), Some([0.0; JOINTS]));
    }
    for i in -10..=2700 {
        let t_s = f64::from(i) * 1e-3;
        let (a, b) = (pchip.sample(t_s), cubic.sample(t_s));
        assert_eq!(
            a.q_rad.map(f64::to_bits),
            b.q_rad.map(f64::to_bits),
            "t {t_s}"
        );
        assert_eq!(
            a.qd_rad_s.map(f64::to_bits),
            b.qd_rad_s.map(f64::to_bits),
            "t {t_s}"
        );
        assert_eq!(a.pump_on, b.pump_on);
    }
    for segment in 0..knots.len() - 1 {
        assert_eq!(
            pchip.peak_speed_rad_s(segment),
            cubic.peak_speed_rad_s(segment)
        );
        assert_eq!(
            pchip.peak_accel_rad_s2(segment),
            cubic.peak_accel_rad_s2(segment)
        );
    }
    // And `through` times such a path exactly as Cubic does.
    let waypoints: Vec<Waypoint> = knots[1..].iter().map(|k| wp(k.q_rad, k.pump_on)).collect();
    let start = wp(knots[0].q_rad, false);
    let limits = SpeedLimits::new([2.0, 1.5, 3.0, 3.0, 3.0, 3.0]).unwrap();
    let through_pchip =
        Plan::through(&start, &waypoints, &limits, &options(TimeScaling::Pchip)).unwrap();
    let through_cubic =
        Plan::through(&start, &waypoints, &limits, &options(TimeScaling::Cubic)).unwrap();
    assert_eq!(through_pchip.knots(), through_cubic.knots());
}

#[test]
fn a_collinear_move_is_much_faster_than_stopping_at_every_knot() {
    let start = wp([0.0; JOINTS], false);
    let line: Vec<Waypoint> = (1..=4)
        .map(|i| {
            let s = f64::from(i) * 0.4;
            wp([s, -0.5 * s, 0.25 * s, 0.0, 0.1 * s, 0.0], false)
        })
        .collect();
    let limits = SpeedLimits::new([2.0; JOINTS]).unwrap();
    let free = PlanOptions {
        max_accel_rad_s2: f64::INFINITY,
        max_accel_empty_rad_s2: f64::INFINITY,
        ..options(TimeScaling::Pchip)
    };
    let pchip = Plan::through(&start, &line, &limits, &free).unwrap();
    let cubic_options = PlanOptions {
        scaling: TimeScaling::Cubic,
        ..free
    };
    let cubic = Plan::through(&start, &line, &limits, &cubic_options).unwrap();
    assert_eq!(pchip.knots().len(), 5);
    let ratio = pchip.duration_s() / cubic.duration_s();
    eprintln!(
        "5 collinear knots: pchip {:.4} s, cubic {:.4} s, ratio {ratio:.4}",
        pchip.duration_s(),
        cubic.duration_s()
    );
    assert!(
        ratio < 0.8,
        "pchip {} s, cubic {} s",
        pchip.duration_s(),
        cubic.duration_s()
    );
    // The interior knots are passed at speed; the plan stays within the limits.
    for k in 1..4 {
        assert!(pchip.knot_velocity_rad_s(k).unwrap()[0] > 0.5);
    }
    assert_eq!(
        pchip.validate_limits(&limits, &[-3.0; JOINTS], &[3.0; JOINTS]),
        Ok(())
    );
    // A longer line gains more: the start and the stop are the only slow segments.
    let long: Vec<Waypoint> = (1..=16)
        .map(|i| wp([f64::from(i) * 0.1, 0.0, 0.0, 0.0, 0.0, 0.0], false))
        .collect();
    let pchip = Plan::through(&start, &long, &limits, &free).unwrap();
    let cubic = Plan::through(&start, &long, &limits, &cubic_options).unwrap();
    eprintln!(
        "17 collinear knots: ratio {:.4}",
        pchip.duration_s() / cubic.duration_s()
    );
    assert!(pchip.duration_s() < 0.75 * cubic.duration_s());
}

#[test]
fn through_keeps_speed_and_both_acceleration_bounds_on_a_stacking_cycle() {
    let (home, waypoints) = stacking_cycle();
    let limits = cell_limits();
    let opts = options(TimeScaling::Pchip);
    let plan = Plan::through(&home, &waypoints, &limits, &opts).unwrap();
    let cubic = Plan::through(&home, &waypoints, &limits, &options(TimeScaling::Cubic)).unwrap();
    // Same knots but for the times: positions, flags and dwells.
    assert_eq!(plan.knots().len(), cubic.knots().len());
    for (a, b) in plan.knots().iter().zip(cubic.knots()) {
        assert_eq!((a.q_rad, a.pump_on), (b.q_rad, b.pump_on));
    }
    assert_eq!(
        plan.validate_limits(&limits, &[-3.0; JOINTS], &[3.0; JOINTS]),
        Ok(())
    );
    assert_eq!(plan.validate_accel(&opts), Ok(()));
    assert!(plan.duration_s() < cubic.duration_s());
    eprintln!(
        "stacking cycle, {} knots: pchip {:.3} s, cubic {:.3} s, ratio {:.3}",
        plan.knots().len(),
        plan.duration_s(),
        cubic.duration_s(),
        plan.duration_s() / cubic.duration_s()
    );
    // Dense sampling: speed within the limit, acceleration (finite differences of the sampled
    // velocity) within the bound of the segment's pump state.
    let dt_s = 1e-4;
    let knots = plan.knots();
    for pair in knots.windows(2) {
        let bound = opts.accel_bound_rad_s2(pair[0].pump_on);
        let mut t_s = pair[0].t_s;
        while t_s + dt_s < pair[1].t_s {
            let (a, b) = (plan.sample(t_s), plan.sample(t_s + dt_s));
            for joint in 0..JOINTS {
                assert!(a.qd_rad_s[joint].abs() <= 4.5 * (1.0 + 1e-9), "t {t_s}");
                let accel = (b.qd_rad_s[joint] - a.qd_rad_s[joint]) / dt_s;
                assert!(
                    accel.abs() <= bound * (1.0 + 1e-6),
                    "t {t_s} joint {joint}: {accel}"
                );
            }
            t_s += dt_s;
        }
    }
    // Some segments are at a limit: the plan is not slack.
    let tight = (0..knots.len() - 1).any(|segment| {
        let speed = plan.peak_speed_rad_s(segment).unwrap();
        let accel = plan.peak_accel_rad_s2(segment).unwrap();
        let bound = opts.accel_bound_rad_s2(knots[segment].pump_on);
        speed.iter().any(|&v| v > 4.5 * 0.99) || accel.iter().any(|&a| a > bound * 0.99)
    });
    assert!(tight);
}

#[test]
fn velocity_is_continuous_and_each_joint_monotone_on_each_segment() {
    let (home, waypoints) = stacking_cycle();
    let plan = Plan::through(
        &home,
        &waypoints,
        &cell_limits(),
        &options(TimeScaling::Pchip),
    )
    .unwrap();
    let knots = plan.knots();
    for (k, knot) in knots.iter().enumerate().skip(1) {
        let d = plan.knot_velocity_rad_s(k).unwrap();
        let before = velocity_before(&plan, knot.t_s);
        let at = plan.sample(knot.t_s);
        assert_eq!(at.q_rad, knot.q_rad);
        for joint in 0..JOINTS {
            assert!(
                (before[joint] - d[joint]).abs() < 1e-6,
                "knot {k}: {before:?} {d:?}"
            );
            if k + 1 < knots.len() {
                assert_eq!(at.qd_rad_s[joint], d[joint]);
            }
        }
    }
    let blended = (1..knots.len() - 1).any(|k| plan.knot_velocity_rad_s(k).unwrap() != [0.0; 6]);
    assert!(blended, "the cycle passes through some knots");
    for pair in knots.windows(2) {
        let mut previous = pair[0].q_rad;
        for i in 1..=500 {
            let t_s = pair[0].t_s + (pair[1].t_s - pair[0].t_s) * f64::from(i) / 500.0;
            let q = plan.sample(t_s).q_rad;
            for joint in 0..JOINTS {
                let (lo, hi) = if pair[0].q_rad[joint] <= pair[1].q_rad[joint] {
                    (pair[0].q_rad[joint], pair[1].q_rad[joint])
                } else {
                    (pair[1].q_rad[joint], pair[0].q_rad[joint])
                };
                assert!(q[joint] >= lo - 1e-12 && q[joint] <= hi + 1e-12);
                let step =
                    (q[joint] - previous[joint]) * (pair[1].q_rad[joint] - pair[0].q_rad[joint]);
                assert!(step >= -1e-24, "joint {joint} turns back at {t_s}");
            }
            previous = q;
        }
    }
}

#[test]
fn the_plan_round_trips_through_its_knots_bit_for_bit() {
    let (home, waypoints) = stacking_cycle();
    let plan = Plan::through(
        &home,
        &waypoints,
        &cell_limits(),
        &options(TimeScaling::Pchip),
    )
    .unwrap();
    assert_eq!(plan.scaling(), TimeScaling::Pchip);
    let rebuilt = Plan::from_knots(plan.knots(), TimeScaling::try_from(3).unwrap()).unwrap();
    assert_eq!(rebuilt, plan);
    for i in 0..=4000 {
        let t_s = plan.duration_s() * f64::from(i) / 4000.0;
        let (a, b) = (plan.sample(t_s), rebuilt.sample(t_s));
        assert_eq!(a.q_rad.map(f64::to_bits), b.q_rad.map(f64::to_bits));
        assert_eq!(a.qd_rad_s.map(f64::to_bits), b.qd_rad_s.map(f64::to_bits));
    }
}

#[test]
fn validate_checks_the_blended_peaks() {
    // 0 → 1 → 2 rad in 1 s segments: knot 1 at 1 rad/s; segment 0 peaks at 4/3 rad/s (τ = 2/3),
    // below the 1.5 rad/s of a cubic that stops there, but above a 1.3 rad/s limit.
    let knots = [
        knot(0.0, q2(0.0, 0.0), false),
        knot(1.0, q2(1.0, 0.0), false),
        knot(2.0, q2(2.0, 0.0), false),
    ];
    let plan = Plan::from_knots(&knots, TimeScaling::Pchip).unwrap();
    let limits = SpeedLimits::new([1.3; JOINTS]).unwrap();
    let error = plan.validate_limits(&limits, &[-3.0; JOINTS], &[3.0; JOINTS]);
    assert!(
        matches!(error, Err(PlanError::SpeedLimit { segment: 0, joint: 0, speed_rad_s, .. })
            if (speed_rad_s - 4.0 / 3.0).abs() < 1e-12),
        "{error:?}"
    );
    let limits = SpeedLimits::new([1.34; JOINTS]).unwrap();
    assert_eq!(
        plan.validate_limits(&limits, &[-3.0; JOINTS], &[3.0; JOINTS]),
        Ok(())
    );
    // Acceleration: (6δ - 4m0 - 2m1) / h = 4 rad/s² at the start, (2m0 + 4m1 - 6δ) / h = -2 at the end.
    assert_eq!(plan.peak_accel_rad_s2(0).unwrap()[0], 4.0);
    let bounded = |max: f64| PlanOptions {
        max_accel_rad_s2: max,
        max_accel_empty_rad_s2: max,
        ..PlanOptions::default()
    };
    assert_eq!(plan.validate_accel(&bounded(4.0)), Ok(()));
    assert_eq!(
        plan.validate_accel(&bounded(3.9)),
        Err(PlanError::AccelLimit {
            segment: 0,
            joint: 0,
            accel_rad_s2: 4.0,
            max_rad_s2: 3.9
        })
    );
    assert!(matches!(
        plan.validate_accel(&bounded(f64::NAN)),
        Err(PlanError::BadMaxAccel { .. })
    ));
}

#[test]
fn peak_figures_of_the_other_scalings() {
    let knots = [
        knot(0.0, q2(0.0, 0.0), false),
        knot(2.0, q2(1.0, -2.0), false),
    ];
    let cubic = Plan::from_knots(&knots, TimeScaling::Cubic).unwrap();
    assert_eq!(cubic.peak_speed_rad_s(0).unwrap()[..2], [0.75, 1.5]);
    assert_eq!(cubic.peak_accel_rad_s2(0).unwrap()[..2], [1.5, 3.0]);
    assert_eq!(cubic.knot_velocity_rad_s(1), Some([0.0; JOINTS]));
    let quintic = Plan::from_knots(&knots, TimeScaling::Quintic).unwrap();
    assert_eq!(quintic.peak_speed_rad_s(0).unwrap()[0], 1.875 / 2.0);
    let linear = Plan::from_knots(&knots, TimeScaling::Linear).unwrap();
    assert_eq!(linear.peak_speed_rad_s(0).unwrap()[..3], [0.5, 1.0, 0.0]);
    let accel = linear.peak_accel_rad_s2(0).unwrap();
    assert_eq!(accel[..3], [f64::INFINITY, f64::INFINITY, 0.0]);
    assert_eq!(linear.knot_velocity_rad_s(0), None);
    assert!(
        linear
            .validate_accel(&options(TimeScaling::Linear))
            .is_err()
    );
    assert_eq!(linear.validate_accel(&PlanOptions::default()), Ok(()));
    assert_eq!(cubic.peak_speed_rad_s(1), None);
}

#[test]
fn knot_times_rounded_to_whole_ns_stay_within_a_small_slack() {
    // The wire (shared_types::TrajectoryV2) carries knot times in whole ns. The knot velocities of
    // the rebuilt plan then move by about the relative rounding of the durations, far below the
    // servo loop's 1e-6 slack on the speed limits.
    let (home, waypoints) = stacking_cycle();
    let limits = cell_limits();
    let plan = Plan::through(&home, &waypoints, &limits, &options(TimeScaling::Pchip)).unwrap();
    let rounded: Vec<Knot> = plan
        .knots()
        .iter()
        .map(|k| Knot {
            t_s: (k.t_s * 1e9).round() / 1e9,
            ..*k
        })
        .collect();
    let received = Plan::from_knots(&rounded, TimeScaling::Pchip).unwrap();
    let slack = SpeedLimits::new(limits.max_rad_s.map(|v| v * (1.0 + 1e-6))).unwrap();
    assert_eq!(
        received.validate_limits(&slack, &[-3.0; JOINTS], &[3.0; JOINTS]),
        Ok(())
    );
    for k in 0..plan.knots().len() {
        let (a, b) = (
            plan.knot_velocity_rad_s(k).unwrap(),
            received.knot_velocity_rad_s(k).unwrap(),
        );
        for joint in 0..JOINTS {
            assert!(
                (a[joint] - b[joint]).abs() <= 1e-6 * a[joint].abs(),
                "knot {k}"
            );
            assert_eq!(
                a[joint] == 0.0,
                b[joint] == 0.0,
                "knot {k}: the stops do not move"
            );
        }
    }
}

#[test]
fn an_overflowing_pchip_plan_is_an_error_not_a_panic() {
    let (far, back) = (wp(q2(1e300, 0.0), false), wp(q2(-1e300, 0.0), false));
    let limits = SpeedLimits::new([1e-10; JOINTS]).unwrap();
    let error = Plan::through(&back, &[far, back], &limits, &options(TimeScaling::Pchip));
    assert!(
        matches!(error, Err(PlanError::NonFiniteTime { knot: 1, .. })),
        "{error:?}"
    );
}
