//! Joint-space plans through waypoints, and their sampling.
//!
//! A [`Plan`] is a list of [`Knot`]s (segment boundaries with explicit times) and one
//! [`TimeScaling`]. Between knots `k` and `k + 1` every joint follows
//! `q(t) = q_k + (q_{k+1} - q_k) · s((t - t_k) / (t_{k+1} - t_k))`, plus, for
//! [`TimeScaling::Pchip`], the Hermite terms of knot velocities computed from the neighbouring knots
//! (see `crate::pchip`). The knots are the whole state, so a plan sent as its knots and rebuilt with
//! [`Plan::from_knots`] samples bit for bit like the original.

use crate::error::{PlanError, SpeedLimitError};
use crate::pchip;
use crate::scaling::TimeScaling;
use crate::{JOINTS, Joints};

/// Relative slack allowed by [`Plan::validate_limits`] on a segment's peak speed (and by
/// [`Plan::validate_accel`] on its peak acceleration), for float rounding in the duration and the
/// division.
const SPEED_TOLERANCE: f64 = 1e-9;

/// A target of the arm: joint angles and the suction pump state (one row of seed Eq. 13-14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Joint angles in the motor frame, radians.
    pub q_rad: Joints,
    /// The 7th column of seed Eq. 13-14: suction is on while the arm is at this waypoint and until a
    /// later waypoint turns it off. The flag switches when the arm *reaches* the waypoint, so the
    /// move into it runs with the previous waypoint's flag.
    pub pump_on: bool,
}

/// A segment boundary of a plan, with its explicit time.
///
/// This is the wire form of a plan: [`Plan::knots`] gives them and [`Plan::from_knots`] rebuilds the
/// same plan from them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knot {
    /// Time since the start of the plan, seconds.
    pub t_s: f64,
    /// Joint angles at that time, radians.
    pub q_rad: Joints,
    /// Pump state from this knot's time until the next knot.
    pub pump_on: bool,
    /// [`TimeScaling::Trapezoid`] only: how long the segment that starts at this knot accelerates
    /// (and, at its end, decelerates), seconds, at most half the segment. 0 for every other
    /// scaling and for the last knot.
    pub ramp_s: f64,
}

/// The state of a plan at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Joint angles, radians.
    pub q_rad: Joints,
    /// Joint velocities, rad/s.
    pub qd_rad_s: Joints,
    /// Pump state.
    pub pump_on: bool,
}

/// Per-joint speed limits that the planner never exceeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimits {
    /// Maximum joint speed, rad/s; each must be finite and > 0. The field is public for
    /// convenience; every operation that takes limits checks them again.
    pub max_rad_s: Joints,
}

impl SpeedLimits {
    /// Checks that every limit is finite and strictly positive.
    ///
    /// # Errors
    ///
    /// [`SpeedLimitError`] naming the first joint whose limit is NaN, infinite, zero or negative.
    ///
    /// ```
    /// use trajectory::SpeedLimits;
    ///
    /// assert!(SpeedLimits::new([2.5; 6]).is_ok());
    /// assert!(SpeedLimits::new([2.5, 2.5, 0.0, 2.5, 2.5, 2.5]).is_err());
    /// ```
    pub fn new(max_rad_s: Joints) -> Result<Self, SpeedLimitError> {
        let limits = Self { max_rad_s };
        limits.validate()?;
        Ok(limits)
    }

    /// Checks that every limit is finite and strictly positive.
    ///
    /// # Errors
    ///
    /// [`SpeedLimitError`] naming the first joint whose limit is NaN, infinite, zero or negative.
    pub fn validate(&self) -> Result<(), SpeedLimitError> {
        for (joint, &value) in self.max_rad_s.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(SpeedLimitError { joint, value });
            }
        }
        Ok(())
    }
}

