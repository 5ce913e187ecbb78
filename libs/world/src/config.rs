//! What the world is built from: the cell's geometry and materials, and the suction cup's model.

use kinematics::{Arm, JOINTS, Joints};
use rt_config::CellConfig;
use shared_types::BlockColor;

use crate::error::WorldError;

/// The suction cup and its rigid support (seed II-D), the figures behind a grip.
///
/// The load model (see the crate docs, "Grip"): the seal holds while
/// `N + 4 |M| / r <= coverage * F_max` and the shear stays within `cup_friction * (coverage * F_max - N)`,
/// with `F_max = vacuum_kpa * pi * r^2`. With the defaults a centred top grip of a 25 g block
/// uses ~13 % of the grip, a top grip more than ~13 mm off centre drops, and a side grip holds
/// only with the support under the block (at rest it uses ~20 % of the grip then; the seed's
/// gripper carried side grips reliably, so a supported side grip must have room for the
/// accelerations of a carry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperModel {
    /// Radius of the cup's lip, mm.
    pub cup_radius_mm: f64,
    /// Pressure difference the pump holds in a sealed cup, kPa.
    pub vacuum_kpa: f64,
    /// Friction of the rubber lip on the block face.
    pub cup_friction: f64,
    /// How far the lip stands out beyond the rigid cup body, mm: the face of the cup (the FK tool
    /// frame) is the lip's free end, the collider stops this far behind it, so the cup can press
    /// onto a face by this much without pushing the block.
    pub lip_mm: f64,
    /// A grip forms when the cup face is at most this far from a block face, mm (and at most
    /// `lip_mm` pressed into it).
    pub attach_distance_mm: f64,
    /// ... and the cup axis within this angle of the face's inward normal, rad.
    pub attach_angle_rad: f64,
    /// The rigid support beside the cup (seed II-D, Fig. 3): it bears on the gripped face this far
    /// from the cup centre along the cup frame's -x axis (below the cup in a side grip with
    /// `grasp::side(.., roll = 0)`). `None`: a bare cup, which cannot hold a side grip.
    pub support_offset_mm: Option<f64>,
    /// A held block pushed this far from where the cup holds it (a collision) breaks the seal, mm.
    pub slip_limit_mm: f64,
    /// ... or turned this far, rad.
    pub slip_limit_rad: f64,
    /// Time constant of the low-pass filter on the cup's acceleration that enters the load, s
    /// (the lip's compliance; it also keeps the servos' step-wise motion from spiking the load).
    pub accel_filter_s: f64,
}

impl Default for GripperModel {
    fn default() -> Self {
        Self {
            cup_radius_mm: 8.0,
            vacuum_kpa: 9.5,
            cup_friction: 0.8,
            lip_mm: 2.0,
            attach_distance_mm: 3.0,
            attach_angle_rad: 10f64.to_radians(),
            support_offset_mm: Some(12.0),
            slip_limit_mm: 3.0,
            slip_limit_rad: 8f64.to_radians(),
            accel_filter_s: 0.01,
        }
    }
}

impl GripperModel {
    /// Largest pull of a sealed, fully covered cup, N.
    pub fn max_pull_n(&self) -> f64 {
        let r_m = self.cup_radius_mm * 1e-3;
        self.vacuum_kpa * 1e3 * std::f64::consts::PI * r_m * r_m
    }
}

/// Thresholds of the block monitor (rest, knocks).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorModel {
    /// A block is still when slower than this, mm/s ...
    pub rest_speed_mm_s: f64,
    /// ... and turning slower than this, rad/s ...
    pub rest_spin_rad_s: f64,
    /// ... for this long, s; then it is at rest and its pose is the reference for knocks.
    pub rest_time_s: f64,
    /// A block at rest that moves this far from its rest pose is knocked, mm ...
    pub knock_distance_mm: f64,
    /// ... or turns this far (tilt or yaw), rad.
    pub knock_angle_rad: f64,
}

