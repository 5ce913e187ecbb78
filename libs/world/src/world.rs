//! The world: board, blocks, the arm's solids and the cup, stepped on an injected clock.

use kinematics::solids::ArmShape;
use kinematics::{ChainFrames, JOINTS, Joints, Se3};
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::math::Pose;
use rapier3d_f64::prelude::{
    ColliderBuilder, ColliderHandle, FixedJointBuilder, Group, ImpulseJointHandle,
    InteractionGroups, InteractionTestMode, RigidBodyBuilder, RigidBodyHandle,
};
use shared_types::BlockColor;

use crate::arm::{ArmBodies, GROUP_BLOCKS, GROUP_BOARD, GROUP_HELD};
use crate::config::WorldConfig;
use crate::convert::{M_PER_MM, m_from_mm, pose_from_se3};
use crate::crash::{self, CrashWatch};
use crate::error::WorldError;
use crate::grip::{self, Contact, DropReason, GripLoad};
use crate::monitor::{Monitor, Watch};
use crate::physics::{Physics, new_physics};
use crate::scene::Scene;
use crate::support::{self, Face, Support};
use crate::truth::{EventCounts, KnockCause, WorldEvent};
use crate::vacuum::Seal;

/// Longest step accepted, s (longer steps let fast links tunnel through blocks).
pub const MAX_STEP_S: f64 = 0.005;

/// Thickness of the board's solid below the surface, m.
const BOARD_THICKNESS_M: f64 = 0.02;

/// One block's bodies and watch.
#[derive(Debug, Clone)]
pub(crate) struct BlockBody {
    pub color: BlockColor,
    pub body: RigidBodyHandle,
    pub collider: ColliderHandle,
    pub monitor: Monitor,
}

/// The block the cup holds.
#[derive(Debug, Clone, Copy)]
struct Held {
    index: usize,
    joint: ImpulseJointHandle,
    /// The block's pose in the cup frame, fixed by the grip.
    rel: Pose,
    contact: Contact,
    /// Filter state of the block centre's motion with the cup: last position, velocity, accel.
    last_com: DVec3,
    velocity: DVec3,
    accel: DVec3,
    load: Option<GripLoad>,
    /// Whether the block has been off its support since the grip formed.
    lifted: bool,
}

/// Groups of a free block: it touches everything.
fn block_groups() -> InteractionGroups {
    InteractionGroups::new(GROUP_BLOCKS, Group::ALL, InteractionTestMode::And)
}

/// Groups of the held block: board and free blocks, not the arm that holds it.
fn held_groups() -> InteractionGroups {
    InteractionGroups::new(
        GROUP_HELD,
        GROUP_BOARD | GROUP_BLOCKS,
        InteractionTestMode::And,
    )
}

