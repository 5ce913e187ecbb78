//! What the world is built from: the cell's geometry and materials, and the suction cup's model.

use kinematics::{Arm, JOINTS, Joints};
use rt_config::CellConfig;
use shared_types::BlockColor;

use crate::error::WorldError;

/// The pump, the tube and the leak behind the cup's vacuum ([`crate::vacuum`]).
///
/// The seed names no pump ("a brushed motor vacuum pump", II-E): these are a typical small 12 V
/// DC diaphragm pump's. Each figure's source is beside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VacuumModel {
    /// The pump's rated (dead-headed) vacuum, kPa: a micro vacuum pump draws a sealed container
    /// from 100 kPa down to 60 kPa absolute (ruixupump.com, "Definition of a Small Vacuum Pump",
    /// 2026), i.e. 40 kPa; the many 12 V "370" diaphragm pumps sold are rated 40 to 80 kPa, and
    /// the low end is taken.
    pub pump_rated_vacuum_kpa: f64,
    /// The pump's free-air flow, L/min: a PM6503-12V micro vacuum pump measured 1.9 L/min at
    /// 1.2 W, 12 V (woyaojiankangwang.com, "indirect pumping" test: 550 mL in 17 s).
    pub pump_free_flow_l_min: f64,
    /// Inner diameter of the tube from the pump up the arm, mm: the pump's nozzle is press-fit
    /// into it (seed II-E); such pumps have ~4 to 5 mm nozzles, and 4 mm is taken.
    pub tube_inner_diameter_mm: f64,
    /// Length of the tube, m: from the pump outside the workspace (seed II-E) up the arm, about
    /// the arm's reach (0.45 m) plus the way from the base to beyond the board's edge (~0.5 m).
    pub tube_length_m: f64,
    /// Volume of the cup's own chamber and the pump head's dead volume, mL (a 16 mm cup: ~1 mL,
    /// a diaphragm head: ~0.5 mL).
    pub cup_and_pump_volume_ml: f64,
    /// The leak's conductance, mL/s of ambient air per kPa of vacuum. The seed gives no figure,
    /// only that the cup "equalizes through small inlet leaks" with "a substantial fall time"
    /// (VIII-A); it is the one figure here identified rather than looked up: from the cell's
    /// observed fall, 0.2 to 0.5 s after the pump stops (rexarm-cell.md), its middle, 0.35 s,
    /// for a 25 g block on a centred top grip at steady vacuum (0.75 and 1.6 mL/s/kPa give 0.5
    /// and 0.2 s). As a check, it is the laminar flow under the lip through a gap of 16 um
    /// (`C = pi d h^3 / (12 mu l)`, 1 mm of lip contact), the roughness of sanded wood.
    pub leak_ml_s_kpa: f64,
}

impl Default for VacuumModel {
    fn default() -> Self {
        Self {
            pump_rated_vacuum_kpa: 40.0,
            pump_free_flow_l_min: 1.9,
            tube_inner_diameter_mm: 4.0,
            tube_length_m: 1.0,
            cup_and_pump_volume_ml: 1.5,
            leak_ml_s_kpa: 1.017,
        }
    }
}

impl VacuumModel {
    /// The evacuated volume (tube, cup, pump head), m^3.
    pub fn volume_m3(&self) -> f64 {
        let r_m = self.tube_inner_diameter_mm * 0.5e-3;
        std::f64::consts::PI * r_m * r_m * self.tube_length_m + self.cup_and_pump_volume_ml * 1e-6
    }

    /// The leak's conductance in SI, m^3/s of ambient air per Pa.
    pub fn leak_conductance_m3_s_pa(&self) -> f64 {
        self.leak_ml_s_kpa * 1e-6 * 1e-3
    }
}

