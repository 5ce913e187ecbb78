//! Time scalings: the shape `s(τ)` of one segment in normalised time.
//!
//! A segment from `q0` to `q1` lasting `T` seconds is `q(t) = q0 + Δq · s(t / T)` with `Δq = q1 - q0`,
//! so `dq/dt = Δq · s'(τ) / T`. Every scaling here runs from `s(0) = 0` to `s(1) = 1` and is monotonic,
//! so a joint never leaves the interval between the segment's two end points, and its speed peaks at
//! `peak_rate() · |Δq| / T`.
//!
//! [`TimeScaling::Pchip`] is the exception to "one shape per segment": its segments blend through
//! the knots with velocities computed from the neighbouring knots (see `crate::pchip`), so
//! [`TimeScaling::eval`] can only give the shape of a Pchip segment between two stops, and
//! [`TimeScaling::peak_rate`] and [`TimeScaling::peak_accel`] give bounds valid for every Pchip
//! segment. The exact per-segment figures are [`Plan::peak_speed_rad_s`](crate::Plan::peak_speed_rad_s)
//! and [`Plan::peak_accel_rad_s2`](crate::Plan::peak_accel_rad_s2).

use thiserror::Error;

/// The shape of a segment in normalised time `τ = t / T ∈ [0, 1]`.
///
/// The discriminants are fixed so that the scaling can travel in a wire message as a `u8`
/// (see [`TimeScaling::try_from`]).
///
/// In configuration files it is written `"linear"`, `"cubic"`, `"quintic"`, `"pchip"` or
/// `"trapezoid"`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
#[repr(u8)]
pub enum TimeScaling {
    /// Straight-line, constant-speed interpolation (seed Eq. 1-3): `s(τ) = τ`.
    ///
    /// In real time `q(t) = a0 + a1 t` with `a0 = q0` and `a1 = Δq / T`. The velocity jumps at every
    /// knot, which is what makes the arm jerk between segments.
    Linear = 0,
    /// The cubic with zero velocity at both ends (seed Eq. 4-8): `s(τ) = 3τ² - 2τ³`.
    ///
    /// The seed writes the coefficients for normalised time (`a2 = 3Δq`, `a3 = -2Δq`); in real time
    /// with duration `T` they are `a0 = q0`, `a1 = 0`, `a2 = 3Δq / T²`, `a3 = -2Δq / T³`. The speed
    /// peaks at mid-segment at `1.5 · Δq / T`.
    #[default]
    Cubic = 1,
    /// The quintic with zero velocity and zero acceleration at both ends:
    /// `s(τ) = 10τ³ - 15τ⁴ + 6τ⁵`.
    ///
    /// In real time `a3 = 10Δq / T³`, `a4 = -15Δq / T⁴`, `a5 = 6Δq / T⁵`. The speed peaks at
    /// mid-segment at `1.875 · Δq / T`.
    Quintic = 2,
    /// Blended via-points: a piecewise cubic Hermite per joint that passes *through* interior knots
    /// with a non-zero velocity instead of stopping at each of them.
    ///
    /// Segment `k` (knots `k` to `k + 1`, duration `h_k`, secant `δ_k = (q_{k+1} - q_k) / h_k` per
    /// joint) is the cubic with the knot positions at both ends and the knot velocities `d_k`,
    /// `d_{k+1}` there:
    /// `q(t) = q_k + Δq · (3τ² - 2τ³) + h_k · (d_k · τ(1 - τ)² - d_{k+1} · τ²(1 - τ))`, `τ = (t - t_k) / h_k`.
    ///
    /// The knot velocities are a pure function of the knots (times, angles, pump flags), so the
    /// wire form of a plan, its knots and this code, still describes it completely. Per joint:
    /// - `d = 0` at the first and the last knot;
    /// - `d = 0` at a knot whose `pump_on` differs from the previous knot's: the pump switches
    ///   there, so the arm is still;
    /// - otherwise the monotone PCHIP slope of Fritsch–Carlson in the form of Fritsch–Butland, as
    ///   SciPy's `PchipInterpolator` computes it inside the data: with the secants `δ_{k-1}`, `δ_k`
    ///   and the durations `h_{k-1}`, `h_k` of the two segments around knot `k`, `d_k = 0` unless
    ///   both secants are non-zero with the same sign, and then
    ///   `d_k = (w1 + w2) / (w1 / δ_{k-1} + w2 / δ_k)` with `w1 = 2h_k + h_{k-1}`,
    ///   `w2 = h_k + 2h_{k-1}` (evaluated as `(w1 + w2) Δq_{k-1} Δq_k / (w1 h_{k-1} Δq_k + w2 h_k Δq_{k-1})`;
    ///   a result that overflows to a non-finite number is taken as 0).
    ///
    /// Consequences: `d = 0` wherever a neighbouring segment does not move that joint (so a pump
    /// dwell, a zero-motion segment, stops the arm at both its ends) and where the joint reverses;
    /// the weighted harmonic mean keeps `0 ≤ d_k / δ ≤ 3` for both neighbouring secants, which is
    /// inside the Fritsch–Carlson region, so each joint is monotone on each segment and never leaves
    /// the interval between the segment's end knots (checking the knots for joint limits stays
    /// enough); the velocity is continuous at every knot; and a plan whose knot velocities are all
    /// zero samples exactly (bit for bit) like [`Cubic`](Self::Cubic).
    ///
    /// The speed of a segment peaks at up to `3 · |Δq| / T`, its acceleration at up to
    /// `12 · |Δq| / T²`; the exact figures depend on the neighbours
    /// ([`Plan::peak_speed_rad_s`](crate::Plan::peak_speed_rad_s),
    /// [`Plan::peak_accel_rad_s2`](crate::Plan::peak_accel_rad_s2)), and
    /// [`Plan::through`](crate::Plan::through) times the segments with them.
    Pchip = 3,
    /// A trapezoidal velocity profile per segment: constant acceleration for a ramp, cruise at
    /// constant speed, the mirror-image deceleration; every joint of a segment follows the same
    /// shape, so the arm stays on the straight joint-space line between the knots (as with
    /// [`Cubic`](Self::Cubic)) and stops at every knot.
    ///
    /// The ramp lasts [`Knot::ramp_s`](crate::Knot::ramp_s) of the segment's first knot; with the
    /// ramp fraction `ρ = ramp_s / T ∈ (0, 1/2]` and the cruise rate `V = 1 / (1 - ρ)`:
    /// `s = V τ² / 2ρ` for `τ < ρ`, `s = V (τ - ρ/2)` up to `1 - ρ`, `s = 1 - V (1 - τ)² / 2ρ` after.
    /// The speed peaks at `V · |Δq| / T` on the whole cruise and the acceleration is
    /// `V / ρ · |Δq| / T² = |Δq| / (ramp_s (T - ramp_s))` on both ramps. `ρ = 1/2` is the triangle
    /// (peak rate 2, acceleration `4 |Δq| / T²`).
    ///
    /// For a move that the speed limit `v` bounds, this takes `|Δq| / v + v / a` where a cubic
    /// takes `1.5 |Δq| / v`; for a short move that the acceleration bound `a` bounds,
    /// `2 √(|Δq| / a)` where a cubic takes `√(6 |Δq| / a)` ([`Plan::through`](crate::Plan::through)
    /// times it so). The acceleration steps at the ends of the ramps, as a cubic's does at its knots.
    Trapezoid = 4,
}

