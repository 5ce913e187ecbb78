//! The least time the servos can take between two poses along the straight joint path, from
//! rest to rest: time-optimal path parameterisation on a grid of the path (the phase plane
//! `(s, ṡ²)`, a forward pass at the largest path acceleration and a backward pass at the least,
//! each under the speed limit curve), with the whole model of [`TorqueModel`]: the mass matrix,
//! gravity, Coriolis, the rotors, friction and the torque-speed line at the firmware's largest
//! duty (not the planner's design share of it). It is what the task's lower bound
//! (`crate::bound`) charges each transfer.
//!
//! On the path `q(s) = qa + s Δ` a joint's torque is `A u + g + h1 x` with `u = s̈`,
//! `x = ṡ²`, `A = M Δ + armature Δ` and `h1` the Coriolis torque at `qd = Δ` (it grows with
//! the square of the speed); its duty adds `Δ √x / w0` and friction. Each joint's duty within
//! `±max_duty` bounds `u` from both sides at each `(s, x)`.

use kinematics::{JOINTS, Joints};

use super::{MAX_DUTY, TorqueModel};

/// Grid intervals along the path.
const STEPS: usize = 100;
/// Bisections for the speed limit curve.
const BISECTIONS: usize = 40;

/// One grid point's dynamics along the path.
struct Point {
    /// `A_j`: torque per unit path acceleration.
    a: Joints,
    /// Gravity torque.
    g: Joints,
    /// Coriolis torque per unit `x`.
    h1: Joints,
}

impl TorqueModel {
    /// The least time from `qa` to `qb` at rest at both ends, along the straight joint path, s
    /// (`loaded`: a block on the cup). 0 for no move.
    pub fn fastest_s(&self, qa: &Joints, qb: &Joints, loaded: bool) -> f64 {
        let delta: Joints = core::array::from_fn(|j| qb[j] - qa[j]);
        if delta.iter().all(|d| d.abs() < 1e-12) {
            return 0.0;
        }
        let mut inertia = self.inertia.clone();
        inertia.set_payload(loaded.then_some(self.block));
        let points: Vec<Point> = (0..=STEPS)
            .map(|i| {
                let s = i as f64 / STEPS as f64;
                let q: Joints = core::array::from_fn(|j| qa[j] + s * delta[j]);
                let t = inertia.terms(&q, &delta);
                Point {
                    a: core::array::from_fn(|j| {
                        let inertial: f64 =
                            (0..JOINTS).map(|c| t.mass_kg_m2[j][c] * delta[c]).sum();
                        inertial + self.motors[j].armature_kg_m2 * delta[j]
                    }),
                    g: t.gravity_nm,
                    h1: t.bias_nm,
                }
            })
            .collect();
        let x_limit: Vec<f64> = points.iter().map(|p| self.speed_limit(&delta, p)).collect();
        let ds = 1.0 / STEPS as f64;
        // Forward: as hard as the motors allow from rest.
        let mut x = vec![0.0; STEPS + 1];
        for i in 0..STEPS {
            let up = self
                .accel_bounds(&delta, &points[i], x[i])
                .map_or(0.0, |(_, hi)| hi);
            x[i + 1] = (x[i] + 2.0 * ds * up).clamp(0.0, x_limit[i + 1]);
        }
        // Backward: able to stop at the end.
        x[STEPS] = 0.0;
        for i in (0..STEPS).rev() {
            let down = self
                .accel_bounds(&delta, &points[i + 1], x[i + 1])
                .map_or(0.0, |(lo, _)| lo);
            x[i] = x[i].min((x[i + 1] - 2.0 * ds * down).max(0.0));
        }
        (0..STEPS)
            .map(|i| {
                let v = x[i].sqrt() + x[i + 1].sqrt();
                if v > 0.0 { 2.0 * ds / v } else { f64::INFINITY }
            })
            .sum()
    }

