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
    ///     Knot { t_s: 0.0, q_rad: [0.0; 6], pump_on: false, ramp_s: 0.0 },
    ///     Knot { t_s: 2.0, q_rad: [1.0; 6], pump_on: false, ramp_s: 0.0 },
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

impl Lookahead {
    /// [`command`](Self::command), with the moving speed raised where the arm has fallen behind:
    /// per joint at least `|goal - present| / lookahead_s` (still clamped to `[min, max]`), the
    /// speed that would close the gap to the goal in one lookahead.
    ///
    /// Following the plan's own speed alone, a servo that lags (the P controller needs an error to
    /// move, and the bus reads and writes each take a cycle) never makes the lag up: near a stop the
    /// plan's speed falls to the minimum while the servo is still short of the goal, and it crawls
    /// the rest of the way. On time, `|goal - present|` is the distance the plan covers in the next
    /// lookahead: at constant or falling speed that is at most the plan's speed times the
    /// lookahead, so nothing changes; while the plan accelerates it is the mean speed over the next
    /// lookahead, a little above the present one (and never above the speed at the window's end),
    /// which starts the servo a step ahead of the plan's ramp. Past the plan's end it is what
    /// closes the last gap. With a lookahead of 0 it is
    /// [`command`](Self::command). `present_rad` is the latest reading of each joint.
    ///
    /// The gap to the goal, not the lag behind the plan's present position, is the measure: the
    /// readings come round robin, one joint a cycle, so a lag measured against the plan's present
    /// position saws by the distance a joint moves between its readings, and a speed fed back
    /// from it shakes the cup at that rate (`eval stack` dropped blocks by the dozen). Against
    /// the gap of a whole lookahead the same saw is a small share, and only matters where the
    /// arm has fallen behind by more than it. Taking the window's surplus off while the plan
    /// speeds up (so a move from rest starts from rest) was tried too and dropped blocks by the
    /// dozen: the servo then falls behind on every ramp and the catch-up comes mid-move.
    ///
    /// ```
    /// use trajectory::{Knot, Lookahead, Plan, TimeScaling};
    ///
    /// let knots = [
    ///     Knot { t_s: 0.0, q_rad: [0.0; 6], pump_on: false, ramp_s: 0.0 },
    ///     Knot { t_s: 1.0, q_rad: [1.0; 6], pump_on: false, ramp_s: 0.0 },
    /// ];
    /// let plan = Plan::from_knots(&knots, TimeScaling::Cubic)?;
    /// let lookahead = Lookahead::new(0.1, [0.05; 6], [4.0; 6])?;
    ///
    /// // Past the end, 0.2 rad short of the last knot: 2 rad/s, not the minimum.
    /// let late = lookahead.command_toward(&plan, 1.0, &[0.8; 6]);
    /// assert!(late.speed_rad_s.iter().all(|v| (v - 2.0).abs() < 1e-9));
    /// // On time it is the plain command.
    /// let on_time = plan.sample(0.5).q_rad;
    /// let lag_free = lookahead.command_toward(&plan, 0.5, &on_time);
    /// assert_eq!(lag_free.goal_rad, lookahead.command(&plan, 0.5).goal_rad);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    #[must_use]
    pub fn command_toward(&self, plan: &Plan, t_s: f64, present_rad: &Joints) -> ServoCommand {
        let mut command = self.command(plan, t_s);
        command.speed_rad_s =
            self.catch_up_rad_s(&command.goal_rad, present_rad, &command.speed_rad_s);
        command
    }

