use super::*;
use crate::plan::Sample;

/// Dense samples of one joint of a Hermite segment: `(τ, dq/dt)` from the real sampler's pieces.
fn speeds(dq_rad: f64, duration_s: f64, m0: f64, m1: f64) -> Vec<(f64, f64)> {
    let (d0, d1) = ([m0, 0.0, 0.0, 0.0, 0.0, 0.0], [m1, 0.0, 0.0, 0.0, 0.0, 0.0]);
    (0..=20_000)
        .map(|i| {
            let tau = f64::from(i) / 20_000.0;
            let (_, rate) = TimeScaling::Cubic.eval(tau);
            let mut sample = Sample {
                q_rad: [0.0; JOINTS],
                qd_rad_s: [dq_rad * rate / duration_s, 0.0, 0.0, 0.0, 0.0, 0.0],
                pump_on: false,
            };
            add_blend(&mut sample, &d0, &d1, tau, duration_s);
            (tau, sample.qd_rad_s[0])
        })
        .collect()
}

/// End-velocity pairs over the monotone region `0 ≤ m / δ ≤ 3`, for both signs of the move.
fn cases() -> impl Iterator<Item = (f64, f64, f64, f64)> {
    let alphas = [0.0, 0.3, 1.0, 1.5, 2.2, 3.0];
    [(0.8, 0.4), (-1.3, 0.25)]
        .into_iter()
        .flat_map(move |(dq, h)| {
            alphas.into_iter().flat_map(move |a| {
                alphas
                    .into_iter()
                    .map(move |b| (dq, h, a * dq / h, b * dq / h))
            })
        })
}

#[test]
fn the_hermite_segment_meets_its_knots_and_velocities() {
    for (dq, h, m0, m1) in cases() {
        let (d0, d1) = ([m0; JOINTS], [m1; JOINTS]);
        for (tau, q_expected, qd_expected) in [(0.0, 0.0, m0), (1.0, dq, m1)] {
            let (s, rate) = TimeScaling::Cubic.eval(tau);
            let mut sample = Sample {
                q_rad: [dq * s; JOINTS],
                qd_rad_s: [dq * rate / h; JOINTS],
                pump_on: false,
            };
            add_blend(&mut sample, &d0, &d1, tau, h);
            assert!(
                (sample.q_rad[0] - q_expected).abs() < 1e-15,
                "{dq} {m0} {m1}"
            );
            assert!(
                (sample.qd_rad_s[0] - qd_expected).abs() < 1e-12,
                "{dq} {m0} {m1}"
            );
        }
    }
}

#[test]
fn peak_speed_is_the_maximum_of_the_sampled_speed() {
    for (dq, h, m0, m1) in cases() {
        let sampled = speeds(dq, h, m0, m1)
            .into_iter()
            .map(|(_, v)| v.abs())
            .fold(0.0, f64::max);
        let peak = peak_speed_rad_s(TimeScaling::Pchip, dq, h, m0, m1);
        assert!(
            peak >= sampled * (1.0 - 1e-12),
            "{dq} {m0} {m1}: {peak} < {sampled}"
        );
        assert!(
            peak <= sampled * (1.0 + 1e-8),
            "{dq} {m0} {m1}: {peak} > {sampled}"
        );
        // The bound of `TimeScaling::peak_rate`.
        assert!(peak <= TimeScaling::Pchip.peak_rate() * dq.abs() / h * (1.0 + 1e-12));
    }
}

#[test]
fn peak_accel_is_the_maximum_of_the_sampled_acceleration() {
    for (dq, h, m0, m1) in cases() {
        let samples = speeds(dq, h, m0, m1);
        let sampled = samples
            .windows(2)
            .map(|pair| ((pair[1].1 - pair[0].1) / ((pair[1].0 - pair[0].0) * h)).abs())
            .fold(0.0, f64::max);
        let peak = peak_accel_rad_s2(TimeScaling::Pchip, dq, h, m0, m1);
        let scale = dq.abs() / (h * h);
        assert!(
            (peak - sampled).abs() <= 1e-3 * scale,
            "{dq} {m0} {m1}: {peak} vs {sampled}"
        );
        assert!(peak <= TimeScaling::Pchip.peak_accel().unwrap_or(0.0) * scale * (1.0 + 1e-12));
    }
}

#[test]
fn a_segment_in_the_monotone_region_never_turns_back() {
    for (dq, h, m0, m1) in cases() {
        assert!(
            speeds(dq, h, m0, m1).iter().all(|&(_, v)| v * dq >= -1e-12),
            "{dq} {m0} {m1}"
        );
    }
}

#[test]
fn the_blended_slope_stays_within_three_secants() {
    // Over a grid of duration ratios and secant ratios: 0 ≤ d / δ ≤ 3 for both neighbours.
    for h0 in [0.01, 0.1, 1.0, 10.0] {
        for h1 in [0.01, 0.3, 1.0, 30.0] {
            for dq0 in [1e-6, 0.01, 1.0, 3.0] {
                for dq1 in [1e-6, 0.02, 1.0, 5.0] {
                    let knots = [
                        Knot {
                            t_s: 0.0,
                            q_rad: [0.0; JOINTS],
                            pump_on: true,
                            ramp_s: 0.0,
                        },
                        Knot {
                            t_s: h0,
                            q_rad: [dq0; JOINTS],
                            pump_on: true,
                            ramp_s: 0.0,
                        },
                        Knot {
                            t_s: h0 + h1,
                            q_rad: [dq0 + dq1; JOINTS],
                            pump_on: true,
                            ramp_s: 0.0,
                        },
                    ];
                    let d = knot_velocity(&knots, 1)[0];
                    let (s0, s1) = (dq0 / h0, dq1 / h1);
                    assert!(d > 0.0, "{h0} {h1} {dq0} {dq1}");
                    assert!(
                        d <= 3.0 * s0.min(s1) * (1.0 + 1e-12),
                        "{h0} {h1} {dq0} {dq1}"
                    );
                    // Equal secants give that secant back.
                    if (s0 - s1).abs() < 1e-300 {
                        assert!((d - s0).abs() < 1e-12 * s0);
                    }
                }
            }
        }
    }
}

