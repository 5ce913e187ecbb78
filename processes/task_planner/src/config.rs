//! The planner's settings: what it takes from the cell file, and the tuning knobs (CLI flags,
//! never config keys) with their defaults.

use dynamixel::model::Model;
use kinematics::Arm;
use rt_config::{CellConfig, ServoModel};
use shared_types::BlockColor;
use trajectory::{PlanOptions, SpeedLimits};

use crate::error::SetupError;
use crate::motion::torque::TorqueModel;

/// Where task 2 ("Line 'em up") puts the blocks: a straight line of equally spaced centres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSpec {
    /// Centre of the line, world x and y, mm.
    pub centre_mm: [f64; 2],
    /// Direction of the line about world z, rad (0 = along +x); the first colour sits at the
    /// negative end.
    pub angle_rad: f64,
    /// Distance between neighbouring centres, mm (at least a block plus a gap).
    pub spacing_mm: f64,
}

/// The planner's tuning: tolerances, timing and budgets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tuning {
    /// A detection is used only if its frame was captured at least this long after the last
    /// motion ended (blocks and arm settled, a whole exposure after the stop), ns; after a pick,
    /// which lets nothing go, any frame captured after the stop counts.
    pub settle_ns: u64,
    /// A placed block whose centre is further than this from its slot is placed again, mm.
    pub place_tolerance_mm: f64,
    /// A block is "still where it was" (a failed grasp) within this distance, mm.
    pub same_place_mm: f64,
    /// Detections below this confidence are ignored.
    pub min_confidence: f64,
    /// Attempts of one step (a grasp, a placement) before the task fails.
    pub max_attempts: u32,
    /// Tower collapses the planner rebuilds from before it gives up.
    pub max_rebuilds: u32,
    /// Pick-and-place moves in one task before it gives up (a bound on any loop).
    pub max_moves: u32,
    /// How long a sent plan may go unaccepted before it is sent again, ns.
    pub accept_timeout_ns: u64,
    /// How long the planner waits for a fresh detection before it reports the camera silent
    /// (it keeps waiting; the status says why), ns.
    pub camera_timeout_ns: u64,
    /// Observations in a row without a needed colour before the task fails.
    pub max_missing_observations: u32,
    /// Clearance kept between the arm (cup, held block, forearm) and other blocks, mm.
    pub clearance_mm: f64,
    /// The held block is released this far above its support, mm.
    pub release_gap_mm: f64,
    /// The pre-place pose above a side placement, mm above the placing pose.
    pub side_preplace_mm: f64,
    /// Where task 2 puts the line.
    pub line: LineSpec,
    /// The observing pose between moves when `observe_cup_down` is off: joints 2 to 5
    /// (shoulder, elbow, wrist 1, wrist 2), rad; the base and the last wrist joint stay where
    /// they are. The default (wrist 2 at -pi/4, the rest 0) is the arm straight up over its base
    /// (the cup ~18 mm off the axis, 427 mm up): the camera above sees the whole board but the
    /// base, and every block and the stack are one short move away (a cup-down holding pose high
    /// over the board is only reachable reaching back over the base on this arm, and its links
    /// cross the camera's view of the stack).
    pub observe_rad: [f64; 4],
    /// When `true`, the observing pose is the cup-down `[task] hold_*` pose instead.
    pub observe_cup_down: bool,
    /// Fastest joint speed while the cup holds a block from the top, rad/s (at most the speed
    /// limits): a base swing at speed throws the block outward, and the moment of that on the
    /// small cup peels it.
    pub holding_max_rad_s: f64,
}

impl Default for Tuning {
    fn default() -> Self {
        Self {
            settle_ns: 50_000_000,
            place_tolerance_mm: 8.0,
            same_place_mm: 12.0,
            min_confidence: 0.5,
            max_attempts: 3,
            max_rebuilds: 2,
            max_moves: 60,
            accept_timeout_ns: 1_500_000_000,
            camera_timeout_ns: 3_000_000_000,
            max_missing_observations: 10,
            clearance_mm: 12.0,
            release_gap_mm: 4.0,
            side_preplace_mm: 20.0,
            line: LineSpec {
                centre_mm: [-140.0, 0.0],
                angle_rad: std::f64::consts::FRAC_PI_2,
                spacing_mm: 45.0,
            },
            observe_rad: [0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_4],
            observe_cup_down: false,
            holding_max_rad_s: 3.0,
        }
    }
}

