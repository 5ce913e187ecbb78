//! The encoder thread: camera frames to JPEG (RGB, and the depth colour-mapped), on OpenCV, off
//! the bridge thread, so encoding never delays a command. It takes a frame only when it is free
//! (a channel of one), so it never queues, and keeps the newest result in a `watch`.

use std::sync::Arc;
use std::sync::mpsc::Receiver;

use axum::body::Bytes;
use opencv::core::{Mat, MatTraitConst};
use opencv::imgproc;
use shared_types::FRAME_HEIGHT;
use tokio::sync::watch;

use vision::jpeg::{self, JpegError};

use crate::core::image::depth_to_gray;

/// A frame copied out of shared memory for the encoder.
#[derive(Debug)]
pub struct RawFrame {
    /// The camera's seq.
    pub seq: u64,
    /// Capture time, ns.
    pub stamp_ns: u64,
    /// R, G, B bytes.
    pub rgb: Vec<u8>,
    /// Raw disparity.
    pub depth_raw: Vec<u16>,
}

/// The newest encoded frame.
#[derive(Debug)]
pub struct Jpegs {
    /// The camera's seq.
    pub seq: u64,
    /// Capture time, ns.
    pub stamp_ns: u64,
    /// The RGB image.
    pub rgb: Bytes,
    /// The depth image, colour-mapped.
    pub depth: Bytes,
    /// The raw disparity, for what the mouse points at.
    pub depth_raw: Vec<u16>,
}

/// Encoding failed, naming the OpenCV call.
pub type EncodeError = JpegError;

fn cv<T>(what: &'static str, r: opencv::Result<T>) -> Result<T, EncodeError> {
    r.map_err(|e| JpegError {
        what,
        reason: e.message,
    })
}

/// Encodes one frame: RGB to BGR, the depth to 8 bits through the JET colour map.
///
/// # Errors
///
/// [`EncodeError`] naming the OpenCV call.
pub fn encode(
    frame: &RawFrame,
    quality: i32,
    scratch: &mut Vec<u8>,
) -> Result<(Bytes, Bytes), EncodeError> {
    let rows = FRAME_HEIGHT as i32;
    let rgb = Bytes::from(jpeg::encode_rgb(&frame.rgb, rows, quality, scratch)?);
    depth_to_gray(&frame.depth_raw, scratch);
    let flat = cv("Mat::from_slice", Mat::from_slice(scratch))?;
    let gray = cv("Mat::reshape", flat.reshape(1, rows))?;
    let mut colored = Mat::default();
    cv(
        "applyColorMap",
        imgproc::apply_color_map(&gray, &mut colored, imgproc::COLORMAP_JET),
    )?;
    let depth = Bytes::from(jpeg::encode_mat(&colored, quality)?);
    Ok((rgb, depth))
}

/// Runs until the bridge is gone: encodes each frame it gets into `out`.
pub fn run(frames: Receiver<RawFrame>, out: watch::Sender<Option<Arc<Jpegs>>>, quality: u32) {
    let quality = i32::try_from(quality).unwrap_or(80);
    let mut scratch = Vec::new();
    let mut failures = 0u64;
    while let Ok(frame) = frames.recv() {
        match encode(&frame, quality, &mut scratch) {
            Ok((rgb, depth)) => {
                out.send_replace(Some(Arc::new(Jpegs {
                    seq: frame.seq,
                    stamp_ns: frame.stamp_ns,
                    rgb,
                    depth,
                    depth_raw: frame.depth_raw,
                })));
            }
            Err(e) => {
                failures += 1;
                if failures <= 5 || failures.is_multiple_of(100) {
                    tracing::warn!(failures, "frame {} not encoded: {e}", frame.seq);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{FRAME_PIXELS, RGB_BYTES};

    #[test]
    fn a_frame_encodes_to_two_jpegs() {
        let mut rgb = vec![0u8; RGB_BYTES];
        for (i, b) in rgb.iter_mut().enumerate() {
            *b = (i % 251) as u8;
        }
        let frame = RawFrame {
            seq: 1,
            stamp_ns: 2,
            rgb,
            depth_raw: (0..FRAME_PIXELS).map(|i| (i % 2048) as u16).collect(),
        };
        let (rgb, depth) = encode(&frame, 80, &mut Vec::new()).unwrap();
        for jpg in [&rgb, &depth] {
            assert_eq!(&jpg[..3], &[0xFF, 0xD8, 0xFF], "JPEG start of image");
            assert!(jpg.len() > 1000 && jpg.len() < 400_000, "{}", jpg.len());
        }
    }
}
