//! The timing of a Pchip plan by [`Plan::through`](crate::Plan::through).
//!
//! A segment's duration changes the knot velocities at both its ends, so the peaks of its two
//! neighbours too: the segments are timed together. Which knot velocities are zero does not depend
//! on the timing (it is fixed by the pump flags and the signs of the moves), so every moving segment
//! starts at a lower bound of its duration that knows it, per joint moving `|Δq|` at limit `v`
//! within bound `a`: `1.5 |Δq| / v` and `sqrt(6 |Δq| / a)` with both ends still (exact: the cubic),
//! `(4/3) |Δq| / v` and `sqrt(2 |Δq| / a)` with one (the least peaks over every velocity of the
//! other end), `|Δq| / v` with none (the mean speed). A segment between two stops is so timed
//! exactly as [`TimeScaling::Cubic`] times it. Then rounds of stretching run over all of them at once (from the velocities of the
//! previous round): a segment whose worst ratio `r = max(peak speed / limit, sqrt(peak accel /
//! bound))` is above 1 is stretched by `r · STRETCH`. Stretching a segment alone by `r` would bring
//! it to `r = 1` if its knot velocities scaled with it, which they nearly do; the small excess makes
//! the rounds settle in a few steps (typically 2 to 10). If they have not settled after
//! [`ROUNDS`], every moving segment is scaled by the worst ratio, which divides every knot velocity
//! by it exactly (the PCHIP slopes are homogeneous of degree -1 in the durations) and every
//! acceleration by its square.

use crate::error::PlanError;
use crate::pchip::{knot_velocity, segment_peaks};
use crate::plan::{Knot, PlanOptions, SpeedLimits, advance, check_accel, check_speed};
use crate::scaling::TimeScaling;
use crate::{JOINTS, Joints};

/// Relative excess of each stretch, so that the rounds settle instead of creeping up to `r = 1`.
const STRETCH: f64 = 1.0001;
/// A ratio up to this is accepted: far below the 1e-9 slack of the checks, far above the rounding of
/// a segment timed exactly at its limit (a segment between two stops is timed as `Cubic` and must
/// not be stretched for an ulp).
const ACCEPT: f64 = 1.0 + 1e-12;
/// Rounds of per-segment stretching before the uniform scaling.
const ROUNDS: usize = 50;
/// Rounds of uniform scaling: one is enough in exact arithmetic; the rest absorbs the rounding of
/// the knot times.
const UNIFORM_ROUNDS: usize = 8;

/// Retimes `knots` (positions and pump flags as [`Plan::through`](crate::Plan::through) laid them
/// out) from `durations_s`, one per segment, stretching the moving segments until every one is within
/// `limits` and the acceleration bound of its pump state. Zero-motion segments keep their duration.
///
/// # Errors
///
/// [`PlanError::NonFiniteTime`] if the times overflow; [`PlanError::SpeedLimit`] or
/// [`PlanError::AccelLimit`] if the rounds could not fit a segment (not expected: the uniform
/// scaling fits in one round up to rounding).
pub(crate) fn fit(
    knots: &mut [Knot],
    durations_s: &mut [f64],
    limits: &SpeedLimits,
    options: &PlanOptions,
) -> Result<(), PlanError> {
    fit_in(knots, durations_s, limits, options, ROUNDS)
}

/// Raises each duration to the lower bound of its segment (see the module docs).
fn raise_to_lower_bounds(
    knots: &mut [Knot],
    durations_s: &mut [f64],
    limits: &SpeedLimits,
    options: &PlanOptions,
) -> Result<(), PlanError> {
    retime(knots, durations_s)?;
    let mut d0_rad_s = knot_velocity(knots, 0);
    for (segment, duration_s) in durations_s.iter_mut().enumerate() {
        let d1_rad_s = knot_velocity(knots, segment + 1);
        let (from, to) = (&knots[segment], &knots[segment + 1]);
        let bound_rad_s2 = options.accel_bound_rad_s2(from.pump_on);
        for joint in 0..JOINTS {
            let dq_rad = (to.q_rad[joint] - from.q_rad[joint]).abs();
            let still = usize::from(d0_rad_s[joint] == 0.0) + usize::from(d1_rad_s[joint] == 0.0);
            let (speed_factor, accel_factor) = match still {
                2 => (TimeScaling::Cubic.peak_rate(), 6.0),
                1 => (4.0 / 3.0, 2.0),
                _ => (1.0, 0.0),
            };
            *duration_s = duration_s.max(speed_factor * dq_rad / limits.max_rad_s[joint]);
            if bound_rad_s2.is_finite() && accel_factor > 0.0 {
                *duration_s = duration_s.max((accel_factor * dq_rad / bound_rad_s2).sqrt());
            }
        }
        d0_rad_s = d1_rad_s;
    }
    Ok(())
}

