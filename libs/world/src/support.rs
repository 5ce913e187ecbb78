//! What stops the arm when its end bears on a face: the cup coming down on a block's top, or a
//! held block set down on the board or on the block below.
//!
//! The arm's links are kinematic bodies on the servos' joints, so whatever they touch, the solver
//! moves out of their way with any force it needs. On a real arm a cup that comes down a few
//! millimetres low rests on the block with what the servos push (their P controller against the
//! error), and a block set down low presses on the one below. So the face the end bears on is a
//! contact of the servos' dynamics: the world finds it ([`World::support`](crate::World::support)),
//! the servos' step ([`Support::push_n`]) pushes back with the face's stiffness along its normal,
//! and the joints stop where the motors' torque balances it.
//!
//! The force law, with `d` the depth the bearing point is pressed past the face: the cup's lip
//! first (`k_lip` over `soft_mm`, the lip's height), then the rigid cup body or the wood
//! (`k_rigid`). A held block has no lip between it and the face below (`soft_mm` 0).

use kinematics::Se3;
use nalgebra::Vector3;
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::math::Pose;

use crate::config::GripperModel;
use crate::convert::M_PER_MM;

/// How far above a face (or how far pressed in) the bearing point may be for the face to count,
/// mm: a face is handed on before the contact, so the servos' step finds it at the first touch.
pub(crate) const REACH_MM: f64 = 10.0;

/// A face the arm's end bears on (or is about to).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Support {
    /// The point that bears, rigid with the cup, in the cup face frame (FK tool frame), mm.
    pub tool_point_mm: [f64; 3],
    /// A point of the face, world frame, mm.
    pub face_point_mm: [f64; 3],
    /// The face's outward unit normal, world frame.
    pub normal: [f64; 3],
    /// Compliant travel before the rigid stop, mm: the cup's lip, or 0 for wood on wood.
    pub soft_mm: f64,
    /// Stiffness of the compliant travel, N/mm.
    pub soft_n_per_mm: f64,
    /// Stiffness past it, N/mm.
    pub rigid_n_per_mm: f64,
}

impl Support {
    /// How deep the bearing point is pressed past the face with the cup at `cup`, mm (negative:
    /// above it).
    pub fn depth_mm(&self, cup: &Se3) -> f64 {
        let p = cup.transform_point(&Vector3::from(self.tool_point_mm));
        (Vector3::from(self.face_point_mm) - p).dot(&Vector3::from(self.normal))
    }

    /// The face's push on the end at `depth_mm` pressed in, N, and its stiffness there, N/m
    /// (0 and 0 above the face).
    pub fn push_n(&self, depth_mm: f64) -> (f64, f64) {
        if depth_mm <= 0.0 {
            return (0.0, 0.0);
        }
        let soft = depth_mm.min(self.soft_mm);
        let rigid = (depth_mm - self.soft_mm).max(0.0);
        let force = self.soft_n_per_mm * soft + self.rigid_n_per_mm * rigid;
        let k = if rigid > 0.0 {
            self.rigid_n_per_mm
        } else {
            self.soft_n_per_mm
        };
        (force, k * 1e3)
    }
}

/// A candidate face: its centre and outward normal (world, m), and its half size, m.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Face {
    pub centre: DVec3,
    pub normal: DVec3,
    pub half_m: f64,
}

/// The face of `block` (half size `half_m`) that points up the most.
pub(crate) fn top_face(block: &Pose, half_m: f64) -> Face {
    let axes = [DVec3::X, DVec3::Y, DVec3::Z];
    let mut best = (DVec3::Z, f64::NEG_INFINITY);
    for a in axes {
        for n in [a, -a] {
            let w = block.rotation * n;
            if w.z > best.1 {
                best = (w, w.z);
            }
        }
    }
    Face {
        centre: block.translation + best.0 * half_m,
        normal: best.0,
        half_m,
    }
}

/// The face of `block` that points down the most: where a held block bears.
pub(crate) fn bottom_face(block: &Pose, half_m: f64) -> Face {
    let up = top_face(block, half_m);
    Face {
        centre: block.translation - up.normal * half_m,
        normal: -up.normal,
        half_m,
    }
}

impl Face {
    /// How far `point` is above the face along its normal, m, if it lies over the face (within
    /// its half size in the face's plane) and within [`REACH_MM`] of it.
    pub fn height_over(&self, point: DVec3) -> Option<f64> {
        let d = point - self.centre;
        let h = d.dot(self.normal);
        let in_plane = d - self.normal * h;
        let reach = REACH_MM * M_PER_MM;
        (in_plane.abs().max_element() <= self.half_m && h.abs() <= reach).then_some(h)
    }
}

/// The support of the point `point` (world, m), rigid with the cup at `cup`, bearing on `face`.
pub(crate) fn support_on(
    gripper: &GripperModel,
    cup: &Pose,
    point: DVec3,
    face: &Face,
    soft_mm: f64,
) -> Support {
    let local = cup.inverse_transform_point(point) / M_PER_MM;
    let c = face.centre / M_PER_MM;
    Support {
        tool_point_mm: [local.x, local.y, local.z],
        face_point_mm: [c.x, c.y, c.z],
        normal: [face.normal.x, face.normal.y, face.normal.z],
        soft_mm,
        soft_n_per_mm: gripper.lip_stiffness_n_per_mm,
        rigid_n_per_mm: gripper.rigid_stiffness_n_per_mm,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d_f64::glamx::DQuat;

    fn support() -> Support {
        Support {
            tool_point_mm: [0.0; 3],
            face_point_mm: [0.0, 0.0, 35.0],
            normal: [0.0, 0.0, 1.0],
            soft_mm: 2.0,
            soft_n_per_mm: 1.6,
            rigid_n_per_mm: 200.0,
        }
    }

    #[test]
    fn the_lip_gives_first_then_the_rigid_cup_stops_it() {
        let s = support();
        assert_eq!(s.push_n(-1.0), (0.0, 0.0));
        let (f, k) = s.push_n(1.0);
        assert!((f - 1.6).abs() < 1e-12 && (k - 1600.0).abs() < 1e-9);
        let (f, k) = s.push_n(2.5);
        assert!((f - (3.2 + 100.0)).abs() < 1e-9 && (k - 2e5).abs() < 1e-6);
    }

    #[test]
    fn the_depth_is_measured_along_the_faces_normal() {
        let s = support();
        let cup = Se3::new(
            nalgebra::Rotation3::identity(),
            Vector3::new(4.0, -3.0, 33.5),
        );
        assert!((s.depth_mm(&cup) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn a_turned_block_offers_the_face_that_is_up_and_only_over_it() {
        let half = 0.0175;
        let block = Pose::from_parts(
            DVec3::new(0.1, 0.0, half),
            DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
        );
        let top = top_face(&block, half);
        assert!((top.normal.z - 1.0).abs() < 1e-9);
        assert!((top.centre.z - 2.0 * half).abs() < 1e-9);
        let above = DVec3::new(0.1, 0.01, 2.0 * half + 0.002);
        assert!((top.height_over(above).unwrap() - 0.002).abs() < 1e-9);
        assert!(top.height_over(DVec3::new(0.13, 0.0, 0.036)).is_none());
        assert!(top.height_over(DVec3::new(0.1, 0.0, 0.06)).is_none());
        let bottom = bottom_face(&block, half);
        assert!(bottom.centre.z.abs() < 1e-9 && (bottom.normal.z + 1.0).abs() < 1e-9);
    }
}
