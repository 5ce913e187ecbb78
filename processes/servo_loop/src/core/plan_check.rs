//! Checks a received plan before the follower may use it: the whole motion check of the servo
//! loop, whoever sent the plan.
//!
//! Two stages. [`PlanChecker::check`] needs nothing of the arm's present state, so the servo
//! loop runs it on its own checker thread, off the 1 kHz cycle; in order, the first failure
//! wins: the wire structure (`TrajectoryV2::validate`: plan id, commander, scaling, count,
//! finite angles, strictly increasing times), the stamp (not older than the age limit, not in
//! the future beyond the clock tolerance), the first knot at 0 s, every segment within the
//! joints' speed and acceleration bounds (exact peaks), and then the path sampled so that no
//! joint moves more than `sample_step_rad` between two samples: every joint inside its limits,
//! and the arm's solids (`kinematics::solids`, the shapes the virtual cell collides) above the
//! board and clear of the base and of each other. The loop then admits a plan that passed
//! ([`admit`]) with what only it knows, in O(joints): the start (the arm must reach the first
//! knot within one lookahead at its speed limits) and the junction (the plan must start at the
//! velocity the arm is being commanded now, within one cycle at the acceleration bound). The
//! lease and the plan-id order are the core's (`lease.rs`).

use core::fmt::{self, Write};

use kinematics::Arm;
use kinematics::solids::{ArmShape, ArmSolids};
use shared_types::{KnotV1, MAX_KNOTS, RejectCode, TEXT_CAPACITY, TrajectoryV2};
use trajectory::{Joints, Knot, Plan, PlanError, PlanOptions, SpeedLimits, TimeScaling};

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

impl fmt::Display for Text {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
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
    /// The reason's code (in `ArmStatusV2.last_reject_code`).
    pub code: RejectCode,
    /// The reason, naming the knot, joint and values.
    pub text: Text,
}

impl Rejection {
    pub(crate) fn new(code: RejectCode, args: fmt::Arguments<'_>) -> Self {
        Self {
            code,
            text: Text::format(args),
        }
    }
}

/// What a plan is checked against.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanLimits {
    /// Lower joint limits, rad.
    pub min_rad: Joints,
    /// Upper joint limits, rad.
    pub max_rad: Joints,
    /// Joint speed limits.
    pub speed: SpeedLimits,
    /// Acceleration bound of every joint, rad/s² (the arm's own: `motion.max_accel_empty_rad_s2`).
    pub max_accel_rad_s2: f64,
    /// Oldest `stamp_ns` accepted, as an age at acceptance, ns.
    pub max_age_ns: u64,
    /// How far `stamp_ns` may lie in the future (the clocks of two processes on one machine are
    /// one CLOCK_MONOTONIC; this covers the stamp taken just before the check), ns.
    pub max_lead_ns: u64,
    /// How long the arm may take to reach the first knot at its speed limits, s.
    pub start_window_s: f64,
    /// How much a joint's commanded velocity may step where a plan takes over, rad/s.
    pub junction_rad_s: Joints,
    /// The path is sampled so that no joint moves more than this between samples, rad.
    pub sample_step_rad: f64,
    /// The least gap kept between the arm's solids and the board, the base and each other, mm.
    pub clearance_mm: f64,
    /// The arm (FK of every link).
    pub arm: Arm,
    /// The sizes of its solids.
    pub solids: ArmSolids,
    /// How far the rigid cup body ends behind the cup face, mm.
    pub lip_mm: f64,
}

use kinematics::solids::GUARD_MAX_SAMPLES_PER_SEGMENT as MAX_SAMPLES_PER_SEGMENT;

/// A plan that passed [`PlanChecker::check`]: only the checker makes one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckedPlan {
    sample: TrajectoryV2,
}

impl CheckedPlan {
    /// The plan as it came on the wire.
    pub fn sample(&self) -> &TrajectoryV2 {
        &self.sample
    }
}

/// What the checker says of one plan.
#[derive(Debug, Clone, Copy, PartialEq)]
// The 4 KB plan travels by value through a bounded queue preallocated once: no allocation.
#[allow(clippy::large_enum_variant)]
pub enum Verdict {
    /// It passed every check that does not need the arm's present state.
    Passed(CheckedPlan),
    /// It was refused.
    Refused {
        /// The plan's id.
        plan_id: u64,
        /// Its commander.
        commander_id: u64,
        /// Why.
        rejection: Rejection,
    },
}

/// The stateless half of the motion check, with its own plan storage (reused: no allocation
/// after the first plan).
#[derive(Debug)]
pub struct PlanChecker {
    limits: PlanLimits,
    plan: Plan,
}

impl PlanChecker {
    /// A checker for `limits`.
    pub fn new(limits: PlanLimits) -> Result<Self, PlanError> {
        let rest = [Knot {
            t_s: 0.0,
            q_rad: [0.0; JOINTS],
            pump_on: false,
            ramp_s: 0.0,
        }];
        let plan = Plan::with_capacity(&rest, TimeScaling::Cubic, MAX_KNOTS)?;
        Ok(Self { limits, plan })
    }

    /// The limits checked against.
    pub fn limits(&self) -> &PlanLimits {
        &self.limits
    }

    /// Checks `sample`, received at `now_ns`.
    pub fn check(&mut self, sample: &TrajectoryV2, now_ns: u64) -> Verdict {
        match self.check_inner(sample, now_ns) {
            Ok(()) => Verdict::Passed(CheckedPlan { sample: *sample }),
            Err(rejection) => Verdict::Refused {
                plan_id: sample.plan_id,
                commander_id: sample.commander_id,
                rejection,
            },
        }
    }

