//! MCAP recordings of a run, for Foxglove and for `rexarm replay`.
//!
//! A recording (`rexarm record --mcap FILE`) has two kinds of channel:
//!
//! * **Foxglove JSON** (`jsonschema` schemas, `json` messages): `/arm/state`, `/arm/status`,
//!   `/task/status` (rexarm's own schemas), `/camera/rgb` (`foxglove.CompressedImage`, JPEG),
//!   `/vision/annotations` (`foxglove.ImageAnnotations`), `/vision/blocks` and `/sim/truth`
//!   (`foxglove.SceneUpdate`, a cube per block) and `/tf` (`foxglove.FrameTransforms`, the
//!   arm's DH frames, decimated);
//! * **raw** (`rexarm/raw`): `/raw/<service>` for `arm/state`, `arm/status`, `task/status`,
//!   `camera/frame`, `vision/blocks` and `sim/truth`, each message one sample's bytes; the
//!   schema names the type and its size. These are what `rexarm replay` publishes again.
//!
//! Every message's log and publish time is its sample's CLOCK_MONOTONIC `stamp_ns` (a
//! detection's image annotations carry its frame's capture time inside, so Foxglove pairs them
//! with the image); a sample older than the last on its channel is written at that last time
//! (and counted), so log times never go back on a channel.

pub mod encode;
pub mod foxglove;
pub mod raw;
pub mod reader;
pub mod replay;
pub mod schemas;
#[cfg(test)]
mod tests;
pub mod wire_json;
pub mod writer;

pub use encode::{JsonEncoder, JsonMessage, Sample};
pub use reader::{McapReadError, RawMessage, RawReader, Survey};
pub use writer::{Decimator, McapRecorder, McapWriteError, RecorderOptions, WriteStats};

/// The Foxglove JSON channels of a recording, in channel order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JsonChannel {
    /// `/arm/state`, `rexarm.ArmState`: every `arm/state` sample.
    ArmState,
    /// `/arm/status`, `rexarm.ArmStatus`.
    ArmStatus,
    /// `/task/status`, `rexarm.TaskStatus`: the planner's steps.
    TaskStatus,
    /// `/camera/rgb`, `foxglove.CompressedImage`.
    CameraRgb,
    /// `/vision/annotations`, `foxglove.ImageAnnotations`.
    Annotations,
    /// `/vision/blocks`, `foxglove.SceneUpdate`.
    Detections,
    /// `/sim/truth`, `foxglove.SceneUpdate`.
    Truth,
    /// `/tf`, `foxglove.FrameTransforms`.
    Transforms,
}

impl JsonChannel {
    /// Every JSON channel, in channel order.
    pub const ALL: [Self; 8] = [
        Self::ArmState,
        Self::ArmStatus,
        Self::TaskStatus,
        Self::CameraRgb,
        Self::Annotations,
        Self::Detections,
        Self::Truth,
        Self::Transforms,
    ];

    /// The channel's topic.
    pub const fn topic(self) -> &'static str {
        match self {
            Self::ArmState => "/arm/state",
            Self::ArmStatus => "/arm/status",
            Self::TaskStatus => "/task/status",
            Self::CameraRgb => "/camera/rgb",
            Self::Annotations => "/vision/annotations",
            Self::Detections => "/vision/blocks",
            Self::Truth => "/sim/truth",
            Self::Transforms => "/tf",
        }
    }

    /// The schema's name and JSON Schema text.
    pub const fn schema(self) -> (&'static str, &'static str) {
        match self {
            Self::ArmState => (schemas::ARM_STATE_NAME, schemas::ARM_STATE),
            Self::ArmStatus => (schemas::ARM_STATUS_NAME, schemas::ARM_STATUS),
            Self::TaskStatus => (schemas::TASK_STATUS_NAME, schemas::TASK_STATUS),
            Self::CameraRgb => (schemas::COMPRESSED_IMAGE_NAME, schemas::COMPRESSED_IMAGE),
            Self::Annotations => (schemas::IMAGE_ANNOTATIONS_NAME, schemas::IMAGE_ANNOTATIONS),
            Self::Detections | Self::Truth => (schemas::SCENE_UPDATE_NAME, schemas::SCENE_UPDATE),
            Self::Transforms => (schemas::FRAME_TRANSFORMS_NAME, schemas::FRAME_TRANSFORMS),
        }
    }
}
