//! The camera's RGB frame to JPEG on OpenCV, on a thread of its own so that encoding (a few ms
//! a frame) never delays a command. It takes a frame only when it is free (a channel of one).

use std::sync::mpsc::{Receiver, Sender};

use opencv::core::{Mat, MatTraitConst, Vector};
use opencv::imgcodecs;
use shared_types::FRAME_HEIGHT;

/// A frame copied out of shared memory for the encoder.
#[derive(Debug)]
pub struct RawFrame {
    /// The camera's seq.
    pub seq: u64,
    /// Capture time, ns.
    pub stamp_ns: u64,
    /// Width, px.
    pub width_px: u32,
    /// Height, px.
    pub height_px: u32,
    /// R, G, B bytes, row by row.
    pub rgb: Vec<u8>,
}

/// An encoded frame.
#[derive(Debug)]
pub struct Jpeg {
    /// The camera's seq.
    pub seq: u64,
    /// Capture time, ns.
    pub stamp_ns: u64,
    /// Width, px.
    pub width_px: u32,
    /// Height, px.
    pub height_px: u32,
    /// The JPEG file's bytes.
    pub bytes: Vec<u8>,
}

/// Encoding failed.
#[derive(Debug, thiserror::Error)]
#[error("{what}: {reason}")]
pub struct EncodeError {
    what: &'static str,
    reason: String,
}

fn cv<T>(what: &'static str, r: opencv::Result<T>) -> Result<T, EncodeError> {
    r.map_err(|e| EncodeError {
        what,
        reason: e.message,
    })
}

/// Swaps R and B in place: OpenCV encodes BGR.
pub fn rgb_to_bgr(pixels: &mut [u8]) {
    for px in pixels.chunks_exact_mut(3) {
        px.swap(0, 2);
    }
}

/// Encodes `frame` (its `rgb` turned to BGR in place) at `quality`.
///
/// # Errors
///
/// [`EncodeError`] naming the OpenCV call.
pub fn encode(frame: &mut RawFrame, quality: i32) -> Result<Vec<u8>, EncodeError> {
    rgb_to_bgr(&mut frame.rgb);
    let rows = i32::try_from(frame.height_px).unwrap_or(FRAME_HEIGHT as i32);
    let flat = cv("Mat::from_slice", Mat::from_slice(&frame.rgb))?;
    let bgr = cv("Mat::reshape", flat.reshape(3, rows))?;
    let mut out = Vector::<u8>::new();
    let params = Vector::<i32>::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, quality]);
    if !cv(
        "imencode",
        imgcodecs::imencode(".jpg", &bgr, &mut out, &params),
    )? {
        return Err(EncodeError {
            what: "imencode",
            reason: "OpenCV could not encode the image".into(),
        });
    }
    Ok(Vec::<u8>::from(out))
}

/// Encodes every frame it receives until the sender is gone.
pub fn run(frames: Receiver<RawFrame>, out: Sender<Jpeg>, quality: i32) {
    while let Ok(mut f) = frames.recv() {
        match encode(&mut f, quality) {
            Ok(bytes) => {
                let jpeg = Jpeg {
                    seq: f.seq,
                    stamp_ns: f.stamp_ns,
                    width_px: f.width_px,
                    height_px: f.height_px,
                    bytes,
                };
                if out.send(jpeg).is_err() {
                    return;
                }
            }
            Err(e) => tracing::warn!(seq = f.seq, "camera JPEG: {e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_becomes_a_jpeg_file() {
        let (w, h) = (64u32, 48u32);
        let mut f = RawFrame {
            seq: 1,
            stamp_ns: 2,
            width_px: w,
            height_px: h,
            rgb: vec![200; (w * h * 3) as usize],
        };
        let bytes = encode(&mut f, 70).unwrap();
        assert_eq!(&bytes[..2], &[0xff, 0xd8], "JPEG SOI marker");
        let mut px = vec![1, 2, 3];
        rgb_to_bgr(&mut px);
        assert_eq!(px, [3, 2, 1]);
    }
}