impl Default for MonitorModel {
    fn default() -> Self {
        Self {
            rest_speed_mm_s: 2.0,
            rest_spin_rad_s: 0.05,
            rest_time_s: 0.05,
            knock_distance_mm: 3.0,
            knock_angle_rad: 5f64.to_radians(),
        }
    }
}

/// Sizes of the arm's solids: one geometry with the servo loop's motion check.
pub use kinematics::solids::ArmSolids;

/// Everything [`World::new`](crate::World::new) and [`Scene::random`](crate::Scene::random) need.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    /// The arm (FK of every link frame).
    pub arm: Arm,
    /// Joints of the arm when the world is created, motor frame, rad.
    pub start_joints_rad: Joints,
    /// Side of the square board, mm.
    pub board_size_mm: f64,
    /// Edge of a block, mm.
    pub block_size_mm: f64,
    /// Mass of a block, g.
    pub block_mass_g: f64,
    /// Coulomb friction, block on block and block on board.
    pub block_friction: f64,
    /// The colours of one set, in task order.
    pub colors: Vec<BlockColor>,
    /// Radial reach asked of the gripper, mm from the base axis: nearest ...
    pub reach_min_mm: f64,
    /// ... and farthest.
    pub reach_max_mm: f64,
    /// Stack location `[task] stack_x_mm, stack_y_mm`, kept free by random scenes.
    pub stack_xy_mm: [f64; 2],
    /// Buffer rectangle of `[task]`, `[min_x, max_x, min_y, max_y]` mm, kept free.
    pub buffer_mm: [f64; 4],
    /// The suction cup.
    pub gripper: GripperModel,
    /// Rest and knock thresholds.
    pub monitor: MonitorModel,
    /// The arm's solids.
    pub solids: ArmSolids,
    /// Solver iterations per step (rapier's substeps).
    pub solver_iterations: usize,
}

impl WorldConfig {
    /// From the cell config: `[arm]` (tables, limits, reach), `[board]`, `[blocks]`, `[task]`;
    /// the arm starts at zero joints (upright). The cup's and monitor's models take their defaults.
    pub fn from_cell(cell: &CellConfig) -> Result<Self, WorldError> {
        let blocks = cell.blocks();
        let mut colors = Vec::with_capacity(blocks.colors.len());
        for name in &blocks.colors {
            let color = name
                .parse::<BlockColor>()
                .map_err(|_| WorldError::BadConfig {
                    what: "blocks.colors",
                    value: f64::NAN,
                    reason: "a colour name is not a BlockColor",
                })?;
            colors.push(color);
        }
        let task = cell.task();
        let config = Self {
            arm: cell.arm().clone(),
            start_joints_rad: [0.0; JOINTS],
            board_size_mm: cell.board().size_mm,
            block_size_mm: blocks.size_mm,
            block_mass_g: blocks.mass_g,
            block_friction: blocks.friction,
            colors,
            reach_min_mm: cell.file().arm.reach_min_mm,
            reach_max_mm: cell.file().arm.reach_max_mm,
            stack_xy_mm: [task.stack_x_mm, task.stack_y_mm],
            buffer_mm: [
                task.buffer_min_x_mm,
                task.buffer_max_x_mm,
                task.buffer_min_y_mm,
                task.buffer_max_y_mm,
            ],
            gripper: GripperModel::default(),
            monitor: MonitorModel::default(),
            solids: ArmSolids::default(),
            solver_iterations: 4,
        };
        config.check()?;
        Ok(config)
    }

