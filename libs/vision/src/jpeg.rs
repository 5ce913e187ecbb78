//! JPEG files of camera images, through OpenCV's `imencode`: the operator panel's video, the
//! fleet gateway's low-rate image and the recorder's `/camera/rgb` all encode with these.

use opencv::core::{Mat, ToInputArray, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;

/// An image that could not be encoded, naming the OpenCV call.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what}: {reason}")]
pub struct JpegError {
    /// The call that failed.
    pub what: &'static str,
    /// OpenCV's reason.
    pub reason: String,
}

fn cv<T>(what: &'static str, r: opencv::Result<T>) -> Result<T, JpegError> {
    r.map_err(|e| JpegError {
        what,
        reason: e.message,
    })
}

/// `mat` (BGR, or one channel; a `Mat` or a view of one) as a JPEG of `quality` (1 ..= 100).
///
/// # Errors
///
/// [`JpegError`] naming the OpenCV call.
pub fn encode_mat(mat: &impl ToInputArray, quality: i32) -> Result<Vec<u8>, JpegError> {
    let mut out = Vector::<u8>::new();
    let params = Vector::<i32>::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, quality]);
    if !cv(
        "imencode",
        imgcodecs::imencode(".jpg", mat, &mut out, &params),
    )? {
        return Err(JpegError {
            what: "imencode",
            reason: "OpenCV could not encode the image".into(),
        });
    }
    Ok(out.to_vec())
}

/// Packed 8-bit `rows`-row pixels of `channels` channels (3: BGR, 1: grey) as a JPEG of
/// `quality`.
///
/// # Errors
///
/// [`JpegError`] naming the OpenCV call (a size that is not `rows` whole rows, say).
pub fn encode_packed(
    pixels: &[u8],
    channels: i32,
    rows: i32,
    quality: i32,
) -> Result<Vec<u8>, JpegError> {
    let flat = cv("Mat::from_slice", Mat::from_slice(pixels))?;
    let image = cv("Mat::reshape", flat.reshape(channels, rows))?;
    encode_mat(&image, quality)
}

/// Packed RGB pixels (`rows` rows) as a JPEG of `quality`, through `scratch` (the BGR copy
/// OpenCV wants).
///
/// # Errors
///
/// [`JpegError`] naming the OpenCV call.
pub fn encode_rgb(
    rgb: &[u8],
    rows: i32,
    quality: i32,
    scratch: &mut Vec<u8>,
) -> Result<Vec<u8>, JpegError> {
    rgb_to_bgr(rgb, scratch);
    encode_packed(scratch, 3, rows, quality)
}

/// `rgb` with R and B swapped, into `bgr`.
pub fn rgb_to_bgr(rgb: &[u8], bgr: &mut Vec<u8>) {
    bgr.clear();
    bgr.extend(rgb.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]));
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn rgb_pixels_become_a_jpeg_file() {
        let (w, h) = (64usize, 48usize);
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i % 251) as u8).collect();
        let mut scratch = Vec::new();
        let bytes = encode_rgb(&rgb, h as i32, 80, &mut scratch).unwrap();
        assert_eq!(&bytes[..2], &[0xff, 0xd8], "JPEG SOI marker");
        let decoded =
            imgcodecs::imdecode(&Vector::<u8>::from_slice(&bytes), imgcodecs::IMREAD_COLOR)
                .unwrap();
        assert_eq!((decoded.cols(), decoded.rows()), (w as i32, h as i32));
        let mut px = Vec::new();
        rgb_to_bgr(&[1, 2, 3, 4, 5, 6], &mut px);
        assert_eq!(px, [3, 2, 1, 6, 5, 4]);
    }

    #[test]
    fn a_size_of_no_whole_rows_is_refused_naming_the_call() {
        let e = encode_packed(&[0u8; 10], 3, 4, 80).unwrap_err();
        assert_eq!(e.what, "Mat::reshape", "{e}");
    }
}
