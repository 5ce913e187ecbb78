//! block_detector: camera frames to block detections.
//!
//! Subscribes `camera/frame` (newest frame only, borrowed in place) and `arm/state` (the newest
//! joints, to mask blocks under the arm's links), runs vision's detector on each new frame and
//! publishes `vision/blocks` with the frame's `seq` and capture stamp.
//!
//! - [`core`]: the pure part: [`core::BlockFinder::detect_into`] is a function of (frame,
//!   calibration, joints); [`core::Stats`] counts on an injected clock.
//! - [`shell`]: iceoryx2 ports and the loop.
#![warn(missing_docs)]

mod cli;
pub mod core;
pub mod shell;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use rt_config::CellConfig;
use shared_types::services::ServiceNames;
use vision::{Calibration, ColorModel, DetectParams};

pub use cli::{Cli, beside_config};
use proc_shell::Failure;
use shell::{CalibrationPlan, ShellError, Stopped};

/// Runs the process; returns its exit status (0 clean stop, 1 config or input error, 2 runtime
/// failure). Logs go to stderr (`RUST_LOG`, default `info`).
pub fn run(cli: &Cli) -> ExitCode {
    proc_shell::run_process("block_detector", || run_inner(cli))
}

impl From<ShellError> for Failure {
    fn from(e: ShellError) -> Self {
        if e.is_input_error() {
            Self::input(e)
        } else {
            Self::runtime(e)
        }
    }
}

/// The calibration plan of the command line: `--auto-calibrate`, else `--calib FILE`, else
/// `calibration.toml` next to the config. A missing or invalid file is an input error naming it.
fn calibration_plan(cli: &Cli, cell: &CellConfig) -> Result<CalibrationPlan, Failure> {
    if cli.auto_calibrate {
        if let Some(path) = &cli.write_calib {
            check_writable_dir(path)?;
        }
        let inputs =
            vision::auto::AutoInputs::from_config(cell, None, None, String::new(), Vec::new());
        return Ok(CalibrationPlan::Auto {
            inputs: Box::new(inputs),
            write: cli.write_calib.clone(),
        });
    }
    let (path, defaulted) = match &cli.calib {
        Some(p) => (p.clone(), false),
        None => (beside_config(&cli.config, "calibration.toml"), true),
    };
    if defaulted && !path.is_file() {
        return Err(Failure::input(format!(
            "no calibration: {} does not exist (give --calib FILE, make one with `rexarm calibrate auto`, or pass --auto-calibrate)",
            path.display()
        )));
    }
    let cal = Calibration::load(&path)
        .map_err(|e| Failure::input(format!("calibration {}: {e}", path.display())))?;
    shell::log_calibration(&cal, &format!("loaded from {}", path.display()));
    Ok(CalibrationPlan::Loaded(Box::new(cal)))
}

fn check_writable_dir(path: &Path) -> Result<(), Failure> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if dir.is_dir() {
        Ok(())
    } else {
        Err(Failure::input(format!(
            "--write-calib {}: directory {} does not exist",
            path.display(),
            dir.display()
        )))
    }
}

fn run_inner(cli: &Cli) -> Result<(), Failure> {
    let cell = CellConfig::load(&cli.config).map_err(Failure::input)?;
    let names = ServiceNames::new(&cli.namespace).map_err(Failure::input)?;
    let plan = calibration_plan(cli, &cell)?;
    let colors_path = cli
        .colors
        .clone()
        .unwrap_or_else(|| beside_config(&cli.config, "colors.toml"));
    let colors = ColorModel::load(&colors_path).map_err(|e| {
        Failure::input(format!(
            "colour model {}: {e} (make one with `rexarm calibrate colors`)",
            colors_path.display()
        ))
    })?;
    let params = DetectParams::for_block(cell.blocks().size_mm, cell.board().size_mm);
    tracing::info!(
        block_mm = params.block_mm,
        board_mm = params.board_mm,
        "colour model {} ({} classes)",
        colors_path.display(),
        colors.file().classes.len()
    );
    let arm = match &cli.arm_calib {
        Some(path) => {
            kinematics::calibration::load_arm(path, cell.arm()).map_err(Failure::input)?
        }
        None => cell.arm().clone(),
    };
    let mut finder = core::BlockFinder::new(colors, params, arm);
    let node = proc_shell::node().map_err(Failure::runtime)?;
    // iceoryx2 installs its SIGINT/SIGTERM handler on the first wait: do it now, before
    // `ready:`, so that a signal from then on stops the process cleanly.
    if shell::termination_requested(&node) {
        return Ok(());
    }
    let ports = shell::open_ports(&node, &names)?;
    let report = shell::run(&node, &ports, &mut finder, plan)?;
    let why = match report.stopped {
        Stopped::Signal => "signal",
    };
    let c = report.counters;
    tracing::info!(
        frames_seen = c.frames_seen,
        detected = c.detected,
        dropped = c.dropped,
        rejected = c.rejected,
        truncated = c.truncated,
        restarts = c.restarts,
        calibration_failures = c.calibration_failures,
        arm_rejected = c.arm_rejected,
        "stopped: {why}"
    );
    Ok(())
}
