//! Plans the servos can follow: each segment slowed, if it must be, until the duty every joint
//! needs along it stays within a share of what its firmware can give.
//!
//! The duty a joint needs is the virtual cell's model of it (and the servo loop's feed-forward):
//! `(g + h + (M + Ja) qdd) / tau_stall + qd / w0 + friction / tau_stall`, from
//! `kinematics::dynamics` (the arm's point masses, a block on the cup while the pump runs) and
//! `dynamixel::motor` (the e-Manual's torque-speed line, the rotors, friction). Slowing a segment
//! by `k` divides its speeds by `k` and its accelerations and Coriolis torques by `k^2`, so the
//! least `k >= 1` that fits is found by bisection on samples of the segment. Gravity alone never
//! shrinks with `k`: a pose whose weight needs more than the cap is left as it is (the cap is a
//! share of the whole duty, so that leaves the feedback its room anyway).

use dynamixel::model::Model;
use dynamixel::motor::MotorSpec;
use kinematics::dynamics::ArmInertia;
use kinematics::{Arm, JOINTS, Joints};
use trajectory::{Knot, Plan, PlanError};

mod fastest;

/// The share of the firmware's largest duty (the MX series' 96.25 %) a plan may ask of a joint:
/// the rest is the servo's feedback's, to correct what the model misses. A design margin.
pub const DUTY_SHARE: f64 = 0.75;
/// Largest duty of the drives (BAM's MX figure; the AX-12A's is full duty, taken as the same).
const MAX_DUTY: f64 = 0.9625;
/// Samples per segment.
const SAMPLES: usize = 24;
/// Step of the acceleration's central difference, s.
const H_S: f64 = 2e-3;
/// Slowest a segment is made, times its planned duration.
const MAX_STRETCH: f64 = 4.0;

/// The arm's dynamics and motors, for the plans' torque check.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueModel {
    inertia: ArmInertia,
    motors: [MotorSpec; JOINTS],
    /// A held block: kg and its centre past the cup face, mm.
    block: (f64, f64),
}

impl TorqueModel {
    /// The model of `arm` on servos `models`, carrying blocks of `block_kg` and `block_size_mm`.
    pub fn new(arm: Arm, models: [Model; JOINTS], block_kg: f64, block_size_mm: f64) -> Self {
        Self {
            inertia: ArmInertia::rexarm(arm),
            motors: models.map(MotorSpec::of),
            block: (block_kg, block_size_mm / 2.0),
        }
    }

    /// The largest duty any joint needs at `(q, qd, qdd)`, as a share of the cap
    /// `DUTY_SHARE * MAX_DUTY` (<= 1 fits): the check [`stretch`](Self::stretch) makes,
    /// computed whole, for the tests.
    #[cfg(test)]
    fn load(&self, inertia: &ArmInertia, q: &Joints, qd: &Joints, qdd: &Joints) -> f64 {
        let t = inertia.terms(q, qd);
        let torques = t.joint_torques_nm(qdd, &self.motors.map(|m| m.armature_kg_m2));
        let cap = DUTY_SHARE * MAX_DUTY;
        (0..JOINTS)
            .map(|j| self.motors[j].duty_for(torques[j], qd[j]).abs() / cap)
            .fold(0.0, f64::max)
    }