/// The physical half of the virtual cell. See the crate docs.
pub struct World {
    pub(crate) config: WorldConfig,
    pub(crate) physics: Physics,
    arm: ArmBodies,
    pub(crate) blocks: Vec<BlockBody>,
    held: Option<Held>,
    /// After a drop the cup does not grip again until the vacuum has gone off.
    disarmed: bool,
    /// The vacuum in the cup (built up by the pump while the cup is sealed on a face).
    seal: Seal,
    joints_rad: Joints,
    cup: Pose,
    time_s: f64,
    events: Vec<WorldEvent>,
    counts: EventCounts,
    touched: Vec<bool>,
    crashes: CrashWatch,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("time_s", &self.time_s)
            .field("blocks", &self.blocks.len())
            .field("held", &self.held.map(|h| h.index))
            .field("joints_rad", &self.joints_rad)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl World {
    /// A world with the scene's blocks (ids = scene indices) and the arm at
    /// `config.start_joints_rad`. Blocks start exactly where the scene puts them and are at rest
    /// once they have been still for the monitor's rest time (see [`World::settle`]).
    pub fn new(config: &WorldConfig, scene: &Scene) -> Result<World, WorldError> {
        config.check()?;
        scene.validate(config)?;
        let mut physics = new_physics(config.solver_iterations);
        let half_board = config.board_size_mm / 2.0 * M_PER_MM;
        let board = physics
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(DVec3::new(
                0.0,
                0.0,
                -BOARD_THICKNESS_M / 2.0,
            )));
        let board_collider =
            ColliderBuilder::cuboid(half_board, half_board, BOARD_THICKNESS_M / 2.0)
                .friction(config.block_friction)
                .collision_groups(InteractionGroups::new(
                    GROUP_BOARD,
                    Group::ALL,
                    InteractionTestMode::And,
                ));
        physics
            .colliders
            .insert_with_parent(board_collider, board, &mut physics.bodies);
        let half = config.block_size_mm / 2.0 * M_PER_MM;
        let mass_kg = config.block_mass_g * 1e-3;
        let mut blocks = Vec::with_capacity(scene.blocks.len());
        for (index, spec) in scene.blocks.iter().enumerate() {
            let pose = Pose::from_parts(
                m_from_mm(spec.centre_mm),
                rapier3d_f64::glamx::DQuat::from_rotation_z(spec.yaw_rad),
            );
            let body = physics.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(pose)
                    .user_data(index as u128 + 1),
            );
            let collider = ColliderBuilder::cuboid(half, half, half)
                .mass(mass_kg)
                .friction(config.block_friction)
                .collision_groups(block_groups())
                .user_data(index as u128 + 1);
            let collider =
                physics
                    .colliders
                    .insert_with_parent(collider, body, &mut physics.bodies);
            blocks.push(BlockBody {
                color: spec.color,
                body,
                collider,
                monitor: Monitor::default(),
            });
        }
        let joints_rad = config.start_joints_rad;
        if joints_rad.iter().any(|q| !q.is_finite()) {
            return Err(WorldError::BadConfig {
                what: "start_joints_rad",
                value: f64::NAN,
                reason: "must be finite",
            });
        }
        let arm = ArmBodies::new(&mut physics, config, &joints_rad);
        let cup = pose_from_se3(&config.arm.fk(&joints_rad));
        Ok(World {
            config: config.clone(),
            physics,
            arm,
            touched: vec![false; blocks.len()],
            blocks,
            held: None,
            disarmed: false,
            seal: Seal::default(),
            joints_rad,
            cup,
            time_s: 0.0,
            events: Vec::new(),
            counts: EventCounts::default(),
            crashes: CrashWatch::default(),
        })
    }

    /// Advances the world by `dt_s` (at most [`MAX_STEP_S`]; 1 ms is the cell's step): the arm's
    /// links move to the FK poses of `joints_rad` (motor frame) over the step, and `pump_on` is
    /// the **pump's** state. The cup's vacuum follows it ([`crate::vacuum`]): it builds up once
    /// the cup seals on a face and leaks away after the pump stops, and the block is let go
    /// (`Released`) when the vacuum left no longer holds it.
    ///
    /// Returns the events of this step (grips, releases, drops, knocks, crashes).
    pub fn step(
        &mut self,
        dt_s: f64,
        joints_rad: &Joints,
        pump_on: bool,
    ) -> Result<&[WorldEvent], WorldError> {
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= MAX_STEP_S) {
            return Err(WorldError::BadInput {
                what: "dt_s",
                value: dt_s,
                reason: "must be finite, > 0 and <= MAX_STEP_S (5 ms)",
            });
        }
        if let Some(q) = joints_rad.iter().find(|q| !q.is_finite()) {
            return Err(WorldError::BadInput {
                what: "joints_rad",
                value: *q,
                reason: "must be finite",
            });
        }
        self.events.clear();
        let frames = self.arm.drive(&mut self.physics, &self.config, joints_rad);
        self.joints_rad = *joints_rad;
        self.cup = pose_from_se3(&frames[JOINTS]);
        self.time_s += dt_s;
        if pump_on && self.held.is_none() && !self.disarmed {
            self.try_grasp();
        }
        if !pump_on {
            self.disarmed = false;
        }
        let sealed = self.held.is_some();
        self.seal
            .step(&self.config.gripper.vacuum, dt_s, pump_on, sealed);
        if self.held.is_some() {
            self.check_load(dt_s, pump_on);
        }
        self.press_support(dt_s);
        self.physics.integration_parameters.dt = dt_s;
        self.physics.step();
        self.check_slip();
        self.watch_blocks(dt_s);
        self.watch_crashes(frames);
        Ok(&self.events)
    }

    /// The arm's solids at the joints of this step (their FK `frames`) against the board, the
    /// turret and each other (`crash.rs`): a `Crash` for every contact that began.
    fn watch_crashes(&mut self, frames: [Se3; JOINTS + 1]) {
        let (c, g) = (&self.config, &self.config.gripper);
        let shape = ArmShape::on_frames(&c.arm, &c.solids, g.lip_mm, &ChainFrames { frames });
        let overlaps = crash::overlaps_mm(&shape, g.lip_mm, g.cup_diameter_mm / 2.0);
        for (solid, other, depth_mm) in self.crashes.update(&overlaps).into_iter().flatten() {
            self.push(WorldEvent::Crash {
                time_s: self.time_s,
                solid,
                other,
                depth_mm,
            });
        }
    }

    fn push(&mut self, event: WorldEvent) {
        match event {
            WorldEvent::Grasped { .. } => self.counts.grasped += 1,
            WorldEvent::Released { .. } => self.counts.released += 1,
            WorldEvent::Dropped { .. } => self.counts.dropped += 1,
            WorldEvent::Knocked {
                cause: KnockCause::Picking,
                ..
            } => self.counts.nudged += 1,
            WorldEvent::Knocked { .. } => self.counts.knocked += 1,
            WorldEvent::Crash { .. } => self.counts.crashes += 1,
        }
        self.events.push(event);
    }

    fn block_pose(&self, index: usize) -> Option<Pose> {
        let b = self.blocks.get(index)?;
        self.physics.bodies.get(b.body).map(|body| *body.position())
    }

    /// Grips the block whose face the cup is on, if any.
    fn try_grasp(&mut self) {
        let half = self.config.block_size_mm / 2.0 * M_PER_MM;
        let mut best: Option<(usize, Contact, Pose)> = None;
        for index in 0..self.blocks.len() {
            let Some(pose) = self.block_pose(index) else {
                continue;
            };
            if let Some(c) = grip::find_contact(&self.config.gripper, &self.cup, &pose, half)
                && best.is_none_or(|(_, b, _)| c.gap_m.abs() < b.gap_m.abs())
            {
                best = Some((index, c, pose));
            }
        }
        let Some((index, contact, pose)) = best else {
            return;
        };
        let rel = self.cup.inverse() * pose;
        let joint = FixedJointBuilder::new()
            .local_frame1(rel)
            .local_frame2(Pose::IDENTITY)
            .contacts_enabled(false);
        let hand = self.arm.bodies[3];
        let block = &mut self.blocks[index];
        let joint = self
            .physics
            .impulse_joints
            .insert(hand, block.body, joint, true);
        if let Some(c) = self.physics.colliders.get_mut(block.collider) {
            c.set_collision_groups(held_groups());
        }
        block.monitor.grasped();
        self.held = Some(Held {
            index,
            joint,
            rel,
            contact,
            last_com: pose.translation,
            velocity: DVec3::ZERO,
            accel: DVec3::ZERO,
            load: None,
            lifted: false,
        });
        self.push(WorldEvent::Grasped {
            time_s: self.time_s,
            id: index,
            offset_mm: contact.offset_m / M_PER_MM,
            coverage: contact.coverage,
        });
    }

    /// Ends the grip (released or dropped): the block is free again.
    fn let_go(&mut self, held: Held) {
        self.physics.impulse_joints.remove(held.joint, true);
        if let Some(block) = self.blocks.get(held.index)
            && let Some(c) = self.physics.colliders.get_mut(block.collider)
        {
            c.set_collision_groups(block_groups());
        }
        self.held = None;
    }

    fn drop_held(&mut self, held: Held, reason: DropReason) {
        self.let_go(held);
        self.disarmed = true;
        self.push(WorldEvent::Dropped {
            time_s: self.time_s,
            id: held.index,
            reason,
        });
    }

    /// Updates the held block's filtered motion with the cup and drops it if the load is too much
    /// for the vacuum in the cup; with the pump off, lets it go (`Released`) once the vacuum left
    /// can no longer hold it up, resting on its support or not.
    fn check_load(&mut self, dt_s: f64, pump_on: bool) {
        let Some(mut held) = self.held else {
            return;
        };
        let com = self.cup.transform_point(held.rel.translation);
        let alpha = dt_s / (self.config.gripper.accel_filter_s + dt_s);
        let raw_velocity = (com - held.last_com) / dt_s;
        let velocity = held.velocity + (raw_velocity - held.velocity) * alpha;
        let raw_accel = (velocity - held.velocity) / dt_s;
        held.accel += (raw_accel - held.accel) * alpha;
        held.velocity = velocity;
        held.last_com = com;
        let mass_kg = self.config.block_mass_g * 1e-3;
        let load = grip::load(
            &self.config.gripper,
            &held.contact,
            &self.cup,
            com,
            mass_kg,
            held.accel,
            self.seal.vacuum_kpa(),
        );
        held.load = Some(load);
        self.held = Some(held);
        if !pump_on {
            if load.failure(&self.config.gripper).is_some() {
                self.let_go(held);
                self.push(WorldEvent::Released {
                    time_s: self.time_s,
                    id: held.index,
                });
            }
            return;
        }
        // While the block still touches the board or other blocks they carry (part of) it, and
        // the load model, which has the cup carry everything, would judge too early.
        if !held.lifted {
            if self.held_block_touches() {
                return;
            }
            if let Some(h) = self.held.as_mut() {
                h.lifted = true;
            }
        }
        if let Some(reason) = load.failure(&self.config.gripper) {
            self.drop_held(held, reason);
        }
    }

    /// Whether the held block has an active contact (board or block).
    fn held_block_touches(&self) -> bool {
        let Some(block) = self.held.and_then(|h| self.blocks.get(h.index)) else {
            return false;
        };
        self.physics
            .narrow_phase
            .contact_pairs_with(block.collider)
            .any(|pair| pair.has_any_active_contact())
    }

    /// After the solver: a held block pushed off its grip (a collision) is lost. Not before it
    /// has first left its support: the cup's lip gives there (`lip_mm`), while the fixed joint
    /// that stands for the grip would drive the block into the board by the servos' last
    /// fraction of a millimetre of settling, which the solver answers by turning the block in
    /// place; once the block is off its support the joint holds it where the grip formed.
    fn check_slip(&mut self) {
        let Some(held) = self.held else {
            return;
        };
        if self.held_block_touches() {
            return;
        }
        let Some(actual) = self.block_pose(held.index) else {
            return;
        };
        let expected = self.cup * held.rel;
        let (d, a) = grip::slip(&expected, &actual);
        let g = &self.config.gripper;
        if d > g.slip_limit_mm * M_PER_MM || a > g.slip_limit_rad {
            self.drop_held(held, DropReason::Struck);
        }
    }

    /// Marks which blocks touch an arm link or the held block in `self.touched`.
    fn mark_arm_touches(&mut self) {
        self.touched.iter_mut().for_each(|t| *t = false);
        let held_collider = self
            .held
            .and_then(|h| self.blocks.get(h.index))
            .map(|b| b.collider);
        let narrow = &self.physics.narrow_phase;
        let sources = self.arm.colliders.iter().copied().chain(held_collider);
        for source in sources {
            for pair in narrow.contact_pairs_with(source) {
                if !pair.has_any_active_contact() {
                    continue;
                }
                let other = if pair.collider1 == source {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if let Some(index) = self.block_index(other)
                    && let Some(t) = self.touched.get_mut(index)
                {
                    *t = true;
                }
            }
        }
    }

    fn block_index(&self, collider: ColliderHandle) -> Option<usize> {
        let data = self.physics.colliders.get(collider)?.user_data;
        usize::try_from(data).ok()?.checked_sub(1)
    }

    /// The moving free block touching block `index` that moves fastest, if any.
    fn moving_neighbour(&self, index: usize) -> Option<usize> {
        let collider = self.blocks.get(index)?.collider;
        let mut best: Option<(usize, f64)> = None;
        for pair in self.physics.narrow_phase.contact_pairs_with(collider) {
            if !pair.has_any_active_contact() {
                continue;
            }
            let other = if pair.collider1 == collider {
                pair.collider2
            } else {
                pair.collider1
            };
            let Some(j) = self.block_index(other) else {
                continue;
            };
            let speed = self
                .physics
                .bodies
                .get(self.blocks[j].body)
                .map_or(0.0, |b| b.linvel().length());
            if best.is_none_or(|(_, s)| speed > s) {
                best = Some((j, speed));
            }
        }
        best.map(|(j, _)| j)
    }

    /// Rest and knock bookkeeping of every free block.
    fn watch_blocks(&mut self, dt_s: f64) {
        self.mark_arm_touches();
        let held = self.held.map(|h| h.index);
        for index in 0..self.blocks.len() {
            if Some(index) == held {
                continue;
            }
            let Some(body) = self.physics.bodies.get(self.blocks[index].body) else {
                continue;
            };
            let pose = *body.position();
            let speed = body.linvel().length();
            let spin = body.angvel().length();
            let touched = self.touched[index];
            let monitor = &mut self.blocks[index].monitor;
            if touched && monitor.rest.is_some() {
                monitor.touched_by_arm = true;
            }
            let by_arm = monitor.touched_by_arm || touched;
            if let Watch::Left(moved_m, turned_rad) =
                monitor.update(&self.config.monitor, dt_s, &pose, speed, spin)
            {
                let half = self.config.block_size_mm / 2.0 * M_PER_MM;
                let cause = if by_arm {
                    if grip::on_face(&self.config.gripper, &self.cup, &pose, half) {
                        KnockCause::Picking
                    } else {
                        KnockCause::Arm
                    }
                } else {
                    self.moving_neighbour(index)
                        .map_or(KnockCause::Unknown, KnockCause::Block)
                };
                self.push(WorldEvent::Knocked {
                    time_s: self.time_s,
                    id: index,
                    cause,
                    moved_mm: moved_m / M_PER_MM,
                    turned_rad,
                });
            }
        }
    }

    /// Steps with the arm still and the vacuum as it is until every free block is at rest, for at
    /// most `max_s` seconds in 1 ms steps. Returns whether the world settled.
    pub fn settle(&mut self, max_s: f64) -> Result<bool, WorldError> {
        let q = self.joints_rad;
        let vacuum = self.held.is_some();
        let mut t = 0.0;
        while !self.is_settled() {
            if t >= max_s {
                return Ok(false);
            }
            self.step(1e-3, &q, vacuum)?;
            t += 1e-3;
        }
        Ok(true)
    }

    /// Whether every block not held is at rest.
    pub fn is_settled(&self) -> bool {
        let held = self.held.map(|h| h.index);
        self.blocks
            .iter()
            .enumerate()
            .all(|(i, b)| Some(i) == held || b.monitor.rest.is_some())
    }

    /// Time of the world: the sum of the steps, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The joints of the last step (or the start), motor frame, rad.
    pub fn joints_rad(&self) -> &Joints {
        &self.joints_rad
    }

    /// The cup face pose (FK tool frame) after the last step, mm.
    pub fn cup_pose(&self) -> Se3 {
        self.config.arm.fk(&self.joints_rad)
    }

    /// The face the arm's end bears on, or is within a few millimetres of ([`crate::support`]):
    /// under a held block the nearest free block's top or the board, else the free block's top
    /// under the cup face (the cup within 30 degrees of square to it). The servos' step takes it
    /// as a contact, so the joints stop on it instead of the solver shoving the block away.
    pub fn support(&self) -> Option<Support> {
        self.bearing().map(|(s, _)| s)
    }

    /// [`World::support`] and the block whose face it is (`None`: the board).
    fn bearing(&self) -> Option<(Support, Option<usize>)> {
        let half = self.config.block_size_mm / 2.0 * M_PER_MM;
        let g = &self.config.gripper;
        let (point, soft_mm, mut best) = match self.held {
            Some(h) => {
                let bottom = support::bottom_face(&(self.cup * h.rel), half);
                let p = bottom.centre;
                let board = Face {
                    centre: DVec3::new(p.x, p.y, 0.0),
                    normal: DVec3::Z,
                    half_m: f64::INFINITY,
                };
                (p, 0.0, board.height_over(p).map(|h| (h, board, None)))
            }
            None => (self.cup.translation, g.lip_mm, None),
        };
        let approach = self.cup.rotation * DVec3::Z;
        for index in 0..self.blocks.len() {
            if self.held.is_some_and(|h| h.index == index) {
                continue;
            }
            let Some(pose) = self.block_pose(index) else {
                continue;
            };
            let face = support::top_face(&pose, half);
            if self.held.is_none() && (-approach).dot(face.normal) < 30f64.to_radians().cos() {
                continue;
            }
            if let Some(h) = face.height_over(point)
                && best.is_none_or(|(b, _, _)| h < b)
            {
                best = Some((h, face, Some(index)));
            }
        }
        best.map(|(_, face, index)| {
            (
                support::support_on(g, &self.cup, point, &face, soft_mm),
                index,
            )
        })
    }

    /// The face's push on the block the arm's end bears on, as an impulse over `dt_s` at the
    /// bearing point: the reaction of the force the servos' step feels.
    fn press_support(&mut self, dt_s: f64) {
        let Some((s, Some(index))) = self.bearing() else {
            return;
        };
        let cup = self.config.arm.fk(&self.joints_rad);
        let (force_n, _) = s.push_n(s.depth_mm(&cup));
        if force_n <= 0.0 {
            return;
        }
        let n = DVec3::from_array(s.normal);
        let at = self
            .cup
            .transform_point(DVec3::from_array(s.tool_point_mm) * M_PER_MM);
        if let Some(body) = self
            .blocks
            .get(index)
            .and_then(|b| self.physics.bodies.get_mut(b.body))
        {
            body.apply_impulse_at_point(-n * force_n * dt_s, at, true);
        }
    }

    /// The id of the block the cup holds.
    pub fn held(&self) -> Option<usize> {
        self.held.map(|h| h.index)
    }

    /// The vacuum in the cup after the last step, kPa (0 unless sealed on a block).
    pub fn cup_vacuum_kpa(&self) -> f64 {
        self.seal.vacuum_kpa()
    }

    /// The load on the cup of the held block at the last step, if one is held.
    pub fn grip_load(&self) -> Option<GripLoad> {
        self.held.and_then(|h| h.load)
    }

    /// Events of the last step.
    pub fn events(&self) -> &[WorldEvent] {
        &self.events
    }

    /// Counts of every event since the world was made.
    pub fn counts(&self) -> EventCounts {
        self.counts
    }

    /// The configuration the world was built with.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Number of blocks (ids are `0..len`).
    pub fn len(&self) -> usize {
        self.blocks.len()
    }

    /// Whether the world has no blocks.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }
}
