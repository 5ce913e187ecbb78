//! Checks a received plan before the follower may use it.
//!
//! In order, the first failure wins: the wire structure (`TrajectoryV1::validate`: plan id,
//! scaling, count, finite angles, strictly increasing times), the age of the plan, the first
//! knot at 0 s, every knot inside the joint limits, every segment within the joints' speed
//! limits, and the start: the arm must be able to reach the first knot from where it is within
//! one lookahead at its speed limits (the follower's setpoint runs one lookahead ahead, so a
//! farther start would jump).

use core::fmt::{self, Write};

use shared_types::{KnotV1, MAX_KNOTS, RejectCode, TEXT_CAPACITY, TrajectoryV1};
use trajectory::{Joints, Knot, Plan, PlanError, SpeedLimits};

use crate::JOINTS;

/// Relative slack on the speed limits when checking a plan (see [`check`]).
pub const SPEED_SLACK: f64 = 1e-6;

/// A short text in a fixed buffer, written with `write!` and truncated at capacity (on a char
/// boundary), so a rejection is explained without allocating.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Text {
    buf: [u8; TEXT_CAPACITY],
    len: usize,
}

impl Default for Text {
    fn default() -> Self {
        Self {
            buf: [0; TEXT_CAPACITY],
            len: 0,
        }
    }
}

impl fmt::Debug for Text {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl Text {
    /// The text written so far.
    pub fn as_str(&self) -> &str {
        // Only whole chars are ever copied in, so this cannot fail.
        core::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
    }

    /// A text holding `args`, truncated to capacity.
    pub fn format(args: fmt::Arguments<'_>) -> Self {
        let mut text = Self::default();
        // Our `write_str` never fails; truncation is silent by design.
        let _ = text.write_fmt(args);
        text
    }
}

impl Write for Text {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for c in s.chars() {
            let mut utf8 = [0u8; 4];
            let bytes = c.encode_utf8(&mut utf8).as_bytes();
            let Some(slot) = self.buf.get_mut(self.len..self.len + bytes.len()) else {
                return Ok(());
            };
            slot.copy_from_slice(bytes);
            self.len += bytes.len();
        }
        Ok(())
    }
}

/// Why a plan was refused: the code for machines and a sentence for people.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rejection {
    /// The reason's code (in `ArmStatusV1.last_reject_code`).
    pub code: RejectCode,
    /// The reason, naming the knot, joint and values.
    pub text: Text,
}

impl Rejection {
    fn new(code: RejectCode, args: fmt::Arguments<'_>) -> Self {
        Self {
            code,
            text: Text::format(args),
        }
    }
}

/// What a plan is checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanLimits {
    /// Lower joint limits, rad.
    pub min_rad: Joints,
    /// Upper joint limits, rad.
    pub max_rad: Joints,
    /// Joint speed limits.
    pub speed: SpeedLimits,
    /// Oldest `stamp_ns` accepted, as an age at acceptance, ns.
    pub max_age_ns: u64,
    /// How long the arm may take to reach the first knot at its speed limits, s.
    pub start_window_s: f64,
}

/// Checks `plan` received at `now_ns` with the arm at `arm_rad`, building it into `candidate`
/// (whose storage is reused: no allocation within its capacity). On success `candidate` holds the
/// plan, its knots' times in seconds from acceptance.
pub fn check(
    plan: &TrajectoryV1,
    now_ns: u64,
    arm_rad: &Joints,
    limits: &PlanLimits,
    candidate: &mut Plan,
) -> Result<(), Rejection> {
    let id = plan.plan_id;
    if let Err(e) = plan.validate() {
        return Err(Rejection::new(RejectCode::Malformed, format_args!("{e}")));
    }
    let age_ns = now_ns.saturating_sub(plan.stamp_ns);
    if age_ns > limits.max_age_ns {
        return Err(Rejection::new(
            RejectCode::Stale,
            format_args!(
                "plan {id} is {} ms old, more than {} ms",
                age_ns / 1_000_000,
                limits.max_age_ns / 1_000_000
            ),
        ));
    }
    // `validate` has checked the count and the scaling code.
    let (Ok(knots), Ok(scaling)) = (plan.knots(), plan.scaling()) else {
        return Err(Rejection::new(
            RejectCode::Malformed,
            format_args!("plan {id}"),
        ));
    };
    let mut scratch = [Knot {
        t_s: 0.0,
        q_rad: [0.0; JOINTS],
        pump_on: false,
        ramp_s: 0.0,
    }; MAX_KNOTS];
    for (slot, knot) in scratch.iter_mut().zip(knots) {
        *slot = to_knot(knot);
    }
    candidate
        .replace_knots(&scratch[..knots.len()], scaling)
        .map_err(|e| plan_error(id, &e))?;
    // Knot times travel in whole ns: a planner's segment sized exactly at a joint's limit comes
    // back up to 0.5 ns shorter, a relative 5e-9 on a 100 ms segment. Allow 1e-6 of slack (the
    // follower clamps the commanded speed to the limit regardless).
    let speed = SpeedLimits {
        max_rad_s: limits.speed.max_rad_s.map(|v| v * (1.0 + SPEED_SLACK)),
    };
    candidate
        .validate_limits(&speed, &limits.min_rad, &limits.max_rad)
        .map_err(|e| match e {
            // Name the nominal limit, not the one with the slack.
            PlanError::SpeedLimit {
                segment,
                joint,
                speed_rad_s,
                ..
            } => plan_error(
                id,
                &PlanError::SpeedLimit {
                    segment,
                    joint,
                    speed_rad_s,
                    max_rad_s: limits.speed.max_rad_s[joint],
                },
            ),
            e => plan_error(id, &e),
        })?;
    check_start(id, &scratch[0].q_rad, arm_rad, limits)
}

fn to_knot(knot: &KnotV1) -> Knot {
    Knot {
        // ns to s: exact for every time below 2^53 ns (104 days).
        t_s: knot.t_ns as f64 / 1e9,
        q_rad: knot.q_rad,
        pump_on: knot.pump_on == 1,
        // ns to s, as the time.
        ramp_s: f64::from(knot.ramp_ns) / 1e9,
    }
}

fn plan_error(id: u64, e: &PlanError) -> Rejection {
    let code = match e {
        PlanError::JointLimit { .. } => RejectCode::JointLimit,
        PlanError::SpeedLimit { .. } => RejectCode::SpeedLimit,
        _ => RejectCode::Malformed,
    };
    Rejection::new(code, format_args!("plan {id}: {e}"))
}

fn check_start(
    id: u64,
    first_rad: &Joints,
    arm_rad: &Joints,
    limits: &PlanLimits,
) -> Result<(), Rejection> {
    for joint in 0..JOINTS {
        let distance_rad = (first_rad[joint] - arm_rad[joint]).abs();
        let max_rad_s = limits.speed.max_rad_s[joint];
        let need_s = distance_rad / max_rad_s;
        if need_s > limits.start_window_s {
            return Err(Rejection::new(
                RejectCode::StartMismatch,
                format_args!(
                    "plan {id}: joint {joint} starts {distance_rad:.3} rad from the arm: {:.0} ms at \
                     {max_rad_s} rad/s, over {:.0} ms",
                    need_s * 1e3,
                    limits.start_window_s * 1e3
                ),
            ));
        }
    }
    Ok(())
}
