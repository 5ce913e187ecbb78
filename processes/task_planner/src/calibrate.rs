//! The arm calibration routine (`--task calibrate-arm`): blocks placed and seen.
//!
//! [`TOWER`] blocks are stacked at one site, then moved top first onto the next site (so the
//! order flips and no block has to be set aside), over [`SITES_MM`]: twelve transfers with the
//! cup at three heights, at four places around the base. The heights are what tell the
//! shoulder's zero from the wrist's: both shift a block sideways, but only the shoulder's shift
//! changes with the height of the cup. Towers no higher than the top placements go
//! (`[task] top_place_layers`): a side placement turns the held face away from the top.
//!
//! Each move is a [`Transfer`] (the block seen, the joints at seal and release, the block seen
//! again); [`kinematics::calibration::fit`] then finds the arm's joint zero offsets and link
//! errors. The stages are the planner's own stack task with the stack site and the colours
//! changed, so every check and recovery of a task applies.

use std::path::Path;

use kinematics::calibration::{ArmErrors, Fit, FitOptions, Transfer, fit};
use serde::{Deserialize, Serialize};
use shared_types::{BlockColor, TaskKind, TaskStep};

use crate::config::PlannerConfig;
use crate::core::{Inputs, Outputs, Planner};
use crate::events::LogEvent;
use crate::task::Task;

/// Where the three blocks are stacked, in turn, world x, y, mm: around the base (base offsets
/// show as a turn), near and far (the elbow), clear of the stack site and the buffer of the
/// default cell.
pub const SITES_MM: [[f64; 2]; 4] = [
    [-100.0, 90.0],
    [60.0, -140.0],
    [-150.0, -40.0],
    [90.0, 110.0],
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

    fn stage_planner(
        cfg: &PlannerConfig,
        colors: &[BlockColor],
        stage: usize,
        first_plan_id: u64,
    ) -> Planner {
        let mut c = cfg.clone();
        c.stack_xy_mm = SITES_MM[stage];
        c.colors = colors.to_vec();
        if stage % 2 == 1 {
            c.colors.reverse();
        }
        Planner::new(c, Task::Stack, first_plan_id)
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
            } else if self.stage + 1 < SITES_MM.len() {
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

/// An arm calibration as a file: what the planner loads with `--arm-calib`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmCalibrationFile {
    /// Physical joint angle minus the servo's reading, per joint (base first), deg.
    pub zero_offset_deg: [f64; 6],
    /// True minus nominal length of l01, l2, l34, d56, a6, mm.
    pub link_error_mm: [f64; 5],
    /// Transfers the fit used.
    pub transfers: usize,
    /// RMS miss of the nominal arm's prediction over them, mm.
    pub rms_nominal_mm: f64,
    /// ... and of the fitted arm's, mm.
    pub rms_fitted_mm: f64,
}

/// Largest zero offset a calibration file may hold, deg: more is a wrong file, not an arm.
pub const MAX_ZERO_OFFSET_DEG: f64 = 10.0;
/// Largest link error a calibration file may hold, mm.
pub const MAX_LINK_ERROR_MM: f64 = 10.0;

impl ArmCalibrationFile {
    /// The file of a fit from `transfers` transfers.
    pub fn from_fit(fit: &Fit, transfers: usize) -> Self {
        Self {
            zero_offset_deg: fit.errors.zero_rad.map(f64::to_degrees),
            link_error_mm: fit.errors.link_mm,
            transfers,
            rms_nominal_mm: fit.rms_nominal_mm,
            rms_fitted_mm: fit.rms_fitted_mm,
        }
    }

    /// The errors it holds.
    pub fn errors(&self) -> ArmErrors {
        ArmErrors {
            zero_rad: self.zero_offset_deg.map(f64::to_radians),
            link_mm: self.link_error_mm,
        }
    }

    /// The file as TOML, with a header saying what it is.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).unwrap_or_default();
        format!(
            "# rexarm arm calibration (task_planner --task calibrate-arm): the arm's joint zero\n\
             # offsets and link-length errors against config/cell.toml's [arm], found from\n\
             # blocks it placed and the camera saw. Load it with task_planner --arm-calib.\n{body}"
        )
    }

    /// Parses and checks a file's text; `path` names it in errors.
    ///
    /// # Errors
    ///
    /// A message naming the file and the key: bad TOML, a value not finite or out of range.
    pub fn parse(text: &str, path: &Path) -> Result<Self, String> {
        let file: Self = toml::from_str(text).map_err(|e| format!("{}: {e}", path.display()))?;
        for (i, v) in file.zero_offset_deg.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= MAX_ZERO_OFFSET_DEG) {
                return Err(format!(
                    "{}: zero_offset_deg[{i}] = {v}: must be finite and within +-{MAX_ZERO_OFFSET_DEG} deg",
                    path.display()
                ));
            }
        }
        for (i, v) in file.link_error_mm.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= MAX_LINK_ERROR_MM) {
                return Err(format!(
                    "{}: link_error_mm[{i}] = {v}: must be finite and within +-{MAX_LINK_ERROR_MM} mm",
                    path.display()
                ));
            }
        }
        Ok(file)
    }

    /// Reads and checks `path`.
    ///
    /// # Errors
    ///
    /// A message naming the file: unreadable, or [`ArmCalibrationFile::parse`]'s.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text, path)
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
