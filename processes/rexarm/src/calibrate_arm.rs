//! `rexarm calibrate arm`: the lab's calibration of the virtual cell's arm. The planner's own
//! routine (`task_planner --task calibrate-arm`: blocks stacked in turn at four sites, seen by
//! the camera, then a fit of the arm's zero offsets and link errors) is run in a lockstep copy
//! of `virtual_cell --seed S`: its hidden arm, its camera (calibrated by the lab as
//! `calibrate lab` does), a scene of its own. On a real cell the same routine runs live:
//! `task_planner --task calibrate-arm --write-arm-calib FILE` with the set up.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use render::{CellGeometry, Renderer, Rig};
use serde_json::json;
use task_planner::{ArmCalibrationFile, PlannerConfig, Task, Tuning};

use crate::eval::lab::{Buffers, LabPlan, calibrate_camera};
use crate::eval::stack::DetectionSource;
use crate::eval::stack::arm::calibrate_arm;
use crate::eval::stack::run::RunContext;
use crate::{CliError, load_config};

/// Arguments of `rexarm calibrate arm`.
#[derive(Debug, Args)]
pub struct ArmArgs {
    /// The virtual cell's `--seed` (its arm's hidden error and its camera's rig).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where to write the calibration (task_planner `--arm-calib`, supervisor `--arm-calib`).
    #[arg(long)]
    pub out: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Seed offset of the lab's camera session for the arm's run (apart from `calibrate lab`'s).
const LAB_SEED: u64 = 0x4152_4d5f_4c41_4253;

/// `rexarm calibrate arm`.
pub fn arm(config: &Path, a: &ArmArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let planner = PlannerConfig::from_cell(&cell, Tuning::default()).context("the planner")?;
    let true_arm = world::true_arm(cell.arm(), Some(a.seed)).context("the hidden arm")?;
    let mut geometry = CellGeometry::from_config(&cell).context("[board] and [blocks]")?;
    geometry.arm = true_arm.clone();
    let rig = Rig::sampled(cell.camera(), a.seed).context("[camera]")?;
    let lab = {
        let mut renderer = Renderer::new(rig.clone(), geometry.clone()).context("the camera")?;
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed ^ LAB_SEED);
        calibrate_camera(
            &mut renderer,
            &cell,
            &LabPlan::default(),
            &mut rng,
            &mut Buffers::new(),
        )
        .map_err(|e| anyhow::anyhow!("the lab's camera session (seed {}): {e}", a.seed))?
    };
    let ctx = RunContext {
        cell: &cell,
        planner: &planner,
        task: Task::Stack,
        rig: &rig,
        true_arm: &true_arm,
        geometry: &geometry,
        lab: &lab,
        timeout_ns: crate::eval::stack::arm::ROUTINE_TIMEOUT_NS,
        trace: false,
        planner_start_ns: 2_000_000_000,
        detections: DetectionSource::Camera,
    };
    let routine = calibrate_arm(&ctx, a.seed).map_err(|e| {
        anyhow::anyhow!(
            "the arm calibration of the virtual cell (seed {}): {e}",
            a.seed
        )
    })?;
    let (fit, transfers, routine_s) = (&routine.fit, routine.transfers.len(), routine.routine_s);
    let file = ArmCalibrationFile::from_fit(fit, transfers);
    file.store(&a.out)
        .map_err(|e| anyhow::anyhow!("writing {e}"))?;
    if a.json {
        return Ok(json!({
            "written": a.out.display().to_string(),
            "seed": a.seed,
            "transfers": transfers,
            "routine_s": routine_s,
            "rms_nominal_mm": fit.rms_nominal_mm,
            "rms_fitted_mm": fit.rms_fitted_mm,
            "rms_holdout_mm": fit.rms_holdout_mm,
            "accepted": fit.accepted,
            "zero_offset_deg": file.zero_offset_deg,
            "link_error_mm": file.link_error_mm,
        })
        .to_string());
    }
    let mut s = String::new();
    let _ = write!(
        s,
        "virtual arm (seed {}): {transfers} transfers in {routine_s:.0} s of the routine; blocks \
         landed {:.1} mm RMS from the nominal arm's prediction, {:.1} mm from the fit's, {:.1} mm \
         from a fit of the others: {}\n\
         zero offsets {:.2?} deg, link errors {:.2?} mm\nwrote {}",
        a.seed,
        fit.rms_nominal_mm,
        fit.rms_fitted_mm,
        fit.rms_holdout_mm,
        if fit.accepted {
            "the fit is kept"
        } else {
            "the fit is rejected, the file holds the nominal arm"
        },
        file.zero_offset_deg,
        file.link_error_mm,
        a.out.display()
    );
    Ok(s)
}
