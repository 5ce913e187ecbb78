//! The Foxglove JSON messages of one wire sample, made once and handed to every sink: the MCAP
//! writer ([`super::McapRecorder`]) and the live server ([`crate::live`]). Pure: samples and
//! settings in, JSON bytes out.

use kinematics::{Arm, FrameSet};
use shared_types::{ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, TaskStatusV2};
use vision::Calibration;

use super::writer::Decimator;
use super::{JsonChannel, foxglove, wire_json};

/// One JSON message for a channel, stamped with its sample's CLOCK_MONOTONIC time.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JsonMessage {
    /// Its channel.
    pub channel: JsonChannel,
    /// The sample's `stamp_ns`.
    pub stamp_ns: u64,
    /// The publisher's counter.
    pub seq: u64,
    /// The JSON text.
    pub data: Vec<u8>,
}

/// A wire sample to encode.
#[derive(Debug, Clone, Copy)]
pub enum Sample<'a> {
    /// `arm/state`: `/arm/state`, and `/tf` when its decimation keeps it.
    State(&'a ArmStateV1),
    /// `arm/status`: `/arm/status`.
    Status(&'a ArmStatusV2),
    /// `task/status`: `/task/status`.
    Task(&'a TaskStatusV2),
    /// `vision/blocks`: `/vision/annotations` and `/vision/blocks`.
    Blocks(&'a BlockDetectionsV1),
    /// `sim/truth`: `/sim/truth`.
    Truth(&'a BlockDetectionsV1),
    /// A camera frame and its JPEG: `/camera/rgb` (nothing without a JPEG).
    Frame(&'a CameraFrameV1, Option<&'a [u8]>),
}

/// What the JSON messages are made with.
#[derive(Debug, Clone)]
pub struct JsonEncoder {
    arm: Arm,
    block_size_mm: f64,
    calibration: Option<Calibration>,
    transforms: Decimator,
}

impl JsonEncoder {
    /// Transforms at most `transforms_hz` a second; detections' top faces projected with
    /// `calibration` (else squares at their centres).
    pub fn new(
        arm: Arm,
        block_size_mm: f64,
        transforms_hz: f64,
        calibration: Option<Calibration>,
    ) -> Self {
        Self {
            arm,
            block_size_mm,
            calibration,
            transforms: Decimator::at_hz(transforms_hz),
        }
    }

    /// Appends the messages of `sample` to `out`, in channel order.
    pub fn encode(&mut self, sample: Sample<'_>, out: &mut Vec<JsonMessage>) {
        let mut push = |channel, stamp_ns, seq, data| {
            out.push(JsonMessage {
                channel,
                stamp_ns,
                seq,
                data,
            });
        };
        match sample {
            Sample::State(s) => {
                push(
                    JsonChannel::ArmState,
                    s.stamp_ns,
                    s.seq,
                    wire_json::arm_state(s),
                );
                if self.transforms.take(s.stamp_ns) {
                    let chain = self.arm.fk_frames(FrameSet::Upright, &s.position_rad);
                    let tf = foxglove::frame_transforms(s.stamp_ns, &chain);
                    push(JsonChannel::Transforms, s.stamp_ns, s.seq, tf);
                }
            }
            Sample::Status(s) => push(
                JsonChannel::ArmStatus,
                s.stamp_ns,
                s.seq,
                wire_json::arm_status(s),
            ),
            Sample::Task(s) => push(
                JsonChannel::TaskStatus,
                s.stamp_ns,
                s.seq,
                wire_json::task_status(s),
            ),
            Sample::Blocks(d) => {
                let size_mm = self.block_size_mm;
                let annotations = match &self.calibration {
                    Some(cal) => {
                        let project = |x: f64, y: f64, z: f64| cal.world_to_rgb(x, y, z);
                        foxglove::image_annotations(d, size_mm, Some(&project))
                    }
                    None => foxglove::image_annotations(d, size_mm, None),
                };
                push(JsonChannel::Annotations, d.stamp_ns, d.seq, annotations);
                let scene = foxglove::scene_update(d, "detections", size_mm, 1.0);
                push(JsonChannel::Detections, d.stamp_ns, d.seq, scene);
            }
            Sample::Truth(d) => {
                let scene = foxglove::scene_update(d, "truth", self.block_size_mm, 0.5);
                push(JsonChannel::Truth, d.stamp_ns, d.seq, scene);
            }
            Sample::Frame(f, jpeg) => {
                if let Some(jpeg) = jpeg {
                    let image = foxglove::compressed_image(f.stamp_ns, jpeg);
                    push(JsonChannel::CameraRgb, f.stamp_ns, f.seq, image);
                }
            }
        }
    }
}
