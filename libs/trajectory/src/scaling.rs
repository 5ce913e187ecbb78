//! Time scalings: the shape `s(τ)` of one segment in normalised time.
//!
//! A segment from `q0` to `q1` lasting `T` seconds is `q(t) = q0 + Δq · s(t / T)` with `Δq = q1 - q0`,
//! so `dq/dt = Δq · s'(τ) / T`. Every scaling here runs from `s(0) = 0` to `s(1) = 1` and is monotonic,
//! so a joint never leaves the interval between the segment's two end points, and its speed peaks at
//! `peak_rate() · |Δq| / T`.

use thiserror::Error;

/// The shape of a segment in normalised time `τ = t / T ∈ [0, 1]`.
///
/// The discriminants are fixed so that the scaling can travel in a wire message as a `u8`
/// (see [`TimeScaling::try_from`]).
///
/// In configuration files it is written `"linear"`, `"cubic"` or `"quintic"`.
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
}

impl TimeScaling {
    /// Evaluates the scaling at normalised time `tau`, returning `(s, ds/dτ)`.
    ///
    /// `tau` is clamped to `[0, 1]`, so the result is always a point of the segment.
    ///
    /// ```
    /// use trajectory::TimeScaling;
    ///
    /// assert_eq!(TimeScaling::Cubic.eval(0.0), (0.0, 0.0));
    /// assert_eq!(TimeScaling::Cubic.eval(0.5), (0.5, 1.5));
    /// assert_eq!(TimeScaling::Cubic.eval(1.0), (1.0, 0.0));
    /// assert_eq!(TimeScaling::Linear.eval(0.25), (0.25, 1.0));
    /// ```
    #[must_use]
    pub fn eval(self, tau: f64) -> (f64, f64) {
        let tau = tau.clamp(0.0, 1.0);
        let rest = 1.0 - tau;
        match self {
            Self::Linear => (tau, 1.0),
            // 3τ² - 2τ³ and 6τ(1 - τ), in forms that are exact at both ends.
            Self::Cubic => (tau * tau * (3.0 - 2.0 * tau), 6.0 * tau * rest),
            // 10τ³ - 15τ⁴ + 6τ⁵ and 30τ²(1 - τ)².
            Self::Quintic => (
                tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
                30.0 * (tau * rest) * (tau * rest),
            ),
        }
    }

    /// The maximum of `ds/dτ` over `[0, 1]`: 1 for linear, 1.5 for cubic, 1.875 for quintic.
    ///
    /// A segment that moves a joint by `Δq` in `T` seconds drives it at most at
    /// `peak_rate() · |Δq| / T`; the planner sizes `T` from it.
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
        }
    }
}

impl TimeScaling {
    /// The maximum of `|d²s/dτ²|` over `[0, 1]`: 6 for cubic (at both ends), `10/√3` for quintic
    /// (at `τ = 1/2 ± √3/6`), and `None` for linear, whose velocity jumps at the knots.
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
            Self::Linear => None,
            Self::Cubic => Some(6.0),
            Self::Quintic => Some(10.0 / 3f64.sqrt()),
        }
    }
}

/// A `u8` that names no [`TimeScaling`] (a corrupt or newer wire message).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
#[error("unknown time scaling code {value} (expected 0 = linear, 1 = cubic, 2 = quintic)")]
pub struct UnknownTimeScaling {
    /// The code received.
    pub value: u8,
}

impl TimeScaling {
    /// Every scaling, in code order.
    pub const ALL: [TimeScaling; 3] = [Self::Linear, Self::Cubic, Self::Quintic];

    /// The name used in configuration files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Cubic => "cubic",
            Self::Quintic => "quintic",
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

    /// Parses `linear`, `cubic` or `quintic`.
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
                format!("unknown time scaling '{s}' (expected linear, cubic or quintic)")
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
            _ => Err(UnknownTimeScaling { value }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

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
        for scaling in ALL {
            assert_eq!(TimeScaling::try_from(scaling as u8), Ok(scaling));
        }
        assert_eq!(
            TimeScaling::try_from(3),
            Err(UnknownTimeScaling { value: 3 })
        );
    }
}
