//! Timing a route into a plan: at the speed limits with the cup empty, slower while it holds a
//! block (from the top), slowest where a side grip is carried.

use kinematics::Joints;
use kinematics::solids::{
    ArmShape, ArmSolids, GUARD_CLEARANCE_MM, GUARD_LIP_MM, GUARD_MAX_SAMPLES_PER_SEGMENT,
    GUARD_SAMPLE_STEP_RAD,
};
use shared_types::MAX_KNOTS;
use trajectory::{Knot, Plan, PlanOptions, SpeedLimits, Waypoint};

use super::{
    LIFT_MAX_ACCEL_RAD_S2, MotionPlanner, Planned, SIDE_GRIP_MAX_ACCEL_RAD_S2, SIDE_GRIP_MAX_RAD_S,
};
use crate::error::MotionError;

/// What the planner keeps beyond the guard's clearance, mm: the guard samples the plan as the
/// servo loop times it, which may differ from the planner's timing by a cycle.
const GUARD_MARGIN_MM: f64 = 1.0;

/// How fast a segment may go: by what the cup holds while it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Carry {
    /// The pump is off: the speed limits.
    Empty,
    /// The pump is on: at most `Tuning::holding_max_rad_s`.
    Holding,
    /// A side grip's carry: at most [`SIDE_GRIP_MAX_RAD_S`] and [`SIDE_GRIP_MAX_ACCEL_RAD_S2`].
    Gentle,
    /// A top grip lifted straight up off where it lay: at most `Tuning::holding_max_rad_s`, and
    /// [`LIFT_MAX_ACCEL_RAD_S2`].
    Lift,
}

/// The waypoints whose segments are timed other than by the pump state: the segment into
/// waypoint `i` is [`Carry::Gentle`] if `gentle` holds `i`, else [`Carry::Lift`] if `lift` does.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(super) struct Slow {
    /// A side grip's carry.
    pub gentle: std::ops::Range<usize>,
    /// A top grip's lift off the board.
    pub lift: std::ops::Range<usize>,
}

impl MotionPlanner<'_> {
    pub(super) fn finish(
        &self,
        q0: &Joints,
        pump_on: bool,
        route: Vec<Waypoint>,
    ) -> Result<Planned, MotionError> {
        self.finish_gentle(q0, pump_on, route, &Slow::default())
    }

    /// Like [`finish`](Self::finish), with the segments into the waypoints of `slow.gentle` (a
    /// side grip's carry, which peels under a swing) timed as [`Carry::Gentle`] and those of
    /// `slow.lift` (a top grip pulled straight up, which only loads the seal in tension) as
    /// [`Carry::Lift`].
    pub(super) fn finish_gentle(
        &self,
        q0: &Joints,
        pump_on: bool,
        route: Vec<Waypoint>,
        slow: &Slow,
    ) -> Result<Planned, MotionError> {
        let end_q = route.last().map_or(*q0, |w| w.q_rad);
        let start = Waypoint {
            q_rad: *q0,
            pump_on,
        };
        // The segment into waypoint i runs with the pump as the waypoint before left it.
        let carry = |i: usize| {
            let before = if i == 0 {
                pump_on
            } else {
                route[i - 1].pump_on
            };
            if slow.gentle.contains(&i) {
                Carry::Gentle
            } else if slow.lift.contains(&i) && before {
                Carry::Lift
            } else if before {
                Carry::Holding
            } else {
                Carry::Empty
            }
        };
        let mut from = start;
        let mut knots: Vec<Knot> = Vec::new();
        let mut i = 0;
        while i < route.len() {
            let class = carry(i);
            let mut end = i + 1;
            while end < route.len() && carry(end) == class {
                end += 1;
            }
            let part = &route[i..end];
            let (limits, options) = self.limits_for(class);
            let plan = Plan::through(&from, part, &limits, &options)?;
            let offset_s = knots.last().map_or(0.0, |k| k.t_s);
            let skip = usize::from(!knots.is_empty());
            // The part's first knot is the last one already there; it starts the part's first
            // segment, so it takes that segment's ramp (a trapezoid's; 0 otherwise).
            if let (Some(last), Some(first)) = (knots.last_mut(), plan.knots().first()) {
                last.ramp_s = first.ramp_s;
            }
            knots.extend(plan.knots().iter().skip(skip).map(|k| Knot {
                t_s: offset_s + k.t_s,
                ..*k
            }));
            from = route[end - 1];
            i = end;
        }
        if knots.is_empty() {
            // No waypoint: the trajectory crate's error says so.
            Plan::through(&start, &route, &self.cfg.limits, &self.cfg.plan_options)?;
        }
        let plan = Plan::from_knots(&knots, self.cfg.plan_options.scaling)?;
        // Slowed where the servos' torque could not keep up (the cell's motor model).
        let plan = self.cfg.torque.fit(&plan)?;
        self.guarded(&plan)?;
        planned(plan, end_q)
    }

    /// The servo loop's guard on `plan`, as the servo loop will run it: every solid clear of the
    /// board, the base and the others along the whole path, by the guard's sampling and with the
    /// arm it uses ([`PlannerConfig::guard_arm`](crate::PlannerConfig)), plus
    /// [`GUARD_MARGIN_MM`] for the re-timing the servo loop may do.
    pub(crate) fn guarded(&self, plan: &Plan) -> Result<(), MotionError> {
        for (t_s, q) in plan.path_samples(GUARD_SAMPLE_STEP_RAD, GUARD_MAX_SAMPLES_PER_SEGMENT) {
            let shape = ArmShape::at(&self.cfg.guard_arm, &ArmSolids::default(), GUARD_LIP_MM, &q);
            if let Some(contact) = shape.first_contact(GUARD_CLEARANCE_MM + GUARD_MARGIN_MM) {
                return Err(MotionError::Blocked {
                    what: "the plan",
                    detail: format!("at {t_s:.3} s {contact} (the servo loop would refuse it)"),
                });
            }
        }
        Ok(())
    }

    /// The speed limits and plan options of a class of segment.
    fn limits_for(&self, class: Carry) -> (SpeedLimits, PlanOptions) {
        let mut limits = self.cfg.limits;
        let mut options = self.cfg.plan_options;
        let cap = match class {
            Carry::Empty => return (limits, options),
            Carry::Holding => self.cfg.tuning.holding_max_rad_s,
            Carry::Gentle => {
                options.max_accel_rad_s2 = options.max_accel_rad_s2.min(SIDE_GRIP_MAX_ACCEL_RAD_S2);
                SIDE_GRIP_MAX_RAD_S
            }
            Carry::Lift => {
                // Above the configured loaded bound, never above the empty arm's.
                options.max_accel_rad_s2 = LIFT_MAX_ACCEL_RAD_S2
                    .max(options.max_accel_rad_s2)
                    .min(options.max_accel_empty_rad_s2);
                self.cfg.tuning.holding_max_rad_s
            }
        };
        for v in &mut limits.max_rad_s {
            *v = v.min(cap);
        }
        (limits, options)
    }
}

/// The plan and its end, if it fits one trajectory sample.
fn planned(plan: Plan, end_q: Joints) -> Result<Planned, MotionError> {
    if plan.knots().len() > MAX_KNOTS {
        return Err(MotionError::TooManyKnots {
            knots: plan.knots().len(),
            max: MAX_KNOTS,
        });
    }
    Ok(Planned { plan, end_q })
}