/// An axis-aligned rectangle on the board, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Lower x, mm.
    pub min_x_mm: f64,
    /// Upper x, mm.
    pub max_x_mm: f64,
    /// Lower y, mm.
    pub min_y_mm: f64,
    /// Upper y, mm.
    pub max_y_mm: f64,
}

/// Everything the planner's core needs, as plain values (no file, no I/O).
#[derive(Debug, Clone)]
pub struct PlannerConfig {
    /// Kinematics and joint limits.
    pub arm: Arm,
    /// The arm the servo loop's guard checks plans with (the cell's nominal one, also when
    /// `arm` is calibrated): every plan is checked against it before it is sent.
    pub guard_arm: Arm,
    /// The joints' speed limits (the servos' real ones).
    pub limits: SpeedLimits,
    /// Scaling, shortest segment, pump dwells.
    pub plan_options: PlanOptions,
    /// The servo loop's lookahead, s: a plan ends this long after its last knot.
    pub lookahead_s: f64,
    /// Cube edge, mm.
    pub block_size_mm: f64,
    /// Colours in task order (stack bottom first, line first end first).
    pub colors: Vec<BlockColor>,
    /// Stack location `p_s`, mm.
    pub stack_xy_mm: [f64; 2],
    /// Lift distance `h_l` above a block before the vertical approach, mm.
    pub lift_mm: f64,
    /// Holding pose `p_h` of the cup face, mm (the arm observes from here).
    pub hold_mm: [f64; 3],
    /// Layers placed from the top; higher ones from the side.
    pub top_place_layers: u32,
    /// Where unstacked and cleared blocks go first.
    pub buffer: Rect,
    /// Pick 'n sort's zones (`[sort]`).
    pub sort: SortZones,
    /// Tolerances, timing and budgets.
    pub tuning: Tuning,
    /// The arm's dynamics and motors: every plan is slowed where the servos could not follow it.
    pub torque: TorqueModel,
    /// How long a place's end waits for the board's pump state after a servo loop restart, ns:
    /// the gripper driver asks the board until it answers or says READY, for at most
    /// `[gripper] ready_timeout_ms`; one second more for the answer to reach the plan.
    pub pump_wait_ns: u64,
}

/// Pick 'n sort's two colour zones: which colours are warm, and each zone's spots.
#[derive(Debug, Clone, PartialEq)]
pub struct SortZones {
    /// The warm zone's colours (every other colour is cool).
    pub warm: Vec<BlockColor>,
    /// The warm zone's spots, world x, y, mm.
    pub warm_spots_mm: Vec<[f64; 2]>,
    /// The cool zone's spots.
    pub cool_spots_mm: Vec<[f64; 2]>,
}

impl SortZones {
    /// The spots of `color`'s zone.
    pub fn spots_of(&self, color: BlockColor) -> &[[f64; 2]] {
        if self.warm.contains(&color) {
            &self.warm_spots_mm
        } else {
            &self.cool_spots_mm
        }
    }
}

