//! The arm calibration routine (`--task calibrate-arm`): blocks placed and seen.
//!
//! [`TOWER`] blocks are stacked at a site near the base, then set out top first in a line far
//! out, then stacked again elsewhere, and so on over [`STAGES`]: fifteen transfers with the cup
//! at three heights and from 130 to 190 mm out, around the base. The heights are what tell the
//! shoulder's zero from the wrist's (both shift a block sideways, but only the shoulder's shift
//! changes with the height of the cup), the radii what tell the base's from the forearm roll's.
//! Towers no higher than the top placements go (`[task] top_place_layers`): a side placement
//! turns the held face away from the top.
//!
//! Each move is a [`Transfer`] (the block seen, the joints at seal and release, the block seen
//! again); [`kinematics::calibration::fit`] then finds the arm's joint zero offsets and link
//! errors. The stages are the planner's own stack task with the stack site and the colours
//! changed, so every check and recovery of a task applies.

pub use kinematics::calibration::ArmCalibrationFile;
use kinematics::calibration::{ArmErrors, Fit, FitOptions, Transfer, fit};
use shared_types::{BlockColor, TaskKind, TaskStep};

use crate::config::PlannerConfig;
use crate::core::{Inputs, Outputs, Planner};
use crate::events::LogEvent;
use crate::task::Task;

/// One stage of the routine: where the blocks go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stage {
    /// Stacked at a site, world x, y, mm (the cup at three heights).
    Tower([f64; 2]),
    /// In a line on the board: centre (world x, y, mm) and direction (rad), far out (the cup
    /// at the radius a tower cannot be built at, which tells the base's zero from the wrist's).
    Line([f64; 2], f64),
}

/// The stages, in order: towers near the base and lines far out, around it (base offsets show as
/// a turn growing with the radius, the wrist's as one that does not), clear of the stack site
/// and the buffer of the default cell.
pub const STAGES: [Stage; 5] = [
    Stage::Tower([-100.0, 90.0]),
    Stage::Line([0.0, 185.0], 0.0),
    Stage::Tower([60.0, -140.0]),
    Stage::Line([-40.0, -180.0], 0.0),
    Stage::Tower([-150.0, -40.0]),
];

/// Blocks in each tower.
pub const TOWER: usize = 3;

/// The routine, driven like a [`Planner`].
#[derive(Debug, Clone)]
pub struct ArmCalibrator {
    cfg: PlannerConfig,
    colors: Vec<BlockColor>,
    stage: usize,
    planner: Planner,
    transfers: Vec<Transfer>,
    started_ns: Option<u64>,
    result: Option<Result<Fit, String>>,
}

impl ArmCalibrator {
    /// The routine with the first [`TOWER`] colours of `[blocks] colors`; plan ids from
    /// `first_plan_id`.
    ///
    /// # Errors
    ///
    /// A message when the cell has fewer colours.
    pub fn new(cfg: PlannerConfig, first_plan_id: u64) -> Result<Self, String> {
        let colors = cfg
            .colors
            .get(..TOWER)
            .ok_or_else(|| format!("the arm calibration needs {TOWER} colours in [blocks] colors"))?
            .to_vec();
        let planner = Self::stage_planner(&cfg, &colors, 0, first_plan_id);
        Ok(Self {
            cfg,
            colors,
            stage: 0,
            planner,
            transfers: Vec::new(),
            started_ns: None,
            result: None,
        })
    }

    /// The planner of stage `stage`: the k-th tower's colours, bottom first, are `colors`,
    /// reversed for every odd k, and a line after it takes them top first, so nothing has to be
    /// set aside.
    fn stage_planner(
        cfg: &PlannerConfig,
        colors: &[BlockColor],
        stage: usize,
        first_plan_id: u64,
    ) -> Planner {
        let mut c = cfg.clone();
        // A block is set down to see where it lands: wherever it stands on the one below
        // counts (up to 0.45 of a block off, the planner's side-placement bound), or the arm's
        // own error, the very thing measured, would have it placed again and again.
        c.tuning.place_tolerance_mm = c.tuning.place_tolerance_mm.max(0.45 * c.block_size_mm);
        c.colors = colors.to_vec();
        let towers_before = STAGES[..stage]
            .iter()
            .filter(|s| matches!(s, Stage::Tower(_)))
            .count();
        if towers_before % 2 == 1 {
            c.colors.reverse();
        }
        match STAGES[stage] {
            Stage::Tower(xy) => {
                c.stack_xy_mm = xy;
                Planner::new(c, Task::Stack, first_plan_id)
            }
            Stage::Line(centre_mm, angle_rad) => {
                c.tuning.line = crate::config::LineSpec {
                    centre_mm,
                    angle_rad,
                    ..c.tuning.line
                };
                Planner::new(c, Task::Line, first_plan_id)
            }
        }
    }

