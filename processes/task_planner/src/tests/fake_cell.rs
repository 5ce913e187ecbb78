//! A small deterministic cell for the planner's tests: a kinematic arm that follows plans
//! exactly, a suction cup that grips the block under it while the pump is on (and drops it where
//! released, onto whatever is below), and a camera that sees the blocks at 30 Hz with seeded
//! noise and a detector latency. Faults are injected by the tests: grasps that do not take,
//! releases that land off, a tower knocked over, a camera that freezes.

use kinematics::{Joints, Se3};
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::{
    ArmMode, ArmStateV1, ArmStatusV2, BlockColor, BlockDetectionsV1, BlockV1, RejectCode,
};
use trajectory::Plan;

use crate::PlanOut;
use crate::config::PlannerConfig;

/// Camera frame period, ns (30 Hz).
pub const FRAME_PERIOD_NS: u64 = 33_333_333;
/// Time from capture to detections published, ns.
pub const DETECT_LATENCY_NS: u64 = 45_000_000;

/// One block of the fake world: centre of the cube and yaw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FakeBlock {
    pub color: BlockColor,
    pub centre_mm: [f64; 3],
    pub yaw_rad: f64,
}

#[derive(Debug)]
struct Active {
    id: u64,
    plan: Plan,
    start_ns: u64,
}

/// The fake cell.
#[derive(Debug)]
pub struct FakeCell {
    cfg: PlannerConfig,
    /// The arm as it is (the planner's `cfg.arm` unless a test makes it imperfect).
    pub true_arm: kinematics::Arm,
    pub blocks: Vec<FakeBlock>,
    q: Joints,
    active: Option<Active>,
    pending: Option<PlanOut>,
    pump: bool,
    /// Held block and its pose in the cup frame.
    held: Option<(usize, Se3)>,
    /// Whether this pump-on period may still grip (false after a failed grasp was injected).
    may_grip: bool,
    rng: ChaCha8Rng,
    pub noise_mm: f64,
    pub state: ArmStateV1,
    pub status: ArmStatusV2,
    pub detections: Option<BlockDetectionsV1>,
    queued: Vec<BlockDetectionsV1>,
    next_frame_ns: u64,
    frame_seq: u64,
    /// The camera captures nothing while set.
    pub camera_frozen: bool,
    /// Grasps (pump-on periods) that will not take.
    pub fail_grasps: u32,
    /// Offset added to the next released block's centre, mm.
    pub offset_next_release: Option<[f64; 2]>,
    /// When the last plan ended, ns (for the stale-detection invariant).
    pub last_motion_end_ns: u64,
    /// Whether that motion let a block go (its pump went off on the way).
    pub last_motion_released: bool,
    /// Times the arm or a held block ran into a block.
    pub knocks: usize,
    /// What the first knock was.
    pub first_knock: Option<String>,
    /// Times a plan was refused.
    pub rejects: usize,
    /// Blocks the camera does not see while the arm stands straight up over its base (shoulder
    /// and elbow within 0.05 rad of 0), as the links hide a strip of the board from it.
    pub hidden_by_upright_arm: Vec<usize>,
}

impl FakeCell {
    pub fn new(cfg: &PlannerConfig, blocks: Vec<FakeBlock>, q0: Joints, seed: u64) -> Self {
        let mut cell = Self {
            cfg: cfg.clone(),
            true_arm: cfg.arm.clone(),
            blocks,
            q: q0,
            active: None,
            pending: None,
            pump: false,
            held: None,
            may_grip: true,
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise_mm: 0.8,
            state: ArmStateV1::default(),
            status: ArmStatusV2::default(),
            detections: None,
            queued: Vec::new(),
            next_frame_ns: 0,
            frame_seq: 0,
            camera_frozen: false,
            fail_grasps: 0,
            offset_next_release: None,
            last_motion_end_ns: 0,
            last_motion_released: false,
            knocks: 0,
            first_knock: None,
            rejects: 0,
            hidden_by_upright_arm: Vec::new(),
        };
        cell.fill_state(0);
        cell
    }