    /// The path accelerations `(least, largest)` every joint's duty allows at `x = ṡ²`, or
    /// `None` where none does.
    fn accel_bounds(&self, delta: &Joints, p: &Point, x: f64) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let rate = x.max(0.0).sqrt();
        for (j, (m, d)) in self.motors.iter().zip(delta).enumerate() {
            let a = p.a[j];
            if a.abs() < 1e-12 {
                // Not driven along the path: it only holds its load, which no timing changes
                // (as in `TorqueModel::fit`, gravity alone is left as it is).
                continue;
            }
            let moving = m.duty_for(0.0, d * rate);
            let rest = p.g[j] + p.h1[j] * x;
            // duty = (A u + rest) / tau_stall + moving, within +-MAX_DUTY.
            let tau_lo = m.stall_torque_nm * (-MAX_DUTY - moving) - rest;
            let tau_hi = m.stall_torque_nm * (MAX_DUTY - moving) - rest;
            let (l, h) = if a > 0.0 {
                (tau_lo / a, tau_hi / a)
            } else {
                (tau_hi / a, tau_lo / a)
            };
            lo = lo.max(l);
            hi = hi.min(h);
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// The largest `x = ṡ²` at which some path acceleration is allowed at `p`.
    fn speed_limit(&self, delta: &Joints, p: &Point) -> f64 {
        if self.accel_bounds(delta, p, 0.0).is_none() {
            return 0.0;
        }
        // No joint turns faster than twice its motor's ideal speed (back-driven by gravity at
        // the most), which bounds the search.
        let fastest = (0..JOINTS)
            .filter(|&j| delta[j].abs() > 1e-12)
            .map(|j| 2.0 * self.motors[j].ideal_speed_rad_s() / delta[j].abs())
            .fold(f64::INFINITY, f64::min);
        let (mut ok, mut bad) = (0.0, fastest * fastest);
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (ok + bad);
            if self.accel_bounds(delta, p, mid).is_some() {
                ok = mid;
            } else {
                bad = mid;
            }
        }
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::MODELS;
    use super::*;
    use dynamixel::model::Model;
    use dynamixel::motor::MotorSpec;
    use kinematics::Arm;

    fn model() -> TorqueModel {
        TorqueModel::new(Arm::rexarm(), MODELS, 0.025, 35.0)
    }

    #[test]
    fn a_long_base_swing_is_ruled_by_the_motor_speed() {
        // The base turns about the vertical: no gravity; a long swing cruises near the motor's
        // speed at full duty less friction.
        let m = model();
        let a = [0.0; JOINTS];
        let b = [3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let t = m.fastest_s(&a, &b, false);
        let spec = MotorSpec::of(Model::Mx28);
        let cruise_s = 3.0 / (MAX_DUTY * spec.ideal_speed_rad_s());
        assert!(t > cruise_s && t < 1.25 * cruise_s, "{t} vs {cruise_s}");
    }

    #[test]
    fn farther_is_longer_a_load_is_never_faster_and_no_move_takes_no_time() {
        let m = model();
        let a = [0.2, 0.3, -0.4, 0.1, 0.5, 0.0];
        let near = [0.4, 0.6, -0.2, 0.1, 0.3, 0.2];
        let far = [1.4, 1.2, 0.6, -0.5, -0.4, 1.0];
        let t_near = m.fastest_s(&a, &near, false);
        let t_far = m.fastest_s(&a, &far, false);
        assert!(t_near > 0.0 && t_far > t_near, "{t_near} {t_far}");
        assert!(m.fastest_s(&a, &far, true) >= t_far);
        assert_eq!(m.fastest_s(&a, &a, false), 0.0);
        // The same either way along the path (within the grid's error).
        let back = m.fastest_s(&far, &a, false);
        assert!((back - t_far).abs() < 0.1 * t_far, "{back} vs {t_far}");
    }

    #[test]
    fn the_fastest_move_beats_the_plan_the_torque_fit_accepts() {
        // The planner's fit keeps a share of the duty back for the feedback, and a cubic is no
        // bang-bang: its plan of the same move is slower than the bound.
        use trajectory::{Knot, Plan, TimeScaling};
        let m = model();
        let a = [0.0, 0.2, 0.3, 0.0, 0.0, 0.0];
        let b = [1.2, 1.4, -0.4, 0.3, 0.2, 0.0];
        let knot = |t_s, q_rad| Knot {
            t_s,
            q_rad,
            pump_on: false,
            ramp_s: 0.0,
        };
        let plan = Plan::from_knots(&[knot(0.0, a), knot(0.2, b)], TimeScaling::Cubic).unwrap();
        let fitted = m.fit(&plan).unwrap().duration_s();
        let fastest = m.fastest_s(&a, &b, false);
        assert!(fastest < fitted, "{fastest} vs {fitted}");
        assert!(fastest > 0.2, "{fastest}: faster than the motors turn");
    }
}
