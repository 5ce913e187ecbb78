//! The arm calibration's file (TOML), checked when it is read.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{ArmErrors, Fit};

/// An arm calibration as a file: what the planner, the detector and the servo loop load with
/// `--arm-calib`.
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
    /// ... and of each transfer by a fit of the others (leave-one-out), mm.
    #[serde(default)]
    pub rms_holdout_mm: Option<f64>,
    /// Whether the fit was kept: a rejected fit (no better than the nominal arm on moves it
    /// did not see) leaves every offset and error at zero, the nominal arm.
    #[serde(default = "accepted_default")]
    pub accepted: bool,
}

/// Files written before the hold-out check held accepted fits only.
fn accepted_default() -> bool {
    true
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
            rms_holdout_mm: Some(fit.rms_holdout_mm),
            accepted: fit.accepted,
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
             # blocks it placed and the camera saw. Load it with task_planner --arm-calib.\n{}{body}",
            if self.accepted {
                ""
            } else {
                "# The fit was rejected (it predicted the moves it did not see no better than the\n\
                 # nominal arm): the offsets and errors are zero, the arm is the nominal one.\n"
            }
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

    /// Writes the file to `path` through a temporary file beside it, so a reader never sees
    /// half of it.
    ///
    /// # Errors
    ///
    /// A message naming the file when it cannot be written.
    pub fn store(&self, path: &Path) -> Result<(), String> {
        let tmp = path.with_extension("toml.tmp");
        std::fs::write(&tmp, self.to_toml())
            .and_then(|()| std::fs::rename(&tmp, path))
            .map_err(|e| format!("{}: {e}", path.display()))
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

/// The arm of the calibration at `path` applied to `nominal` (what every process that takes
/// `--arm-calib` does with it).
///
/// # Errors
///
/// A message naming the file: unreadable, malformed, out of range, or an arm that is no arm.
pub fn load_arm(path: &Path, nominal: &crate::Arm) -> Result<crate::Arm, String> {
    let file = ArmCalibrationFile::load(path)?;
    file.errors()
        .apply(nominal)
        .map_err(|e| format!("{}: {e}", path.display()))
}