/// [`fit`] with `rounds` rounds of per-segment stretching before the uniform scaling.
pub(crate) fn fit_in(
    knots: &mut [Knot],
    durations_s: &mut [f64],
    limits: &SpeedLimits,
    options: &PlanOptions,
    rounds: usize,
) -> Result<(), PlanError> {
    let moving = |segment: usize| knots[segment].q_rad != knots[segment + 1].q_rad;
    let moving: Vec<bool> = (0..durations_s.len()).map(moving).collect();
    raise_to_lower_bounds(knots, durations_s, limits, options)?;
    for _ in 0..rounds {
        retime(knots, durations_s)?;
        let mut stretched = false;
        for_each_ratio(knots, limits, options, |segment, ratio| {
            if moving[segment] && exceeds(ratio, ACCEPT) {
                durations_s[segment] *= ratio * STRETCH;
                stretched = true;
            }
        });
        if !stretched {
            return Ok(());
        }
    }
    for _ in 0..UNIFORM_ROUNDS {
        retime(knots, durations_s)?;
        let mut worst = 0.0_f64;
        for_each_ratio(knots, limits, options, |segment, ratio| {
            if moving[segment] && exceeds(ratio, worst) {
                worst = ratio;
            }
        });
        if worst <= ACCEPT {
            return Ok(());
        }
        for (duration_s, &moves) in durations_s.iter_mut().zip(&moving) {
            if moves {
                *duration_s *= worst * STRETCH;
            }
        }
    }
    retime(knots, durations_s)?;
    first_violation(knots, limits, options)
}

/// `value > limit`, or `value` is NaN (a NaN ratio is a violation, never a pass).
fn exceeds(value: f64, limit: f64) -> bool {
    value > limit || value.is_nan()
}

/// Sets the knot times from the durations, rounding each end up (see `advance`).
fn retime(knots: &mut [Knot], durations_s: &[f64]) -> Result<(), PlanError> {
    let mut t_s = 0.0;
    for (index, (knot, &duration_s)) in knots.iter_mut().skip(1).zip(durations_s).enumerate() {
        t_s = advance(t_s, duration_s);
        if !t_s.is_finite() {
            return Err(PlanError::NonFiniteTime {
                knot: index + 1,
                t_s,
            });
        }
        knot.t_s = t_s;
    }
    Ok(())
}

/// Calls `visit(segment, ratio)` for each segment, with its worst ratio of peak speed to limit and
/// of the square root of peak acceleration to bound (NaN if a peak is NaN).
fn for_each_ratio(
    knots: &[Knot],
    limits: &SpeedLimits,
    options: &PlanOptions,
    mut visit: impl FnMut(usize, f64),
) {
    let mut d0_rad_s = knot_velocity(knots, 0);
    for (segment, pair) in knots.windows(2).enumerate() {
        let d1_rad_s = knot_velocity(knots, segment + 1);
        let (speed_rad_s, accel_rad_s2) =
            segment_peaks(TimeScaling::Pchip, &pair[0], &pair[1], &d0_rad_s, &d1_rad_s);
        let bound_rad_s2 = options.accel_bound_rad_s2(pair[0].pump_on);
        visit(
            segment,
            worst_ratio(&speed_rad_s, &accel_rad_s2, limits, bound_rad_s2),
        );
        d0_rad_s = d1_rad_s;
    }
}

fn worst_ratio(
    speed_rad_s: &Joints,
    accel_rad_s2: &Joints,
    limits: &SpeedLimits,
    bound_rad_s2: f64,
) -> f64 {
    let mut worst = 0.0_f64;
    for joint in 0..JOINTS {
        let mut ratio = speed_rad_s[joint] / limits.max_rad_s[joint];
        if bound_rad_s2.is_finite() {
            let accel_ratio = (accel_rad_s2[joint] / bound_rad_s2).sqrt();
            if exceeds(accel_ratio, ratio) {
                ratio = accel_ratio;
            }
        }
        // NaN is kept, so that it counts as a violation.
        if exceeds(ratio, worst) {
            worst = ratio;
        }
    }
    worst
}

/// The first segment outside the limits or bounds, or `Ok` if all are within them (with the slack
/// of the checks).
fn first_violation(
    knots: &[Knot],
    limits: &SpeedLimits,
    options: &PlanOptions,
) -> Result<(), PlanError> {
    let mut d0_rad_s = knot_velocity(knots, 0);
    for (segment, pair) in knots.windows(2).enumerate() {
        let d1_rad_s = knot_velocity(knots, segment + 1);
        let (speed_rad_s, accel_rad_s2) =
            segment_peaks(TimeScaling::Pchip, &pair[0], &pair[1], &d0_rad_s, &d1_rad_s);
        check_speed(segment, &speed_rad_s, limits)?;
        check_accel(
            segment,
            &accel_rad_s2,
            options.accel_bound_rad_s2(pair[0].pump_on),
        )?;
        d0_rad_s = d1_rad_s;
    }
    Ok(())
}
