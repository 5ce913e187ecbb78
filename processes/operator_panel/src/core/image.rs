//! The camera for people: the raw disparity as an 8-bit image
//! for the colour map, and what the mouse points at (pixel, depth, world x, y, z from the
//! camera's calibration).

use serde::Serialize;
use shared_types::{DEPTH_NO_DATA, FRAME_HEIGHT, FRAME_WIDTH};
use vision::Calibration;

/// The raw disparity mapped to 255 (the nearest shown), and to 1 (the farthest).
pub const NEAR_RAW: u16 = 400;
/// See [`NEAR_RAW`].
pub const FAR_RAW: u16 = 1050;

/// Raw disparity to 8 bits for a colour map: near is bright (255), far dark (1), no data 0.
pub fn depth_to_gray(depth_raw: &[u16], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(depth_raw.len());
    let span = f64::from(FAR_RAW - NEAR_RAW);
    out.extend(depth_raw.iter().map(|&raw| {
        if raw >= DEPTH_NO_DATA {
            return 0;
        }
        let r = raw.clamp(NEAR_RAW, FAR_RAW);
        let f = f64::from(FAR_RAW - r) / span;
        (1.0 + f * 254.0).round() as u8
    }));
}

/// Which image the mouse is over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// The RGB image.
    Rgb,
    /// The depth image (its own lens and pixels).
    Depth,
}

/// What the mouse points at.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PixelInfo {
    /// The pixel asked about, column.
    pub u_px: u32,
    /// Row.
    pub v_px: u32,
    /// The raw disparity read there (the depth image's pixel for the RGB one); `None`: no data.
    pub depth_raw: Option<u16>,
    /// World x, y, z of the surface seen there, mm; `None` without a calibration or a reading.
    pub world_mm: Option<[f64; 3]>,
    /// RGB view: where the pixel's ray meets the board's plane (z = 0), world x, y, mm: a spot
    /// on the board whether or not the depth camera reads it (a shadow at a tower's foot).
    pub board_mm: Option<[f64; 2]>,
    /// Why there is no world point, if there is none.
    pub note: Option<String>,
}

/// A pixel out of the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("pixel ({u}, {v}) is outside the {FRAME_WIDTH}x{FRAME_HEIGHT} image")]
pub struct OutsideImage {
    /// Column.
    pub u: u32,
    /// Row.
    pub v: u32,
}

fn raw_at(depth: &[u16], u: f64, v: f64) -> Option<u16> {
    let (u, v) = (u.round(), v.round());
    if !(0.0..FRAME_WIDTH as f64).contains(&u) || !(0.0..FRAME_HEIGHT as f64).contains(&v) {
        return None;
    }
    let raw = *depth.get(v as usize * FRAME_WIDTH + u as usize)?;
    (raw < DEPTH_NO_DATA).then_some(raw)
}

/// What pixel (`u`, `v`) of `view` shows, from the frame's `depth` and the calibration.
///
/// On the depth image the reading is the pixel's own: its height over the board, then the RGB
/// pixel it maps to and the world point there. On the RGB image the depth pixel seeing it is
/// found from the registration (twice, the second time with the reading found the first).
///
/// # Errors
///
/// [`OutsideImage`].
pub fn pixel_info(
    view: View,
    u: u32,
    v: u32,
    depth: &[u16],
    cal: Option<&Calibration>,
) -> Result<PixelInfo, OutsideImage> {
    if u as usize >= FRAME_WIDTH || v as usize >= FRAME_HEIGHT {
        return Err(OutsideImage { u, v });
    }
    let (uf, vf) = (f64::from(u), f64::from(v));
    let Some(cal) = cal else {
        let depth_raw = match view {
            View::Depth => raw_at(depth, uf, vf),
            View::Rgb => None,
        };
        return Ok(PixelInfo {
            u_px: u,
            v_px: v,
            depth_raw,
            world_mm: None,
            board_mm: None,
            note: Some("no camera calibration loaded (operator_panel --calib FILE)".into()),
        });
    };
    let (raw, depth_px, rgb_px) = match view {
        View::Depth => {
            let raw = raw_at(depth, uf, vf);
            (
                raw,
                (uf, vf),
                raw.map(|r| cal.depth_to_rgb(uf, vf, f64::from(r))),
            )
        }
        View::Rgb => {
            let mut guess = cal.plane_raw(uf, vf);
            let mut found = None;
            for _ in 0..2 {
                let Some((ud, vd)) = cal.rgb_to_depth(uf, vf, guess) else {
                    break;
                };
                found = raw_at(depth, ud, vd).map(|r| (r, (ud, vd)));
                match found {
                    Some((r, _)) => guess = f64::from(r),
                    None => break,
                }
            }
            match found {
                Some((r, dpx)) => (Some(r), dpx, Some((uf, vf))),
                None => (None, (uf, vf), None),
            }
        }
    };
    let world = match (raw, rgb_px) {
        (Some(r), Some((ur, vr))) => {
            let z = cal.height_mm(cal.plane_raw(depth_px.0, depth_px.1), r);
            cal.rgb_to_world(ur, vr, z).map(|(x, y)| [x, y, z])
        }
        _ => None,
    };
    let note = world
        .is_none()
        .then(|| "no depth reading there (shadow or edge)".to_owned());
    let board_mm = match view {
        View::Rgb => cal.rgb_to_world(uf, vf, 0.0).map(|(x, y)| [x, y]),
        View::Depth => None,
    };
    Ok(PixelInfo {
        u_px: u,
        v_px: v,
        depth_raw: raw,
        world_mm: world,
        board_mm,
        note,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_is_mapped_near_bright() {
        let mut out = Vec::new();
        depth_to_gray(&[DEPTH_NO_DATA, NEAR_RAW, FAR_RAW, 0, 2000, 725], &mut out);
        assert_eq!(&out[..5], &[0, 255, 1, 255, 1]);
        assert!(out[5] > 100 && out[5] < 160, "{}", out[5]);
    }

    #[test]
    fn pixels_outside_or_without_a_calibration_say_so() {
        let depth = vec![700u16; FRAME_WIDTH * FRAME_HEIGHT];
        assert_eq!(
            pixel_info(View::Rgb, 640, 0, &depth, None),
            Err(OutsideImage { u: 640, v: 0 })
        );
        let p = pixel_info(View::Depth, 10, 20, &depth, None).unwrap();
        assert_eq!(p.depth_raw, Some(700));
        assert!(p.world_mm.is_none() && p.board_mm.is_none());
        assert!(p.note.unwrap().contains("--calib"));
    }
}