/// How [`Plan::through`] times its segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// The shape of every segment.
    pub scaling: TimeScaling,
    /// Floor on every segment's duration, seconds (finite, > 0). It keeps tiny moves from becoming
    /// needlessly violent and gives a repeated waypoint a short dwell.
    pub min_segment_s: f64,
    /// Hold at a waypoint where the pump turns on, seconds (finite, >= 0), so suction can build
    /// before the arm lifts. 0 inserts nothing; a positive value inserts a zero-motion segment of
    /// `max(pump_dwell_s, min_segment_s)`.
    pub pump_dwell_s: f64,
    /// Hold at a waypoint where the pump turns off, seconds (finite, >= 0), so the cup can leak
    /// back to ambient pressure and let the block go before the arm moves away (0.2 to 0.5 s on
    /// the seed's gripper). Inserted like `pump_dwell_s`.
    pub release_dwell_s: f64,
    /// Acceleration bound of every joint, rad/s² (> 0; infinite: none). A segment lasts at least
    /// `sqrt(peak_accel · |Δq| / a)` for its largest move, so short moves do not jerk (a vacuum
    /// grip peels under a hard jerk). Linear segments have no bound to keep.
    pub max_accel_rad_s2: f64,
    /// Acceleration bound of a segment that starts with the pump off, rad/s² (> 0; infinite:
    /// none): the cup holds nothing there, so only the arm's own dynamics limit it. Segments with
    /// the pump on keep `max_accel_rad_s2`.
    pub max_accel_empty_rad_s2: f64,
}

impl Default for PlanOptions {
    /// Cubic scaling, 50 ms minimum segment, no pump dwell.
    fn default() -> Self {
        Self {
            scaling: TimeScaling::Cubic,
            min_segment_s: 0.05,
            pump_dwell_s: 0.0,
            release_dwell_s: 0.0,
            max_accel_rad_s2: f64::INFINITY,
            max_accel_empty_rad_s2: f64::INFINITY,
        }
    }
}

impl PlanOptions {
    /// The acceleration bound of a segment that starts with the pump as `pump_on`.
    #[must_use]
    pub fn accel_bound_rad_s2(&self, pump_on: bool) -> f64 {
        if pump_on {
            self.max_accel_rad_s2
        } else {
            self.max_accel_empty_rad_s2
        }
    }

    fn validate(&self) -> Result<(), PlanError> {
        if !(self.min_segment_s.is_finite() && self.min_segment_s > 0.0) {
            return Err(PlanError::BadMinSegment {
                value_s: self.min_segment_s,
            });
        }
        for value_rad_s2 in [self.max_accel_rad_s2, self.max_accel_empty_rad_s2] {
            if value_rad_s2.is_nan() || value_rad_s2 <= 0.0 {
                return Err(PlanError::BadMaxAccel { value_rad_s2 });
            }
        }
        for value_s in [self.pump_dwell_s, self.release_dwell_s] {
            if !(value_s.is_finite() && value_s >= 0.0) {
                return Err(PlanError::BadPumpDwell { value_s });
            }
        }
        Ok(())
    }
}

/// A timed joint-space trajectory: knots joined by segments of one [`TimeScaling`].
///
/// Invariants (checked by both constructors): at least one knot, the first at 0 s, strictly
/// increasing times, every number finite.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    knots: Vec<Knot>,
    scaling: TimeScaling,
}

