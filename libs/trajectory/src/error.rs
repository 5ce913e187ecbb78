//! Errors of the planner and of the lookahead sampler, one enum per operation.
//!
//! Every variant carries the offending value and where it was found (waypoint, knot, segment or joint
//! index, all from 0), so a rejected plan can be logged without re-deriving why.

use thiserror::Error;

/// Why a plan could not be built ([`Plan::through`](crate::Plan::through),
/// [`Plan::from_knots`](crate::Plan::from_knots)) or was refused by
/// [`Plan::validate_limits`](crate::Plan::validate_limits).
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum PlanError {
    /// `Plan::through` was given no waypoint to move to.
    #[error("no waypoints: a plan needs at least one waypoint after the start")]
    NoWaypoints,
    /// `Plan::from_knots` was given no knot.
    #[error("no knots: a plan needs at least one knot")]
    NoKnots,
    /// A knot's ramp is negative, not finite, longer than half its segment (trapezoid), or set on
    /// a plan of another scaling (or on the last knot).
    #[error(
        "knot {knot} ramp {ramp_s} s: half its segment is {half_segment_s} s, and a {scaling} plan \
         takes a ramp of 0 to that if trapezoid, else none"
    )]
    BadRamp {
        /// Index of the knot.
        knot: usize,
        /// The ramp received, seconds.
        ramp_s: f64,
        /// Half of the segment starting at the knot (0 for the last), seconds.
        half_segment_s: f64,
        /// The plan's scaling.
        scaling: crate::TimeScaling,
    },
    /// A joint of the start waypoint is NaN or infinite.
    #[error("start joint {joint} is not finite: {value} rad")]
    NonFiniteStart {
        /// Joint index.
        joint: usize,
        /// The value found.
        value: f64,
    },
    /// A joint of a waypoint is NaN or infinite.
    #[error("waypoint {waypoint} joint {joint} is not finite: {value} rad")]
    NonFiniteWaypoint {
        /// Index in the waypoint slice.
        waypoint: usize,
        /// Joint index.
        joint: usize,
        /// The value found.
        value: f64,
    },
    /// A joint of a knot is NaN or infinite.
    #[error("knot {knot} joint {joint} is not finite: {value} rad")]
    NonFinite {
        /// Knot index.
        knot: usize,
        /// Joint index.
        joint: usize,
        /// The value found.
        value: f64,
    },
    /// The time of a knot is NaN or infinite (also what an overflowing plan duration becomes).
    #[error("knot {knot} time is not finite: {t_s} s")]
    NonFiniteTime {
        /// Knot index.
        knot: usize,
        /// The time found.
        t_s: f64,
    },
    /// The first knot is not at t = 0.
    #[error("the first knot is at {t_s} s; a plan starts at 0 s")]
    FirstKnotNotAtZero {
        /// The time found.
        t_s: f64,
    },
    /// A knot is not strictly later than the one before it.
    #[error("knot {knot} at {t_s} s is not after the previous knot at {previous_s} s")]
    TimeNotIncreasing {
        /// Knot index.
        knot: usize,
        /// Its time.
        t_s: f64,
        /// The time of knot `knot - 1`.
        previous_s: f64,
    },
    /// A speed limit is NaN, infinite, zero or negative.
    #[error("speed limit of joint {joint} must be finite and > 0, got {value} rad/s")]
    BadSpeedLimit {
        /// Joint index.
        joint: usize,
        /// The limit found.
        value: f64,
    },
    /// `PlanOptions::min_segment_s` is NaN, infinite, zero or negative.
    #[error("min_segment_s must be finite and > 0, got {value_s} s")]
    BadMinSegment {
        /// The value found.
        value_s: f64,
    },
    /// `PlanOptions::pump_dwell_s` or `release_dwell_s` is NaN, infinite or negative.
    #[error("pump and release dwells must be finite and >= 0, got {value_s} s")]
    BadPumpDwell {
        /// The value found.
        value_s: f64,
    },
    /// `PlanOptions::max_accel_rad_s2` or `max_accel_empty_rad_s2` is NaN, zero or negative.
    #[error("the acceleration bound must be > 0 (infinite: none), got {value_rad_s2} rad/s^2")]
    BadMaxAccel {
        /// The value found.
        value_rad_s2: f64,
    },
    /// A joint range given to `validate_limits` is not finite or has its minimum above its maximum.
    #[error("joint {joint} range [{min_rad}, {max_rad}] rad is not a finite, ordered interval")]
    BadJointRange {
        /// Joint index.
        joint: usize,
        /// The lower limit given.
        min_rad: f64,
        /// The upper limit given.
        max_rad: f64,
    },
    /// A knot puts a joint outside its range.
    #[error("knot {knot} joint {joint} at {value_rad} rad is outside [{min_rad}, {max_rad}] rad")]
    JointLimit {
        /// Knot index.
        knot: usize,
        /// Joint index.
        joint: usize,
        /// The joint's position at the knot.
        value_rad: f64,
        /// The joint's lower limit.
        min_rad: f64,
        /// The joint's upper limit.
        max_rad: f64,
    },
    /// A segment drives a joint faster than its limit at the segment's peak.
    #[error(
        "segment {segment} drives joint {joint} at {speed_rad_s} rad/s, above its limit {max_rad_s} rad/s"
    )]
    SpeedLimit {
        /// Segment index (segment `i` runs from knot `i` to knot `i + 1`).
        segment: usize,
        /// Joint index.
        joint: usize,
        /// The segment's peak speed for that joint.
        speed_rad_s: f64,
        /// The joint's limit.
        max_rad_s: f64,
    },
    /// A segment accelerates a joint harder than the bound of its pump state at the segment's peak
    /// ([`Plan::validate_accel`](crate::Plan::validate_accel), or a Pchip plan that
    /// [`Plan::through`](crate::Plan::through) could not fit within the bound).
    #[error(
        "segment {segment} accelerates joint {joint} at {accel_rad_s2} rad/s^2, above its bound {max_rad_s2} rad/s^2"
    )]
    AccelLimit {
        /// Segment index (segment `i` runs from knot `i` to knot `i + 1`).
        segment: usize,
        /// Joint index.
        joint: usize,
        /// The segment's peak `|d²q/dt²|` for that joint.
        accel_rad_s2: f64,
        /// The bound of the segment (by the pump flag of its first knot).
        max_rad_s2: f64,
    },
}

