//! Command-line arguments of `task_planner`.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use shared_types::BlockColor;

use crate::config::{LineSpec, PlannerConfig, Tuning};
use crate::error::SetupError;
use crate::task::Task;

/// The task to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TaskArg {
    /// Task 3, "Stack 'em high": every colour in one stack, in order.
    Stack,
    /// Task 2, "Line 'em up": every colour in a line, in order.
    Line,
    /// Task 1, "Pick 'n stack": three colours (`--colors`) stacked.
    PickStack,
    /// The arm calibration: three blocks stacked in turn at four sites, then the arm's zero
    /// offsets and link errors fitted and written to `--write-arm-calib`.
    CalibrateArm,
    /// One block of the colour `--colors` names set on the board at `--place-at X,Y`.
    Place,
    /// "To the sky": as many blocks as the arm can place in one tower, any colours.
    Sky,
    /// "Pick 'n sort": every block to its colour's zone of `[sort]`.
    Sort,
}

/// The rexarm task planner: reads vision/blocks, arm/state and arm/status, sends plans on
/// arm/trajectory and its progress on task/status until the task is done.
#[derive(Debug, Clone, Parser)]
#[command(name = "task_planner", version)]
pub struct Args {
    /// The cell file.
    #[arg(long, env = "REXARM_CONFIG", default_value = rt_config::DEFAULT_CELL_PATH)]
    pub config: PathBuf,
    /// iceoryx2 service namespace.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = "rexarm")]
    pub namespace: String,
    /// The task.
    #[arg(long, value_enum)]
    pub task: TaskArg,
    /// pick-stack: the three colours, bottom first (default: the first three of [blocks] colors).
    #[arg(long, value_delimiter = ',')]
    pub colors: Vec<String>,
    /// place: where the block goes, world x,y in mm.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub place_at: Vec<f64>,
    /// Write the task's account here at the end (JSON: task, success, order, duration_s,
    /// blocks_placed, max_misalignment_mm, dropped, ...), also when stopped by a signal.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// After a motion that let a block go, a frame counts only if captured this long after the
    /// stop, ms: a whole exposure (33 ms at 30 Hz) and the last of the arm's sway.
    #[arg(long, default_value_t = 50)]
    pub settle_ms: u64,
    /// A placed block further than this from its slot is placed again, mm.
    #[arg(long, default_value_t = 8.0)]
    pub place_tolerance_mm: f64,
    /// Attempts of one grasp or placement before the task fails.
    #[arg(long, default_value_t = 3)]
    pub max_attempts: u32,
    /// line: centre of the line, world x,y in mm.
    #[arg(long, value_delimiter = ',', num_args = 2, default_values_t = [-140.0, 0.0])]
    pub line_centre_mm: Vec<f64>,
    /// line: direction of the line, degrees about z (0 = along +x).
    #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
    pub line_angle_deg: f64,
    /// line: distance between neighbouring block centres, mm.
    #[arg(long, default_value_t = 45.0)]
    pub line_spacing_mm: f64,
    /// An arm calibration (`--task calibrate-arm`'s file): plan with the arm it found instead
    /// of the nominal [arm] tables.
    #[arg(long, value_name = "FILE")]
    pub arm_calib: Option<PathBuf>,
    /// calibrate-arm: where to write the calibration found (required with that task).
    #[arg(long, value_name = "FILE")]
    pub write_arm_calib: Option<PathBuf>,
}

impl Args {
    /// The tuning the flags give.
    pub fn tuning(&self) -> Tuning {
        let centre = match self.line_centre_mm.as_slice() {
            [x, y] => [*x, *y],
            _ => [f64::NAN, f64::NAN],
        };
        Tuning {
            settle_ns: self.settle_ms.saturating_mul(1_000_000),
            place_tolerance_mm: self.place_tolerance_mm,
            max_attempts: self.max_attempts,
            line: LineSpec {
                centre_mm: centre,
                angle_rad: self.line_angle_deg.to_radians(),
                spacing_mm: self.line_spacing_mm,
            },
            ..Tuning::default()
        }
    }

    /// The task the flags name, its colours checked against the cell.
    ///
    /// # Errors
    ///
    /// [`SetupError`] for unknown or repeated colours, or a count other than three.
    pub fn task(&self, cfg: &PlannerConfig) -> Result<Task, SetupError> {
        match self.task {
            // The routine's stages are stack tasks; it is built by `job`.
            TaskArg::Stack | TaskArg::CalibrateArm => Ok(Task::Stack),
            TaskArg::Line => Ok(Task::Line),
            TaskArg::Sky => Ok(Task::Sky),
            TaskArg::Sort => Ok(Task::Sort),
            TaskArg::Place => {
                let color = match self.colors.as_slice() {
                    [c] => c
                        .trim()
                        .parse::<BlockColor>()
                        .map_err(|e| SetupError::Colors(e.to_string()))?,
                    _ => {
                        return Err(SetupError::Colors(format!(
                            "--task place takes one colour in --colors, got {:?}",
                            self.colors
                        )));
                    }
                };
                match self.place_at.as_slice() {
                    [x, y] if x.is_finite() && y.is_finite() => Ok(Task::Place {
                        color,
                        xy_mm: [*x, *y],
                    }),
                    _ => Err(SetupError::Colors(format!(
                        "--task place needs --place-at X,Y (world mm), got {:?}",
                        self.place_at
                    ))),
                }
            }
            TaskArg::PickStack => {
                let colors: Vec<BlockColor> = if self.colors.is_empty() {
                    cfg.colors.iter().copied().take(3).collect()
                } else {
                    self.colors
                        .iter()
                        .map(|c| {
                            c.trim()
                                .parse::<BlockColor>()
                                .map_err(|e| SetupError::Colors(e.to_string()))
                        })
                        .collect::<Result<_, _>>()?
                };
                let distinct = colors
                    .iter()
                    .enumerate()
                    .all(|(i, c)| !colors[..i].contains(c));
                match colors.as_slice() {
                    [a, b, c] if distinct => Ok(Task::PickStack([*a, *b, *c])),
                    _ => Err(SetupError::PickStackColors {
                        given: self.colors.clone(),
                    }),
                }
            }
        }
    }

    /// The configuration with `--arm-calib` applied, and the job the flags name.
    ///
    /// # Errors
    ///
    /// [`SetupError`]: a bad calibration file, colours, or calibrate-arm without
    /// `--write-arm-calib`.
    pub fn job(&self, cfg: PlannerConfig, first_plan_id: u64) -> Result<crate::Job, SetupError> {
        let cfg = match &self.arm_calib {
            Some(path) => {
                let arm = kinematics::calibration::load_arm(path, &cfg.arm)
                    .map_err(SetupError::ArmCalib)?;
                PlannerConfig { arm, ..cfg }
            }
            None => cfg,
        };
        if self.task == TaskArg::CalibrateArm {
            if self.write_arm_calib.is_none() {
                return Err(SetupError::ArmCalib(
                    "--task calibrate-arm needs --write-arm-calib FILE".to_owned(),
                ));
            }
            let c = crate::ArmCalibrator::new(cfg, first_plan_id).map_err(SetupError::Colors)?;
            return Ok(crate::Job::CalibrateArm(Box::new(c)));
        }
        let task = self.task(&cfg)?;
        Ok(crate::Job::Task(Box::new(crate::Planner::new(
            cfg,
            task,
            first_plan_id,
        ))))
    }
}