    /// A plan arrives; the cell takes it at its next step.
    pub fn submit(&mut self, plan: PlanOut) {
        self.pending = Some(plan);
    }

    pub fn holding(&self) -> bool {
        self.held.is_some()
    }

    /// Advances the cell to `now_ns`.
    pub fn step(&mut self, now_ns: u64) {
        if let Some(p) = self.pending.take() {
            self.take(now_ns, p);
        }
        if let Some(active) = &self.active {
            let t_s = now_ns.saturating_sub(active.start_ns) as f64 / 1e9;
            let sample = active.plan.sample(t_s);
            let done = t_s >= active.plan.duration_s() + self.cfg.lookahead_s;
            let released = active.plan.pump_events().any(|(_, on)| !on);
            self.q = sample.q_rad;
            self.set_pump(sample.pump_on);
            if done {
                self.last_motion_released = released;
                self.active = None;
                self.last_motion_end_ns = now_ns;
            }
        }
        self.move_held();
        self.grip();
        self.check_knocks();
        self.camera(now_ns);
        self.fill_state(now_ns);
    }

    fn take(&mut self, now_ns: u64, p: PlanOut) {
        let first = p.plan.knots()[0].q_rad;
        let off = first
            .iter()
            .zip(&self.q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let limits = self.cfg.arm.limits();
        let min: Joints = std::array::from_fn(|j| limits[j].min_rad);
        let max: Joints = std::array::from_fn(|j| limits[j].max_rad);
        let checked = p.plan.validate_limits(&self.cfg.limits, &min, &max);
        if off > 0.05 || checked.is_err() {
            self.rejects += 1;
            let text = format!("start {off:.3} rad away, limits {checked:?}");
            self.status
                .record_reject(p.plan_id, RejectCode::StartMismatch, &text);
            return;
        }
        self.status.accepted_plans += 1;
        self.active = Some(Active {
            id: p.plan_id,
            plan: p.plan,
            start_ns: now_ns,
        });
    }

    fn cup(&self) -> Se3 {
        self.true_arm.fk(&self.q)
    }

    fn set_pump(&mut self, on: bool) {
        if on && !self.pump {
            self.may_grip = self.fail_grasps == 0;
            self.fail_grasps = self.fail_grasps.saturating_sub(1);
        }
        if !on && self.pump {
            self.release();
        }
        self.pump = on;
    }

    fn grip(&mut self) {
        if !self.pump || self.held.is_some() || !self.may_grip {
            return;
        }
        let cup = self.cup();
        let axis = cup.rotation * Vector3::z();
        if axis.z > -0.95 {
            return;
        }
        let s = self.cfg.block_size_mm;
        let c = cup.translation_mm;
        let found = self.blocks.iter().position(|b| {
            let top = b.centre_mm[2] + s / 2.0;
            (b.centre_mm[0] - c.x).hypot(b.centre_mm[1] - c.y) < 8.0
                && (c.z - top) < 3.0
                && (c.z - top) > -3.0
        });
        if let Some(i) = found {
            let b = &self.blocks[i];
            // The suction pulls the top face onto the cup face.
            let mut centre = b.centre_mm;
            centre[2] = c.z - s / 2.0;
            let pose = Se3::new(
                Rotation3::from_axis_angle(&Vector3::z_axis(), b.yaw_rad),
                Vector3::from(centre),
            );
            self.held = Some((i, cup.inverse().compose(&pose)));
        }
    }

    fn move_held(&mut self) {
        if let Some((i, rel)) = self.held {
            let pose = self.cup().compose(&rel);
            self.blocks[i].centre_mm = pose.position_mm();
        }
    }

    fn release(&mut self) {
        let Some((i, rel)) = self.held.take() else {
            return;
        };
        let pose = self.cup().compose(&rel);
        let s = self.cfg.block_size_mm;
        // Yaw of the block: a horizontal face normal's direction, folded into a quarter turn.
        let m = pose.rotation.matrix();
        let axis = (0..3)
            .map(|k| m.column(k).into_owned())
            .min_by(|a, b| a.z.abs().total_cmp(&b.z.abs()))
            .unwrap_or_else(Vector3::x);
        let yaw = fold_quarter(axis.y.atan2(axis.x));
        let mut c = pose.position_mm();
        if let Some([dx, dy]) = self.offset_next_release.take() {
            c[0] += dx;
            c[1] += dy;
        }
        // Falls onto the highest support under its centre.
        let support = self
            .blocks
            .iter()
            .enumerate()
            .filter(|&(j, o)| {
                j != i
                    && (o.centre_mm[0] - c[0]).hypot(o.centre_mm[1] - c[1]) < 0.9 * s
                    && o.centre_mm[2] < c[2]
            })
            .map(|(_, o)| o.centre_mm[2] + s / 2.0)
            .fold(0.0, f64::max);
        self.blocks[i] = FakeBlock {
            color: self.blocks[i].color,
            centre_mm: [c[0], c[1], support + s / 2.0],
            yaw_rad: yaw,
        };
    }

    fn check_knocks(&mut self) {
        let s = self.cfg.block_size_mm;
        let held = self.held.map(|(i, _)| i);
        let cup = self.cup().translation_mm;
        for (j, o) in self.blocks.iter().enumerate() {
            if Some(j) == held {
                continue;
            }
            let top = o.centre_mm[2] + s / 2.0;
            // The cup face more than 2 mm inside another block.
            let (sin, cos) = o.yaw_rad.sin_cos();
            let (dx, dy) = (cup.x - o.centre_mm[0], cup.y - o.centre_mm[1]);
            let local = [dx * cos + dy * sin, -dx * sin + dy * cos];
            let cup_in = local.iter().all(|d| d.abs() < 0.5 * s - 2.0)
                && cup.z < top - 2.0
                && cup.z > o.centre_mm[2] - 0.5 * s;
            // The held block overlapping another.
            let held_in = held.is_some_and(|h| {
                let b = self.blocks[h].centre_mm;
                (b[0] - o.centre_mm[0]).abs() < 0.9 * s
                    && (b[1] - o.centre_mm[1]).abs() < 0.9 * s
                    && (b[2] - o.centre_mm[2]).abs() < 0.9 * s
            });
            if cup_in || held_in {
                self.knocks += 1;
                if self.first_knock.is_none() {
                    self.first_knock = Some(format!(
                        "plan {:?} t {:?}: {} (cup {cup_in}, held {held_in}) at {:.1?}, cup {:.1?}, held {:?}",
                        self.active.as_ref().map(|a| a.id),
                        self.active.as_ref().map(|a| a.start_ns),
                        o.color,
                        o.centre_mm,
                        [cup.x, cup.y, cup.z],
                        held.map(|h| self.blocks[h].centre_mm)
                    ));
                }
            }
        }
    }

    fn camera(&mut self, now_ns: u64) {
        if let Some(pos) = self.queued.iter().rposition(|d| d.stamp_ns <= now_ns) {
            self.detections = Some(self.queued[pos]);
            self.queued.drain(..=pos);
        }
        if now_ns < self.next_frame_ns {
            return;
        }
        self.next_frame_ns = now_ns + FRAME_PERIOD_NS;
        if self.camera_frozen {
            return;
        }
        self.frame_seq += 1;
        let mut d = BlockDetectionsV1 {
            seq: self.frame_seq,
            stamp_ns: now_ns + DETECT_LATENCY_NS,
            frame_seq: self.frame_seq,
            frame_stamp_ns: now_ns,
            ..BlockDetectionsV1::default()
        };
        let s = self.cfg.block_size_mm;
        let held = self.held.map(|(i, _)| i);
        let cup = self.cup().translation_mm;
        let noise = self.noise_mm;
        let upright = self.q[1].abs() < 0.05 && self.q[2].abs() < 0.05;
        for (i, b) in self.blocks.iter().enumerate() {
            // The held block is masked with the arm; so is what the hand hides.
            let hidden = ((b.centre_mm[0] - cup.x).hypot(b.centre_mm[1] - cup.y) < 25.0
                && cup.z > b.centre_mm[2])
                || (upright && self.hidden_by_upright_arm.contains(&i));
            if Some(i) == held || hidden {
                continue;
            }
            let top = b.centre_mm[2] + s / 2.0;
            let mut n = || self.rng.gen_range(-noise..=noise);
            let block = BlockV1 {
                color: b.color.code(),
                // Heights are small and positive: the cast cannot truncate.
                layer: ((top / s).round() as u8).clamp(1, 8),
                x_mm: b.centre_mm[0] + n(),
                y_mm: b.centre_mm[1] + n(),
                z_mm: top + 0.5 * n(),
                yaw_rad: fold_quarter(b.yaw_rad + 0.01 * n()),
                u_px: 320.0,
                v_px: 240.0,
                confidence: 0.95,
                ..BlockV1::default()
            };
            let _ = d.push_block(block);
        }
        self.queued.push(d);
    }

    fn fill_state(&mut self, now_ns: u64) {
        let (id, t) = match &self.active {
            Some(a) => (a.id, now_ns.saturating_sub(a.start_ns)),
            None => (0, 0),
        };
        let mode = if id == 0 {
            ArmMode::Holding
        } else {
            ArmMode::Following
        };
        self.state = ArmStateV1 {
            seq: self.state.seq + 1,
            stamp_ns: now_ns,
            position_rad: self.q,
            plan_id: id,
            plan_time_ns: t,
            pump_on: u8::from(self.pump),
            pump_confirmed: u8::from(self.pump),
            mode: mode.code(),
            ..ArmStateV1::default()
        };
        self.status.stamp_ns = now_ns;
        self.status.mode = mode.code();
        self.status.active_plan_id = id;
    }

    /// Knocks the top `n` blocks of the column at `xy` off to free places on the board.
    pub fn knock_column(&mut self, xy: [f64; 2], n: usize) -> usize {
        let s = self.cfg.block_size_mm;
        let mut column: Vec<usize> = (0..self.blocks.len())
            .filter(|&i| {
                let c = self.blocks[i].centre_mm;
                (c[0] - xy[0]).hypot(c[1] - xy[1]) < 0.7 * s
            })
            .collect();
        column
            .sort_by(|&a, &b| self.blocks[b].centre_mm[2].total_cmp(&self.blocks[a].centre_mm[2]));
        let mut moved = 0;
        for &i in column.iter().take(n) {
            let spot = free_spot(&self.blocks, s, &mut self.rng, &[xy]);
            if let Some(p) = spot {
                self.blocks[i].centre_mm = [p[0], p[1], s / 2.0];
                self.blocks[i].yaw_rad = self.rng.gen_range(-0.7..0.7);
                moved += 1;
            }
        }
        moved
    }
}

/// An angle folded into `[-pi/4, pi/4)`.
pub fn fold_quarter(a: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    (a + q / 2.0).rem_euclid(q) - q / 2.0
}

/// A random spot 100 ..= 210 mm from the base, clear of `blocks` and of `avoid` (1.5 blocks).
pub fn free_spot(
    blocks: &[FakeBlock],
    s: f64,
    rng: &mut ChaCha8Rng,
    avoid: &[[f64; 2]],
) -> Option<[f64; 2]> {
    for _ in 0..2000 {
        let r = rng.gen_range(100.0..=210.0);
        let a = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
        let p = [r * f64::cos(a), r * f64::sin(a)];
        let clear = blocks
            .iter()
            .all(|b| (b.centre_mm[0] - p[0]).hypot(b.centre_mm[1] - p[1]) > 1.42 * s + 10.0)
            && avoid
                .iter()
                .all(|q| (q[0] - p[0]).hypot(q[1] - p[1]) > 1.5 * s + 10.0);
        if clear {
            return Some(p);
        }
    }
    None
}
