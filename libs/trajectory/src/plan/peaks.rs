//! The plan-level figures of every segment: knot velocities, exact peak speed and acceleration,
//! and the acceleration check. The per-segment math is in `crate::pchip`.

use super::{Plan, PlanOptions, SPEED_TOLERANCE, SpeedLimits};
use crate::error::PlanError;
use crate::pchip;
use crate::scaling::TimeScaling;
use crate::{JOINTS, Joints};

impl Plan {
    /// Checks that no segment's peak `|acceleration|` is above the bound of its pump state,
    /// [`PlanOptions::accel_bound_rad_s2`] of the segment's first knot (only the two bounds of
    /// `options` are used), with the relative slack of 1e-9 of [`validate_limits`](Self::validate_limits).
    /// An infinite bound checks nothing. Linear plans fail any finite bound on a segment that moves:
    /// their velocity steps at the knots. Allocation-free.
    ///
    /// # Errors
    ///
    /// [`PlanError::AccelLimit`] naming the first segment and joint too hard, after
    /// [`PlanError::BadMaxAccel`] if a bound is NaN, zero or negative.
    ///
    /// ```
    /// use trajectory::{Plan, PlanError, PlanOptions, SpeedLimits, TimeScaling, Waypoint};
    ///
    /// let start = Waypoint { q_rad: [0.0; 6], pump_on: false };
    /// let via = Waypoint { q_rad: [0.5; 6], pump_on: false };
    /// let goal = Waypoint { q_rad: [1.0; 6], pump_on: false };
    /// let limits = SpeedLimits::new([2.0; 6])?;
    /// let options = PlanOptions {
    ///     scaling: TimeScaling::Pchip,
    ///     max_accel_rad_s2: 8.0,
    ///     max_accel_empty_rad_s2: 8.0,
    ///     ..PlanOptions::default()
    /// };
    /// let plan = Plan::through(&start, &[via, goal], &limits, &options)?;
    /// assert_eq!(plan.validate_accel(&options), Ok(()));
    /// let harder = PlanOptions { max_accel_empty_rad_s2: 4.0, ..options };
    /// assert!(matches!(plan.validate_accel(&harder), Err(PlanError::AccelLimit { segment: 0, .. })));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn validate_accel(&self, options: &PlanOptions) -> Result<(), PlanError> {
        for value_rad_s2 in [options.max_accel_rad_s2, options.max_accel_empty_rad_s2] {
            if value_rad_s2.is_nan() || value_rad_s2 <= 0.0 {
                return Err(PlanError::BadMaxAccel { value_rad_s2 });
            }
        }
        self.for_each_segment(|segment, _, accel_rad_s2, pump_on| {
            check_accel(segment, accel_rad_s2, options.accel_bound_rad_s2(pump_on))
        })
    }

    /// The velocity of every joint at knot `knot`, rad/s, where the segments on either side meet:
    /// zero for cubic and quintic (their segments stop at the knots), the knot velocity of
    /// [`TimeScaling::Pchip`] (zero at the first and last knot and at a pump switch), and `None`
    /// for linear (its velocity steps at a knot) or for a knot past the end.
    ///
    /// ```
    /// use trajectory::{Knot, Plan, TimeScaling};
    ///
    /// let at = |t_s: f64, q0: f64| Knot { t_s, q_rad: [q0, 0.0, 0.0, 0.0, 0.0, 0.0], pump_on: false, ramp_s: 0.0 };
    /// let knots = [at(0.0, 0.0), at(1.0, 1.0), at(2.0, 2.0)];
    /// let plan = Plan::from_knots(&knots, TimeScaling::Pchip)?;
    /// assert_eq!(plan.knot_velocity_rad_s(1), Some([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    /// assert_eq!(plan.knot_velocity_rad_s(2), Some([0.0; 6]));
    /// assert_eq!(plan.knot_velocity_rad_s(3), None);
    /// # Ok::<(), trajectory::PlanError>(())
    /// ```
    #[must_use]
    pub fn knot_velocity_rad_s(&self, knot: usize) -> Option<Joints> {
        if knot >= self.knots.len() || self.scaling == TimeScaling::Linear {
            return None;
        }
        Some(pchip::end_velocity(self.scaling, &self.knots, knot))
    }

    /// The exact peak speed of every joint over segment `segment` (knot `segment` to
    /// `segment + 1`), rad/s, or `None` past the last segment.
    ///
    /// `peak_rate · |Δq| / T` for linear, cubic and quintic; for Pchip the largest `|dq/dt|` of
    /// the Hermite cubic, whose derivative is a quadratic in `τ`: the larger of its two end
    /// velocities and of its vertex when that falls inside the segment.
    ///
    /// ```
    /// use trajectory::{Knot, Plan, TimeScaling};
    ///
    /// let at = |t_s: f64, q0: f64| Knot { t_s, q_rad: [q0, 0.0, 0.0, 0.0, 0.0, 0.0], pump_on: false, ramp_s: 0.0 };
    /// let knots = [at(0.0, 0.0), at(1.0, 1.0), at(2.0, 2.0)];
    /// let cubic = Plan::from_knots(&knots, TimeScaling::Cubic)?;
    /// assert_eq!(cubic.peak_speed_rad_s(0).map(|v| v[0]), Some(1.5));
    /// // From rest to 1 rad/s over 1 rad in 1 s: dq/dt = 4τ - 3τ², 4/3 rad/s at τ = 2/3.
    /// let pchip = Plan::from_knots(&knots, TimeScaling::Pchip)?;
    /// let peak = pchip.peak_speed_rad_s(0).map_or(0.0, |v| v[0]);
    /// assert!((peak - 4.0 / 3.0).abs() < 1e-12);
    /// assert_eq!(pchip.peak_speed_rad_s(2), None);
    /// # Ok::<(), trajectory::PlanError>(())
    /// ```
    #[must_use]
    pub fn peak_speed_rad_s(&self, segment: usize) -> Option<Joints> {
        self.segment_peaks(segment)
            .map(|(speed_rad_s, _)| speed_rad_s)
    }

    /// The path's samples for a clearance check: each segment cut so that no joint moves more
    /// than `step_rad` between two samples (by its peak speed; at most `max_per_segment` cuts),
    /// both ends included, as `(t_s, q_rad)`. The servo loop's guard and the planner sample the
    /// same way, so a plan the planner found clear is the plan the guard finds clear.
    pub fn path_samples(
        &self,
        step_rad: f64,
        max_per_segment: usize,
    ) -> impl Iterator<Item = (f64, Joints)> + '_ {
        let segments = self.knots.len().saturating_sub(1);
        let single = (segments == 0).then(|| (0.0, self.knots[0].q_rad));
        (0..segments)
            .flat_map(move |segment| {
                let (t0, t1) = (self.knots[segment].t_s, self.knots[segment + 1].t_s);
                let peak = self.peak_speed_rad_s(segment).unwrap_or([0.0; JOINTS]);
                let travel_rad = peak.iter().fold(0.0, |m: f64, v| m.max(v * (t1 - t0)));
                // A non-finite travel (a linear plan's) samples the ends only.
                let steps = (travel_rad / step_rad).ceil();
                let steps = if steps.is_finite() {
                    (steps as usize).clamp(1, max_per_segment.max(1))
                } else {
                    1
                };
                (0..=steps).map(move |k| {
                    let t_s = t0 + (t1 - t0) * k as f64 / steps as f64;
                    (t_s, self.sample(t_s).q_rad)
                })
            })
            .chain(single)
    }

    /// The exact peak `|d²q/dt²|` of every joint over segment `segment`, rad/s², or `None` past
    /// the last segment.
    ///
    /// `6 · |Δq| / T²` for cubic (at both ends), `10/√3 · |Δq| / T²` for quintic, infinity for a
    /// joint a linear segment moves (its velocity steps at the knots); for Pchip the larger of
    /// the Hermite cubic's accelerations at its two ends, the second derivative being linear in `τ`.
    #[must_use]
    pub fn peak_accel_rad_s2(&self, segment: usize) -> Option<Joints> {
        self.segment_peaks(segment)
            .map(|(_, accel_rad_s2)| accel_rad_s2)
    }

    fn segment_peaks(&self, segment: usize) -> Option<(Joints, Joints)> {
        let (from, to) = (self.knots.get(segment)?, self.knots.get(segment + 1)?);
        let d0_rad_s = pchip::end_velocity(self.scaling, &self.knots, segment);
        let d1_rad_s = pchip::end_velocity(self.scaling, &self.knots, segment + 1);
        Some(pchip::segment_peaks(
            self.scaling,
            from,
            to,
            &d0_rad_s,
            &d1_rad_s,
        ))
    }

    /// Calls `check(segment, peak speeds, peak accelerations, pump flag)` for each segment in
    /// order, computing each knot velocity once, and stops at the first error.
    pub(super) fn for_each_segment(
        &self,
        mut check: impl FnMut(usize, &Joints, &Joints, bool) -> Result<(), PlanError>,
    ) -> Result<(), PlanError> {
        let mut d0_rad_s = pchip::end_velocity(self.scaling, &self.knots, 0);
        for (segment, pair) in self.knots.windows(2).enumerate() {
            let d1_rad_s = pchip::end_velocity(self.scaling, &self.knots, segment + 1);
            let (speed_rad_s, accel_rad_s2) =
                pchip::segment_peaks(self.scaling, &pair[0], &pair[1], &d0_rad_s, &d1_rad_s);
            check(segment, &speed_rad_s, &accel_rad_s2, pair[0].pump_on)?;
            d0_rad_s = d1_rad_s;
        }
        Ok(())
    }
}

