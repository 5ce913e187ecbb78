//! The arm's solids as simple shapes on the FK frames, and how close they come to the board, the
//! base and each other.
//!
//! One geometry for everyone who asks what the arm occupies: the virtual cell builds its rigid
//! bodies from [`ArmShape`] (so the links it collides are these), and the servo loop checks every
//! plan's path against the same shapes before it moves the arm.
//!
//! Five solids, each rigid on one DH frame of the upright chain (motor-frame joints):
//!
//! | solid | frame | shape |
//! |---|---|---|
//! | turret | 1 | a cylinder on the base axis from the board (z = 0) up to a turret radius below the shoulder axis |
//! | upper arm | 2 | a capsule shoulder to elbow |
//! | forearm | 3 | a capsule elbow to wrist centre |
//! | wrist | 6 | a capsule on the wrist axis (which lies `a6` from the cup axis), from the wrist centre to the cup body |
//! | cup | 6 | a cylinder on the cup axis, ending `lip_mm` behind the cup face |
//!
//! The clearance queries treat the turret and the cup as capsules on the same axes: the turret's
//! rounded top then reaches the shoulder axis, where the shoulder servo sits; the cup's capsule is
//! inscribed in its cylinder (its axis shortened by the radius at both ends), so it reaches
//! exactly as far along the axis as the cup face and misses at most `r (1 - 1/√2)` (2.9 mm for
//! the 10 mm cup) at the rims of its end faces.

use nalgebra::Vector3;

use crate::{Arm, ChainFrames, FrameSet, JOINTS, Joints};

/// The servo loop's guard samples a plan's path so that no joint moves more than this between
/// two samples, rad: 1.6 mm at the cup 330 mm out, which the clearance checks may miss between
/// samples. The planner checks its plans the same way before it sends them.
pub const GUARD_SAMPLE_STEP_RAD: f64 = 0.005;
/// ... at most this many samples a segment (a segment of 3 rad at 0.005 rad a step takes 600).
pub const GUARD_MAX_SAMPLES_PER_SEGMENT: usize = 4096;
/// The gap the guard wants between the solids and the board, the base and each other, mm (0: no
/// contact).
pub const GUARD_CLEARANCE_MM: f64 = 0.0;
/// Where the cup's rigid body ends behind its face for the guard, mm: the virtual cell's lip
/// (`world::GripperModel::lip_mm`).
pub const GUARD_LIP_MM: f64 = 2.0;

/// Sizes of the arm's solids, mm (what the links can hit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSolids {
    /// Radius of the base turret (a cylinder from the board to the shoulder axis).
    pub turret_radius_mm: f64,
    /// Radius of the upper arm's capsule (shoulder to elbow).
    pub upper_arm_radius_mm: f64,
    /// Radius of the forearm's capsule (elbow to wrist centre).
    pub forearm_radius_mm: f64,
    /// Radius of the wrist's capsule (wrist centre towards the cup).
    pub wrist_radius_mm: f64,
    /// Radius of the rigid cup body (a cylinder on the cup axis).
    pub cup_body_radius_mm: f64,
    /// Length of the cup body along the cup axis, mm.
    pub cup_body_length_mm: f64,
}

impl Default for ArmSolids {
    fn default() -> Self {
        // The renderer draws 48 / 42 / 36 / 30 mm wide boxes; capsules of those diameters.
        Self {
            turret_radius_mm: 24.0,
            upper_arm_radius_mm: 18.0,
            forearm_radius_mm: 16.0,
            wrist_radius_mm: 13.0,
            cup_body_radius_mm: 10.0,
            cup_body_length_mm: 30.0,
        }
    }
}

/// A segment swept by a sphere, in the base frame, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the axis.
    pub a_mm: Vector3<f64>,
    /// The other end of the axis.
    pub b_mm: Vector3<f64>,
    /// Radius.
    pub radius_mm: f64,
}

impl Capsule {
    /// The lowest z of the capsule's surface, mm.
    pub fn bottom_z_mm(&self) -> f64 {
        self.a_mm.z.min(self.b_mm.z) - self.radius_mm
    }

    /// The gap between the two surfaces, mm (negative: they overlap by that much).
    pub fn gap_mm(&self, other: &Capsule) -> f64 {
        segment_distance_mm(&self.a_mm, &self.b_mm, &other.a_mm, &other.b_mm)
            - self.radius_mm
            - other.radius_mm
    }
}

/// The solids of the arm at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmShape {
    /// The solids, in [`Solid`] order.
    pub capsules: [Capsule; SOLIDS],
    /// The DH frame each solid is rigid on.
    pub frames: [usize; SOLIDS],
}

/// How many solids [`ArmShape`] has.
pub const SOLIDS: usize = 5;

