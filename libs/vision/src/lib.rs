//! Camera calibration and block detection for the Rexarm cell, on OpenCV.
//!
//! - [`Calibration`]: the calibration file (`config/calibration.toml`) and pixel <-> world maps.
//! - [`intrinsic::calibrate_chessboard`]: RGB intrinsics from chessboard images.
//! - [`fit`]: registration from point pairs, the board plane, the seed's Eq. 10 levels.
//! - [`auto::auto_calibrate`]: everything from one frame of the board.
//! - [`detect::Detector`]: blocks from a frame (pure: frame, calibration, joints, params in;
//!   blocks out).
//!
//! See README.md for the file format and the pipeline.

mod arm_mask;
pub mod auto;
pub mod board;
pub mod calibration;
pub mod camera;
pub mod color;
pub mod detect;
mod error;
pub mod fiducials;
pub mod fit;
pub mod frame;
pub mod intrinsic;
pub mod jpeg;
pub mod labels;
pub mod overlay;
pub mod parallax;
pub mod spread;
pub mod white;

pub use calibration::{Calibration, CalibrationFile};
pub use camera::{Intrinsics, Pose};
pub use color::ColorModel;
pub use detect::{ArmState, Block, DetectParams, Detector};
pub use error::VisionError;
pub use frame::{DepthFormat, Frame, FrameRef};
