//! The arm's rigid-body dynamics: point masses on the upright (motor-frame) chain, from which the
//! joint-space mass matrix `M(q)`, the gravity torques `g(q)` and the Coriolis and centrifugal
//! torques `h(q, qd)` follow, so that the torques at the joints are `M qdd + h + g`.
//!
//! Each mass rides on the chain at `a + fraction * (b - a)` of two frame origins: each servo body
//! at the origin of the frame whose axis it drives, each link's brackets halfway between two
//! origins, the cup at the cup face, a held block half a block beyond it. A point's velocity is
//! `J qd`, with column `j` = `z_j x (p - o_j)` for the frames joint `j` moves; then
//! `M = sum m J^T J`, `g = sum m g J^T e_z` and `h = sum m J^T (Jdot qd)`, `Jdot qd` the
//! acceleration of each point with `qdd = 0`, from one forward-kinematics pass. Checked in the
//! tests against the energy: `g = dV/dq`, `qd^T M qd / 2` the kinetic energy of the points, and
//! `h = Mdot qd - d(qd^T M qd / 2)/dq` by differences.
//!
//! Masses (point masses, no rotational inertia of their own: the links are slender and the motors'
//! reflected rotors, which [`dynamixel::motor`] adds on the diagonal, are ten times larger): MX-28
//! 72 g and AX-12A 54.6 g (e-Manual weights); each link's brackets 40 g and the cup with its
//! support and tube 30 g (estimates, the seed gives no masses); a 35 mm pine block 25 g comes from
//! `[blocks]` through the caller.

use nalgebra::Vector3;

use crate::{Arm, FrameSet, JOINTS, Joints};

/// Standard gravity, m/s^2.
pub const G_M_S2: f64 = 9.806_65;
/// Mass of an MX-28, kg (e-Manual).
pub const MX28_KG: f64 = 0.072;
/// Mass of an AX-12A, kg (e-Manual).
pub const AX12A_KG: f64 = 0.0546;
/// Mass of each link's brackets, kg (estimate).
pub const LINK_KG: f64 = 0.040;
/// Mass of the cup, its support and the tube, kg (estimate).
pub const CUP_KG: f64 = 0.030;

/// A point mass on the chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMass {
    /// First frame (0 = base, `i` = after DH row `i`).
    pub frame_a: usize,
    /// Second frame.
    pub frame_b: usize,
    /// Where between the two origins, 0..=1.
    pub fraction: f64,
    /// Mass, kg.
    pub kg: f64,
}

/// `M(q)`, `g(q)` and `h(q, qd)` at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsTerms {
    /// Joint-space mass matrix of the links (symmetric), kg m^2.
    pub mass_kg_m2: [[f64; JOINTS]; JOINTS],
    /// Torque each joint must give against gravity, N m.
    pub gravity_nm: Joints,
    /// Coriolis and centrifugal torques, N m.
    pub bias_nm: Joints,
}

impl DynamicsTerms {
    /// The torques the joints must give for accelerations `qdd_rad_s2`: `g + h + M qdd`, plus
    /// `armature_kg_m2 * qdd` on the diagonal (the motors' reflected rotors), N m.
    pub fn joint_torques_nm(&self, qdd_rad_s2: &Joints, armature_kg_m2: &Joints) -> Joints {
        core::array::from_fn(|j| {
            let inertial: f64 = (0..JOINTS)
                .map(|c| self.mass_kg_m2[j][c] * qdd_rad_s2[c])
                .sum();
            self.gravity_nm[j] + self.bias_nm[j] + inertial + armature_kg_m2[j] * qdd_rad_s2[j]
        })
    }
}

/// The arm's point masses and, optionally, a held block.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmInertia {
    arm: Arm,
    masses: Vec<PointMass>,
    /// A held block: its mass, kg, and its centre's distance beyond the cup face, mm.
    payload: Option<(f64, f64)>,
}

/// Velocities and accelerations (with `qdd = 0`) of the chain's origins: what the Coriolis and
/// centrifugal torques are made of. Joint `j` turns about `z_j` at `o_j` and moves every frame
/// `k > j`; the body of frame `k` turns at `w_k = sum_{j<k} z_j qd_j`, so `z_j` itself turns at
/// `w_j x z_j`, and a point `p` of body `k` has `v = sum_{j<k} qd_j z_j x (p - o_j)` and
/// `a = sum_{j<k} qd_j (zdot_j x (p - o_j) + z_j x (v - v_j))`.
struct Accelerations {
    origin: [Vector3<f64>; JOINTS + 1],
    velocity: [Vector3<f64>; JOINTS + 1],
    zdot: [Vector3<f64>; JOINTS + 1],
}