impl TimeScaling {
    /// Evaluates the scaling at normalised time `tau`, returning `(s, ds/dτ)`.
    ///
    /// `tau` is clamped to `[0, 1]`, so the result is always a point of the segment.
    ///
    /// For [`Pchip`](Self::Pchip) this is the shape of a segment between two stops (both knot
    /// velocities zero), the cubic `3τ² - 2τ³`: a blended segment adds a velocity term that only
    /// the plan knows ([`Plan::sample`](crate::Plan::sample) evaluates it).
    ///
    /// ```
    /// use trajectory::TimeScaling;
    ///
    /// assert_eq!(TimeScaling::Cubic.eval(0.0), (0.0, 0.0));
    /// assert_eq!(TimeScaling::Cubic.eval(0.5), (0.5, 1.5));
    /// assert_eq!(TimeScaling::Cubic.eval(1.0), (1.0, 0.0));
    /// assert_eq!(TimeScaling::Linear.eval(0.25), (0.25, 1.0));
    /// ```
    ///
    /// For [`Trapezoid`](Self::Trapezoid), whose shape depends on its ramp, this is the triangle
    /// (ramp fraction 1/2); [`trapezoid_shape`] gives any ramp.
    #[must_use]
    pub fn eval(self, tau: f64) -> (f64, f64) {
        let tau = tau.clamp(0.0, 1.0);
        let rest = 1.0 - tau;
        match self {
            Self::Trapezoid => trapezoid_shape(tau, 0.5),
            Self::Linear => (tau, 1.0),
            // 3τ² - 2τ³ and 6τ(1 - τ), in forms that are exact at both ends.
            Self::Cubic | Self::Pchip => (tau * tau * (3.0 - 2.0 * tau), 6.0 * tau * rest),
            // 10τ³ - 15τ⁴ + 6τ⁵ and 30τ²(1 - τ)².
            Self::Quintic => (
                tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
                30.0 * (tau * rest) * (tau * rest),
            ),
        }
    }

