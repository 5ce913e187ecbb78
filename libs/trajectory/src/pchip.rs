//! The blended via-points of [`TimeScaling::Pchip`]: knot velocities, the Hermite term a blended
//! segment adds to the cubic shape, and the exact peak speed and acceleration of a segment of any
//! scaling. The timing of [`Plan::through`](crate::Plan::through) for Pchip is in [`timing`].
//!
//! Everything here is a pure function of the knots, computed on the fly without allocation, so the
//! 1 kHz sampler and the plan check of the servo loop can use it.
//!
//! With `τ = (t - t_k) / h` on a segment of duration `h` that moves a joint by `Δq` between knot
//! velocities `m0` and `m1`, the Hermite cubic is
//! `q = q_k + Δq · (3τ² - 2τ³) + h · (m0 · τ(1 - τ)² - m1 · τ²(1 - τ))`; with `δ = Δq / h`:
//! - `dq/dt = A τ² + B τ + m0`, `A = 3(m0 + m1 - 2δ)`, `B = 6δ - 4m0 - 2m1`, a quadratic whose largest
//!   magnitude over `[0, 1]` is at an end or at its vertex `τ = -B / 2A`;
//! - `d²q/dt² = (B + 2A τ) / h`, linear, so its largest magnitude is at an end:
//!   `(6δ - 4m0 - 2m1) / h` at `τ = 0` and `(2m0 + 4m1 - 6δ) / h` at `τ = 1`.

pub(crate) mod timing;

use crate::plan::{Knot, Sample};
use crate::scaling::TimeScaling;
use crate::{JOINTS, Joints};

/// The velocity of every joint at knot `k` of a Pchip plan, rad/s (see [`TimeScaling::Pchip`]).
///
/// Zero at the first and the last knot (and for an index past the end), at a pump switch, and for
/// every joint that reverses at the knot or that a neighbouring segment does not move.
pub(crate) fn knot_velocity(knots: &[Knot], k: usize) -> Joints {
    let mut velocity_rad_s = [0.0; JOINTS];
    let (Some(before), Some(at), Some(after)) = (
        k.checked_sub(1).and_then(|index| knots.get(index)),
        knots.get(k),
        knots.get(k + 1),
    ) else {
        return velocity_rad_s;
    };
    if at.pump_on != before.pump_on {
        return velocity_rad_s;
    }
    let (h0_s, h1_s) = (at.t_s - before.t_s, after.t_s - at.t_s);
    let (w1_s, w2_s) = (2.0 * h1_s + h0_s, h1_s + 2.0 * h0_s);
    for (joint, velocity) in velocity_rad_s.iter_mut().enumerate() {
        let dq0_rad = at.q_rad[joint] - before.q_rad[joint];
        let dq1_rad = after.q_rad[joint] - at.q_rad[joint];
        let same_sign = (dq0_rad > 0.0 && dq1_rad > 0.0) || (dq0_rad < 0.0 && dq1_rad < 0.0);
        if same_sign {
            // (w1 + w2) / (w1 / δ0 + w2 / δ1), with δ = Δq / h, in one division.
            let blended =
                (w1_s + w2_s) * dq0_rad * dq1_rad / (w1_s * h0_s * dq1_rad + w2_s * h1_s * dq0_rad);
            *velocity = if blended.is_finite() { blended } else { 0.0 };
        }
    }
    velocity_rad_s
}

/// The velocity of every joint at knot `k` of a plan of `scaling`: [`knot_velocity`] for Pchip,
/// zero for the others (linear's velocity steps at a knot; the segments of cubic and quintic stop
/// there).
pub(crate) fn end_velocity(scaling: TimeScaling, knots: &[Knot], k: usize) -> Joints {
    if scaling == TimeScaling::Pchip {
        knot_velocity(knots, k)
    } else {
        [0.0; JOINTS]
    }
}

/// The peak speed (rad/s) and peak `|acceleration|` (rad/s²) of every joint over the segment from
/// `from` to `to`, whose knot velocities are `d0_rad_s` and `d1_rad_s`.
pub(crate) fn segment_peaks(
    scaling: TimeScaling,
    from: &Knot,
    to: &Knot,
    d0_rad_s: &Joints,
    d1_rad_s: &Joints,
) -> (Joints, Joints) {
    let duration_s = to.t_s - from.t_s;
    let mut speed_rad_s = [0.0; JOINTS];
    let mut accel_rad_s2 = [0.0; JOINTS];
    if scaling == TimeScaling::Trapezoid {
        // Cruise |Δq| / (T - r) and ramps |Δq| / (r (T - r)); a ramp of 0 steps the speed.
        let ramp_s = from.ramp_s.clamp(0.0, 0.5 * duration_s);
        let cruise_s = duration_s - ramp_s;
        for joint in 0..JOINTS {
            let dq_rad = (to.q_rad[joint] - from.q_rad[joint]).abs();
            speed_rad_s[joint] = dq_rad / cruise_s;
            accel_rad_s2[joint] = if dq_rad == 0.0 {
                0.0
            } else if ramp_s > 0.0 {
                dq_rad / (ramp_s * cruise_s)
            } else {
                f64::INFINITY
            };
        }
        return (speed_rad_s, accel_rad_s2);
    }
    for joint in 0..JOINTS {
        let dq_rad = to.q_rad[joint] - from.q_rad[joint];
        let (m0, m1) = (d0_rad_s[joint], d1_rad_s[joint]);
        speed_rad_s[joint] = peak_speed_rad_s(scaling, dq_rad, duration_s, m0, m1);
        accel_rad_s2[joint] = peak_accel_rad_s2(scaling, dq_rad, duration_s, m0, m1);
    }
    (speed_rad_s, accel_rad_s2)
}