/// The arm's solids, base first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solid {
    /// The base turret.
    Turret = 0,
    /// Shoulder to elbow.
    UpperArm = 1,
    /// Elbow to wrist centre.
    Forearm = 2,
    /// Wrist centre to the cup body.
    Wrist = 3,
    /// The rigid cup body.
    Cup = 4,
}

impl Solid {
    /// Every solid, base first.
    pub const ALL: [Solid; SOLIDS] = [
        Solid::Turret,
        Solid::UpperArm,
        Solid::Forearm,
        Solid::Wrist,
        Solid::Cup,
    ];

    /// Its name, for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Solid::Turret => "turret",
            Solid::UpperArm => "upper arm",
            Solid::Forearm => "forearm",
            Solid::Wrist => "wrist",
            Solid::Cup => "cup",
        }
    }
}

/// The pairs of solids that are not joined and so must never meet. Joined pairs (turret and
/// upper arm at the shoulder, upper arm and forearm at the elbow, forearm and wrist at the wrist
/// centre, wrist and cup) touch by construction.
pub const APART: [(Solid, Solid); 6] = [
    (Solid::Turret, Solid::Forearm),
    (Solid::Turret, Solid::Wrist),
    (Solid::Turret, Solid::Cup),
    (Solid::UpperArm, Solid::Wrist),
    (Solid::UpperArm, Solid::Cup),
    (Solid::Forearm, Solid::Cup),
];

impl ArmShape {
    /// The solids of `arm` at the motor-frame joints `q_rad`, the rigid cup body ending `lip_mm`
    /// behind the cup face (the compliant lip).
    pub fn at(arm: &Arm, solids: &ArmSolids, lip_mm: f64, q_rad: &Joints) -> Self {
        Self::on_frames(
            arm,
            solids,
            lip_mm,
            &arm.fk_frames(FrameSet::Upright, q_rad),
        )
    }

    /// The same from the upright chain's frames already computed (`arm.fk_frames(
    /// FrameSet::Upright, q)`): the FK is half the cost of the shape, and the world steps it
    /// every millisecond anyway.
    pub fn on_frames(arm: &Arm, solids: &ArmSolids, lip_mm: f64, chain: &ChainFrames) -> Self {
        let f = &chain.frames;
        let links = arm.links();
        let o = |i: usize| f[i].translation_mm;
        let turret_top = (links.l01_mm - solids.turret_radius_mm).max(1.0);
        // The turret stands on the board on the base axis (frame 0's z).
        let turret = Capsule {
            a_mm: Vector3::new(f[0].translation_mm.x, f[0].translation_mm.y, 0.0),
            b_mm: Vector3::new(f[0].translation_mm.x, f[0].translation_mm.y, turret_top),
            radius_mm: solids.turret_radius_mm,
        };
        let hand = &f[JOINTS];
        let behind = lip_mm + solids.cup_body_length_mm;
        let wrist_end = (links.d56_mm - behind).max(0.0);
        let wrist = Capsule {
            a_mm: hand.transform_point(&Vector3::new(links.a6_mm, 0.0, -links.d56_mm)),
            b_mm: hand.transform_point(&Vector3::new(
                links.a6_mm,
                0.0,
                -(links.d56_mm - wrist_end),
            )),
            radius_mm: solids.wrist_radius_mm,
        };
        let cup = Capsule {
            a_mm: hand.transform_point(&Vector3::new(0.0, 0.0, -behind)),
            b_mm: hand.transform_point(&Vector3::new(0.0, 0.0, -lip_mm)),
            radius_mm: solids.cup_body_radius_mm,
        };
        Self {
            capsules: [
                turret,
                Capsule {
                    a_mm: o(1),
                    b_mm: o(2),
                    radius_mm: solids.upper_arm_radius_mm,
                },
                Capsule {
                    a_mm: o(3),
                    b_mm: o(4),
                    radius_mm: solids.forearm_radius_mm,
                },
                wrist,
                cup,
            ],
            frames: [1, 2, 3, JOINTS, JOINTS],
        }
    }

    /// One solid.
    pub fn get(&self, solid: Solid) -> &Capsule {
        &self.capsules[solid as usize]
    }

    /// The capsule the clearance queries use for `solid`: the solid itself, but the cup's
    /// cylinder as the capsule inscribed in it (see the module docs).
    pub fn clearance_capsule(&self, solid: Solid) -> Capsule {
        let c = *self.get(solid);
        if solid != Solid::Cup {
            return c;
        }
        let axis = c.b_mm - c.a_mm;
        let len = axis.norm();
        if len <= 2.0 * c.radius_mm {
            let mid = c.a_mm + axis * 0.5;
            return Capsule {
                a_mm: mid,
                b_mm: mid,
                radius_mm: c.radius_mm,
            };
        }
        let inset = axis * (c.radius_mm / len);
        Capsule {
            a_mm: c.a_mm + inset,
            b_mm: c.b_mm - inset,
            radius_mm: c.radius_mm,
        }
    }

