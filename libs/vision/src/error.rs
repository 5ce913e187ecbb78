//! The errors of the vision library: one enum, every variant names what went wrong and where.

use std::path::{Path, PathBuf};

/// What went wrong in calibration, frame loading or detection.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's or decoder's reason.
        reason: String,
    },
    /// An image has the wrong size.
    #[error("{what}: image is {width}x{height}, expected {expected_width}x{expected_height}")]
    ImageSize {
        /// Which image (path or role).
        what: String,
        /// Width found, px.
        width: i32,
        /// Height found, px.
        height: i32,
        /// Width expected, px.
        expected_width: i32,
        /// Height expected, px.
        expected_height: i32,
    },
    /// An image has the wrong pixel format for its role.
    #[error("{what}: {reason}")]
    ImageFormat {
        /// Which image.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The depth image has no usable reading.
    #[error("{what}: no valid depth reading ({valid} of {total} pixels valid)")]
    NoDepth {
        /// Which image.
        what: String,
        /// Valid pixels found.
        valid: usize,
        /// Pixels in the image.
        total: usize,
    },
    /// A calibration step could not find what it needs in the images.
    #[error("{step}: {reason}")]
    NotFound {
        /// The calibration step (`intrinsic`, `auto: board in RGB`, ...).
        step: &'static str,
        /// What was not found, and how much was.
        reason: String,
    },
    /// A fit had too few or degenerate inputs.
    #[error("{step}: {reason}")]
    Fit {
        /// The fit (`register`, `depth`, `extrinsic`, ...).
        step: &'static str,
        /// Why it failed (counts, rank).
        reason: String,
    },
    /// A calibration or colour-model file is malformed or fails validation.
    #[error("{path}: {reason}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// The key or value that is wrong.
        reason: String,
    },
    /// A parameter is out of its range.
    #[error("{name} = {value}: {reason}")]
    Param {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: String,
        /// The allowed range.
        reason: String,
    },
    /// OpenCV reported an error.
    #[error("OpenCV, {context}: {message}")]
    OpenCv {
        /// What we asked of it.
        context: &'static str,
        /// Its message.
        message: String,
    },
}

/// Wraps OpenCV results with the context of the call.
pub(crate) trait CvContext<T> {
    /// Names the OpenCV call that failed.
    fn cv(self, context: &'static str) -> Result<T, VisionError>;
}

impl<T> CvContext<T> for opencv::Result<T> {
    fn cv(self, context: &'static str) -> Result<T, VisionError> {
        self.map_err(|e| VisionError::OpenCv {
            context,
            message: e.message,
        })
    }
}

/// Reads a TOML file's text: an `Io` error when it cannot be read, a `BadFile` error at the line
/// and column of the first byte that is not UTF-8.
pub(crate) fn read_text(path: &Path) -> Result<String, VisionError> {
    let bytes = std::fs::read(path).map_err(|e| VisionError::Io {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let before = bytes.get(..at).unwrap_or_default();
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let line_start = before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1);
        let column = std::str::from_utf8(before.get(line_start..).unwrap_or_default())
            .map_or(0, |s| s.chars().count())
            + 1;
        VisionError::BadFile {
            path: path.to_owned(),
            reason: format!(
                "line {line}, column {column}: not UTF-8 (byte 0x{:02X} at offset {at})",
                bytes.get(at).copied().unwrap_or(0)
            ),
        }
    })
}