/// The suction cup and its rigid support (seed II-D), the figures behind a grip.
///
/// The load model (see the crate docs, "Grip"): the seal holds while
/// `N + 4 |M| / r <= coverage * F` and the shear stays within `cup_friction * (coverage * F - N)`,
/// with `F = dp * pi * r^2` and `dp` the vacuum in the cup now ([`crate::vacuum::Seal`]: up to
/// ~15.9 kPa, 3.2 N, with the default pump and leak). With the defaults a centred top grip of
/// a 25 g block at steady vacuum uses ~8 % of the grip, and a side grip holds only with the
/// support under the block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperModel {
    /// Effective diameter of the cup's sealed area, mm (`[gripper] cup_diameter_mm`).
    pub cup_diameter_mm: f64,
    /// The pump, tube and leak.
    pub vacuum: VacuumModel,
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
    /// Axial stiffness of the lip, N/mm, while it is pressed onto a face ([`crate::Support`]).
    /// An estimate from the model's own figures, not a measurement: a flat cup's lip flattens
    /// under its own pull once sealed, so its `lip_mm` take about the steady pull (3.2 N, see
    /// above): 3.2 N / 2 mm = 1.6 N/mm.
    pub lip_stiffness_n_per_mm: f64,
    /// Stiffness past the lip (the cup's rigid body on the face, or a held block on the one below:
    /// the cup mount, the bracket and the wood in series), N/mm. An estimate: at the servos'
    /// push of a few newtons any figure from 50 to 500 N/mm leaves the depth within 0.1 mm.
    pub rigid_stiffness_n_per_mm: f64,
}

impl Default for GripperModel {
    fn default() -> Self {
        Self {
            cup_diameter_mm: rt_config::GripperConfig::default().cup_diameter_mm,
            vacuum: VacuumModel::default(),
            cup_friction: 0.8,
            lip_mm: 2.0,
            attach_distance_mm: 3.0,
            attach_angle_rad: 10f64.to_radians(),
            support_offset_mm: Some(12.0),
            slip_limit_mm: 3.0,
            slip_limit_rad: 8f64.to_radians(),
            accel_filter_s: 0.01,
            lip_stiffness_n_per_mm: 1.6,
            rigid_stiffness_n_per_mm: 200.0,
        }
    }
}

impl GripperModel {
    /// Radius of the cup's sealed area, m.
    pub fn cup_radius_m(&self) -> f64 {
        self.cup_diameter_mm * 0.5e-3
    }

    /// Pull of a sealed, fully covered cup at a vacuum of `vacuum_kpa`, N.
    pub fn pull_n(&self, vacuum_kpa: f64) -> f64 {
        let r_m = self.cup_radius_m();
        vacuum_kpa * 1e3 * std::f64::consts::PI * r_m * r_m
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
            gripper: GripperModel {
                cup_diameter_mm: cell.gripper().cup_diameter_mm,
                ..GripperModel::default()
            },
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
            ("gripper.cup_diameter_mm", g.cup_diameter_mm),
            (
                "gripper.vacuum.pump_rated_vacuum_kpa",
                g.vacuum.pump_rated_vacuum_kpa,
            ),
            (
                "gripper.vacuum.pump_free_flow_l_min",
                g.vacuum.pump_free_flow_l_min,
            ),
            (
                "gripper.vacuum.tube_inner_diameter_mm",
                g.vacuum.tube_inner_diameter_mm,
            ),
            ("gripper.vacuum.tube_length_m", g.vacuum.tube_length_m),
            (
                "gripper.vacuum.cup_and_pump_volume_ml",
                g.vacuum.cup_and_pump_volume_ml,
            ),
            ("gripper.vacuum.leak_ml_s_kpa", g.vacuum.leak_ml_s_kpa),
            ("gripper.attach_distance_mm", g.attach_distance_mm),
            ("gripper.attach_angle_rad", g.attach_angle_rad),
            ("gripper.slip_limit_mm", g.slip_limit_mm),
            ("gripper.slip_limit_rad", g.slip_limit_rad),
            ("gripper.accel_filter_s", g.accel_filter_s),
            ("gripper.lip_stiffness_n_per_mm", g.lip_stiffness_n_per_mm),
            (
                "gripper.rigid_stiffness_n_per_mm",
                g.rigid_stiffness_n_per_mm,
            ),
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