    /// The least stretch of the segment from `a` to `b` of `plan` that keeps every sample within
    /// the cap (1 when it already fits or when gravity alone does not).
    fn stretch(&self, plan: &Plan, a: &Knot, b: &Knot) -> f64 {
        let mut inertia = self.inertia.clone();
        inertia.set_payload(a.pump_on.then_some(self.block));
        let span = b.t_s - a.t_s;
        if span <= 0.0 || a.q_rad == b.q_rad {
            return 1.0;
        }
        // Per sample, once: the gravity torque `g` and the rest at the planned timing,
        // `h + (M + Ja) qdd`, which slowing by `k` divides by `k^2` (h is quadratic in qd); the
        // bisection below then needs no dynamics of its own.
        let armature = self.motors.map(|m| m.armature_kg_m2);
        let samples: Vec<(Joints, Joints, Joints)> = (0..=SAMPLES)
            .map(|i| {
                let t = a.t_s + span * i as f64 / SAMPLES as f64;
                let s = plan.sample(t);
                let (lo, hi) = ((t - H_S).max(a.t_s), (t + H_S).min(b.t_s));
                let (sl, sh) = (plan.sample(lo), plan.sample(hi));
                let qdd: Joints =
                    core::array::from_fn(|j| (sh.qd_rad_s[j] - sl.qd_rad_s[j]) / (hi - lo));
                let terms = inertia.terms(&s.q_rad, &s.qd_rad_s);
                let all = terms.joint_torques_nm(&qdd, &armature);
                let dynamic: Joints = core::array::from_fn(|j| all[j] - terms.gravity_nm[j]);
                (terms.gravity_nm, dynamic, s.qd_rad_s)
            })
            .collect();
        let cap = DUTY_SHARE * MAX_DUTY;
        let fits = |k: f64| {
            samples.iter().all(|(gravity, dynamic, qd)| {
                (0..JOINTS).all(|j| {
                    let torque = gravity[j] + dynamic[j] / (k * k);
                    self.motors[j].duty_for(torque, qd[j] / k).abs() <= cap
                })
            })
        };
        if fits(1.0) || !fits(MAX_STRETCH) {
            return 1.0;
        }
        let (mut lo, mut hi) = (1.0, MAX_STRETCH);
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            if fits(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }

    /// `plan` with each segment slowed as much as it needs (the same knots and ramps' shares).
    ///
    /// # Errors
    ///
    /// What [`Plan::from_knots`] refuses (nothing a valid plan turns into).
    pub fn fit(&self, plan: &Plan) -> Result<Plan, PlanError> {
        let knots = plan.knots();
        let mut out: Vec<Knot> = Vec::with_capacity(knots.len());
        let mut t = 0.0;
        for (i, k) in knots.iter().enumerate() {
            let factor = knots
                .get(i + 1)
                .map_or(1.0, |next| self.stretch(plan, k, next));
            out.push(Knot {
                t_s: t,
                ramp_s: k.ramp_s * factor,
                ..*k
            });
            if let Some(next) = knots.get(i + 1) {
                t += (next.t_s - k.t_s) * factor;
            }
        }
        Plan::from_knots(&out, plan.scaling())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajectory::TimeScaling;

    /// The Rexarm's servos, base first (`config/cell.toml`).
    pub(super) const MODELS: [Model; JOINTS] = [
        Model::Mx28,
        Model::Mx28,
        Model::Mx28,
        Model::Ax12a,
        Model::Ax12a,
        Model::Ax12a,
    ];

    fn swing(seconds: f64, pump_on: bool) -> Plan {
        let knot = |t_s, q: f64| Knot {
            t_s,
            q_rad: [q, 1.2 * q, 0.0, 0.0, 0.0, 0.0],
            pump_on,
            ramp_s: 0.0,
        };
        Plan::from_knots(&[knot(0.0, 0.0), knot(seconds, 1.2)], TimeScaling::Cubic).unwrap()
    }

    #[test]
    fn a_slow_move_is_left_alone_a_violent_one_is_slowed_until_it_fits() {
        let m = TorqueModel::new(Arm::rexarm(), MODELS, 0.025, 35.0);
        let slow = swing(3.0, false);
        assert_eq!(m.fit(&slow).unwrap(), slow);
        // 1.4 rad of shoulder in 0.3 s: 7 rad/s peak (beyond the motor), 93 rad/s^2.
        let fast = swing(0.3, false);
        let fitted = m.fit(&fast).unwrap();
        let d = fitted.duration_s();
        assert!(d > 0.3 && d < 1.2, "{d}");
        // It fits now, and a tenth faster would not.
        let mut inertia = m.inertia.clone();
        inertia.set_payload(None);
        let check = |p: &Plan| {
            (0..=100).all(|i| {
                let t = p.duration_s() * i as f64 / 100.0;
                let (s, a) = (p.sample(t), p.sample((t + 1e-3).min(p.duration_s())));
                let qdd: Joints = core::array::from_fn(|j| (a.qd_rad_s[j] - s.qd_rad_s[j]) / 1e-3);
                m.load(&inertia, &s.q_rad, &s.qd_rad_s, &qdd) <= 1.02
            })
        };
        assert!(check(&fitted));
        assert!(!check(&swing(0.9 * d, false)));
    }

    #[test]
    fn a_held_block_asks_for_more() {
        let m = TorqueModel::new(Arm::rexarm(), MODELS, 0.025, 35.0);
        let empty = m.fit(&swing(0.3, false)).unwrap().duration_s();
        let held = m.fit(&swing(0.3, true)).unwrap().duration_s();
        assert!(held >= empty, "{held} vs {empty}");
    }
}
