//! Jogs and nudges as plans: where a request takes the arm, checked against the joint limits and
//! the reach, and the plan there at the operator's speed scale.
//!
//! The servo loop checks every plan again in full (speeds, accelerations, the arm's solids, the
//! lease); what is checked here is what the operator needs to hear about before anything is sent.

use kinematics::{Arm, JOINT_NAMES, JointLimit, Joints, ik};
use trajectory::{Plan, PlanOptions, SpeedLimits, Waypoint};

use super::command::{JogRequest, NudgeRequest, RequestError};

/// The largest joint change a nudge may take, rad: more is another IK branch, not a nudge.
pub const MAX_NUDGE_JOINT_RAD: f64 = 0.6;

/// The arm's model and the cell's limits, for planning moves.
#[derive(Debug, Clone)]
pub struct MotionModel {
    arm: Arm,
    speed: SpeedLimits,
    options: PlanOptions,
}

impl MotionModel {
    /// A model of `arm` with the cell's speed limits and plan options.
    pub fn new(arm: Arm, speed: SpeedLimits, options: PlanOptions) -> Self {
        Self {
            arm,
            speed,
            options,
        }
    }

    /// The arm.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    fn limits(&self) -> &[JointLimit; 6] {
        self.arm.limits()
    }

    /// Where jog `j` takes the arm from `present`.
    ///
    /// # Errors
    ///
    /// [`RequestError::JointLimit`] past the joint's limit.
    pub fn jog_target(&self, present: &Joints, j: &JogRequest) -> Result<Joints, RequestError> {
        let mut target = *present;
        let joint = j.joint.min(target.len() - 1);
        target[joint] += j.delta_deg.to_radians();
        let limit = self.limits()[joint];
        if !(limit.min_rad <= target[joint] && target[joint] <= limit.max_rad) {
            return Err(RequestError::JointLimit {
                joint,
                name: JOINT_NAMES[joint],
                target_deg: target[joint].to_degrees(),
                min_deg: limit.min_rad.to_degrees(),
                max_deg: limit.max_rad.to_degrees(),
            });
        }
        Ok(target)
    }

    /// Where nudge `n` takes the arm from `present`: the cup moved along the world axes, its
    /// orientation kept, the IK solution nearest to `present`.
    ///
    /// # Errors
    ///
    /// [`RequestError::Unreachable`] when no solution lies within the limits, or the nearest
    /// one is another branch (a joint more than [`MAX_NUDGE_JOINT_RAD`] away).
    pub fn nudge_target(&self, present: &Joints, n: &NudgeRequest) -> Result<Joints, RequestError> {
        let mut pose = self.arm.fk(present);
        pose.translation_mm.x += n.dx_mm;
        pose.translation_mm.y += n.dy_mm;
        pose.translation_mm.z += n.dz_mm;
        let t = pose.translation_mm;
        let unreachable = |reason: String| RequestError::Unreachable {
            x_mm: t.x,
            y_mm: t.y,
            z_mm: t.z,
            reason,
        };
        let solutions =
            ik::solve(&self.arm, &pose, present).map_err(|e| unreachable(e.to_string()))?;
        let Some(best) = solutions.as_slice().first().map(|s| s.q_rad) else {
            return Err(unreachable("no solution inside the joint limits".into()));
        };
        if let Some((joint, d)) = (0..best.len())
            .map(|j| (j, (best[j] - present[j]).abs()))
            .find(|(_, d)| *d > MAX_NUDGE_JOINT_RAD)
        {
            return Err(unreachable(format!(
                "the nearest solution turns joint {joint} ({}) by {:.1} deg, another branch of \
                 the arm: jog the joints instead",
                JOINT_NAMES[joint],
                d.to_degrees()
            )));
        }
        Ok(best)
    }

    /// Whether the cup can set a block of `block_mm` down at `(x_mm, y_mm)` on the board: a
    /// top-down pose on the block's top face, in any quarter turn, inside the joint limits.
    ///
    /// # Errors
    ///
    /// [`RequestError::OutOfReach`] with the IK's reason.
    pub fn reach_board(
        &self,
        present: &Joints,
        x_mm: f64,
        y_mm: f64,
        block_mm: f64,
    ) -> Result<(), RequestError> {
        let at = [x_mm, y_mm, block_mm];
        let mut last = String::from("no solution inside the joint limits");
        for pose in kinematics::grasp::top_down_quarter_turns(at, 0.0) {
            match ik::solve(&self.arm, &pose, present) {
                Ok(s) if !s.as_slice().is_empty() => return Ok(()),
                Ok(_) => {}
                Err(e) => last = e.to_string(),
            }
        }
        Err(RequestError::OutOfReach {
            x_mm,
            y_mm,
            reason: last,
        })
    }

    /// The plan from `present` to `target` at `speed_scale` of each joint's speed limit, the pump
    /// kept as it is.
    ///
    /// # Errors
    ///
    /// [`RequestError::Plan`] when the trajectory library refuses (a scale out of range).
    pub fn plan(
        &self,
        present: &Joints,
        target: &Joints,
        pump_on: bool,
        speed_scale: f64,
    ) -> Result<Plan, RequestError> {
        let start = Waypoint {
            q_rad: *present,
            pump_on,
        };
        let goal = Waypoint {
            q_rad: *target,
            pump_on,
        };
        self.plan_through(&start, &[goal], speed_scale)
    }

    /// The plan from `start` through `points` at `speed_scale` of each joint's speed limit; it
    /// must fit one trajectory sample.
    ///
    /// # Errors
    ///
    /// [`RequestError::Plan`] when the library refuses or the plan has more than
    /// [`shared_types::MAX_KNOTS`] knots.
    pub fn plan_through(
        &self,
        start: &Waypoint,
        points: &[Waypoint],
        speed_scale: f64,
    ) -> Result<Plan, RequestError> {
        super::command::check_speed_scale(speed_scale)?;
        let mut limits = self.speed;
        for v in &mut limits.max_rad_s {
            *v *= speed_scale;
        }
        let plan = Plan::through(start, points, &limits, &self.options).map_err(|e| {
            RequestError::Plan {
                reason: e.to_string(),
            }
        })?;
        if plan.knots().len() > shared_types::MAX_KNOTS {
            return Err(RequestError::Plan {
                reason: format!(
                    "{} knots (the pump's dwells add some): one plan holds {}; fewer waypoints",
                    plan.knots().len(),
                    shared_types::MAX_KNOTS
                ),
            });
        }
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> MotionModel {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
        let cell = rt_config::CellConfig::load(path).unwrap();
        MotionModel::new(
            cell.arm().clone(),
            *cell.speed_limits(),
            cell.plan_options(),
        )
    }

    const SOME_POSE: Joints = [0.2, 0.3, 0.8, 0.4, 0.1, 0.0];

    #[test]
    fn a_jog_moves_one_joint_within_its_limits() {
        let m = model();
        let target = m
            .jog_target(
                &SOME_POSE,
                &JogRequest {
                    joint: 2,
                    delta_deg: 10.0,
                },
            )
            .unwrap();
        assert!((target[2] - SOME_POSE[2] - 10f64.to_radians()).abs() < 1e-12);
        assert_eq!(target[0], SOME_POSE[0]);
        let mut near = SOME_POSE;
        near[2] = m.limits()[2].max_rad - 0.01;
        let e = m
            .jog_target(
                &near,
                &JogRequest {
                    joint: 2,
                    delta_deg: 5.0,
                },
            )
            .unwrap_err();
        assert!(
            e.to_string().starts_with("jog of joint 2 (elbow) to ")
                && e.to_string().contains("beyond its limits"),
            "{e}"
        );
    }

    #[test]
    fn a_place_on_the_board_is_checked_for_reach() {
        let m = model();
        m.reach_board(&SOME_POSE, 150.0, 100.0, 35.0).unwrap();
        let e = m
            .reach_board(&SOME_POSE, 700.0, 0.0, 35.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("place at (700.0, 0.0) mm: out of reach: "),
            "{e}"
        );
    }

    #[test]
    fn a_nudge_moves_the_cup_and_keeps_its_orientation() {
        let m = model();
        let n = NudgeRequest {
            dz_mm: 10.0,
            ..NudgeRequest::default()
        };
        let q = m.nudge_target(&SOME_POSE, &n).unwrap();
        let before = m.arm().fk(&SOME_POSE);
        let after = m.arm().fk(&q);
        let d = after.translation_mm - before.translation_mm;
        assert!(
            (d.z - 10.0).abs() < 1e-6 && d.x.abs() < 1e-6 && d.y.abs() < 1e-6,
            "{d:?}"
        );
        let far = NudgeRequest {
            dx_mm: 2000.0,
            ..NudgeRequest::default()
        };
        let e = m.nudge_target(&SOME_POSE, &far).unwrap_err();
        assert!(e.to_string().starts_with("nudge to ("), "{e}");
    }

    #[test]
    fn plans_are_slowed_by_the_scale_and_end_at_the_target() {
        let m = model();
        let mut target = SOME_POSE;
        target[0] += 0.3;
        let slow = m.plan(&SOME_POSE, &target, false, 0.1).unwrap();
        let fast = m.plan(&SOME_POSE, &target, false, 1.0).unwrap();
        assert!(slow.duration_s() > 2.0 * fast.duration_s());
        let end = slow.sample(slow.duration_s());
        assert!((end.q_rad[0] - target[0]).abs() < 1e-9);
        assert!(m.plan(&SOME_POSE, &target, false, 0.0).is_err());
    }
}
