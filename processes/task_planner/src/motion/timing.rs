//! Timing a route into a plan: at the speed limits, or gently where a side grip is carried.

use kinematics::Joints;
use shared_types::MAX_KNOTS;
use trajectory::{Knot, Plan, PlanOptions, Waypoint};

use super::{MotionPlanner, Planned, SIDE_GRIP_SPEED};
use crate::error::MotionError;

impl MotionPlanner<'_> {
    pub(super) fn finish(
        &self,
        q0: &Joints,
        pump_on: bool,
        route: Vec<Waypoint>,
    ) -> Result<Planned, MotionError> {
        let start = Waypoint {
            q_rad: *q0,
            pump_on,
        };
        let end_q = route.last().map_or(*q0, |w| w.q_rad);
        let plan = Plan::through(&start, &route, &self.cfg.limits, &self.cfg.plan_options)?;
        planned(plan, end_q)
    }

    /// Like [`finish`](Self::finish), with the waypoints in `slow` (a side grip's carry, which
    /// peels under a jerk) timed at [`SIDE_GRIP_SPEED`] of the speed limits and acceleration bound.
    pub(super) fn finish_gentle(
        &self,
        q0: &Joints,
        pump_on: bool,
        route: Vec<Waypoint>,
        slow: std::ops::Range<usize>,
    ) -> Result<Planned, MotionError> {
        if slow.is_empty() || route.is_empty() {
            return self.finish(q0, pump_on, route);
        }
        let mut gentle_limits = self.cfg.limits;
        for v in &mut gentle_limits.max_rad_s {
            *v *= SIDE_GRIP_SPEED;
        }
        let gentle_options = PlanOptions {
            max_accel_rad_s2: self.cfg.plan_options.max_accel_rad_s2 * SIDE_GRIP_SPEED,
            ..self.cfg.plan_options
        };
        let pieces = [
            (0..slow.start, &self.cfg.limits, &self.cfg.plan_options),
            (slow.clone(), &gentle_limits, &gentle_options),
            (
                slow.end..route.len(),
                &self.cfg.limits,
                &self.cfg.plan_options,
            ),
        ];
        let mut from = Waypoint {
            q_rad: *q0,
            pump_on,
        };
        let mut knots: Vec<Knot> = Vec::new();
        for (range, limits, options) in pieces {
            let Some(part) = route.get(range) else {
                continue;
            };
            if part.is_empty() {
                continue;
            }
            let plan = Plan::through(&from, part, limits, options)?;
            let offset_s = knots.last().map_or(0.0, |k| k.t_s);
            let skip = usize::from(!knots.is_empty());
            knots.extend(plan.knots().iter().skip(skip).map(|k| Knot {
                t_s: offset_s + k.t_s,
                ..*k
            }));
            if let Some(w) = part.last() {
                from = *w;
            }
        }
        let end_q = route.last().map_or(*q0, |w| w.q_rad);
        let plan = Plan::from_knots(&knots, self.cfg.plan_options.scaling)?;
        planned(plan, end_q)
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
