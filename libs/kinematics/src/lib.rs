//! Kinematics of the Rexarm: SE(3) transforms, the seed's two DH frame sets, forward kinematics and
//! the analytical inverse kinematics of seed section IV-C, with every branch.
//!
//! Conventions used everywhere in rexarm:
//! - lengths in millimetres, angles in radians, the world frame on the board surface at the base
//!   axis with z up;
//! - roll-pitch-yaw means `R = Rz(yaw) Ry(pitch) Rx(roll)`;
//! - joint vectors are in the *motor* frame (the upright table, seed Table VI: zero joints are the
//!   servos' zero readings) unless a name says `bent` (Table II, where the IK is derived).
//!
//! ```
//! use kinematics::{Arm, ik::solve};
//! let arm = Arm::rexarm();
//! let q = [0.4, 0.3, 0.8, 0.1, 0.6, -0.2];
//! let pose = arm.fk(&q);
//! let solutions = solve(&arm, &pose, &q).unwrap();
//! let best = solutions.best();
//! assert!(best.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-9));
//! ```
#![warn(missing_docs)]

mod arm;
pub mod calibration;
mod dh;
pub mod dynamics;
mod error;
pub mod grasp;
pub mod ik;
mod se3;
pub mod solids;
pub mod urdf;

pub use arm::{Arm, JointLimit, LinkLengths};
pub use dh::{ChainFrames, DhRow, DhTable, FrameSet, JOINT_NAMES, chain};
pub use error::{GeometryError, IkError, PoseError};
pub use se3::{ROTATION_TOLERANCE, Se3};

/// Number of joints of the arm.
pub const JOINTS: usize = 6;

/// A joint vector, radians.
pub type Joints = [f64; JOINTS];