impl Plan {
    /// Plans from `start` (at t = 0) through each of `waypoints` in turn.
    ///
    /// Each segment lasts as long as its slowest joint needs at its speed limit,
    /// `T = max_i(peak · |Δq_i| / max_rad_s_i)` with `peak` the scaling's
    /// [`peak_rate`](TimeScaling::peak_rate), and at least `options.min_segment_s`; so every joint
    /// stays within its limit and the slowest one reaches it at mid-segment. A waypoint equal to the
    /// previous one is a dwell of `min_segment_s`. Where a waypoint's pump flag differs from the
    /// previous one, and `options.pump_dwell_s > 0`, a zero-motion segment holds the arm there after
    /// the flag has switched.
    ///
    /// With [`TimeScaling::Pchip`] the knots are the same but the arm blends through them, and the
    /// segments are timed together (a segment's duration changes its neighbours' knot velocities):
    /// each starts at `max(max_i |Δq_i| / max_rad_s_i, min_segment_s)`, a lower bound, and is
    /// stretched, in rounds, by its worst ratio `max(peak speed / limit, sqrt(peak |accel| / bound))`
    /// (exact peaks, see [`peak_speed_rad_s`](Self::peak_speed_rad_s) and
    /// [`peak_accel_rad_s2`](Self::peak_accel_rad_s2); the bound is
    /// [`PlanOptions::accel_bound_rad_s2`] of the segment's first knot) until no segment exceeds
    /// either; if 50 rounds do not settle it, every moving segment is scaled by the worst ratio
    /// (which divides every velocity by it and every acceleration by its square). Zero-motion
    /// segments (dwells, repeated waypoints) keep their duration. The result is deterministic and
    /// always within the limits and the bounds.
    ///
    /// # Errors
    ///
    /// [`PlanError::NoWaypoints`] for an empty `waypoints`; [`PlanError::NonFiniteStart`] or
    /// [`PlanError::NonFiniteWaypoint`] for a NaN or infinite angle; [`PlanError::BadSpeedLimit`],
    /// [`PlanError::BadMinSegment`], [`PlanError::BadPumpDwell`] or [`PlanError::BadMaxAccel`] for
    /// bad limits or options; [`PlanError::NonFiniteTime`] if the plan's duration overflows.
    ///
    /// ```
    /// use trajectory::{Plan, PlanOptions, SpeedLimits, Waypoint};
    ///
    /// let start = Waypoint { q_rad: [0.0; 6], pump_on: false };
    /// let grip = Waypoint { q_rad: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0], pump_on: true };
    /// let limits = SpeedLimits::new([1.5; 6])?;
    /// let options = PlanOptions { pump_dwell_s: 0.3, ..PlanOptions::default() };
    ///
    /// let plan = Plan::through(&start, &[grip], &limits, &options)?;
    /// // Cubic: 1.5 · 1 rad / 1.5 rad/s = 1 s of motion, then 0.3 s holding while suction builds.
    /// assert_eq!(plan.duration_s(), 1.3);
    /// assert_eq!(plan.sample(1.0).q_rad, grip.q_rad);
    /// assert!(plan.sample(1.0).pump_on);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn through(
        start: &Waypoint,
        waypoints: &[Waypoint],
        limits: &SpeedLimits,
        options: &PlanOptions,
    ) -> Result<Self, PlanError> {
        limits.validate()?;
        options.validate()?;
        if let Some((joint, value)) = first_non_finite(&start.q_rad) {
            return Err(PlanError::NonFiniteStart { joint, value });
        }
        if waypoints.is_empty() {
            return Err(PlanError::NoWaypoints);
        }
        let pchip = options.scaling == TimeScaling::Pchip;
        let trapezoid = options.scaling == TimeScaling::Trapezoid;
        let peak = options.scaling.peak_rate();
        let mut last = Knot {
            t_s: 0.0,
            q_rad: start.q_rad,
            pump_on: start.pump_on,
            ramp_s: 0.0,
        };
        let mut knots = Vec::with_capacity(1 + 2 * waypoints.len());
        knots.push(last);
        // The intended duration of each segment (the knot times round them up).
        let mut durations_s = Vec::with_capacity(2 * waypoints.len());
        for (index, waypoint) in waypoints.iter().enumerate() {
            if let Some((joint, value)) = first_non_finite(&waypoint.q_rad) {
                return Err(PlanError::NonFiniteWaypoint {
                    waypoint: index,
                    joint,
                    value,
                });
            }
            let bound_rad_s2 = options.accel_bound_rad_s2(last.pump_on);
            let move_s = if pchip {
                // The mean speed of a segment is at most its peak: a lower bound, that
                // `pchip::timing::fit` then stretches.
                move_duration_s(&last.q_rad, &waypoint.q_rad, limits, 1.0)
            } else if trapezoid {
                let (move_s, ramp_s) = trapezoid_timing(
                    &last.q_rad,
                    &waypoint.q_rad,
                    limits,
                    bound_rad_s2,
                    options.min_segment_s,
                );
                if let Some(previous) = knots.last_mut() {
                    previous.ramp_s = ramp_s;
                }
                move_s
            } else {
                move_duration_s(&last.q_rad, &waypoint.q_rad, limits, peak).max(accel_duration_s(
                    &last.q_rad,
                    &waypoint.q_rad,
                    options.scaling,
                    bound_rad_s2,
                ))
            }
            .max(options.min_segment_s);
            let pump_changes = waypoint.pump_on != last.pump_on;
            last = Knot {
                t_s: advance(last.t_s, move_s),
                q_rad: waypoint.q_rad,
                pump_on: waypoint.pump_on,
                ramp_s: 0.0,
            };
            knots.push(last);
            durations_s.push(move_s);
            let dwell_s = if waypoint.pump_on {
                options.pump_dwell_s
            } else {
                options.release_dwell_s
            };
            if pump_changes && dwell_s > 0.0 {
                let hold_s = dwell_s.max(options.min_segment_s);
                if trapezoid {
                    // Nothing moves: any ramp fits; half the hold keeps the knot valid.
                    if let Some(previous) = knots.last_mut() {
                        previous.ramp_s = 0.5 * hold_s;
                    }
                }
                last.t_s = advance(last.t_s, hold_s);
                knots.push(last);
                durations_s.push(hold_s);
            }
        }
        if pchip {
            pchip::timing::fit(&mut knots, &mut durations_s, limits, options)?;
        }
        Self::from_vec(knots, options.scaling)
    }

    /// Rebuilds a plan from its knots, as received in a wire message.
    ///
    /// Refuses an empty list, a first knot not at 0 s, times that do not strictly increase and any
    /// non-finite number. `Plan::from_knots(plan.knots(), plan.scaling())` equals `plan`.
    ///
    /// # Errors
    ///
    /// [`PlanError::NoKnots`], [`PlanError::NonFiniteTime`], [`PlanError::NonFinite`],
    /// [`PlanError::FirstKnotNotAtZero`] or [`PlanError::TimeNotIncreasing`], naming the knot;
    /// then, the times being valid, [`PlanError::BadRamp`] for a [`Knot::ramp_s`] that does not fit.
    ///
    /// ```
    /// use trajectory::{Knot, Plan, TimeScaling};
    ///
    /// let knots = [
    ///     Knot { t_s: 0.0, q_rad: [0.0; 6], pump_on: false, ramp_s: 0.0 },
    ///     Knot { t_s: 2.0, q_rad: [1.0; 6], pump_on: true, ramp_s: 0.0 },
    /// ];
    /// let plan = Plan::from_knots(&knots, TimeScaling::Cubic)?;
    /// assert_eq!(plan.sample(1.0).q_rad, [0.5; 6]);
    /// assert_eq!(plan.sample(1.0).qd_rad_s, [0.75; 6]); // 1.5 · 1 rad / 2 s
    /// # Ok::<(), trajectory::PlanError>(())
    /// ```
    pub fn from_knots(knots: &[Knot], scaling: TimeScaling) -> Result<Self, PlanError> {
        Self::from_vec(knots.to_vec(), scaling)
    }

    /// As [`from_knots`](Self::from_knots), with room for `capacity` knots reserved, so that later
    /// [`replace_knots`](Self::replace_knots) calls of up to that many knots never allocate.
    ///
    /// # Errors
    ///
    /// As [`from_knots`](Self::from_knots).
    pub fn with_capacity(
        knots: &[Knot],
        scaling: TimeScaling,
        capacity: usize,
    ) -> Result<Self, PlanError> {
        let mut vec = Vec::with_capacity(capacity.max(knots.len()));
        vec.extend_from_slice(knots);
        Self::from_vec(vec, scaling)
    }

    /// Replaces the plan by the one `knots` describe, reusing the storage: allocation-free when
    /// `knots.len()` is within the capacity already reserved (see
    /// [`with_capacity`](Self::with_capacity)), which is what a realtime loop receiving plans needs.
    /// On error the plan is left unchanged.
    ///
    /// # Errors
    ///
    /// As [`from_knots`](Self::from_knots).
    ///
    /// ```
    /// use trajectory::{Knot, Plan, TimeScaling};
    ///
    /// let rest = [Knot { t_s: 0.0, q_rad: [0.0; 6], pump_on: false, ramp_s: 0.0 }];
    /// let mut plan = Plan::with_capacity(&rest, TimeScaling::Cubic, 64)?;
    /// let knots = [rest[0], Knot { t_s: 1.0, q_rad: [0.5; 6], pump_on: true, ramp_s: 0.0 }];
    /// plan.replace_knots(&knots, TimeScaling::Linear)?;
    /// assert_eq!(plan, Plan::from_knots(&knots, TimeScaling::Linear)?);
    /// assert!(plan.replace_knots(&[], TimeScaling::Linear).is_err());
    /// assert_eq!(plan.knots().len(), 2);
    /// # Ok::<(), trajectory::PlanError>(())
    /// ```
    pub fn replace_knots(&mut self, knots: &[Knot], scaling: TimeScaling) -> Result<(), PlanError> {
        validate_knots(knots, scaling)?;
        self.knots.clear();
        self.knots.extend_from_slice(knots);
        self.scaling = scaling;
        Ok(())
    }

    fn from_vec(knots: Vec<Knot>, scaling: TimeScaling) -> Result<Self, PlanError> {
        validate_knots(&knots, scaling)?;
        Ok(Self { knots, scaling })
    }

    /// The segment boundaries, first at 0 s, last at [`duration_s`](Self::duration_s).
    #[must_use]
    pub fn knots(&self) -> &[Knot] {
        &self.knots
    }

    /// The shape of every segment.
    #[must_use]
    pub const fn scaling(&self) -> TimeScaling {
        self.scaling
    }

    /// Time of the last knot, seconds.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.knots.last().map_or(0.0, |knot| knot.t_s)
    }

    /// The plan's state at `t_s` seconds after its start.
    ///
    /// Before 0 s it is the first knot at rest; at and after the end, the last knot at rest. At a
    /// knot's time the position is that knot's exactly, and `pump_on` is the flag of the latest knot
    /// at or before `t_s` (the first knot's before 0 s). Sampling is right-continuous: at a knot's
    /// time it evaluates the segment that starts there (which matters only for the velocity of
    /// [`TimeScaling::Linear`]). A NaN time samples the first knot.
    ///
    /// Cost: a binary search over the knots and a few flops per joint; no allocation. Pchip also
    /// computes the two knot velocities of the segment from knots `k - 1 ..= k + 2` (a division
    /// per joint and knot).
    ///
    /// ```
    /// use trajectory::{Knot, Plan, TimeScaling};
    ///
    /// let knots = [
    ///     Knot { t_s: 0.0, q_rad: [0.0; 6], pump_on: false, ramp_s: 0.0 },
    ///     Knot { t_s: 1.0, q_rad: [2.0; 6], pump_on: true, ramp_s: 0.0 },
    /// ];
    /// let plan = Plan::from_knots(&knots, TimeScaling::Linear)?;
    /// let mid = plan.sample(0.25);
    /// assert_eq!((mid.q_rad[0], mid.qd_rad_s[0], mid.pump_on), (0.5, 2.0, false));
    /// let end = plan.sample(5.0);
    /// assert_eq!((end.q_rad[0], end.qd_rad_s[0], end.pump_on), (2.0, 0.0, true));
    /// # Ok::<(), trajectory::PlanError>(())
    /// ```
    #[must_use]
    pub fn sample(&self, t_s: f64) -> Sample {
        // Index of the first knot strictly after `t_s`.
        let next = self.knots.partition_point(|knot| knot.t_s <= t_s);
        if next == 0 {
            // Invariant: `knots` is never empty.
            return at_rest(&self.knots[0]);
        }
        let from = &self.knots[next - 1];
        match self.knots.get(next) {
            Some(to) => {
                let mut sample = self.interpolate(from, to, t_s);
                if self.scaling == TimeScaling::Pchip {
                    let d0_rad_s = pchip::knot_velocity(&self.knots, next - 1);
                    let d1_rad_s = pchip::knot_velocity(&self.knots, next);
                    let duration_s = to.t_s - from.t_s;
                    let tau = (t_s - from.t_s) / duration_s;
                    pchip::add_blend(&mut sample, &d0_rad_s, &d1_rad_s, tau, duration_s);
                }
                sample
            }
            None => at_rest(from),
        }
    }

    /// The segment from `from` to `to` at `t_s` with the scaling's own shape.
    fn interpolate(&self, from: &Knot, to: &Knot, t_s: f64) -> Sample {
        let duration_s = to.t_s - from.t_s;
        let tau = (t_s - from.t_s) / duration_s;
        let (s, rate) = if self.scaling == TimeScaling::Trapezoid {
            crate::scaling::trapezoid_shape(tau, from.ramp_s / duration_s)
        } else {
            self.scaling.eval(tau)
        };
        let rate_per_s = rate / duration_s;
        let mut sample = Sample {
            q_rad: from.q_rad,
            qd_rad_s: [0.0; JOINTS],
            pump_on: from.pump_on,
        };
        for joint in 0..JOINTS {
            let dq_rad = to.q_rad[joint] - from.q_rad[joint];
            sample.q_rad[joint] += dq_rad * s;
            sample.qd_rad_s[joint] = dq_rad * rate_per_s;
        }
        sample
    }

    /// The times (seconds) at which the pump flag changes, with the new state.
    ///
    /// The state before the first event is `knots()[0].pump_on`.
    ///
    /// ```
    /// use trajectory::{Plan, PlanOptions, SpeedLimits, Waypoint};
    ///
    /// let at = |q0: f64, pump_on| Waypoint { q_rad: [q0, 0.0, 0.0, 0.0, 0.0, 0.0], pump_on };
    /// let limits = SpeedLimits::new([1.5; 6])?;
    /// let plan = Plan::through(
    ///     &at(0.0, false),
    ///     &[at(1.0, true), at(0.0, true), at(1.0, false)],
    ///     &limits,
    ///     &PlanOptions::default(),
    /// )?;
    /// let events: Vec<_> = plan.pump_events().collect();
    /// assert_eq!(events, [(1.0, true), (3.0, false)]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn pump_events(&self) -> impl Iterator<Item = (f64, bool)> + '_ {
        self.knots
            .windows(2)
            .filter(|pair| pair[0].pump_on != pair[1].pump_on)
            .map(|pair| (pair[1].t_s, pair[1].pump_on))
    }

    /// Checks a plan before executing it: every knot inside `[joint_min_rad, joint_max_rad]` and
    /// no segment's peak joint speed above `limits` (with a relative slack of 1e-9 for rounding).
    ///
    /// Checking the knots is enough for the joint range because every scaling is monotonic: a joint
    /// stays between the two ends of each segment (Pchip included, see [`TimeScaling::Pchip`]). The
    /// peak speed is exact for every scaling ([`peak_speed_rad_s`](Self::peak_speed_rad_s)).
    /// Allocation-free.
    ///
    /// # Errors
    ///
    /// [`PlanError::JointLimit`] naming the first knot and joint out of range, or
    /// [`PlanError::SpeedLimit`] naming the first segment and joint too fast; before those,
    /// [`PlanError::BadSpeedLimit`] or [`PlanError::BadJointRange`] if the limits themselves are bad.
    ///
    /// ```
    /// use trajectory::{Plan, PlanError, PlanOptions, SpeedLimits, Waypoint};
    ///
    /// let start = Waypoint { q_rad: [0.0; 6], pump_on: false };
    /// let goal = Waypoint { q_rad: [1.0; 6], pump_on: false };
    /// let limits = SpeedLimits::new([2.0; 6])?;
    /// let plan = Plan::through(&start, &[goal], &limits, &PlanOptions::default())?;
    ///
    /// assert_eq!(plan.validate_limits(&limits, &[-3.0; 6], &[3.0; 6]), Ok(()));
    /// let slower = SpeedLimits::new([1.0; 6])?;
    /// assert!(matches!(
    ///     plan.validate_limits(&slower, &[-3.0; 6], &[3.0; 6]),
    ///     Err(PlanError::SpeedLimit { segment: 0, joint: 0, .. })
    /// ));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn validate_limits(
        &self,
        limits: &SpeedLimits,
        joint_min_rad: &Joints,
        joint_max_rad: &Joints,
    ) -> Result<(), PlanError> {
        limits.validate()?;
        for joint in 0..JOINTS {
            let (min_rad, max_rad) = (joint_min_rad[joint], joint_max_rad[joint]);
            if !(min_rad.is_finite() && max_rad.is_finite() && min_rad <= max_rad) {
                return Err(PlanError::BadJointRange {
                    joint,
                    min_rad,
                    max_rad,
                });
            }
        }
        for (knot, k) in self.knots.iter().enumerate() {
            for (joint, &value_rad) in k.q_rad.iter().enumerate() {
                let (min_rad, max_rad) = (joint_min_rad[joint], joint_max_rad[joint]);
                if !(min_rad..=max_rad).contains(&value_rad) {
                    return Err(PlanError::JointLimit {
                        knot,
                        joint,
                        value_rad,
                        min_rad,
                        max_rad,
                    });
                }
            }
        }
        self.for_each_segment(|segment, speed_rad_s, _, _| {
            check_speed(segment, speed_rad_s, limits)
        })
    }
}

