//! The lookahead sampler of seed III-C: turns a plan into Dynamixel goal/moving-speed commands.
//!
//! A Dynamixel tracks its goal position with a P controller whose output saturates at the commanded
//! moving speed. Streaming only `q(t)` as the goal makes it slow down at every setpoint (the error is
//! always small), so the arm stutters. Instead the goal is put `lookahead_s` ahead on the plan, far
//! enough that the P controller saturates, and the moving speed is the plan's own speed `|dq/dt(t)|`;
//! the servo then moves at the planned speed towards a point that keeps running ahead of it.

use crate::error::LookaheadError;
use crate::plan::Plan;
use crate::{JOINTS, Joints};

/// One servo command for all joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoCommand {
    /// Goal positions, radians.
    pub goal_rad: Joints,
    /// Moving speeds, rad/s; never zero (zero means full speed to a Dynamixel).
    pub speed_rad_s: Joints,
    /// Pump state.
    pub pump_on: bool,
}

/// The lookahead sampler's parameters, validated by [`Lookahead::new`].
///
/// The fields are private so that the invariant `0 < min ≤ max` cannot be bypassed: a zero moving
/// speed would send a joint at full speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lookahead {
    lookahead_s: f64,
    min_speed_rad_s: Joints,
    max_speed_rad_s: Joints,
}

impl Lookahead {
    /// Validates the parameters: `lookahead_s` finite and >= 0; per joint, `min_speed_rad_s` finite
    /// and > 0, `max_speed_rad_s` finite and >= the minimum.
    ///
    /// # Errors
    ///
    /// The first violation found, as a [`LookaheadError`] naming the joint and the value.
    ///
    /// ```
    /// use trajectory::{Lookahead, LookaheadError};
    ///
    /// assert!(Lookahead::new(0.1, [0.05; 6], [4.0; 6]).is_ok());
    /// assert_eq!(
    ///     Lookahead::new(0.1, [0.0; 6], [4.0; 6]),
    ///     Err(LookaheadError::BadMinSpeed { joint: 0, value_rad_s: 0.0 })
    /// );
    /// ```
    pub fn new(
        lookahead_s: f64,
        min_speed_rad_s: Joints,
        max_speed_rad_s: Joints,
    ) -> Result<Self, LookaheadError> {
        if !(lookahead_s.is_finite() && lookahead_s >= 0.0) {
            return Err(LookaheadError::BadLookahead {
                value_s: lookahead_s,
            });
        }
        for joint in 0..JOINTS {
            let (min_rad_s, max_rad_s) = (min_speed_rad_s[joint], max_speed_rad_s[joint]);
            if !(min_rad_s.is_finite() && min_rad_s > 0.0) {
                return Err(LookaheadError::BadMinSpeed {
                    joint,
                    value_rad_s: min_rad_s,
                });
            }
            if !max_rad_s.is_finite() {
                return Err(LookaheadError::BadMaxSpeed {
                    joint,
                    value_rad_s: max_rad_s,
                });
            }
            if min_rad_s > max_rad_s {
                return Err(LookaheadError::MinAboveMax {
                    joint,
                    min_rad_s,
                    max_rad_s,
                });
            }
        }
        Ok(Self {
            lookahead_s,
            min_speed_rad_s,
            max_speed_rad_s,
        })
    }

    /// How far ahead on the plan the goal is taken, seconds.
    #[must_use]
    pub const fn lookahead_s(&self) -> f64 {
        self.lookahead_s
    }

    /// The lowest moving speed ever commanded, per joint, rad/s.
    #[must_use]
    pub const fn min_speed_rad_s(&self) -> &Joints {
        &self.min_speed_rad_s
    }

    /// The highest moving speed ever commanded, per joint, rad/s.
    #[must_use]
    pub const fn max_speed_rad_s(&self) -> &Joints {
        &self.max_speed_rad_s
    }

