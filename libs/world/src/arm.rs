//! The arm's solids: kinematic bodies on the FK frames, so the links can hit blocks.
//!
//! Four bodies, each on the DH frame it is rigid in: the base turret (frame 1: a cylinder on the
//! base axis from the board up to just below the shoulder axis), the upper arm (frame 2: a
//! capsule shoulder to elbow), the forearm (frame 3: elbow to wrist centre), and the hand
//! (frame 6, the cup face: a capsule on the wrist axis, which lies `a6` from the cup axis, and the
//! rigid cup body, a cylinder on the cup axis ending `lip_mm` behind the cup face).

use kinematics::solids::{ArmShape, Solid};
use kinematics::{ChainFrames, FrameSet, JOINTS, Joints, Se3};
use nalgebra::Vector3;
use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::math::Pose;
use rapier3d_f64::prelude::{
    ColliderBuilder, ColliderHandle, Group, InteractionGroups, InteractionTestMode,
    RigidBodyBuilder, RigidBodyHandle,
};

use crate::config::WorldConfig;
use crate::convert::{M_PER_MM, pose_from_se3};
use crate::physics::Physics;

/// Collision group of the board.
pub(crate) const GROUP_BOARD: Group = Group::GROUP_1;
/// Collision group of free blocks.
pub(crate) const GROUP_BLOCKS: Group = Group::GROUP_2;
/// Collision group of the arm's links.
pub(crate) const GROUP_ARM: Group = Group::GROUP_3;
/// Collision group of the held block (it does not collide with the arm that holds it).
pub(crate) const GROUP_HELD: Group = Group::GROUP_4;

/// The arm links touch free blocks only (kinematic bodies never touch the board anyway).
pub(crate) fn arm_groups() -> InteractionGroups {
    InteractionGroups::new(GROUP_ARM, GROUP_BLOCKS, InteractionTestMode::And)
}

/// Which frame each body rides on: turret, upper arm, forearm, hand.
pub(crate) const BODY_FRAMES: [usize; 4] = [1, 2, 3, JOINTS];

/// The arm's bodies and colliders.
#[derive(Debug, Clone)]
pub(crate) struct ArmBodies {
    /// Turret, upper arm, forearm, hand.
    pub bodies: [RigidBodyHandle; 4],
    /// Every collider of the arm (one per body, two on the hand).
    pub colliders: Vec<ColliderHandle>,
}

/// A point given in the world frame at the FK pose `frames`, expressed in frame `i`.
fn local(frames: &ChainFrames, i: usize, p_mm: Vector3<f64>) -> DVec3 {
    let l = frames.frames[i].inverse().transform_point(&p_mm);
    DVec3::new(l.x, l.y, l.z) * M_PER_MM
}

/// A cylinder between two local points (m): its pose relative to the body and half height.
fn cylinder_between(a: DVec3, b: DVec3) -> (Pose, f64) {
    let d = b - a;
    let len = d.length();
    let rotation = DQuat::from_rotation_arc(DVec3::Y, d / len);
    (Pose::from_parts((a + b) / 2.0, rotation), len / 2.0)
}

impl ArmBodies {
    /// Builds the bodies at the joints `q_rad`.
    pub fn new(physics: &mut Physics, config: &WorldConfig, q_rad: &Joints) -> Self {
        let frames = config.arm.fk_frames(FrameSet::Upright, q_rad);
        let s = &config.solids;
        let mm = M_PER_MM;
        let mut colliders = Vec::new();
        let mut bodies = [RigidBodyHandle::invalid(); 4];
        for (k, &frame) in BODY_FRAMES.iter().enumerate() {
            let body = RigidBodyBuilder::kinematic_position_based()
                .pose(pose_from_se3(&frames.frames[frame]))
                .build();
            bodies[k] = physics.bodies.insert(body);
        }
        let mut attach = |physics: &mut Physics, body: usize, builder: ColliderBuilder| {
            let collider = builder
                .collision_groups(arm_groups())
                .friction(0.6)
                .density(1000.0);
            let handle =
                physics
                    .colliders
                    .insert_with_parent(collider, bodies[body], &mut physics.bodies);
            colliders.push(handle);
        };
        // The solids of `kinematics::solids`, the shapes the servo loop checks plans against:
        // each capsule's axis in its body's frame; the turret and the cup body as cylinders.
        let shape = ArmShape::at(&config.arm, s, config.gripper.lip_mm, q_rad);
        for (k, solid) in Solid::ALL.iter().enumerate() {
            let c = shape.get(*solid);
            let frame = shape.frames[k];
            let body = BODY_FRAMES
                .iter()
                .position(|&f| f == frame)
                .unwrap_or(BODY_FRAMES.len() - 1);
            let (a, b) = (local(&frames, frame, c.a_mm), local(&frames, frame, c.b_mm));
            if (b - a).length() <= 0.0 {
                continue;
            }
            let builder = match solid {
                Solid::Turret | Solid::Cup => {
                    let (pose, half) = cylinder_between(a, b);
                    ColliderBuilder::cylinder(half, c.radius_mm * mm).position(pose)
                }
                _ => ColliderBuilder::capsule_from_endpoints(a, b, c.radius_mm * mm),
            };
            attach(physics, body, builder);
        }
        Self { bodies, colliders }
    }

    /// Moves the bodies to the FK poses of `q_rad` at the end of the next step (the solver sees
    /// their velocity); returns the frames.
    pub fn drive(&self, physics: &mut Physics, config: &WorldConfig, q_rad: &Joints) -> [Se3; 7] {
        let frames = config.arm.fk_frames(FrameSet::Upright, q_rad);
        for (handle, &frame) in self.bodies.iter().zip(&BODY_FRAMES) {
            if let Some(body) = physics.bodies.get_mut(*handle) {
                let mut pose = pose_from_se3(&frames.frames[frame]);
                // q and -q are one rotation, but the solver derives the body's angular velocity
                // from the quaternion difference: keep the sign continuous, or a sign flip reads
                // as a full turn in one step and flings what the link holds.
                if pose.rotation.dot(body.rotation().to_owned()) < 0.0 {
                    pose.rotation = -pose.rotation;
                }
                body.set_next_kinematic_position(pose);
            }
        }
        frames.frames
    }
}