#[test]
fn knot_velocity_is_zero_where_the_definition_says() {
    let at = |t_s, q0, pump_on| Knot {
        t_s,
        q_rad: [q0, 0.0, 0.0, 0.0, 0.0, 0.0],
        pump_on,
        ramp_s: 0.0,
    };
    let rising = [
        at(0.0, 0.0, false),
        at(1.0, 1.0, false),
        at(2.0, 2.0, false),
    ];
    assert_eq!(knot_velocity(&rising, 1)[0], 1.0);
    assert_eq!(knot_velocity(&rising, 0), [0.0; JOINTS]);
    assert_eq!(knot_velocity(&rising, 2), [0.0; JOINTS]);
    assert_eq!(knot_velocity(&rising, 7), [0.0; JOINTS]);
    assert_eq!(knot_velocity(&[], 0), [0.0; JOINTS]);
    let switching = [at(0.0, 0.0, false), at(1.0, 1.0, true), at(2.0, 2.0, true)];
    assert_eq!(knot_velocity(&switching, 1), [0.0; JOINTS]);
    let flat = [
        at(0.0, 1.0, false),
        at(1.0, 1.0, false),
        at(2.0, 2.0, false),
    ];
    assert_eq!(knot_velocity(&flat, 1), [0.0; JOINTS]);
    let reversing = [
        at(0.0, 0.0, false),
        at(1.0, 1.0, false),
        at(2.0, 0.5, false),
    ];
    assert_eq!(knot_velocity(&reversing, 1), [0.0; JOINTS]);
    // Overflow is taken as zero, not as a NaN or an infinite velocity.
    let huge = [
        at(0.0, -1e308, false),
        at(1e-300, 0.0, false),
        at(1.0, 1e308, false),
    ];
    assert_eq!(knot_velocity(&huge, 1), [0.0; JOINTS]);
}

#[test]
fn other_scalings_peak_at_their_shape() {
    for scaling in [
        TimeScaling::Linear,
        TimeScaling::Cubic,
        TimeScaling::Quintic,
    ] {
        // Knot velocities are ignored: those scalings stop at the knots.
        let speed = peak_speed_rad_s(scaling, -0.6, 0.3, 5.0, 7.0);
        assert_eq!(speed, scaling.peak_rate() * 0.6 / 0.3);
    }
    assert_eq!(
        peak_accel_rad_s2(TimeScaling::Cubic, 0.6, 0.3, 0.0, 0.0),
        6.0 * 0.6 / (0.3 * 0.3)
    );
    assert_eq!(
        peak_accel_rad_s2(TimeScaling::Linear, 0.6, 0.3, 0.0, 0.0),
        f64::INFINITY
    );
    assert_eq!(
        peak_accel_rad_s2(TimeScaling::Linear, 0.0, 0.3, 0.0, 0.0),
        0.0
    );
    // A Pchip segment between stops is computed as the cubic, to the bit.
    assert_eq!(
        peak_speed_rad_s(TimeScaling::Pchip, 0.7, 0.3, 0.0, 0.0),
        peak_speed_rad_s(TimeScaling::Cubic, 0.7, 0.3, 0.0, 0.0)
    );
}

#[test]
fn the_uniform_scaling_alone_also_fits_the_limits() {
    use crate::plan::{Plan, PlanOptions, SpeedLimits};
    // Five knots along a line with a kink in speed, all at the minimum segment: far too fast.
    let at = |t_s: f64, q0: f64, pump_on| Knot {
        t_s,
        q_rad: [q0, -0.5 * q0, 0.0, 0.0, 0.0, 0.0],
        pump_on,
        ramp_s: 0.0,
    };
    let layout = [
        at(0.0, 0.0, false),
        at(0.1, 0.5, false),
        at(0.2, 0.6, false),
        at(0.3, 1.6, true),
        at(0.4, 2.0, true),
    ];
    let limits = SpeedLimits::new([1.5; JOINTS]).expect("positive limits");
    let options = PlanOptions {
        scaling: TimeScaling::Pchip,
        max_accel_rad_s2: 5.0,
        max_accel_empty_rad_s2: 20.0,
        ..PlanOptions::default()
    };
    let plan_with = |rounds: usize| {
        let mut knots = layout;
        let mut durations_s = [0.1; 4];
        timing::fit_in(&mut knots, &mut durations_s, &limits, &options, rounds).expect("fits");
        Plan::from_knots(&knots, TimeScaling::Pchip).expect("valid knots")
    };
    let uniform = plan_with(0);
    let stretched = plan_with(50);
    for plan in [&uniform, &stretched] {
        assert_eq!(
            plan.validate_limits(&limits, &[-3.0; JOINTS], &[3.0; JOINTS]),
            Ok(())
        );
        assert_eq!(plan.validate_accel(&options), Ok(()));
        assert!(plan.knot_velocity_rad_s(1).expect("knot")[0] > 0.0);
    }
    // Stretching segment by segment is never worse here than scaling them all.
    assert!(stretched.duration_s() <= uniform.duration_s());
}