    fn check_inner(&mut self, plan: &TrajectoryV2, now_ns: u64) -> Result<(), Rejection> {
        let limits = &self.limits;
        let id = plan.plan_id;
        if let Err(e) = plan.validate() {
            return Err(Rejection::new(RejectCode::Malformed, format_args!("{e}")));
        }
        check_stamp(id, plan.stamp_ns, now_ns, limits)?;
        build(plan, &mut self.plan)?;
        let candidate = &self.plan;
        // Knot times travel in whole ns: a planner's segment sized exactly at a joint's limit
        // comes back up to 0.5 ns shorter, a relative 5e-9 on a 100 ms segment. Allow 1e-6 of
        // slack (the follower clamps the commanded speed to the limit regardless).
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
        let bound = limits.max_accel_rad_s2 * (1.0 + SPEED_SLACK);
        let accel = PlanOptions {
            max_accel_rad_s2: bound,
            max_accel_empty_rad_s2: bound,
            ..PlanOptions::default()
        };
        candidate.validate_accel(&accel).map_err(|e| match e {
            PlanError::AccelLimit {
                segment,
                joint,
                accel_rad_s2,
                ..
            } => Rejection::new(
                RejectCode::AccelLimit,
                format_args!(
                    "plan {id}: segment {segment} accelerates joint {joint} at \
                         {accel_rad_s2:.1} rad/s², over {:.1}",
                    limits.max_accel_rad_s2
                ),
            ),
            e => plan_error(id, &e),
        })?;
        check_path(id, candidate, limits)
    }
}

/// Refuses a stamp too old or in the future.
fn check_stamp(id: u64, stamp_ns: u64, now_ns: u64, limits: &PlanLimits) -> Result<(), Rejection> {
    let lead_ns = stamp_ns.saturating_sub(now_ns);
    if lead_ns > limits.max_lead_ns {
        return Err(Rejection::new(
            RejectCode::FutureStamp,
            format_args!(
                "plan {id} is stamped {:.1} ms in the future, more than {:.1} ms",
                lead_ns as f64 / 1e6,
                limits.max_lead_ns as f64 / 1e6
            ),
        ));
    }
    let age_ns = now_ns.saturating_sub(stamp_ns);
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
    Ok(())
}

/// Builds the wire plan into `candidate` (its storage reused), knot times in seconds.
pub(crate) fn build(plan: &TrajectoryV2, candidate: &mut Plan) -> Result<(), Rejection> {
    let id = plan.plan_id;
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
        .map_err(|e| plan_error(id, &e))
}

/// Samples the path of every segment: joints inside their limits, the solids clear.
fn check_path(id: u64, plan: &Plan, limits: &PlanLimits) -> Result<(), Rejection> {
    for (t_s, q_rad) in plan.path_samples(limits.sample_step_rad, MAX_SAMPLES_PER_SEGMENT) {
        check_pose(id, &q_rad, t_s, limits)?;
    }
    Ok(())
}

fn check_pose(id: u64, q_rad: &Joints, t_s: f64, limits: &PlanLimits) -> Result<(), Rejection> {
    for (joint, &value_rad) in q_rad.iter().enumerate() {
        let (min_rad, max_rad) = (limits.min_rad[joint], limits.max_rad[joint]);
        // A hair of slack for the sampled curve between knots already checked exactly.
        if value_rad < min_rad - 1e-9 || value_rad > max_rad + 1e-9 {
            return Err(Rejection::new(
                RejectCode::JointLimit,
                format_args!(
                    "plan {id}: at {t_s:.3} s joint {joint} is at {value_rad:.3} rad, outside \
                     {min_rad:.3}..{max_rad:.3}"
                ),
            ));
        }
    }
    let shape = ArmShape::at(&limits.arm, &limits.solids, limits.lip_mm, q_rad);
    if let Some(contact) = shape.first_contact(limits.clearance_mm) {
        return Err(Rejection::new(
            RejectCode::Workspace,
            format_args!("plan {id}: at {t_s:.3} s {contact}"),
        ));
    }
    Ok(())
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
        PlanError::AccelLimit { .. } => RejectCode::AccelLimit,
        _ => RejectCode::Malformed,
    };
    Rejection::new(code, format_args!("plan {id}: {e}"))
}

/// The loop's half: the plan built into `candidate` starts where the arm is (`arm_rad`, within
/// one lookahead at the speed limits) and at the velocity it is commanded now
/// (`commanded_rad_s`, within [`PlanLimits::junction_rad_s`]).
pub fn admit(
    plan: &CheckedPlan,
    arm_rad: &Joints,
    commanded_rad_s: &Joints,
    limits: &PlanLimits,
    candidate: &mut Plan,
) -> Result<(), Rejection> {
    let id = plan.sample.plan_id;
    build(&plan.sample, candidate)?;
    let first = candidate.sample(0.0);
    for joint in 0..JOINTS {
        let distance_rad = (first.q_rad[joint] - arm_rad[joint]).abs();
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
        let step_rad_s = (first.qd_rad_s[joint] - commanded_rad_s[joint]).abs();
        if step_rad_s > limits.junction_rad_s[joint] {
            return Err(Rejection::new(
                RejectCode::Junction,
                format_args!(
                    "plan {id}: joint {joint} would step from {:.3} to {:.3} rad/s where it takes \
                     over (at most {:.3}); stop first",
                    commanded_rad_s[joint], first.qd_rad_s[joint], limits.junction_rad_s[joint]
                ),
            ));
        }
    }
    Ok(())
}