    /// The first way this pose fails to keep `margin_mm` of clearance, if any: a moving solid
    /// (every one but the turret) below the board top (z = 0), or two solids that are not joined
    /// ([`APART`]) closer than the margin.
    pub fn first_contact(&self, margin_mm: f64) -> Option<Contact> {
        for solid in &Solid::ALL[1..] {
            let bottom_mm = self.clearance_capsule(*solid).bottom_z_mm();
            if bottom_mm < margin_mm {
                return Some(Contact::Board {
                    solid: *solid,
                    bottom_mm,
                });
            }
        }
        for (a, b) in APART {
            let gap_mm = self.clearance_capsule(a).gap_mm(&self.clearance_capsule(b));
            if gap_mm < margin_mm {
                return Some(Contact::Solids { a, b, gap_mm });
            }
        }
        None
    }
}

/// A pose that does not keep its clearance (see [`ArmShape::first_contact`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Contact {
    /// A solid reaches below the board top.
    Board {
        /// Which.
        solid: Solid,
        /// Its lowest z, mm (the board top is 0).
        bottom_mm: f64,
    },
    /// Two solids that are not joined come too close (the base turret among them).
    Solids {
        /// One.
        a: Solid,
        /// The other.
        b: Solid,
        /// The gap between their surfaces, mm (negative: overlapping).
        gap_mm: f64,
    },
}

impl core::fmt::Display for Contact {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Contact::Board { solid, bottom_mm } => write!(
                f,
                "the {} reaches {bottom_mm:.1} mm, below the board",
                solid.name()
            ),
            Contact::Solids { a, b, gap_mm } => write!(
                f,
                "the {} and the {} are {gap_mm:.1} mm apart",
                a.name(),
                b.name()
            ),
        }
    }
}

/// The shortest distance between the segments `p0 p1` and `q0 q1`, mm (Ericson, Real-Time
/// Collision Detection, 5.1.9, with the degenerate cases).
pub fn segment_distance_mm(
    p0: &Vector3<f64>,
    p1: &Vector3<f64>,
    q0: &Vector3<f64>,
    q1: &Vector3<f64>,
) -> f64 {
    const EPS: f64 = 1e-12;
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > EPS {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    let closest_p = p0 + d1 * s;
    let closest_q = q0 + d2 * t;
    (closest_p - closest_q).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn segment_distances() {
        // Parallel, crossing, end to end, and points.
        let d = segment_distance_mm(
            &v(0., 0., 0.),
            &v(10., 0., 0.),
            &v(0., 5., 0.),
            &v(10., 5., 0.),
        );
        assert!((d - 5.0).abs() < 1e-12);
        let d = segment_distance_mm(
            &v(-5., 0., 0.),
            &v(5., 0., 0.),
            &v(0., -5., 3.),
            &v(0., 5., 3.),
        );
        assert!((d - 3.0).abs() < 1e-12);
        let d = segment_distance_mm(
            &v(0., 0., 0.),
            &v(1., 0., 0.),
            &v(4., 4., 0.),
            &v(8., 4., 0.),
        );
        assert!((d - 5.0).abs() < 1e-12);
        let d = segment_distance_mm(
            &v(0., 0., 0.),
            &v(0., 0., 0.),
            &v(3., 4., 0.),
            &v(3., 4., 0.),
        );
        assert!((d - 5.0).abs() < 1e-12);
    }

    #[test]
    fn the_rest_pose_is_clear_and_a_folded_arm_is_not() {
        let arm = Arm::rexarm();
        let solids = ArmSolids::default();
        let upright = ArmShape::at(&arm, &solids, 2.0, &[0.0; JOINTS]);
        assert_eq!(upright.first_contact(0.0), None, "{upright:?}");
        // The shoulder laid flat and the elbow bent down: the hand goes through the board.
        let mut q = [0.0; JOINTS];
        q[1] = 1.5;
        q[2] = 1.5;
        let down = ArmShape::at(&arm, &solids, 2.0, &q);
        assert!(
            matches!(down.first_contact(0.0), Some(Contact::Board { .. })),
            "{:?}",
            down.first_contact(0.0)
        );
    }

    #[test]
    fn a_forearm_folded_back_onto_the_turret_is_a_contact() {
        let arm = Arm::rexarm();
        let q = [0.0, -1.738, -2.094, 0.0, -2.0, 0.0];
        let shape = ArmShape::at(&arm, &ArmSolids::default(), 2.0, &q);
        assert!(
            matches!(
                shape.first_contact(0.0),
                Some(Contact::Solids { a: Solid::Turret, b: Solid::Forearm, gap_mm }) if gap_mm < -5.0
            ),
            "{:?}",
            shape.first_contact(0.0)
        );
    }
}