fn at_rest(knot: &Knot) -> Sample {
    Sample {
        q_rad: knot.q_rad,
        qd_rad_s: [0.0; JOINTS],
        pump_on: knot.pump_on,
    }
}

fn first_non_finite(q_rad: &Joints) -> Option<(usize, f64)> {
    q_rad
        .iter()
        .copied()
        .enumerate()
        .find(|(_, value)| !value.is_finite())
}

/// The time the slowest joint needs to move from `from` to `to` without exceeding its limit, for a
/// scaling whose speed peaks at `peak · |Δq| / T`.
fn move_duration_s(from: &Joints, to: &Joints, limits: &SpeedLimits, peak: f64) -> f64 {
    from.iter()
        .zip(to)
        .zip(&limits.max_rad_s)
        .map(|((from_rad, to_rad), max_rad_s)| peak * (to_rad - from_rad).abs() / max_rad_s)
        .fold(0.0, f64::max)
}

/// The shortest segment from `from` to `to` that keeps every joint within
/// `bound_rad_s2` (0 when the scaling or the bound sets none).
fn accel_duration_s(from: &Joints, to: &Joints, scaling: TimeScaling, bound_rad_s2: f64) -> f64 {
    let Some(peak) = scaling.peak_accel() else {
        return 0.0;
    };
    if !bound_rad_s2.is_finite() {
        return 0.0;
    }
    let largest = from
        .iter()
        .zip(to)
        .map(|(a, b)| (b - a).abs())
        .fold(0.0, f64::max);
    (peak * largest / bound_rad_s2).sqrt()
}

