//! The generated URDF read back by a parser nobody here wrote (`urdf-rs`): its chain from
//! `world` to `cup`, composed with the joint angles, is our FK at random joints (the same pose
//! within 1e-6 mm and 1e-9 rad), for the nominal arm and one with errors applied; the limits
//! and drives are the ones given.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kinematics::calibration::ArmErrors;
use kinematics::urdf::{JointDrive, urdf};
use kinematics::{Arm, JOINTS, Joints, Se3};
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DRIVES: [JointDrive; JOINTS] = [
    JointDrive {
        effort_nm: 2.5,
        velocity_rad_s: 4.5,
    },
    JointDrive {
        effort_nm: 2.5,
        velocity_rad_s: 4.5,
    },
    JointDrive {
        effort_nm: 2.5,
        velocity_rad_s: 4.5,
    },
    JointDrive {
        effort_nm: 1.5,
        velocity_rad_s: 4.5,
    },
    JointDrive {
        effort_nm: 1.5,
        velocity_rad_s: 4.5,
    },
    JointDrive {
        effort_nm: 1.5,
        velocity_rad_s: 4.5,
    },
];

/// URDF's `<origin>`: translation, then `Rz(yaw) Ry(pitch) Rx(roll)`; metres to mm.
fn origin(pose: &urdf_rs::Pose) -> Se3 {
    let [r, p, y] = *pose.rpy;
    let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), y)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), p)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), r);
    let t = *pose.xyz;
    Se3::new(rotation, Vector3::new(t[0], t[1], t[2]) * 1000.0)
}

/// The cup's pose through the parsed robot at joints `q`, walking from `world`.
fn urdf_fk(robot: &urdf_rs::Robot, q: &Joints) -> Se3 {
    let mut link = "world".to_owned();
    let mut pose = Se3::identity();
    let mut revolute = 0;
    while let Some(joint) = robot.joints.iter().find(|j| j.parent.link == link) {
        pose = pose.compose(&origin(&joint.origin));
        if joint.joint_type == urdf_rs::JointType::Revolute {
            let axis = nalgebra::Unit::new_normalize(Vector3::from(*joint.axis.xyz));
            let turn = Se3::new(
                Rotation3::from_axis_angle(&axis, q[revolute]),
                Vector3::zeros(),
            );
            pose = pose.compose(&turn);
            revolute += 1;
        }
        link.clone_from(&joint.child.link);
    }
    assert_eq!(link, "cup", "the chain ends at the cup");
    assert_eq!(revolute, JOINTS);
    pose
}

fn check(arm: &Arm, seed: u64) {
    let text = urdf(arm, "rexarm", &DRIVES);
    let robot = urdf_rs::read_from_string(&text).unwrap();
    assert_eq!(robot.name, "rexarm");
    assert_eq!(robot.joints.len(), JOINTS + 1);
    assert_eq!(robot.links.len(), JOINTS + 2);
    for (j, joint) in robot
        .joints
        .iter()
        .filter(|j| j.joint_type == urdf_rs::JointType::Revolute)
        .enumerate()
    {
        let limit = arm.limits()[j];
        assert_eq!(joint.limit.lower, limit.min_rad, "{}", joint.name);
        assert_eq!(joint.limit.upper, limit.max_rad, "{}", joint.name);
        assert_eq!(joint.limit.effort, DRIVES[j].effort_nm);
        assert_eq!(joint.limit.velocity, DRIVES[j].velocity_rad_s);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..200 {
        let q: Joints = core::array::from_fn(|j| {
            let l = arm.limits()[j];
            rng.gen_range(l.min_rad..=l.max_rad)
        });
        let ours = arm.fk(&q);
        let theirs = urdf_fk(&robot, &q);
        let d = (ours.translation_mm - theirs.translation_mm).norm();
        assert!(d < 1e-6, "{d} mm apart at {q:?}");
        assert!(ours.angle_to(&theirs) < 1e-9, "at {q:?}");
    }
}

#[test]
fn the_urdf_is_our_fk_for_the_nominal_arm() {
    check(&Arm::rexarm(), 1);
}

#[test]
fn the_urdf_is_our_fk_for_a_calibrated_arm() {
    let errors = ArmErrors {
        zero_rad: [0.01, -0.02, 0.015, -0.01, 0.02, 0.005],
        link_mm: [0.8, -0.5, 0.6, -0.9, 0.3],
    };
    check(&errors.apply(&Arm::rexarm()).unwrap(), 2);
}