    /// The maximum of `ds/dτ` over `[0, 1]`: 1 for linear, 1.5 for cubic, 1.875 for quintic; for
    /// Pchip the bound 3 that holds for every segment whatever its knot velocities (approached
    /// when a knot velocity is three times the segment's secant), not the 1.5 of the shape that
    /// [`eval`](Self::eval) gives; for Trapezoid 2, the triangle's, the bound for every ramp up to
    /// half the segment (a segment's own is `1 / (1 - ρ)`).
    ///
    /// A segment that moves a joint by `Δq` in `T` seconds drives it at most at
    /// `peak_rate() · |Δq| / T`; the planner sizes `T` from it for every scaling but Pchip, whose
    /// exact peak is [`Plan::peak_speed_rad_s`](crate::Plan::peak_speed_rad_s).
    ///
    /// ```
    /// use trajectory::TimeScaling;
    ///
    /// assert_eq!(TimeScaling::Quintic.peak_rate(), 1.875);
    /// ```
    #[must_use]
    pub const fn peak_rate(self) -> f64 {
        match self {
            Self::Linear => 1.0,
            Self::Cubic => 1.5,
            Self::Quintic => 1.875,
            Self::Pchip => 3.0,
            Self::Trapezoid => 2.0,
        }
    }
}

impl TimeScaling {
    /// The maximum of `|d²s/dτ²|` over `[0, 1]`: 6 for cubic (at both ends), `10/√3` for quintic
    /// (at `τ = 1/2 ± √3/6`), and `None` for linear, whose velocity jumps at the knots, and for
    /// trapezoid, whose acceleration `1 / (ρ (1 - ρ))` grows without bound as its ramp shortens; for Pchip
    /// the bound 12 that holds for every segment whatever its knot velocities (the exact figure is
    /// [`Plan::peak_accel_rad_s2`](crate::Plan::peak_accel_rad_s2)).
    ///
    /// A segment that moves a joint by `Δq` in `T` seconds accelerates it at most at
    /// `peak_accel() · |Δq| / T²`.
    ///
    /// ```
    /// use trajectory::TimeScaling;
    ///
    /// assert_eq!(TimeScaling::Cubic.peak_accel(), Some(6.0));
    /// assert_eq!(TimeScaling::Linear.peak_accel(), None);
    /// ```
    #[must_use]
    pub fn peak_accel(self) -> Option<f64> {
        match self {
            Self::Linear | Self::Trapezoid => None,
            Self::Cubic => Some(6.0),
            Self::Quintic => Some(10.0 / 3f64.sqrt()),
            Self::Pchip => Some(12.0),
        }
    }
}

