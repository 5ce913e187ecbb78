//! `rexarm calibrate lab`: the bench session a lab runs once with a new Kinect, for the virtual
//! cell's camera. The chessboard views, the empty board and the chessboard held flat at several
//! heights are rendered through the camera of `virtual_cell --seed S` (its hidden rig), and the
//! calibration is found from those images alone, as `eval stack` does for its camera.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use render::{CellGeometry, Renderer, Rig};
use serde_json::json;
use vision::calibration::Calibration;

use crate::eval::lab::{Buffers, LabPlan, calibrate_geometry};
use crate::{CliError, load_config};

/// Arguments of `rexarm calibrate lab`.
#[derive(Debug, Args)]
pub struct LabArgs {
    /// The virtual cell's `--seed` (its camera's hidden rig).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where to write the calibration (block_detector `--calib`, supervisor `--calib`).
    #[arg(long)]
    pub out: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Seed offset of the lab's chessboard poses (apart from the rig's own seed).
const POSE_SEED: u64 = 0x4c41_4250_4f53_4553;

/// `rexarm calibrate lab`.
pub fn lab(config: &Path, a: &LabArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let geometry = CellGeometry::from_config(&cell).context("[board] and [blocks]")?;
    let rig = Rig::sampled(cell.camera(), a.seed).context("[camera]")?;
    let mut renderer = Renderer::new(rig, geometry).context("the virtual camera")?;
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed ^ POSE_SEED);
    let found = calibrate_geometry(
        &mut renderer,
        &cell,
        &LabPlan::default(),
        &mut rng,
        &mut Buffers::new(),
    )
    .map_err(|e| {
        anyhow::anyhow!(
            "the lab calibration of the virtual camera (seed {}): {e}",
            a.seed
        )
    })?;
    // Stamped when and how it was made (the lab's own steps are dated for a deterministic eval).
    let mut file = found.calibration.file().clone();
    file.created_utc = vision::calibration::utc_now();
    file.sources = vec![format!(
        "rexarm calibrate lab --seed {}: {} rendered chessboard views, the empty board, plates held flat",
        a.seed, found.chessboard_views_used
    )];
    let cal = &Calibration::new(file).map_err(|e| anyhow::anyhow!("the lab calibration: {e}"))?;
    cal.store(&a.out)?;
    if a.json {
        return Ok(json!({
            "written": a.out.display().to_string(),
            "id": format!("{:016x}", cal.id()),
            "seed": a.seed,
            "chessboard_views_used": found.chessboard_views_used,
            "intrinsic_rms_px": found.intrinsic_rms_px,
            "fiducials": found.fiducials_matched,
        })
        .to_string());
    }
    let mut s = String::new();
    let _ = write!(
        s,
        "virtual camera (seed {}): intrinsics from {} chessboard views (rms {:.3} px), {} reference discs, parallax from plates held flat\nwrote {} ({})",
        a.seed,
        found.chessboard_views_used,
        found.intrinsic_rms_px,
        found.fiducials_matched,
        a.out.display(),
        cal.describe()
    );
    Ok(s)
}