impl Accelerations {
    fn of(fr: &Frames, qd: &Joints) -> Self {
        let mut omega = Vector3::zeros();
        let mut zdot = [Vector3::zeros(); JOINTS + 1];
        for (j, z) in zdot.iter_mut().enumerate() {
            *z = omega.cross(&fr.axis[j]);
            if j < JOINTS {
                omega += fr.axis[j] * qd[j];
            }
        }
        let mut velocity = [Vector3::zeros(); JOINTS + 1];
        for (k, v) in velocity.iter_mut().enumerate() {
            *v = (0..k.min(JOINTS))
                .map(|j| fr.axis[j].cross(&(fr.origin_m[k] - fr.origin_m[j])) * qd[j])
                .sum();
        }
        let mut out = Self {
            origin: [Vector3::zeros(); JOINTS + 1],
            velocity,
            zdot,
        };
        out.origin = core::array::from_fn(|k| out.at(fr, qd, &fr.origin_m[k], &velocity[k], k));
        out
    }

    /// The acceleration of a point `p` (velocity `v`) of the body of frame `k`.
    fn at(
        &self,
        fr: &Frames,
        qd: &Joints,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
        k: usize,
    ) -> Vector3<f64> {
        (0..k.min(JOINTS))
            .map(|j| {
                (self.zdot[j].cross(&(p - fr.origin_m[j]))
                    + fr.axis[j].cross(&(v - self.velocity[j])))
                    * qd[j]
            })
            .sum()
    }

    /// The acceleration of a point `p` rigid with the cup (the body of the last frame).
    fn of_point(&self, fr: &Frames, qd: &Joints, p: &Vector3<f64>) -> Vector3<f64> {
        let v: Vector3<f64> = (0..JOINTS)
            .map(|j| fr.axis[j].cross(&(p - fr.origin_m[j])) * qd[j])
            .sum();
        self.at(fr, qd, p, &v, JOINTS)
    }
}

/// Origins (m) and joint axes of the upright chain at `q`.
struct Frames {
    origin_m: [Vector3<f64>; JOINTS + 1],
    axis: [Vector3<f64>; JOINTS + 1],
    /// The cup face frame's z axis (out of the cup).
    tool_z: Vector3<f64>,
}

impl ArmInertia {
    /// The Rexarm's masses on `arm`'s upright chain (module docs).
    pub fn rexarm(arm: Arm) -> Self {
        let p = |frame_a, frame_b, fraction, kg| PointMass {
            frame_a,
            frame_b,
            fraction,
            kg,
        };
        // Frames 1 and 2 are the shoulder and elbow axes, 4 and 5 the wrist centre, 6 the cup face
        // (the elbow row has no length, so frame 3 sits on frame 2).
        let masses = vec![
            p(1, 1, 0.0, MX28_KG),  // the shoulder servo, on its axis
            p(2, 2, 0.0, MX28_KG),  // the elbow servo
            p(3, 4, 0.5, AX12A_KG), // wrist1, along the forearm
            p(4, 4, 0.0, AX12A_KG), // wrist2, at the wrist centre
            p(5, 6, 0.3, AX12A_KG), // wrist3, toward the cup
            p(JOINTS, JOINTS, 0.0, CUP_KG),
            p(1, 2, 0.5, LINK_KG), // upper arm
            p(3, 4, 0.5, LINK_KG), // forearm
            p(5, 6, 0.5, LINK_KG), // wrist bracket
        ];
        Self {
            arm,
            masses,
            payload: None,
        }
    }

    /// Holds a block of `kg` whose centre is `beyond_mm` past the cup face, or none.
    pub fn set_payload(&mut self, payload: Option<(f64, f64)>) {
        self.payload = payload;
    }

    fn frames(&self, q: &Joints) -> Frames {
        let f = self.arm.fk_frames(FrameSet::Upright, q).frames;
        let origin_m = f.map(|s| s.translation_mm / 1000.0);
        let axis = f.map(|s| {
            let r = s.to_rows();
            Vector3::new(r[0][2], r[1][2], r[2][2])
        });
        Frames {
            origin_m,
            axis,
            tool_z: axis[JOINTS],
        }
    }

    /// A point rigid with the cup, `tool_point_mm` in the cup face frame: where it is at `q`
    /// (world, m) and how it moves with each joint, `dp/dq_j = z_j x (p - o_j)`, m/rad. What a
    /// push on the cup (a face it bears on) does to the joints: `tau = J^T F`.
    pub fn tool_point_jacobian(
        &self,
        q: &Joints,
        tool_point_mm: &Vector3<f64>,
    ) -> (Vector3<f64>, [Vector3<f64>; JOINTS]) {
        let chain = self.arm.fk_frames(FrameSet::Upright, q);
        let p = chain.frames[JOINTS].transform_point(tool_point_mm) / 1000.0;
        let fr = self.frames(q);
        let jac = core::array::from_fn(|j| fr.axis[j].cross(&(p - fr.origin_m[j])));
        (p, jac)
    }