    /// `speed_rad_s` raised per joint to `|goal - present| / lookahead_s` and clamped to
    /// `[min, max]` (unchanged with a lookahead of 0): the moving speed toward a goal held still,
    /// as at the end of a plan.
    #[must_use]
    pub fn catch_up_rad_s(
        &self,
        goal_rad: &Joints,
        present_rad: &Joints,
        speed_rad_s: &Joints,
    ) -> Joints {
        let mut out = *speed_rad_s;
        if self.lookahead_s <= 0.0 {
            return out;
        }
        for (joint, speed) in out.iter_mut().enumerate() {
            let gap_rad_s = (goal_rad[joint] - present_rad[joint]).abs() / self.lookahead_s;
            // NaN (a bad reading) keeps the plan's speed: `max` ignores it.
            *speed = speed
                .max(gap_rad_s)
                .max(self.min_speed_rad_s[joint])
                .min(self.max_speed_rad_s[joint]);
        }
        out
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
                ramp_s: 0.0,
            },
            Knot {
                t_s: 1.0,
                q_rad: [1.0, -1.0, 2.0, 0.0, 0.5, -0.5],
                pump_on: true,
                ramp_s: 0.0,
            },
            Knot {
                t_s: 2.0,
                q_rad: [1.0, -1.0, 2.0, 0.0, 0.5, -0.5],
                pump_on: false,
                ramp_s: 0.0,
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

    /// A single trapezoid move of 1 rad on joint 0 (and -0.5 rad on joint 1) at 1 rad/s and
    /// 2 rad/s²: 0.5 s ramps and 0.5 s of cruise.
    fn trapezoid() -> Plan {
        let start = crate::Waypoint {
            q_rad: [0.0; JOINTS],
            pump_on: false,
        };
        let goal = crate::Waypoint {
            q_rad: [1.0, -0.5, 0.0, 0.0, 0.0, 0.0],
            pump_on: false,
        };
        let options = crate::PlanOptions {
            scaling: TimeScaling::Trapezoid,
            max_accel_rad_s2: 2.0,
            max_accel_empty_rad_s2: 2.0,
            ..crate::PlanOptions::default()
        };
        let limits = crate::SpeedLimits::new([1.0; JOINTS]).expect("valid limits");
        let plan = Plan::through(&start, &[goal], &limits, &options).expect("valid plan");
        assert_eq!(plan.duration_s(), 1.5);
        assert_eq!(plan.knots()[0].ramp_s, 0.5);
        plan
    }

    #[test]
    fn command_toward_on_time_is_the_command_on_the_cruise_and_the_deceleration() {
        let plan = trapezoid();
        let sampler = lookahead(0.1);
        // Cruise 0.5 .. 1.0 s (the window [t, t + 0.1] inside it), then the deceleration and the
        // end: the distance to the goal over one lookahead is at most the present speed.
        for t_s in [0.5, 0.6, 0.75, 0.9, 1.0, 1.2, 1.45, 1.5, 2.0] {
            let on_time = plan.sample(t_s).q_rad;
            let plain = sampler.command(&plan, t_s);
            let toward = sampler.command_toward(&plan, t_s, &on_time);
            assert_eq!(toward.goal_rad, plain.goal_rad, "t = {t_s}");
            assert_eq!(toward.pump_on, plain.pump_on, "t = {t_s}");
            for joint in 0..JOINTS {
                let (a, b) = (toward.speed_rad_s[joint], plain.speed_rad_s[joint]);
                assert!(
                    (a - b).abs() <= 1e-12 * b,
                    "t = {t_s} joint {joint}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn command_toward_on_time_while_accelerating_is_the_mean_speed_of_the_window() {
        // On the ramp the goal one lookahead ahead is further than the present speed covers: the
        // speed becomes the mean over the window, between the speeds at its two ends.
        let plan = trapezoid();
        let sampler = lookahead(0.1);
        for t_s in [0.0, 0.1, 0.25, 0.39] {
            let on_time = plan.sample(t_s).q_rad;
            let toward = sampler.command_toward(&plan, t_s, &on_time);
            let (now, then) = (plan.sample(t_s), plan.sample(t_s + 0.1));
            for joint in 0..2 {
                let mean = (then.q_rad[joint] - now.q_rad[joint]).abs() / 0.1;
                let speed = toward.speed_rad_s[joint];
                assert_eq!(speed, mean.max(0.1), "t = {t_s} joint {joint}");
                assert!(
                    speed >= now.qd_rad_s[joint].abs(),
                    "t = {t_s} joint {joint}"
                );
                assert!(speed <= then.qd_rad_s[joint].abs().max(0.1), "t = {t_s}");
            }
        }
    }

    #[test]
    fn command_toward_late_raises_the_speed_to_close_the_gap() {
        let plan = ramp(TimeScaling::Cubic);
        let sampler = lookahead(0.25);
        // Past the end, with the goal the last knot [1, -1, 2, 0, 0.5, -0.5].
        let present = [0.9, -0.8, 1.0, 0.0, 0.5, -0.49];
        let command = sampler.command_toward(&plan, 2.5, &present);
        assert_eq!(command.goal_rad, plan.knots()[2].q_rad);
        let expected = [0.4, 0.8, 1.8, 0.1, 0.1, 0.1];
        for (joint, (speed, want)) in command.speed_rad_s.iter().zip(expected).enumerate() {
            assert!((speed - want).abs() < 1e-12, "joint {joint}: {speed}");
        }
        // Behind mid-move: the plan's speed is kept where it is the larger.
        let on_time = plan.sample(0.5);
        let mut behind = on_time.q_rad;
        behind[0] -= 0.3;
        let plain = sampler.command(&plan, 0.5);
        let command = sampler.command_toward(&plan, 0.5, &behind);
        let gap = (plain.goal_rad[0] - behind[0]) / 0.25;
        assert!(gap > plain.speed_rad_s[0]);
        assert!((command.speed_rad_s[0] - gap.min(1.8)).abs() < 1e-12);
        assert_eq!(command.speed_rad_s[1..], plain.speed_rad_s[1..]);
    }

    #[test]
    fn command_toward_clamps_to_the_maximum_and_counts_overshoot() {
        let plan = ramp(TimeScaling::Quintic);
        let sampler = lookahead(0.1);
        let goal = plan.knots()[2].q_rad;
        // Far behind: every joint capped at 1.8 rad/s. Past the goal: the gap counts the same.
        let far: Joints = std::array::from_fn(|joint| goal[joint] - 3.0);
        let over: Joints = std::array::from_fn(|joint| goal[joint] + 0.05);
        assert_eq!(
            sampler.command_toward(&plan, 3.0, &far).speed_rad_s,
            [1.8; JOINTS]
        );
        for speed in sampler.command_toward(&plan, 3.0, &over).speed_rad_s {
            assert!((speed - 0.5).abs() < 1e-12, "{speed}");
        }
        // At the goal: the minimum, as `command` gives.
        assert_eq!(
            sampler.command_toward(&plan, 3.0, &goal).speed_rad_s,
            [0.1; JOINTS]
        );
    }

    #[test]
    fn command_toward_with_no_lookahead_is_the_command() {
        let sampler = lookahead(0.0);
        for scaling in TimeScaling::ALL {
            let plan = ramp(scaling);
            for t_s in [0.0, 0.3, 0.5, 1.2, 3.0] {
                let far = [5.0, -5.0, 5.0, -5.0, 5.0, -5.0];
                assert_eq!(
                    sampler.command_toward(&plan, t_s, &far),
                    sampler.command(&plan, t_s),
                    "{scaling} t = {t_s}"
                );
            }
        }
        let speed = [0.3; JOINTS];
        assert_eq!(
            sampler.catch_up_rad_s(&[1.0; JOINTS], &[0.0; JOINTS], &speed),
            speed
        );
    }

    #[test]
    fn a_nan_reading_keeps_the_plan_speed() {
        let plan = ramp(TimeScaling::Cubic);
        let sampler = lookahead(0.25);
        let mut present = plan.knots()[2].q_rad.map(|q| q - 0.2);
        present[0] = f64::NAN;
        present[4] = f64::INFINITY;
        let plain = sampler.command(&plan, 0.5);
        let command = sampler.command_toward(&plan, 0.5, &present);
        // Mid-move joint 0 runs at 1.5 rad/s, below the 1.8 maximum: kept as it is.
        assert_eq!(plain.speed_rad_s[0], 1.5);
        assert_eq!(command.speed_rad_s[0], 1.5);
        // An infinite reading is an infinite gap: the maximum, never more.
        assert_eq!(command.speed_rad_s[4], 1.8);
        for speed in command.speed_rad_s {
            assert!(speed.is_finite() && (0.1..=1.8).contains(&speed), "{speed}");
        }
        // Past the end, a NaN joint stays at the minimum (the plan is at rest there).
        let late = sampler.command_toward(&plan, 5.0, &present);
        assert_eq!(late.speed_rad_s[0], 0.1);
    }

    #[test]
    fn catch_up_is_the_gap_over_the_lookahead_within_min_and_max() {
        let sampler = lookahead(0.5);
        let goal = [1.0, 1.0, 1.0, 1.0, -1.0, 0.0];
        let present = [0.9, 0.0, 1.0, 1.02, -0.7, 10.0];
        let speed = [0.3, 0.3, 0.3, 0.01, 0.3, 0.3];
        let out = sampler.catch_up_rad_s(&goal, &present, &speed);
        // 0.2 < 0.3 keeps 0.3; 2.0 capped to 1.8; 0 keeps 0.3; below min raised to 0.1;
        // 0.6; 20 capped.
        let expected = [0.3, 1.8, 0.3, 0.1, 0.6, 1.8];
        for joint in 0..JOINTS {
            assert!(
                (out[joint] - expected[joint]).abs() < 1e-12,
                "joint {joint}: {} vs {}",
                out[joint],
                expected[joint]
            );
        }
    }
}