/// Why [`SpeedLimits::new`](crate::SpeedLimits::new) refused a limit.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error("speed limit of joint {joint} must be finite and > 0, got {value} rad/s")]
pub struct SpeedLimitError {
    /// Joint index.
    pub joint: usize,
    /// The limit found.
    pub value: f64,
}

impl From<SpeedLimitError> for PlanError {
    fn from(SpeedLimitError { joint, value }: SpeedLimitError) -> Self {
        Self::BadSpeedLimit { joint, value }
    }
}

/// Why [`Lookahead::new`](crate::Lookahead::new) refused its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum LookaheadError {
    /// The lookahead time is NaN, infinite or negative.
    #[error("lookahead must be finite and >= 0, got {value_s} s")]
    BadLookahead {
        /// The value found.
        value_s: f64,
    },
    /// A minimum speed is NaN, infinite, zero or negative. Zero is refused because a Dynamixel reads
    /// a moving speed of 0 as "full speed".
    #[error(
        "minimum speed of joint {joint} must be finite and > 0 (0 means full speed to a Dynamixel), got {value_rad_s} rad/s"
    )]
    BadMinSpeed {
        /// Joint index.
        joint: usize,
        /// The value found.
        value_rad_s: f64,
    },
    /// A maximum speed is NaN or infinite.
    #[error("maximum speed of joint {joint} must be finite, got {value_rad_s} rad/s")]
    BadMaxSpeed {
        /// Joint index.
        joint: usize,
        /// The value found.
        value_rad_s: f64,
    },
    /// A joint's minimum speed is above its maximum.
    #[error(
        "joint {joint}: minimum speed {min_rad_s} rad/s is above maximum speed {max_rad_s} rad/s"
    )]
    MinAboveMax {
        /// Joint index.
        joint: usize,
        /// The minimum given.
        min_rad_s: f64,
        /// The maximum given.
        max_rad_s: f64,
    },
}