/// The trapezoidal shape of [`TimeScaling::Trapezoid`] at normalised time `tau` with ramp fraction
/// `ramp_fraction` (ramp time over segment time), returning `(s, ds/dτ)`.
///
/// `tau` is clamped to `[0, 1]` and `ramp_fraction` to `[0, 1/2]`; a fraction of 0 is the linear
/// shape (the speed steps at both ends), 1/2 the triangle.
///
/// ```
/// use trajectory::trapezoid_shape;
///
/// assert_eq!(trapezoid_shape(0.5, 0.25), (0.5, 4.0 / 3.0));
/// assert_eq!(trapezoid_shape(1.0, 0.25), (1.0, 0.0));
/// assert_eq!(trapezoid_shape(0.5, 0.5), (0.5, 2.0));
/// ```
#[must_use]
pub fn trapezoid_shape(tau: f64, ramp_fraction: f64) -> (f64, f64) {
    let tau = tau.clamp(0.0, 1.0);
    let ramp = ramp_fraction.clamp(0.0, 0.5);
    let rate = 1.0 / (1.0 - ramp);
    let rest = 1.0 - tau;
    if tau < ramp {
        (rate * tau * tau / (2.0 * ramp), rate * tau / ramp)
    } else if rest < ramp {
        (1.0 - rate * rest * rest / (2.0 * ramp), rate * rest / ramp)
    } else {
        (rate * (tau - 0.5 * ramp), rate)
    }
}

/// A `u8` that names no [`TimeScaling`] (a corrupt or newer wire message).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
#[error(
    "unknown time scaling code {value} (expected 0 = linear, 1 = cubic, 2 = quintic, 3 = pchip, 4 = trapezoid)"
)]
pub struct UnknownTimeScaling {
    /// The code received.
    pub value: u8,
}

impl TimeScaling {
    /// Every scaling, in code order.
    pub const ALL: [TimeScaling; 5] = [
        Self::Linear,
        Self::Cubic,
        Self::Quintic,
        Self::Pchip,
        Self::Trapezoid,
    ];

    /// The name used in configuration files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Cubic => "cubic",
            Self::Quintic => "quintic",
            Self::Pchip => "pchip",
            Self::Trapezoid => "trapezoid",
        }
    }
}

impl core::fmt::Display for TimeScaling {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl core::str::FromStr for TimeScaling {
    type Err = String;

    /// Parses `linear`, `cubic`, `quintic`, `pchip` or `trapezoid`.
    ///
    /// ```
    /// use trajectory::TimeScaling;
    ///
    /// assert_eq!("quintic".parse::<TimeScaling>(), Ok(TimeScaling::Quintic));
    /// assert!("spline".parse::<TimeScaling>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|scaling| scaling.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown time scaling '{s}' (expected linear, cubic, quintic, pchip or trapezoid)"
                )
            })
    }
}

impl TryFrom<u8> for TimeScaling {
    type Error = UnknownTimeScaling;