/// Adds to `sample`, the cubic-shape sample of a segment at normalised time `tau` lasting
/// `duration_s`, the Hermite terms of its end velocities `d0_rad_s` and `d1_rad_s`.
///
/// A joint whose two end velocities are zero is left untouched, so it stays bit for bit the cubic.
pub(crate) fn add_blend(
    sample: &mut Sample,
    d0_rad_s: &Joints,
    d1_rad_s: &Joints,
    tau: f64,
    duration_s: f64,
) {
    let tau = tau.clamp(0.0, 1.0);
    let rest = 1.0 - tau;
    // Basis of the end velocities: position h·τ(1-τ)², -h·τ²(1-τ); rate (1-τ)(1-3τ), τ(3τ-2).
    let (rate0, rate1) = (rest * (1.0 - 3.0 * tau), tau * (3.0 * tau - 2.0));
    for joint in 0..JOINTS {
        let (m0, m1) = (d0_rad_s[joint], d1_rad_s[joint]);
        if m0 == 0.0 && m1 == 0.0 {
            continue;
        }
        sample.q_rad[joint] += duration_s * tau * rest * (m0 * rest - m1 * tau);
        sample.qd_rad_s[joint] += m0 * rate0 + m1 * rate1;
    }
}

/// The scaling whose formulas give a segment's peaks: a Pchip segment between two stops is the
/// cubic, and is computed exactly as `Cubic` computes it (the Hermite formulas give the same up to
/// rounding).
fn shape(scaling: TimeScaling, m0_rad_s: f64, m1_rad_s: f64) -> TimeScaling {
    if scaling == TimeScaling::Pchip && m0_rad_s == 0.0 && m1_rad_s == 0.0 {
        TimeScaling::Cubic
    } else {
        scaling
    }
}

/// The largest joint speed over a segment, rad/s: `dq_rad` in `duration_s` with the scaling's
/// shape, or for Pchip the Hermite cubic between end velocities `m0_rad_s` and `m1_rad_s`
/// (ignored by the other scalings, whose knots are stops).
pub(crate) fn peak_speed_rad_s(
    scaling: TimeScaling,
    dq_rad: f64,
    duration_s: f64,
    m0_rad_s: f64,
    m1_rad_s: f64,
) -> f64 {
    let scaling = shape(scaling, m0_rad_s, m1_rad_s);
    if scaling != TimeScaling::Pchip {
        return scaling.peak_rate() * dq_rad.abs() / duration_s;
    }
    let secant_rad_s = dq_rad / duration_s;
    let a = 3.0 * (m0_rad_s + m1_rad_s - 2.0 * secant_rad_s);
    let b = 6.0 * secant_rad_s - 4.0 * m0_rad_s - 2.0 * m1_rad_s;
    let mut peak = m0_rad_s.abs().max(m1_rad_s.abs());
    if a != 0.0 {
        let vertex = -b / (2.0 * a);
        if vertex > 0.0 && vertex < 1.0 {
            peak = peak.max((m0_rad_s + vertex * (b + a * vertex)).abs());
        }
    }
    peak
}

/// The largest `|d²q/dt²|` over a segment, rad/s², as [`peak_speed_rad_s`] takes its arguments.
/// Linear segments report infinity for a joint they move: their velocity steps at the knots.
pub(crate) fn peak_accel_rad_s2(
    scaling: TimeScaling,
    dq_rad: f64,
    duration_s: f64,
    m0_rad_s: f64,
    m1_rad_s: f64,
) -> f64 {
    if dq_rad == 0.0 && m0_rad_s == 0.0 && m1_rad_s == 0.0 {
        return 0.0;
    }
    let scaling = shape(scaling, m0_rad_s, m1_rad_s);
    match (scaling, scaling.peak_accel()) {
        (TimeScaling::Pchip, _) => {
            let secant_rad_s = dq_rad / duration_s;
            let start = 6.0 * secant_rad_s - 4.0 * m0_rad_s - 2.0 * m1_rad_s;
            let end = 2.0 * m0_rad_s + 4.0 * m1_rad_s - 6.0 * secant_rad_s;
            start.abs().max(end.abs()) / duration_s
        }
        (_, Some(peak)) => peak * dq_rad.abs() / (duration_s * duration_s),
        (_, None) => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests;