    /// Whether the routine ended (fitted, or failed).
    pub fn finished(&self) -> bool {
        self.result.is_some()
    }

    /// The fit, once the routine ended (`Err`: why it could not be made).
    pub fn result(&self) -> Option<&Result<Fit, String>> {
        self.result.as_ref()
    }

    /// Every transfer so far.
    pub fn transfers(&self) -> Vec<Transfer> {
        let mut all = self.transfers.clone();
        if self.result.is_none() {
            all.extend_from_slice(self.planner.transfers());
        }
        all
    }

    /// See [`Planner::wants_frame_after_ns`].
    pub fn wants_frame_after_ns(&self) -> Option<u64> {
        self.planner.wants_frame_after_ns()
    }

    /// The step now ([`TaskStep::Done`] once fitted).
    pub fn task_step(&self) -> TaskStep {
        match &self.result {
            Some(Ok(_)) => TaskStep::Done,
            Some(Err(_)) => TaskStep::Failed,
            None => self.planner.task_step(),
        }
    }

    /// One step at `now_ns`: the stage's planner, and between stages the next one.
    pub fn step(&mut self, now_ns: u64, inputs: &Inputs<'_>) -> Outputs {
        let started = *self.started_ns.get_or_insert(now_ns);
        let mut out = self.planner.step(now_ns, inputs);
        if self.result.is_none() && self.planner.finished() {
            self.transfers.extend_from_slice(self.planner.transfers());
            if self.planner.task_step() == TaskStep::Failed {
                let why = out.status.message().unwrap_or("").to_owned();
                self.result = Some(Err(format!("stage {}: {why}", self.stage + 1)));
            } else if self.stage + 1 < STAGES.len() {
                self.stage += 1;
                let next = self.planner.next_plan_id();
                self.planner = Self::stage_planner(&self.cfg, &self.colors, self.stage, next);
                out.events.retain(|e| !matches!(e, LogEvent::Done { .. }));
                out.status.step = TaskStep::Observing.code();
            } else {
                out.events.retain(|e| !matches!(e, LogEvent::Done { .. }));
                let result = fit(&self.cfg.arm, &self.transfers, &FitOptions::default())
                    .map_err(|e| e.to_string());
                let elapsed_s = now_ns.saturating_sub(started) as f64 / 1e9;
                match &result {
                    Ok(f) => out.events.push(LogEvent::ArmFitted {
                        transfers: self.transfers.len(),
                        rms_nominal_mm: f.rms_nominal_mm,
                        rms_fitted_mm: f.rms_fitted_mm,
                        rms_holdout_mm: f.rms_holdout_mm,
                        accepted: f.accepted,
                        elapsed_s,
                    }),
                    Err(e) => out.events.push(LogEvent::Failed {
                        reason: format!("arm fit: {e}"),
                    }),
                }
                out.status.step = if result.is_ok() {
                    TaskStep::Done
                } else {
                    TaskStep::Failed
                }
                .code();
                self.result = Some(result);
            }
        }
        out.status.task = TaskKind::CalibrateArm.code();
        out.status.elapsed_ns = now_ns.saturating_sub(started);
        out
    }
}

impl PlannerConfig {
    /// This configuration with the arm an arm calibration found in place of the nominal one.
    ///
    /// # Errors
    ///
    /// A message when the errors would leave the arm's geometry.
    pub fn with_arm_errors(mut self, errors: &ArmErrors) -> Result<Self, String> {
        self.arm = errors
            .apply(&self.arm)
            .map_err(|e| format!("the arm calibration: {e}"))?;
        Ok(self)
    }
}