impl PlannerConfig {
    /// The planner's view of a validated cell, with `tuning`.
    ///
    /// # Errors
    ///
    /// [`SetupError::Colors`] if `[blocks] colors` names a colour the wire does not know (the cell
    /// rules already prevent that), [`SetupError::Tuning`] for a bad tuning value.
    pub fn from_cell(cell: &CellConfig, tuning: Tuning) -> Result<Self, SetupError> {
        let task = cell.task();
        let colors = cell
            .blocks()
            .colors
            .iter()
            .map(|name| {
                name.parse::<BlockColor>()
                    .map_err(|e| SetupError::Colors(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let config = Self {
            arm: cell.arm().clone(),
            guard_arm: cell.arm().clone(),
            limits: *cell.speed_limits(),
            plan_options: cell.plan_options(),
            lookahead_s: cell.lookahead().lookahead_s(),
            block_size_mm: cell.blocks().size_mm,
            colors,
            stack_xy_mm: [task.stack_x_mm, task.stack_y_mm],
            lift_mm: task.lift_mm,
            hold_mm: [task.hold_x_mm, task.hold_y_mm, task.hold_z_mm],
            top_place_layers: task.top_place_layers,
            buffer: Rect {
                min_x_mm: task.buffer_min_x_mm,
                max_x_mm: task.buffer_max_x_mm,
                min_y_mm: task.buffer_min_y_mm,
                max_y_mm: task.buffer_max_y_mm,
            },
            sort: SortZones {
                warm: cell
                    .sort()
                    .warm_colors
                    .iter()
                    .map(|name| {
                        name.parse::<BlockColor>()
                            .map_err(|e| SetupError::Colors(e.to_string()))
                    })
                    .collect::<Result<Vec<_>, _>>()?,
                warm_spots_mm: cell.sort().spots_mm(true),
                cool_spots_mm: cell.sort().spots_mm(false),
            },
            tuning,
            torque: TorqueModel::new(
                cell.arm().clone(),
                cell.joints().each_ref().map(|j| match j.model {
                    ServoModel::Mx28 => Model::Mx28,
                    ServoModel::Ax12a => Model::Ax12a,
                }),
                cell.blocks().mass_g / 1000.0,
                cell.blocks().size_mm,
            ),
            pump_wait_ns: (u64::from(cell.gripper().ready_timeout_ms) + 1_000) * 1_000_000,
        };
        config.check_tuning()?;
        config.check_sort_spots()?;
        Ok(config)
    }

    /// Every `[sort]` spot takes a block set down from the top (the planner's own placement,
    /// on an empty board): the rules of the cell file know only the reach's radii.
    fn check_sort_spots(&self) -> Result<(), SetupError> {
        let empty = crate::scene::Scene {
            frame_stamp_ns: 0,
            blocks: Vec::new(),
        };
        let motion = crate::motion::MotionPlanner::new(self, &empty);
        for (zone, spots) in [
            ("warm", &self.sort.warm_spots_mm),
            ("cool", &self.sort.cool_spots_mm),
        ] {
            for &[x, y] in spots {
                let dest = crate::task::Dest {
                    xy_mm: [x, y],
                    layer: 1,
                    support_z_mm: 0.0,
                    yaw_rad: 0.0,
                };
                if let Err(e) = motion.place_poses(&[0.0; 6], &dest) {
                    return Err(SetupError::SortSpot {
                        zone,
                        x_mm: x,
                        y_mm: y,
                        reason: e.to_string(),
                    });
                }
            }
        }
        Ok(())
    }

    fn check_tuning(&self) -> Result<(), SetupError> {
        let t = &self.tuning;
        let bad = |what: &'static str, value: f64, reason: &'static str| {
            Err(SetupError::Tuning {
                what,
                value,
                reason,
            })
        };
        let positive = [
            ("place_tolerance_mm", t.place_tolerance_mm),
            ("same_place_mm", t.same_place_mm),
            ("clearance_mm", t.clearance_mm),
            ("side_preplace_mm", t.side_preplace_mm),
            ("holding_max_rad_s", t.holding_max_rad_s),
        ];
        for (what, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return bad(what, value, "must be finite and > 0");
            }
        }
        if !(t.release_gap_mm.is_finite() && (0.0..=10.0).contains(&t.release_gap_mm)) {
            return bad("release_gap_mm", t.release_gap_mm, "must be 0..=10 mm");
        }
        if !(0.0..=1.0).contains(&t.min_confidence) {
            return bad("min_confidence", t.min_confidence, "must be 0..=1");
        }
        if t.max_attempts == 0 || t.max_moves == 0 {
            return bad("max_attempts", f64::from(t.max_attempts), "must be >= 1");
        }
        let line = &t.line;
        if !(line.centre_mm.iter().all(|v| v.is_finite()) && line.angle_rad.is_finite()) {
            return bad("line", f64::NAN, "centre and angle must be finite");
        }
        if !(line.spacing_mm.is_finite() && line.spacing_mm >= self.block_size_mm + 2.0) {
            return bad(
                "line.spacing_mm",
                line.spacing_mm,
                "must be at least the block size plus 2 mm",
            );
        }
        Ok(())
    }
}
