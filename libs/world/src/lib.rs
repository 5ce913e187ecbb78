//! The physical half of rexarm's virtual cell: the board, the blocks, the arm's links and the
//! suction cup as rapier3d rigid bodies, stepped on an injected clock.
//!
//! A pure, deterministic core: no I/O, no threads, no clock. The virtual cell (or the lockstep
//! evaluator) calls [`World::step`] with the step length, the servos' joint angles and the cup's
//! vacuum state, and reads the truth ([`World::block`], [`World::stack_at`]) and the events
//! ([`WorldEvent`]) back. The same scene and the same inputs give bit-identical truth.
//!
//! ```
//! use world::{Scene, SceneOptions, World, WorldConfig};
//! let config = WorldConfig::default_cell();
//! let scene = Scene::random(7, &SceneOptions::default(), &config).unwrap();
//! let mut world = World::new(&config, &scene).unwrap();
//! assert!(world.settle(1.0).unwrap());
//! let q = *world.joints_rad();
//! world.step(1e-3, &q, false).unwrap();
//! assert_eq!(world.blocks().count(), 8);
//! ```
//!
//! # Units and frames
//!
//! The API is in the cell's world frame (origin on the board surface at the base axis, z up), in
//! mm and rad; joints are in the motor frame (`kinematics`' upright table). Inside, the solver
//! works in SI (m, kg, s) with its tolerances scaled to the 35 mm blocks (see `physics.rs`):
//! 0.05 mm slop, 2 mm speculative contacts, `solver_iterations` substeps per step, steps of at
//! most [`MAX_STEP_S`] (1 ms in the cell: a link at 1 m/s moves 1 mm per step, far less than a
//! block, so no CCD is needed).
//!
//! # The arm
//!
//! Four kinematic bodies on the FK frames (turret, upper arm, forearm, hand with the cup), moved
//! with `set_next_kinematic_position`, so contacts see their velocity and a link pushes, tips or
//! knocks a block. The cup face is the FK tool frame; the rigid cup body stops
//! [`GripperModel::lip_mm`] behind it (the lip gives).
//!
//! # Grip
//!
//! The input is the pump's state. With the pump on and no block held, a grip forms on the nearest block face
//! when the cup face is within [`GripperModel::attach_distance_mm`] of it (or pressed in up to
//! the lip), the cup axis within [`GripperModel::attach_angle_rad`] of the face's inward normal,
//! and the cup centre over the face: a fixed joint holds the block where it is relative to the
//! cup. Every step the load on the seal is checked: the force and moment the cup must apply to
//! hold the block (its weight plus the inertial force of the cup's filtered acceleration) give a
//! pull `N` along the cup axis, a shear `S` and a peel moment `M`; the seal of a cup of radius `r`
//! holds while `N + 4 |M| / r <= c F` (the linear pressure distribution under the lip stays
//! compressive) and `S <= mu (c F - N)`, where `F` is the vacuum in the cup now times the cup
//! area and `c` the share of the lip on the face. The vacuum ([`vacuum`]) builds up from 0 once
//! the cup seals (half its steady 15.9 kPa in ~50 ms with the default pump) and leaks away after
//! the pump stops. The rigid support of seed II-D bears on the face beside
//! the cup (cup frame -x) and carries any moment pressing the block onto it, at the cost of extra
//! pull. The check waits while the held block still touches the board or another block (they
//! carry part of it; a block slid along the board is fine). So a centred top grip holds through the servos' moves, a grip far off centre or a side
//! grip with the support above (or without it) peels ([`DropReason::Peeled`]), and a block
//! struck off the cup by a collision is lost ([`DropReason::Struck`]). After a drop the cup does
//! not grip again until the pump has gone off. With the pump off the block is let go
//! ([`WorldEvent::Released`]) once the vacuum left can no longer hold it, resting on its
//! support or not: 0.35 s for a centred top grip of a 25 g block.
//!
//! # Crashes
//!
//! Every step the arm's own solids at the joints ([`kinematics::solids::ArmShape`]) are checked
//! against the board top, the base turret and each other; any overlap is a
//! [`WorldEvent::Crash`], once per contact (the pair must be [`CLEAR_MM`] apart before it crashes
//! again). The cup counts to its face (the lip touching the board is a crash); blocks are not in
//! the check (the cup touches them by design; a push on a block is a knock, not a crash). The
//! kinematic links still pass through: the crash is the verdict, not a force.
//!
//! # Rest and knocks
//!
//! A free block is at rest once it has been still ([`MonitorModel`]) for `rest_time_s`; its pose
//! then is the reference. A block at rest that moves more than `knock_distance_mm` or turns more
//! than `knock_angle_rad` from it is [`WorldEvent::Knocked`], with the cause: the arm (a link or
//! the held block touched it since it came to rest), another moving block, or unknown. It can be
//! knocked again only after it came to rest again. A block placed and released is not knocked
//! (it was held); the blocks it pushes are.
#![warn(missing_docs)]

mod arm;
mod config;
mod convert;
mod crash;
mod error;
mod grip;
mod hidden_arm;
mod monitor;
mod physics;
mod queries;
mod scene;
mod support;
mod truth;
pub mod vacuum;
mod world;

pub use config::{ArmSolids, GripperModel, MonitorModel, VacuumModel, WorldConfig};
pub use crash::{CLEAR_MM, Obstacle};
pub use error::WorldError;
pub use grip::{DropReason, GripLoad};
pub use hidden_arm::{LINK_ERROR_MAX_MM, ZERO_OFFSET_MAX_DEG, hidden_arm_errors, true_arm};
pub use kinematics::solids::Solid;
pub use scene::{BlockSpec, Scene, SceneOptions};
pub use support::Support;
pub use truth::{BlockTruth, EventCounts, KnockCause, Stack, StackLayer, WorldEvent};
pub use world::{MAX_STEP_S, World};