    /// Every point (kg, position m, Jacobian columns) at `q`.
    fn points<'a>(
        &'a self,
        fr: &'a Frames,
    ) -> impl Iterator<Item = (f64, [Vector3<f64>; JOINTS])> + 'a {
        let column = move |k: usize, j: usize| {
            if k > j {
                fr.axis[j].cross(&(fr.origin_m[k] - fr.origin_m[j]))
            } else {
                Vector3::zeros()
            }
        };
        let chain = self.masses.iter().map(move |m| {
            let jac = core::array::from_fn(|j| {
                column(m.frame_a, j) * (1.0 - m.fraction) + column(m.frame_b, j) * m.fraction
            });
            (m.kg, jac)
        });
        let payload = self.payload.map(move |(kg, beyond_mm)| {
            let p = fr.origin_m[JOINTS] + fr.tool_z * (beyond_mm / 1000.0);
            let jac = core::array::from_fn(|j| fr.axis[j].cross(&(p - fr.origin_m[j])));
            (kg, jac)
        });
        chain.chain(payload)
    }

    /// `J qd` of every point at `q`, m/s.
    fn velocities(&self, q: &Joints, qd: &Joints) -> Vec<Vector3<f64>> {
        let fr = self.frames(q);
        self.points(&fr)
            .map(|(_, jac)| (0..JOINTS).map(|j| jac[j] * qd[j]).sum())
            .collect()
    }

    /// The torque each joint must give to hold the arm still at `q`, N m.
    pub fn gravity_nm(&self, q: &Joints) -> Joints {
        let fr = self.frames(q);
        let mut out = [0.0; JOINTS];
        for (kg, jac) in self.points(&fr) {
            for (t, col) in out.iter_mut().zip(&jac) {
                *t += kg * G_M_S2 * col.z;
            }
        }
        out
    }

    /// `M(q)`, `g(q)` and `h(q, qd)`.
    pub fn terms(&self, q: &Joints, qd: &Joints) -> DynamicsTerms {
        let fr = self.frames(q);
        let accel = Accelerations::of(&fr, qd);
        let payload_accel = self.payload.map(|(_, beyond_mm)| {
            let p = fr.origin_m[JOINTS] + fr.tool_z * (beyond_mm / 1000.0);
            accel.of_point(&fr, qd, &p)
        });
        let mut mass_kg_m2 = [[0.0; JOINTS]; JOINTS];
        let mut gravity_nm = [0.0; JOINTS];
        let mut bias_nm = [0.0; JOINTS];
        for (i, (kg, jac)) in self.points(&fr).enumerate() {
            for r in 0..JOINTS {
                gravity_nm[r] += kg * G_M_S2 * jac[r].z;
                let a = match self.masses.get(i) {
                    Some(m) => {
                        accel.origin[m.frame_a] * (1.0 - m.fraction)
                            + accel.origin[m.frame_b] * m.fraction
                    }
                    None => payload_accel.unwrap_or_default(),
                };
                bias_nm[r] += kg * jac[r].dot(&a);
                for c in r..JOINTS {
                    let m = kg * jac[r].dot(&jac[c]);
                    mass_kg_m2[r][c] += m;
                    if c != r {
                        mass_kg_m2[c][r] += m;
                    }
                }
            }
        }
        DynamicsTerms {
            mass_kg_m2,
            gravity_nm,
            bias_nm,
        }
    }

    /// Potential energy at `q`, J (the tests' check of [`gravity_nm`](Self::gravity_nm)).
    pub fn energy_j(&self, q: &Joints) -> f64 {
        let fr = self.frames(q);
        let mut v = 0.0;
        for m in &self.masses {
            let p =
                fr.origin_m[m.frame_a] * (1.0 - m.fraction) + fr.origin_m[m.frame_b] * m.fraction;
            v += m.kg * G_M_S2 * p.z;
        }
        if let Some((kg, beyond_mm)) = self.payload {
            let p = fr.origin_m[JOINTS] + fr.tool_z * (beyond_mm / 1000.0);
            v += kg * G_M_S2 * p.z;
        }
        v
    }

    /// Kinetic energy of the points at `(q, qd)`, J.
    pub fn kinetic_energy_j(&self, q: &Joints, qd: &Joints) -> f64 {
        let kgs: Vec<f64> = self
            .masses
            .iter()
            .map(|m| m.kg)
            .chain(self.payload.map(|(kg, _)| kg))
            .collect();
        self.velocities(q, qd)
            .iter()
            .zip(kgs)
            .map(|(v, kg)| 0.5 * kg * v.norm_squared())
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> ArmInertia {
        let mut a = ArmInertia::rexarm(Arm::rexarm());
        a.set_payload(Some((0.025, 17.5)));
        a
    }

    const QS: [Joints; 3] = [
        [0.0; JOINTS],
        [0.3, 0.9, -0.6, 0.4, 0.7, -0.2],
        [-1.2, -0.5, 1.1, -0.9, 0.3, 1.4],
    ];

    #[test]
    fn gravity_is_the_gradient_of_the_potential() {
        let a = arm();
        for q in QS {
            let g = a.gravity_nm(&q);
            assert_eq!(g, a.terms(&q, &[0.0; JOINTS]).gravity_nm);
            for j in 0..JOINTS {
                let (mut p, mut m) = (q, q);
                p[j] += 1e-6;
                m[j] -= 1e-6;
                let num = (a.energy_j(&p) - a.energy_j(&m)) / 2e-6;
                assert!((g[j] - num).abs() < 1e-6, "joint {j}: {} vs {num}", g[j]);
            }
        }
        // The base turns about the vertical: gravity never loads it.
        assert!(a.gravity_nm(&QS[1])[0].abs() < 1e-12);
    }

    #[test]
    fn the_mass_matrix_gives_the_kinetic_energy() {
        let a = arm();
        let qd = [0.5, -1.0, 2.0, 0.3, -0.7, 1.1];
        for q in QS {
            let m = a.terms(&q, &qd).mass_kg_m2;
            let mut ke = 0.0;
            for r in 0..JOINTS {
                for c in 0..JOINTS {
                    ke += 0.5 * qd[r] * m[r][c] * qd[c];
                    assert!((m[r][c] - m[c][r]).abs() < 1e-15);
                }
                assert!(m[r][r] >= 0.0);
            }
            assert!((ke - a.kinetic_energy_j(&q, &qd)).abs() < 1e-12);
        }
    }

    #[test]
    fn the_bias_is_the_lagrangian_remainder() {
        // h = Mdot qd - d(qd^T M qd / 2)/dq, by differences of M along the motion and across q.
        let a = arm();
        let qd = [0.8, -1.5, 2.0, 0.6, -0.9, 1.2];
        let q = QS[1];
        let h = a.terms(&q, &qd).bias_nm;
        let eps = 1e-6;
        let step = |s: f64| -> Joints { core::array::from_fn(|j| q[j] + qd[j] * s) };
        let mp = a.terms(&step(eps), &qd).mass_kg_m2;
        let mm = a.terms(&step(-eps), &qd).mass_kg_m2;
        for r in 0..JOINTS {
            let mdot_qd: f64 = (0..JOINTS)
                .map(|c| (mp[r][c] - mm[r][c]) / (2.0 * eps) * qd[c])
                .sum();
            let (mut p, mut m) = (q, q);
            p[r] += eps;
            m[r] -= eps;
            let dke = (a.kinetic_energy_j(&p, &qd) - a.kinetic_energy_j(&m, &qd)) / (2.0 * eps);
            let want = mdot_qd - dke;
            assert!((h[r] - want).abs() < 1e-6, "joint {r}: {} vs {want}", h[r]);
        }
    }

    #[test]
    fn the_rexarm_is_light() {
        // Shoulder holding the arm out flat: 0.66 N m (a quarter of an MX-28 stall), a block adds 0.08.
        let mut a = ArmInertia::rexarm(Arm::rexarm());
        let flat = [0.0, core::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0];
        let bare = a.gravity_nm(&flat)[1].abs();
        assert!((0.4..0.9).contains(&bare), "{bare}");
        a.set_payload(Some((0.025, 17.5)));
        let held = a.gravity_nm(&flat)[1].abs();
        // 25 g on a lever of at most the arm's length (under half a metre).
        assert!(
            held > bare && held < bare + 0.025 * G_M_S2 * 0.5,
            "{bare} {held}"
        );
    }

    #[test]
    fn the_tool_points_jacobian_is_the_derivative_of_its_position() {
        let a = arm();
        let tool = Vector3::new(3.0, -4.0, 17.5);
        for q in QS {
            let (p, jac) = a.tool_point_jacobian(&q, &tool);
            let fk = Arm::rexarm().fk(&q).transform_point(&tool) / 1000.0;
            assert!((p - fk).norm() < 1e-12, "{p} vs {fk}");
            for (j, col) in jac.iter().enumerate() {
                let h = 1e-6;
                let (mut lo, mut hi) = (q, q);
                lo[j] -= h;
                hi[j] += h;
                let d = (a.tool_point_jacobian(&hi, &tool).0 - a.tool_point_jacobian(&lo, &tool).0)
                    / (2.0 * h);
                assert!((d - col).norm() < 1e-7, "joint {j}: {col} vs {d}");
            }
        }
    }
}