    /// The command at `t_s` seconds into `plan`.
    ///
    /// `goal_rad` is the plan's position at `t_s + lookahead_s` (the last knot once that is past the
    /// end); `speed_rad_s` is `|dq/dt(t_s)|` clamped per joint to `[min, max]`; `pump_on` is the plan's
    /// flag at `t_s`, not at the lookahead time, so the pump switches when the arm is planned to be at
    /// the waypoint. Allocation-free; meant for the servo loop.
    ///
    /// ```
    /// use trajectory::{Knot, Lookahead, Plan, TimeScaling};
    ///
    /// let knots = [
    ///     Knot { t_s: 0.0, q_rad: [0.0; 6], pump_on: false },
    ///     Knot { t_s: 2.0, q_rad: [1.0; 6], pump_on: false },
    /// ];
    /// let plan = Plan::from_knots(&knots, TimeScaling::Cubic)?;
    /// let lookahead = Lookahead::new(0.5, [0.05; 6], [4.0; 6])?;
    ///
    /// let command = lookahead.command(&plan, 0.5);
    /// assert_eq!(command.goal_rad, plan.sample(1.0).q_rad);
    /// assert_eq!(command.speed_rad_s, plan.sample(0.5).qd_rad_s);
    /// // At rest the speed is the minimum, never 0 (0 would mean full speed).
    /// assert_eq!(lookahead.command(&plan, 0.0).speed_rad_s, [0.05; 6]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    #[must_use]
    pub fn command(&self, plan: &Plan, t_s: f64) -> ServoCommand {
        let now = plan.sample(t_s);
        // Past the end `sample` holds the last knot, so `t_s + lookahead_s` needs no clamping.
        let ahead = plan.sample(t_s + self.lookahead_s);
        let mut speed_rad_s = [0.0; JOINTS];
        for (joint, speed) in speed_rad_s.iter_mut().enumerate() {
            // `max` then `min` rather than `clamp`, which panics on NaN bounds; the bounds are
            // validated, and a NaN speed (impossible from a validated plan) would become `min`.
            *speed = now.qd_rad_s[joint]
                .abs()
                .max(self.min_speed_rad_s[joint])
                .min(self.max_speed_rad_s[joint]);
        }
        ServoCommand {
            goal_rad: ahead.q_rad,
            speed_rad_s,
            pump_on: now.pump_on,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Knot, TimeScaling};

    fn ramp(scaling: TimeScaling) -> Plan {
        let knots = [
            Knot {
                t_s: 0.0,
                q_rad: [0.0; JOINTS],
                pump_on: false,
            },
            Knot {
                t_s: 1.0,
                q_rad: [1.0, -1.0, 2.0, 0.0, 0.5, -0.5],
                pump_on: true,
            },
            Knot {
                t_s: 2.0,
                q_rad: [1.0, -1.0, 2.0, 0.0, 0.5, -0.5],
                pump_on: false,
            },
        ];
        Plan::from_knots(&knots, scaling).expect("valid knots")
    }

    fn lookahead(lookahead_s: f64) -> Lookahead {
        Lookahead::new(lookahead_s, [0.1; JOINTS], [1.8; JOINTS]).expect("valid parameters")
    }

    #[test]
    fn goal_is_the_plan_ahead_and_clamped_at_the_end() {
        let plan = ramp(TimeScaling::Cubic);
        let sampler = lookahead(0.25);
        assert_eq!(
            sampler.command(&plan, 0.5).goal_rad,
            plan.sample(0.75).q_rad
        );
        assert_eq!(sampler.command(&plan, 1.9).goal_rad, plan.knots()[2].q_rad);
        assert_eq!(sampler.command(&plan, 10.0).goal_rad, plan.knots()[2].q_rad);
    }

    #[test]
    fn zero_lookahead_streams_the_plan_itself() {
        let plan = ramp(TimeScaling::Quintic);
        let command = lookahead(0.0).command(&plan, 0.3);
        assert_eq!(command.goal_rad, plan.sample(0.3).q_rad);
    }

    #[test]
    fn speed_is_the_plan_speed_clamped_per_joint() {
        let plan = ramp(TimeScaling::Cubic);
        // Mid-segment speeds are 1.5 · |Δq| / 1 s = [1.5, 1.5, 3.0, 0.0, 0.75, 0.75].
        let command = lookahead(0.1).command(&plan, 0.5);
        assert_eq!(command.speed_rad_s, [1.5, 1.5, 1.8, 0.1, 0.75, 0.75]);
    }

    #[test]
    fn speed_is_the_minimum_at_rest() {
        let plan = ramp(TimeScaling::Cubic);
        let sampler = lookahead(0.1);
        for t_s in [-1.0, 0.0, 1.0, 1.5, 2.0, 3.0] {
            assert_eq!(
                sampler.command(&plan, t_s).speed_rad_s,
                [0.1; JOINTS],
                "t = {t_s}"
            );
        }
    }

    #[test]
    fn pump_follows_the_present_not_the_lookahead_point() {
        let plan = ramp(TimeScaling::Linear);
        let sampler = lookahead(0.5);
        assert!(!sampler.command(&plan, 0.9).pump_on);
        assert!(sampler.command(&plan, 1.0).pump_on);
        assert!(sampler.command(&plan, 1.9).pump_on);
        assert!(!sampler.command(&plan, 2.0).pump_on);
    }

    #[test]
    fn accessors_return_the_parameters() {
        let sampler = lookahead(0.2);
        assert_eq!(sampler.lookahead_s(), 0.2);
        assert_eq!(sampler.min_speed_rad_s(), &[0.1; JOINTS]);
        assert_eq!(sampler.max_speed_rad_s(), &[1.8; JOINTS]);
    }

    #[test]
    fn new_rejects_bad_lookahead() {
        for value_s in [-0.1, f64::NAN, f64::INFINITY] {
            let error = Lookahead::new(value_s, [0.1; JOINTS], [1.0; JOINTS]);
            assert!(
                matches!(error, Err(LookaheadError::BadLookahead { value_s: v }) if v.to_bits() == value_s.to_bits()),
                "{error:?}"
            );
        }
    }

    #[test]
    fn new_rejects_zero_negative_or_non_finite_min_speed() {
        for value in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            let mut min = [0.1; JOINTS];
            min[3] = value;
            let error = Lookahead::new(0.1, min, [1.0; JOINTS]);
            assert!(
                matches!(error, Err(LookaheadError::BadMinSpeed { joint: 3, .. })),
                "{error:?}"
            );
        }
    }

    #[test]
    fn new_rejects_non_finite_max_speed() {
        let mut max = [1.0; JOINTS];
        max[5] = f64::INFINITY;
        assert_eq!(
            Lookahead::new(0.1, [0.1; JOINTS], max),
            Err(LookaheadError::BadMaxSpeed {
                joint: 5,
                value_rad_s: f64::INFINITY
            })
        );
    }

    #[test]
    fn new_rejects_min_above_max() {
        let mut max = [1.0; JOINTS];
        max[2] = 0.05;
        let error = Lookahead::new(0.1, [0.1; JOINTS], max);
        assert_eq!(
            error,
            Err(LookaheadError::MinAboveMax {
                joint: 2,
                min_rad_s: 0.1,
                max_rad_s: 0.05
            })
        );
        let message = error.unwrap_err().to_string();
        assert!(message.contains("joint 2"), "{message}");
    }

    #[test]
    fn min_equal_to_max_is_a_constant_speed() {
        let sampler =
            Lookahead::new(0.1, [0.5; JOINTS], [0.5; JOINTS]).expect("min = max is valid");
        let command = sampler.command(&ramp(TimeScaling::Cubic), 0.5);
        assert_eq!(command.speed_rad_s, [0.5; JOINTS]);
    }
}
