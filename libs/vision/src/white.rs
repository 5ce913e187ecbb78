//! The board's white paint next to a block: the light the block's top face is under.
//!
//! A face's reading is its paint times the light at that spot (exposure, the light's gradient
//! across the board, the lens's vignetting, the light's colour). The board beside it is under
//! the same light, so dividing by the board's reading there leaves the paint (the same ratio
//! `libs/render/src/paint.rs` measures the real cubes' spread by). The estimate is robust to
//! what else is near the face: only near-grey pixels count (the board, but also shadows on it,
//! the dark table, the arm, black blocks), and of those the brighter half, less the top tenth
//! (specks of glare): the lit board.

use crate::frame::{FrameRef, HEIGHT, WIDTH};

/// Half the side of the square around a face's centre the board is read in, px (a block's top
/// face is ~20 px across at the board, ~30 px at the eighth layer).
pub const WHITE_OUTER_PX: usize = 46;
/// Half the side of the square left out at the centre (the face itself), px.
pub const WHITE_INNER_PX: usize = 22;
/// Spacing of the pixels read, px.
const STEP_PX: usize = 2;
/// A pixel is near grey when its largest channel is at most this many times its smallest (the
/// board under a light 6 % warmer or cooler reads up to ~1.17; green paint 1.26).
const MAX_CHANNEL_RATIO: u16 = 125;
/// Darker pixels (sum of the channels) are noise, not a reference.
const MIN_SUM: u16 = 60;
/// Fewest near-grey pixels an estimate is made from.
const MIN_PIXELS: usize = 8;
/// The reference when a frame has nothing grey in it: full scale (the features are then those
/// of the absolute reading).
pub const NO_WHITE: [f64; 3] = [1.0, 1.0, 1.0];