    /// Decodes the wire code of a scaling (its discriminant).
    ///
    /// ```
    /// use trajectory::TimeScaling;
    ///
    /// assert_eq!(TimeScaling::try_from(TimeScaling::Quintic as u8), Ok(TimeScaling::Quintic));
    /// assert!(TimeScaling::try_from(7).is_err());
    /// ```
    fn try_from(value: u8) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(Self::Linear),
            1 => Ok(Self::Cubic),
            2 => Ok(Self::Quintic),
            3 => Ok(Self::Pchip),
            4 => Ok(Self::Trapezoid),
            _ => Err(UnknownTimeScaling { value }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// The scalings whose `eval` is the whole segment (Pchip's is the stop-to-stop shape).
    const ALL: [TimeScaling; 3] = [
        TimeScaling::Linear,
        TimeScaling::Cubic,
        TimeScaling::Quintic,
    ];

    #[test]
    fn default_is_cubic() {
        assert_eq!(TimeScaling::default(), TimeScaling::Cubic);
    }

    #[test]
    fn ends_are_exact() {
        for scaling in ALL {
            assert_eq!(scaling.eval(0.0).0, 0.0, "{scaling:?}");
            assert_eq!(scaling.eval(1.0).0, 1.0, "{scaling:?}");
        }
    }

    #[test]
    fn smooth_scalings_start_and_stop_at_rest() {
        for scaling in [TimeScaling::Cubic, TimeScaling::Quintic] {
            assert_eq!(scaling.eval(0.0).1, 0.0, "{scaling:?}");
            assert_eq!(scaling.eval(1.0).1, 0.0, "{scaling:?}");
        }
    }

    #[test]
    fn tau_outside_the_unit_interval_is_clamped() {
        for scaling in ALL {
            assert_eq!(scaling.eval(-0.5), scaling.eval(0.0), "{scaling:?}");
            assert_eq!(scaling.eval(1.5), scaling.eval(1.0), "{scaling:?}");
        }
    }

    #[test]
    fn polynomials_match_their_closed_forms() {
        for i in 0..=100 {
            let tau = f64::from(i) / 100.0;
            let (s, rate) = TimeScaling::Cubic.eval(tau);
            assert_relative_eq!(s, 3.0 * tau.powi(2) - 2.0 * tau.powi(3), epsilon = 1e-15);
            assert_relative_eq!(rate, 6.0 * tau - 6.0 * tau.powi(2), epsilon = 1e-15);
            let (s, rate) = TimeScaling::Quintic.eval(tau);
            let closed = 10.0 * tau.powi(3) - 15.0 * tau.powi(4) + 6.0 * tau.powi(5);
            assert_relative_eq!(s, closed, epsilon = 1e-14);
            let closed = 30.0 * tau.powi(2) - 60.0 * tau.powi(3) + 30.0 * tau.powi(4);
            assert_relative_eq!(rate, closed, epsilon = 1e-14);
        }
    }

    #[test]
    fn rate_is_the_derivative_of_s() {
        let h = 1e-6;
        for scaling in ALL {
            for i in 1..100 {
                let tau = f64::from(i) / 100.0;
                let numeric = (scaling.eval(tau + h).0 - scaling.eval(tau - h).0) / (2.0 * h);
                assert_relative_eq!(scaling.eval(tau).1, numeric, epsilon = 1e-8);
            }
        }
    }

    #[test]
    fn peak_rate_is_the_maximum_and_reached_at_mid_segment() {
        for scaling in ALL {
            let max = (0..=10_000)
                .map(|i| scaling.eval(f64::from(i) / 10_000.0).1)
                .fold(0.0, f64::max);
            assert_eq!(max, scaling.peak_rate(), "{scaling:?}");
            assert_eq!(scaling.eval(0.5).1, scaling.peak_rate(), "{scaling:?}");
        }
    }

    #[test]
    fn wire_codes_round_trip() {
        for (code, scaling) in TimeScaling::ALL.into_iter().enumerate() {
            assert_eq!(scaling as usize, code);
            assert_eq!(TimeScaling::try_from(scaling as u8), Ok(scaling));
        }
        assert_eq!(TimeScaling::try_from(3), Ok(TimeScaling::Pchip));
        assert_eq!(TimeScaling::try_from(4), Ok(TimeScaling::Trapezoid));
        let error = TimeScaling::try_from(5);
        assert_eq!(error, Err(UnknownTimeScaling { value: 5 }));
        let message = UnknownTimeScaling { value: 5 }.to_string();
        assert!(message.contains("4 = trapezoid"), "{message}");
    }

    #[test]
    fn names_round_trip_through_from_str_display_and_serde() {
        use serde::Deserialize;
        use serde::de::value::{Error, StrDeserializer};
        let names: Vec<&str> = TimeScaling::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(names, ["linear", "cubic", "quintic", "pchip", "trapezoid"]);
        for scaling in TimeScaling::ALL {
            assert_eq!(scaling.name().parse::<TimeScaling>(), Ok(scaling));
            assert_eq!(scaling.to_string(), scaling.name());
            let parsed = TimeScaling::deserialize(StrDeserializer::<Error>::new(scaling.name()));
            assert_eq!(parsed, Ok(scaling));
        }
        let error = "spline".parse::<TimeScaling>().expect_err("unknown name");
        assert!(error.contains("trapezoid"), "{error}");
    }

    #[test]
    fn pchip_alone_is_the_cubic_shape_with_bounds_for_blended_segments() {
        for i in 0..=100 {
            let tau = f64::from(i) / 100.0;
            let (cubic, pchip) = (TimeScaling::Cubic.eval(tau), TimeScaling::Pchip.eval(tau));
            assert_eq!(cubic.0.to_bits(), pchip.0.to_bits());
            assert_eq!(cubic.1.to_bits(), pchip.1.to_bits());
        }
        // Bounds over every blended segment: at least the isolated shape's own maxima.
        assert_eq!(TimeScaling::Pchip.peak_rate(), 3.0);
        assert_eq!(TimeScaling::Pchip.peak_accel(), Some(12.0));
        assert!(TimeScaling::Pchip.peak_rate() >= TimeScaling::Cubic.peak_rate());
    }

    /// Ramp fractions across the whole range, the two ends included.
    const RAMPS: [f64; 7] = [0.0, 1e-3, 0.1, 0.25, 1.0 / 3.0, 0.45, 0.5];

    #[test]
    fn trapezoid_ends_are_exact_and_at_rest_for_every_ramp() {
        for ramp in RAMPS {
            assert_eq!(trapezoid_shape(0.0, ramp).0, 0.0, "ramp {ramp}");
            assert_eq!(trapezoid_shape(1.0, ramp).0, 1.0, "ramp {ramp}");
            if ramp > 0.0 {
                assert_eq!(trapezoid_shape(0.0, ramp).1, 0.0, "ramp {ramp}");
                assert_eq!(trapezoid_shape(1.0, ramp).1, 0.0, "ramp {ramp}");
            }
        }
    }

    #[test]
    fn trapezoid_is_continuous_at_the_ramp_ends() {
        for ramp in RAMPS.into_iter().filter(|&r| r > 0.0) {
            let rate = 1.0 / (1.0 - ramp);
            for edge in [ramp, 1.0 - ramp] {
                let (below, above) = (edge.next_down(), edge.next_up());
                let (s_below, v_below) = trapezoid_shape(below, ramp);
                let (s_at, v_at) = trapezoid_shape(edge, ramp);
                let (s_above, v_above) = trapezoid_shape(above, ramp);
                for (s, v) in [(s_below, v_below), (s_above, v_above)] {
                    assert!(
                        (s - s_at).abs() < 1e-12,
                        "ramp {ramp} edge {edge}: s {s} vs {s_at}"
                    );
                    assert!(
                        (v - v_at).abs() < 1e-9,
                        "ramp {ramp} edge {edge}: v {v} vs {v_at}"
                    );
                }
                // The speed reaches the cruise rate exactly where the ramps meet the cruise.
                assert_relative_eq!(v_at, rate, max_relative = 1e-12);
            }
            // The position at the ramp ends is the closed form: V ρ / 2 and 1 - V ρ / 2.
            assert_relative_eq!(
                trapezoid_shape(ramp, ramp).0,
                0.5 * rate * ramp,
                epsilon = 1e-15
            );
            assert_relative_eq!(
                trapezoid_shape(1.0 - ramp, ramp).0,
                1.0 - 0.5 * rate * ramp,
                epsilon = 1e-15
            );
        }
    }

    #[test]
    fn trapezoid_is_monotone_and_its_speed_never_negative() {
        for ramp in RAMPS {
            let mut previous = trapezoid_shape(0.0, ramp).0;
            for i in 1..=10_000 {
                let (s, rate) = trapezoid_shape(f64::from(i) / 10_000.0, ramp);
                assert!(s >= previous, "ramp {ramp} step {i}: {s} < {previous}");
                assert!((0.0..=1.0).contains(&s), "ramp {ramp}: s {s}");
                assert!(rate >= 0.0, "ramp {ramp}: rate {rate}");
                previous = s;
            }
        }
    }

    #[test]
    fn trapezoid_rate_is_the_derivative_of_s() {
        let h = 1e-7;
        for ramp in RAMPS {
            for i in 1..1000 {
                let tau = f64::from(i) / 1000.0;
                // Skip the kinks of the speed (the ramp ends), where the central difference
                // straddles two pieces.
                if (tau - ramp).abs() < 2.0 * h || (tau - (1.0 - ramp)).abs() < 2.0 * h {
                    continue;
                }
                let numeric = (trapezoid_shape(tau + h, ramp).0 - trapezoid_shape(tau - h, ramp).0)
                    / (2.0 * h);
                let rate = trapezoid_shape(tau, ramp).1;
                assert!(
                    (rate - numeric).abs() < 1e-6,
                    "ramp {ramp} tau {tau}: {rate} vs {numeric}"
                );
            }
        }
    }

    #[test]
    fn trapezoid_accel_is_the_constant_of_its_ramps() {
        // d²s/dτ² = V / ρ = 1 / (ρ (1 - ρ)) on both ramps, 0 on the cruise.
        for ramp in [0.1, 0.25, 0.4, 0.5] {
            let accel = 1.0 / (ramp * (1.0 - ramp));
            let h = 1e-6;
            for tau in [0.3 * ramp, 0.7 * ramp] {
                let numeric = (trapezoid_shape(tau + h, ramp).1 - trapezoid_shape(tau - h, ramp).1)
                    / (2.0 * h);
                assert_relative_eq!(numeric, accel, max_relative = 1e-6);
                let mirror = 1.0 - tau;
                let numeric = (trapezoid_shape(mirror + h, ramp).1
                    - trapezoid_shape(mirror - h, ramp).1)
                    / (2.0 * h);
                assert_relative_eq!(numeric, -accel, max_relative = 1e-6);
            }
        }
    }

    #[test]
    fn trapezoid_of_ramp_zero_is_linear_and_of_one_half_the_triangle() {
        for i in 0..=1000 {
            let tau = f64::from(i) / 1000.0;
            assert_eq!(trapezoid_shape(tau, 0.0), (tau, 1.0), "tau {tau}");
            let (s, rate) = trapezoid_shape(tau, 0.5);
            let (closed_s, closed_rate) = if tau < 0.5 {
                (2.0 * tau * tau, 4.0 * tau)
            } else {
                (1.0 - 2.0 * (1.0 - tau).powi(2), 4.0 * (1.0 - tau))
            };
            assert_relative_eq!(s, closed_s, epsilon = 1e-15);
            assert_relative_eq!(rate, closed_rate, epsilon = 1e-14);
            // `eval` of Trapezoid is the triangle, bit for bit.
            let eval = TimeScaling::Trapezoid.eval(tau);
            assert_eq!(
                (eval.0.to_bits(), eval.1.to_bits()),
                (s.to_bits(), rate.to_bits())
            );
        }
        assert_eq!(trapezoid_shape(0.5, 0.5), (0.5, 2.0));
        let peak = (0..=10_000)
            .map(|i| trapezoid_shape(f64::from(i) / 10_000.0, 0.5).1)
            .fold(0.0, f64::max);
        assert_eq!(peak, TimeScaling::Trapezoid.peak_rate());
        assert_eq!(TimeScaling::Trapezoid.peak_accel(), None);
    }

    #[test]
    fn trapezoid_clamps_tau_and_the_ramp_fraction() {
        for ramp in RAMPS {
            assert_eq!(trapezoid_shape(-0.5, ramp), trapezoid_shape(0.0, ramp));
            assert_eq!(trapezoid_shape(1.5, ramp), trapezoid_shape(1.0, ramp));
        }
        for tau in [0.0, 0.2, 0.5, 0.8, 1.0] {
            assert_eq!(
                trapezoid_shape(tau, 0.9),
                trapezoid_shape(tau, 0.5),
                "tau {tau}"
            );
            assert_eq!(
                trapezoid_shape(tau, f64::INFINITY),
                trapezoid_shape(tau, 0.5)
            );
            assert_eq!(
                trapezoid_shape(tau, -0.3),
                trapezoid_shape(tau, 0.0),
                "tau {tau}"
            );
            assert_eq!(
                trapezoid_shape(tau, f64::NEG_INFINITY),
                trapezoid_shape(tau, 0.0)
            );
        }
    }

    #[test]
    fn trapezoid_cruise_rate_is_one_over_one_minus_the_ramp() {
        for ramp in RAMPS {
            let (_, rate) = trapezoid_shape(0.5, ramp);
            assert_relative_eq!(rate, 1.0 / (1.0 - ramp), max_relative = 1e-15);
            assert!(rate <= TimeScaling::Trapezoid.peak_rate(), "ramp {ramp}");
        }
    }
}
