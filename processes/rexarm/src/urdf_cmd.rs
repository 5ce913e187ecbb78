//! `rexarm urdf`: the arm as a URDF (`kinematics::urdf`), from the cell's DH table or its arm
//! calibration, for RViz, Foxglove's 3D panel, `yourdfpy` or MoveIt.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap::Args;
use dynamixel::model::Model;
use dynamixel::motor::MotorSpec;
use kinematics::urdf::{JointDrive, urdf};
use rt_config::ServoModel;

use crate::{CliError, load_config};

/// Arguments of `rexarm urdf`.
#[derive(Debug, Args)]
pub struct UrdfArgs {
    /// The arm as calibrated (`task_planner --write-arm-calib`, `rexarm calibrate arm`), not the
    /// config's nominal table.
    #[arg(long, value_name = "FILE")]
    pub arm_calib: Option<PathBuf>,
    /// The robot's name.
    #[arg(long, default_value = "rexarm")]
    pub name: String,
    /// Write it to this file instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// `rexarm urdf`.
pub fn urdf_cmd(config: &Path, a: &UrdfArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let nominal = cell.arm().clone();
    let arm = match &a.arm_calib {
        Some(path) => kinematics::calibration::load_arm(path, &nominal)
            .map_err(|e| CliError::Input(anyhow::anyhow!(e)))?,
        None => nominal,
    };
    let limits = cell.speed_limits_rad_s();
    let models = cell.servo_models();
    let drives: [JointDrive; kinematics::JOINTS] = core::array::from_fn(|j| JointDrive {
        effort_nm: MotorSpec::of(match models[j] {
            ServoModel::Mx28 => Model::Mx28,
            ServoModel::Ax12a => Model::Ax12a,
        })
        .stall_torque_nm,
        velocity_rad_s: limits[j],
    });
    let text = urdf(&arm, &a.name, &drives);
    match &a.out {
        Some(path) => {
            std::fs::write(path, &text)
                .with_context(|| format!("writing {}", path.display()))
                .map_err(CliError::Input)?;
            Ok(format!("wrote {}", path.display()))
        }
        None => Ok(text),
    }
}