/// sRGB byte to linear light, 0 ..= 1.
pub(crate) fn linear(c: u8) -> f64 {
    let c = f64::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// A reading at or above this is clipped.
const CLIPPED_BYTE: u8 = 250;
/// A white channel at or above this (linear light; sRGB 250) is clipped: the light there is at
/// least that bright, maybe more.
pub const CLIPPED: f64 = 0.955;
/// How much brighter (in `ln Y`) than a clipped white the light may be: the virtual cell's
/// brightest spot lights the board ~1.25 times past clipping in sRGB, 1.6 in linear light.
pub const CLIPPED_SLACK_LN: f64 = 0.5;

/// How much brighter than `white` the light may be, in `ln Y`: 0 unless it is clipped.
pub fn slack_ln(white: [f64; 3]) -> f64 {
    if white.iter().any(|&w| w >= CLIPPED) {
        CLIPPED_SLACK_LN
    } else {
        0.0
    }
}

/// The white of a board that reads `rgb` (sRGB bytes): linear light per channel.
pub fn white_of_reading(rgb: [u8; 3]) -> [f64; 3] {
    rgb.map(|c| linear(c).max(1e-3))
}

/// A pixel read for the estimate: the sum of its channels and the channels.
type Sample = (u16, [u8; 3]);

/// Reads the board's white next to faces of one frame (see the module docs); its buffers are
/// reused between faces and frames. Where the board beside a face clips, only the white's
/// level is known there (a lower bound, [`slack_ln`]); its colour, the light's, is taken from
/// the board where it does not clip anywhere in the frame.
#[derive(Debug, Clone, Default)]
pub struct WhiteReader {
    scratch: Vec<Sample>,
    /// The frame's unclipped white, once read: `Some(None)` when it has none.
    frame_white: Option<Option<[f64; 3]>>,
}

impl WhiteReader {
    /// A reader with room for one face's pixels.
    pub fn new() -> Self {
        Self {
            scratch: Vec::with_capacity(1200),
            frame_white: None,
        }
    }

    /// Forgets the last frame.
    pub fn new_frame(&mut self) {
        self.frame_white = None;
    }

    /// The board's white around `centre` (RGB px) in linear light per channel. Where the square
    /// holds too little grey (a face in a crowd, at the image's edge), the whole frame is read
    /// instead; where the frame holds none, [`NO_WHITE`].
    pub fn at(&mut self, frame: FrameRef<'_>, centre: (f64, f64)) -> [f64; 3] {
        let local = local_white(frame, centre, &mut self.scratch);
        if local.iter().all(|&w| w < CLIPPED) {
            return local;
        }
        let scratch = &mut self.scratch;
        let unclipped = *self
            .frame_white
            .get_or_insert_with(|| unclipped_white(frame, scratch));
        match unclipped {
            // All of the white's channels are at least the clipped reading: the least level of
            // the frame's colour of light that reaches them.
            Some(w) => {
                let level = (0..3).map(|c| local[c] / w[c]).fold(0.0, f64::max);
                w.map(|c| c * level)
            }
            None => local,
        }
    }
}

/// The board's white around `centre` (see [`WhiteReader::at`]), clipped or not.
fn local_white(frame: FrameRef<'_>, centre: (f64, f64), scratch: &mut Vec<Sample>) -> [f64; 3] {
    scratch.clear();
    let (cu, cv) = (
        centre.0.round().clamp(0.0, (WIDTH - 1) as f64) as usize,
        centre.1.round().clamp(0.0, (HEIGHT - 1) as f64) as usize,
    );
    let (u0, u1) = (
        cu.saturating_sub(WHITE_OUTER_PX),
        (cu + WHITE_OUTER_PX).min(WIDTH - 1),
    );
    let (v0, v1) = (
        cv.saturating_sub(WHITE_OUTER_PX),
        (cv + WHITE_OUTER_PX).min(HEIGHT - 1),
    );
    for v in (v0..=v1).step_by(STEP_PX) {
        for u in (u0..=u1).step_by(STEP_PX) {
            if u.abs_diff(cu).max(v.abs_diff(cv)) >= WHITE_INNER_PX {
                push_grey(scratch, frame.rgb_at(u, v), u8::MAX);
            }
        }
    }
    if scratch.len() < MIN_PIXELS {
        frame_grey(frame, scratch, u8::MAX);
    }
    white_of(scratch).unwrap_or(NO_WHITE)
}

/// The white of the board where it does not clip, over the whole frame.
fn unclipped_white(frame: FrameRef<'_>, scratch: &mut Vec<Sample>) -> Option<[f64; 3]> {
    frame_grey(frame, scratch, CLIPPED_BYTE - 1);
    white_of(scratch)
}

/// The near-grey pixels of the whole frame (every 8th row and column), none brighter than `max`.
fn frame_grey(frame: FrameRef<'_>, out: &mut Vec<Sample>, max: u8) {
    out.clear();
    for v in (0..HEIGHT).step_by(8) {
        for u in (0..WIDTH).step_by(8) {
            push_grey(out, frame.rgb_at(u, v), max);
        }
    }
}

fn push_grey(out: &mut Vec<Sample>, px: [u8; 3], max: u8) {
    let [r, g, b] = px.map(u16::from);
    let (lo, hi) = (r.min(g).min(b), r.max(g).max(b));
    let sum = r + g + b;
    if sum >= MIN_SUM && 100 * hi <= MAX_CHANNEL_RATIO * lo && hi <= u16::from(max) {
        out.push((sum, px));
    }
}

/// The mean (linear light) of the samples from the median to the 90th percentile of brightness.
fn white_of(samples: &mut [Sample]) -> Option<[f64; 3]> {
    if samples.len() < MIN_PIXELS {
        return None;
    }
    samples.sort_unstable_by_key(|s| s.0);
    let n = samples.len();
    let band = &samples[n / 2..(n * 9 / 10).max(n / 2 + 1)];
    let mut sum = [0.0; 3];
    for (_, px) in band {
        for (s, &c) in sum.iter_mut().zip(px) {
            *s += linear(c);
        }
    }
    Some(sum.map(|s| (s / band.len() as f64).max(1e-3)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::PIXELS;

    fn frame_of(fill: impl Fn(usize, usize) -> [u8; 3]) -> Vec<u8> {
        let mut rgb = vec![0u8; 3 * PIXELS];
        for v in 0..HEIGHT {
            for u in 0..WIDTH {
                rgb[3 * (v * WIDTH + u)..3 * (v * WIDTH + u) + 3].copy_from_slice(&fill(u, v));
            }
        }
        rgb
    }

    #[test]
    fn the_white_is_the_lit_board_next_to_the_face_not_its_shadows_or_neighbours() {
        // A warm-lit board, a coloured face at the centre, a yellow block, a shadow and the arm
        // beside it, the dark table below; the board a little brighter to the right.
        let rgb = frame_of(|u, v| {
            let (du, dv) = (u.abs_diff(320), v.abs_diff(240));
            if du.max(dv) < 10 {
                [130, 80, 115]
            } else if (340..360).contains(&u) && (230..250).contains(&v) {
                [246, 197, 10]
            } else if (280..300).contains(&u) {
                [110, 100, 95]
            } else if (300..320).contains(&u) && v < 230 {
                [58, 58, 62]
            } else if v > 275 {
                [21, 17, 19]
            } else {
                let k = 0.95 + 0.000_25 * u as f64;
                [(205.0 * k) as u8, (190.0 * k) as u8, (178.0 * k) as u8]
            }
        });
        let depth = vec![700u16; PIXELS];
        let frame = FrameRef::new(&rgb, &depth).expect("frame");
        let mut reader = WhiteReader::new();
        let w = reader.at(frame, (320.0, 240.0));
        // The lit board around the face reads ~(211, 196, 183).
        for (got, want) in w.iter().zip(white_of_reading([211, 196, 183])) {
            assert!((got / want - 1.0).abs() < 0.02, "{w:?}");
        }
        // Nothing grey anywhere: no reference.
        let rgb = frame_of(|_, _| [200, 20, 20]);
        let frame = FrameRef::new(&rgb, &depth).expect("frame");
        reader.new_frame();
        assert_eq!(reader.at(frame, (320.0, 240.0)), NO_WHITE);
    }

    #[test]
    fn where_the_board_clips_the_white_has_the_colour_of_the_light_elsewhere() {
        // A warm light, brighter to the right: the board clips right of u = 375.
        let light = |u: usize| 0.75 + 0.0009 * u as f64;
        let rgb = frame_of(|u, _| {
            let k = light(u);
            [0, 1, 2].map(|c| ([230.0, 205.0, 185.0][c] * k).min(255.0) as u8)
        });
        let depth = vec![700u16; PIXELS];
        let frame = FrameRef::new(&rgb, &depth).expect("frame");
        let mut reader = WhiteReader::new();
        let clipped = reader.at(frame, (560.0, 240.0));
        let lit = reader.at(frame, (200.0, 240.0));
        // Its level is at least the clipped reading; its colour, the light's.
        assert!(
            clipped[0] >= 1.2 && clipped[2] >= linear(232),
            "{clipped:?}"
        );
        for c in 0..3 {
            let ratio = (clipped[c] / clipped[0]) / (lit[c] / lit[0]);
            assert!((ratio - 1.0).abs() < 0.03, "{clipped:?} {lit:?}");
        }
        assert_eq!(slack_ln(lit), 0.0);
        assert_eq!(slack_ln(clipped), CLIPPED_SLACK_LN);
    }
}