/// The first joint of `segment` whose peak speed is above its limit (with the relative slack).
pub(crate) fn check_speed(
    segment: usize,
    speed_rad_s: &Joints,
    limits: &SpeedLimits,
) -> Result<(), PlanError> {
    for joint in 0..JOINTS {
        let (speed_rad_s, max_rad_s) = (speed_rad_s[joint], limits.max_rad_s[joint]);
        if speed_rad_s > max_rad_s * (1.0 + SPEED_TOLERANCE) || speed_rad_s.is_nan() {
            return Err(PlanError::SpeedLimit {
                segment,
                joint,
                speed_rad_s,
                max_rad_s,
            });
        }
    }
    Ok(())
}

/// The first joint of `segment` whose peak acceleration is above `max_rad_s2` (with the relative
/// slack; an infinite bound passes everything).
pub(crate) fn check_accel(
    segment: usize,
    accel_rad_s2: &Joints,
    max_rad_s2: f64,
) -> Result<(), PlanError> {
    if max_rad_s2 == f64::INFINITY {
        return Ok(());
    }
    for (joint, &accel_rad_s2) in accel_rad_s2.iter().enumerate() {
        if accel_rad_s2 > max_rad_s2 * (1.0 + SPEED_TOLERANCE) || accel_rad_s2.is_nan() {
            return Err(PlanError::AccelLimit {
                segment,
                joint,
                accel_rad_s2,
                max_rad_s2,
            });
        }
    }
    Ok(())
}
