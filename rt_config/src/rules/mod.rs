//! The rules of the cell. Each check names the file, the dotted key, the value and the reason; the
//! first broken rule is reported (the file is fixed one line at a time).
//!
//! Float rules are written in the positive form (`ok = lo <= v && v <= hi`) so that NaN, which
//! fails every comparison, is always rejected.

mod arm;
mod hardware;
mod task;

use std::fmt::Display;
use std::path::Path;

use kinematics::{Arm, JOINTS};

use crate::ConfigError;
use crate::cell::CellFile;

pub(crate) use arm::JointArray;

/// What validation builds on the way: the IK's arm and the joints as a fixed array.
#[derive(Debug)]
pub(crate) struct Validated {
    pub arm: Arm,
    pub joints: JointArray,
    pub servo_ids: [u8; JOINTS],
}

/// Checks every rule of `file` (loaded from `path`).
pub(crate) fn check(file: &CellFile, path: &Path) -> Result<Validated, ConfigError> {
    let c = Check { path };
    let (joints, servo_ids) = arm::joints(&c, &file.arm)?;
    let arm = arm::geometry(&c, &file.arm, &joints)?;
    // Before the sections whose rules refer to the period.
    task::realtime(&c, &file.realtime)?;
    hardware::bus(&c, &file.bus, &joints, &file.realtime)?;
    hardware::gripper(&c, &file.gripper)?;
    hardware::camera(&c, &file.camera)?;
    task::motion(&c, &file.motion, &joints, &file.gripper, &file.realtime)?;
    task::board_and_blocks(&c, &file.board, &file.blocks)?;
    task::task(&c, file, &arm)?;
    task::sort(&c, file)?;
    crate::panel::check(&c, &file.panel)?;
    Ok(Validated {
        arm,
        joints,
        servo_ids,
    })
}

/// Builds errors about one file.
pub(crate) struct Check<'a> {
    pub path: &'a Path,
}

impl Check<'_> {
    /// An `Invalid` error.
    pub fn invalid(
        &self,
        key: impl Display,
        value: impl Display,
        reason: impl Display,
    ) -> ConfigError {
        ConfigError::Invalid {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }

    /// `Ok` if `ok`, else an `Invalid` error with the reason `reason()` gives.
    pub fn require<R: Display>(
        &self,
        ok: bool,
        key: impl Display,
        value: impl Display,
        reason: impl FnOnce() -> R,
    ) -> Result<(), ConfigError> {
        if ok {
            Ok(())
        } else {
            Err(self.invalid(key, value, reason()))
        }
    }

    /// A finite number in `lo..=hi` (`unit` follows the range in the message).
    pub fn within(
        &self,
        key: impl Display,
        v: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<(), ConfigError> {
        self.finite(&key, v)?;
        self.require(lo <= v && v <= hi, key, v, || {
            format!("outside {lo}..={hi}{}", spaced(unit))
        })
    }

    /// A finite number above zero and at most `hi`.
    pub fn positive_upto(
        &self,
        key: impl Display,
        v: f64,
        hi: f64,
        unit: &str,
    ) -> Result<(), ConfigError> {
        self.finite(&key, v)?;
        self.require(0.0 < v && v <= hi, key, v, || {
            format!("must be above 0 and at most {hi}{}", spaced(unit))
        })
    }

    /// A finite number.
    pub fn finite(&self, key: impl Display, v: f64) -> Result<(), ConfigError> {
        self.require(v.is_finite(), key, v, || "not a finite number")
    }

    /// An integer in `lo..=hi`.
    pub fn int_within<T>(
        &self,
        key: impl Display,
        v: T,
        lo: T,
        hi: T,
        unit: &str,
    ) -> Result<(), ConfigError>
    where
        T: PartialOrd + Display + Copy,
    {
        self.require(lo <= v && v <= hi, key, v, || {
            format!("outside {lo}..={hi}{}", spaced(unit))
        })
    }

    /// A non-empty string (device paths).
    pub fn non_empty(&self, key: impl Display, v: &str) -> Result<(), ConfigError> {
        self.require(!v.trim().is_empty(), key, quoted(v), || "must not be empty")
    }
}

/// A string value as TOML writes it.
pub(crate) fn quoted(v: &str) -> String {
    format!("{v:?}")
}

fn spaced(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}
