//! The hidden arm of a lockstep run and the lab's calibration of it: the planner's arm
//! calibration routine (`task_planner --task calibrate-arm`) run in a lockstep cell of the same
//! hidden arm and camera, on a scene of its own, before the scenes.

use kinematics::calibration::{Fit, Transfer, cup_misses};
use kinematics::{Arm, JOINTS};
use serde::{Deserialize, Serialize};
use task_planner::{ArmCalibrator, Job};

use super::run::{RunContext, SceneSpec, run_job};
use crate::eval::EvalError;

/// Mixed into the cell's seed for the calibration's scene.
const CALIBRATION_SCENE_SEED: u64 = 0x4341_4c5f_5343_454e;
/// Simulated time the routine may take, whatever the scenes' timeout, ns.
pub const ROUTINE_TIMEOUT_NS: u64 = 600_000_000_000;

/// The hidden arm, and what the calibration made of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmReport {
    /// The world's arm is the config's (`--exact-arm`).
    pub exact: bool,
    /// The lab ran the arm calibration routine.
    pub calibrated: bool,
    /// The routine's fit passed its hold-out check and the planner used it (else the nominal
    /// arm).
    pub accepted: bool,
    /// Transfers the calibration fitted.
    pub transfers: usize,
    /// RMS miss of the nominal arm's prediction over them, mm.
    pub rms_nominal_mm: Option<f64>,
    /// ... of the calibrated arm's, mm.
    pub rms_fitted_mm: Option<f64>,
    /// ... of each transfer by a fit of the others (leave-one-out), mm.
    pub rms_holdout_mm: Option<f64>,
    /// ... of the hidden arm's, mm: what the camera's own error leaves (scoring only).
    pub rms_true_mm: Option<f64>,
    /// The routine's duration, simulated s.
    pub routine_s: Option<f64>,
    /// Scored against the hidden arm: the worst miss of the cup, mm, over top-down grasps on
    /// the board and up the stack, planned with the nominal arm ...
    pub cup_miss_nominal_mm: f64,
    /// ... and with the planner's arm (the calibrated one, or the nominal) ...
    pub cup_miss_planner_mm: f64,
    /// ... and with the fit's, accepted or not.
    pub cup_miss_fitted_mm: Option<f64>,
    /// The hidden zero offsets, deg (scoring only: nothing under test reads them) ...
    pub hidden_zero_deg: [f64; JOINTS],
    /// ... and the calibration's (accepted or not), deg.
    pub fitted_zero_deg: Option<[f64; JOINTS]>,
    /// The hidden link errors (l01, l2, l34, d56, a6), mm ...
    pub hidden_link_mm: [f64; 5],
    /// ... and the calibration's, mm.
    pub fitted_link_mm: Option<[f64; 5]>,
}

/// The worst distance between where `model` means to put the cup and where `true_arm` puts it,
/// over top-down grasps on a grid of the board (heights of one to eight blocks), mm.
pub fn cup_miss_mm(model: &Arm, true_arm: &Arm, block_mm: f64) -> f64 {
    let grid = [-200.0, -150.0, -100.0, -50.0, 50.0, 100.0, 150.0, 200.0]
        .into_iter()
        .flat_map(|x| {
            [-200.0, -100.0, 0.0, 100.0, 200.0]
                .into_iter()
                .flat_map(move |y| [1.0, 3.0, 8.0].map(|layers| [x, y, layers * block_mm]))
        });
    cup_misses(model, true_arm, grid)
        .map(|m| m.norm())
        .fold(0.0, f64::max)
}

/// What the calibration routine did.
#[derive(Debug, Clone)]
pub struct Routine {
    /// The fit.
    pub fit: Fit,
    /// The transfers it fitted.
    pub transfers: Vec<Transfer>,
    /// The routine's duration, simulated s.
    pub routine_s: f64,
}

/// Runs the calibration routine in a lockstep cell of `ctx` (its hidden arm and camera).
///
/// # Errors
///
/// [`EvalError`] when the routine or the fit failed.
pub fn calibrate_arm(ctx: &RunContext<'_>, cell_seed: u64) -> Result<Routine, EvalError> {
    let routine = ArmCalibrator::new(ctx.planner.clone(), 1).map_err(EvalError::Cell)?;
    // With `--trace`, a routine that fails prints its trace (the planner's log and the world's
    // events) to stderr: the calibration has no scene report of its own.
    let ctx = RunContext {
        timeout_ns: ROUTINE_TIMEOUT_NS,
        ..*ctx
    };
    let spec = SceneSpec {
        index: 0,
        seed: cell_seed ^ CALIBRATION_SCENE_SEED,
        pre_stacked: false,
        extra_blocks: 0,
    };
    let (outcome, job) = run_job(&ctx, &spec, Job::CalibrateArm(Box::new(routine)))?;
    let Job::CalibrateArm(routine) = job else {
        return Err(EvalError::Cell(
            "the calibration came back as a task".to_owned(),
        ));
    };
    if ctx.trace && !matches!(routine.result(), Some(Ok(_))) {
        for line in &outcome.trace {
            eprintln!("arm calibration: {line}");
        }
    }
    match routine.result() {
        Some(Ok(fit)) => Ok(Routine {
            fit: fit.clone(),
            transfers: routine.transfers(),
            routine_s: outcome.duration_s,
        }),
        Some(Err(why)) => Err(EvalError::Cell(format!("arm calibration: {why}"))),
        None => Err(EvalError::Cell(format!(
            "arm calibration did not finish: {} ({})",
            outcome.reason, outcome.planner_message
        ))),
    }
}