    /// The defaults of `rt_config` (the seed's cell: 608 mm board, 35 mm 25 g blocks).
    pub fn default_cell() -> Self {
        let task = rt_config::TaskConfig::default();
        let blocks = rt_config::BlocksConfig::default();
        Self {
            arm: Arm::rexarm(),
            start_joints_rad: [0.0; JOINTS],
            board_size_mm: rt_config::BoardConfig::default().size_mm,
            block_size_mm: blocks.size_mm,
            block_mass_g: blocks.mass_g,
            block_friction: blocks.friction,
            colors: BlockColor::ALL.to_vec(),
            reach_min_mm: rt_config::DEFAULT_REACH_MIN_MM,
            reach_max_mm: rt_config::DEFAULT_REACH_MAX_MM,
            stack_xy_mm: [task.stack_x_mm, task.stack_y_mm],
            buffer_mm: [
                task.buffer_min_x_mm,
                task.buffer_max_x_mm,
                task.buffer_min_y_mm,
                task.buffer_max_y_mm,
            ],
            gripper: GripperModel::default(),
            monitor: MonitorModel::default(),
            solids: ArmSolids::default(),
            solver_iterations: 4,
        }
    }

    /// Checks every figure is finite and in range, naming the first that is not.
    pub fn check(&self) -> Result<(), WorldError> {
        let g = &self.gripper;
        let m = &self.monitor;
        let s = &self.solids;
        let positive = [
            ("board_size_mm", self.board_size_mm),
            ("block_size_mm", self.block_size_mm),
            ("block_mass_g", self.block_mass_g),
            ("gripper.cup_radius_mm", g.cup_radius_mm),
            ("gripper.vacuum_kpa", g.vacuum_kpa),
            ("gripper.attach_distance_mm", g.attach_distance_mm),
            ("gripper.attach_angle_rad", g.attach_angle_rad),
            ("gripper.slip_limit_mm", g.slip_limit_mm),
            ("gripper.slip_limit_rad", g.slip_limit_rad),
            ("gripper.accel_filter_s", g.accel_filter_s),
            ("monitor.rest_speed_mm_s", m.rest_speed_mm_s),
            ("monitor.rest_spin_rad_s", m.rest_spin_rad_s),
            ("monitor.rest_time_s", m.rest_time_s),
            ("monitor.knock_distance_mm", m.knock_distance_mm),
            ("monitor.knock_angle_rad", m.knock_angle_rad),
            ("solids.turret_radius_mm", s.turret_radius_mm),
            ("solids.upper_arm_radius_mm", s.upper_arm_radius_mm),
            ("solids.forearm_radius_mm", s.forearm_radius_mm),
            ("solids.wrist_radius_mm", s.wrist_radius_mm),
            ("solids.cup_body_radius_mm", s.cup_body_radius_mm),
            ("solids.cup_body_length_mm", s.cup_body_length_mm),
        ];
        for (what, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(WorldError::BadConfig {
                    what,
                    value,
                    reason: "must be finite and positive",
                });
            }
        }
        let non_negative = [
            ("block_friction", self.block_friction),
            ("gripper.cup_friction", g.cup_friction),
            ("gripper.lip_mm", g.lip_mm),
            (
                "gripper.support_offset_mm",
                g.support_offset_mm.unwrap_or(0.0),
            ),
            ("reach_min_mm", self.reach_min_mm),
        ];
        for (what, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(WorldError::BadConfig {
                    what,
                    value,
                    reason: "must be finite and >= 0",
                });
            }
        }
        if !(self.reach_max_mm.is_finite() && self.reach_max_mm > self.reach_min_mm) {
            return Err(WorldError::BadConfig {
                what: "reach_max_mm",
                value: self.reach_max_mm,
                reason: "must be finite and above reach_min_mm",
            });
        }
        if !(1..=32).contains(&self.solver_iterations) {
            return Err(WorldError::BadConfig {
                what: "solver_iterations",
                value: self.solver_iterations as f64,
                reason: "must be 1..=32",
            });
        }
        if self.colors.is_empty() {
            return Err(WorldError::BadConfig {
                what: "colors",
                value: 0.0,
                reason: "needs at least one colour",
            });
        }
        Ok(())
    }
}
