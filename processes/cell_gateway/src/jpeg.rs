//! The camera's RGB frame to JPEG on OpenCV, on a thread of its own so that encoding (a few ms
//! a frame) never delays a command. It takes a frame only when it is free (a channel of one).

use std::sync::mpsc::{Receiver, Sender};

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

/// Encoding failed, naming the OpenCV call.
pub type EncodeError = vision::jpeg::JpegError;

/// Encodes `frame` at `quality` (through `scratch`, the BGR copy OpenCV wants).
///
/// # Errors
///
/// [`EncodeError`] naming the OpenCV call.
pub fn encode(
    frame: &RawFrame,
    quality: i32,
    scratch: &mut Vec<u8>,
) -> Result<Vec<u8>, EncodeError> {
    let rows = i32::try_from(frame.height_px).unwrap_or(FRAME_HEIGHT as i32);
    vision::jpeg::encode_rgb(&frame.rgb, rows, quality, scratch)
}

/// Encodes every frame it receives until the sender is gone.
pub fn run(frames: Receiver<RawFrame>, out: Sender<Jpeg>, quality: i32) {
    let mut scratch = Vec::new();
    while let Ok(f) = frames.recv() {
        match encode(&f, quality, &mut scratch) {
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
        let f = RawFrame {
            seq: 1,
            stamp_ns: 2,
            width_px: w,
            height_px: h,
            rgb: vec![200; (w * h * 3) as usize],
        };
        let bytes = encode(&f, 70, &mut Vec::new()).unwrap();
        assert_eq!(&bytes[..2], &[0xff, 0xd8], "JPEG SOI marker");
    }
}
