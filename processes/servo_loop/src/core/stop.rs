//! The smooth stop: the plan being followed is slowed to rest along its own path.
//!
//! The path is the one the checker passed, so a stop never leaves it for somewhere unchecked:
//! the plan's clock runs at a rate `s` that falls from 1 to 0 at `1 / stop_s` a second, where
//! `stop_s` is the plan's fastest joint speed over the stop's acceleration bound (the pump-on
//! bound while the cup holds something, so a stop does not peel the block). A joint then moves at
//! `s · q'(τ)` and accelerates at `s² q''(τ) + ṡ q'(τ)`: the plan's own acceleration, scaled
//! down, plus at most the stop's bound. The follower's setpoint runs `s` lookaheads ahead, so it
//! comes to rest where the arm does. At `s = 0` the arm holds there, torque on.

use trajectory::Joints;

use super::Core;
use crate::JOINTS;

/// A stop in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Stopping {
    /// The plan's time reached, s.
    pub tau_s: f64,
    /// The rate the plan's clock runs at, 1 down to 0.
    pub rate: f64,
    /// How fast the rate falls, 1/s.
    pub fall_per_s: f64,
    /// When the last step ran, ns.
    pub last_ns: u64,
}

impl Core {
    /// Starts a smooth stop of the plan being followed (nothing to do without one).
    pub(super) fn start_stop(&mut self) {
        if !self.plan_active || self.stop.is_some() {
            return;
        }
        let now_ns = self.last_step_ns;
        let tau_s = now_ns.saturating_sub(self.plan_start_ns) as f64 / 1e9;
        let bound = if self.pump_target {
            self.cfg.stop_accel_pump_on_rad_s2
        } else {
            self.cfg.limits.max_accel_rad_s2
        };
        let segments = self.plan.knots().len().saturating_sub(1);
        let fastest_rad_s = (0..segments)
            .filter_map(|s| self.plan.peak_speed_rad_s(s))
            .flat_map(|v| v.into_iter())
            .fold(0.0, f64::max);
        let stop_s = fastest_rad_s / bound;
        if !(stop_s.is_finite() && stop_s > self.cfg.period_ns as f64 / 1e9) {
            // Already (nearly) at rest: hold where the setpoint is now.
            self.hold_rad = self.plan.sample(tau_s).q_rad;
            self.drop_plan();
            return;
        }
        self.stop = Some(Stopping {
            tau_s,
            rate: 1.0,
            fall_per_s: 1.0 / stop_s,
            last_ns: now_ns,
        });
    }

    /// This cycle's goal and speed while stopping; the plan is dropped (holding) at rest.
    pub(super) fn command_stopping(&mut self, now_ns: u64, mut stop: Stopping) -> (Joints, Joints) {
        let dt_s = now_ns.saturating_sub(stop.last_ns) as f64 / 1e9;
        let new_rate = (stop.rate - stop.fall_per_s * dt_s).max(0.0);
        // The clock advances at the mean rate over the step.
        stop.tau_s += 0.5 * (stop.rate + new_rate) * dt_s;
        stop.rate = new_rate;
        stop.last_ns = now_ns;
        let lookahead_s = self.cfg.lookahead.lookahead_s();
        let now = self.plan.sample(stop.tau_s);
        let ahead = self.plan.sample(stop.tau_s + stop.rate * lookahead_s);
        self.pump_target = now.pump_on;
        let speed: Joints = core::array::from_fn(|j| now.qd_rad_s[j].abs() * stop.rate);
        let speed = self
            .cfg
            .lookahead
            .catch_up_rad_s(&ahead.q_rad, &self.position_rad, &speed);
        if stop.rate <= 0.0 {
            self.hold_rad = ahead.q_rad;
            self.drop_plan();
        } else {
            self.stop = Some(stop);
        }
        (ahead.q_rad, speed)
    }

    /// The velocity the arm is being commanded now (the reference, not the reading), rad/s.
    pub(super) fn commanded_velocity_rad_s(&self) -> Joints {
        if !self.plan_active {
            return [0.0; JOINTS];
        }
        match self.stop {
            Some(stop) => {
                let qd = self.plan.sample(stop.tau_s).qd_rad_s;
                core::array::from_fn(|j| qd[j] * stop.rate)
            }
            None => {
                let t_s = self.last_step_ns.saturating_sub(self.plan_start_ns) as f64 / 1e9;
                self.plan.sample(t_s).qd_rad_s
            }
        }
    }

    /// The plan's time now, ns (the stop's slowed clock while stopping).
    pub(super) fn plan_time_ns(&self, now_ns: u64) -> u64 {
        match self.stop {
            Some(stop) => (stop.tau_s * 1e9) as u64,
            None => now_ns.saturating_sub(self.plan_start_ns),
        }
    }
}