/// The duration and the ramp of the quickest [`TimeScaling::Trapezoid`] segment from `from` to `to`
/// within `limits` and `bound_rad_s2`, and at least `min_segment_s` long, seconds.
///
/// With `u = max_i |Δq_i| / v_i` (the time at full speed) and `w = max_i |Δq_i| / a`, a segment of
/// duration `T` and ramp `r` keeps every speed within its limit when `T - r ≥ u` and every
/// acceleration within the bound when `r (T - r) ≥ w`. The quickest is `T = u + w / u` with
/// `r = w / u` when `w ≤ u²` (it reaches full speed), else the triangle `T = 2 √w`, `r = T / 2`.
/// A segment stretched to the floor takes the longest ramp that keeps its speed, `min(T / 2, T - u)`,
/// which is the gentlest. No bound (infinite) gives no ramp.
fn trapezoid_timing(
    from: &Joints,
    to: &Joints,
    limits: &SpeedLimits,
    bound_rad_s2: f64,
    min_segment_s: f64,
) -> (f64, f64) {
    let full_speed_s = move_duration_s(from, to, limits, 1.0);
    let largest_rad = from
        .iter()
        .zip(to)
        .map(|(a, b)| (b - a).abs())
        .fold(0.0, f64::max);
    let ramp_area_s2 = if bound_rad_s2.is_finite() {
        largest_rad / bound_rad_s2
    } else {
        0.0
    };
    let quickest_s = if ramp_area_s2 <= full_speed_s * full_speed_s {
        if full_speed_s > 0.0 {
            full_speed_s + ramp_area_s2 / full_speed_s
        } else {
            0.0
        }
    } else {
        2.0 * ramp_area_s2.sqrt()
    };
    let duration_s = quickest_s.max(min_segment_s);
    let ramp_s = (0.5 * duration_s).min(duration_s - full_speed_s).max(0.0);
    (duration_s, ramp_s)
}

/// `t_s + duration_s`, rounded up if needed so that the segment the sampler sees, `end - t_s`, is
/// never shorter than `duration_s`: rounding the sum down would make the segment a hair faster than
/// the speed limit it was sized for.
pub(crate) fn advance(t_s: f64, duration_s: f64) -> f64 {
    let mut end_s = t_s + duration_s;
    // At most a step or two; the comparison is false for non-finite values, which the knot
    // validation then reports.
    while end_s - t_s < duration_s {
        end_s = end_s.next_up();
    }
    end_s
}

/// Slack allowed on a ramp against half its segment, seconds: a plan that crossed the wire has its
/// times and ramps rounded to whole nanoseconds separately.
const RAMP_TOLERANCE_S: f64 = 1e-8;

fn validate_knots(knots: &[Knot], scaling: TimeScaling) -> Result<(), PlanError> {
    let first = knots.first().ok_or(PlanError::NoKnots)?;
    for (knot, k) in knots.iter().enumerate() {
        if !k.t_s.is_finite() {
            return Err(PlanError::NonFiniteTime { knot, t_s: k.t_s });
        }
        if let Some((joint, value)) = first_non_finite(&k.q_rad) {
            return Err(PlanError::NonFinite { knot, joint, value });
        }
    }
    if first.t_s != 0.0 {
        return Err(PlanError::FirstKnotNotAtZero { t_s: first.t_s });
    }
    for (index, pair) in knots.windows(2).enumerate() {
        if pair[1].t_s <= pair[0].t_s {
            return Err(PlanError::TimeNotIncreasing {
                knot: index + 1,
                t_s: pair[1].t_s,
                previous_s: pair[0].t_s,
            });
        }
    }
    // After the times: a ramp is checked against a segment known to be finite and positive.
    for (knot, k) in knots.iter().enumerate() {
        let half_s = knots
            .get(knot + 1)
            .map_or(0.0, |next| 0.5 * (next.t_s - k.t_s));
        let ramp_ok = if scaling == TimeScaling::Trapezoid {
            k.ramp_s >= 0.0 && k.ramp_s <= half_s + RAMP_TOLERANCE_S
        } else {
            k.ramp_s == 0.0
        };
        if !ramp_ok {
            return Err(PlanError::BadRamp {
                knot,
                ramp_s: k.ramp_s,
                half_segment_s: half_s,
                scaling,
            });
        }
    }
    Ok(())
}

mod peaks;
pub(crate) use peaks::{check_accel, check_speed};

#[cfg(test)]
mod tests;
