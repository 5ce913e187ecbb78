//! The colour model against the light and the paint: cubes as the virtual cell paints and lights
//! them (the renderer's nominal colours, measured on the real frames; each cube's paint spread
//! about them, `libs/render/src/paint.rs`; the light of `render::random_lighting`: exposure,
//! gradient across the board, colour temperature), each read next to the board under the same
//! light. A lab labels a few cubes of each colour, one violet only (as the lab of
//! `rexarm eval stack --seed 8` did), and every other cube must keep its colour. Seeded.
// The helpers outside the tests expect too.
#![allow(clippy::expect_used)]

use shared_types::BlockColor;
use vision::FrameRef;
use vision::color::{ColorModel, LabelledFeatures, features};
use vision::frame::{HEIGHT, PIXELS, WIDTH};
use vision::white::{WhiteReader, slack_ln};

/// The renderer's top-face colours (`libs/render/src/colors.rs`), in `BlockColor::ALL` order.
const PAINT: [[f64; 3]; 8] = [
    [32.0, 27.0, 27.0],
    [143.0, 34.0, 43.0],
    [199.0, 89.0, 17.0],
    [246.0, 197.0, 10.0],
    [102.0, 126.0, 100.0],
    [84.0, 97.0, 148.0],
    [132.0, 83.0, 116.0],
    [202.0, 53.0, 93.0],
];
/// The board's white paint.
const BOARD: [f64; 3] = [217.0, 209.0, 210.0];

/// splitmix64 with Box-Muller normals: a seeded stream without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let u = self.uniform(f64::EPSILON, 1.0);
        let v = self.uniform(0.0, 1.0);
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// The light on one spot: a factor per channel (exposure 0.8 .. 1.15, the board's gradient up
/// to +-27 %, the light's height, colour temperature +-6 %), as the renderer multiplies it.
fn random_light(rng: &mut Rng) -> [f64; 3] {
    let level = rng.uniform(0.8, 1.15) * rng.uniform(0.73, 1.27) * rng.uniform(0.85, 1.0);
    let t = rng.uniform(-1.0, 1.0);
    [
        level * (1.0 + 0.06 * t),
        level * (1.0 + 0.01 * rng.normal()),
        level * (1.0 - 0.06 * t),
    ]
}

/// One cube's paint factors: brightness 6.6 %, each channel 4.2 % (the real frames' spread).
fn random_paint(rng: &mut Rng) -> [f64; 3] {
    let bright = 1.0 + 0.066 * rng.normal();
    [0; 3].map(|_| bright * (1.0 + 0.042 * rng.normal()))
}

fn reading(base: [f64; 3], factors: [f64; 3], rng: &mut Rng) -> [u8; 3] {
    [0, 1, 2].map(|c| {
        (base[c] * factors[c] + rng.normal())
            .round()
            .clamp(0.0, 255.0) as u8
    })
}

/// The board's white beside a face as the detector reads it: a frame whose right half is the
/// board under `light` (around the face, at (480, 240)) and whose left half is the board under
/// three quarters of it (where a bright light does not clip).
fn white_beside(light: [f64; 3], buf: &mut Vec<u8>) -> [f64; 3] {
    let board = |k: f64| [0, 1, 2].map(|c| (BOARD[c] * light[c] * k).round().min(255.0) as u8);
    let (dim, lit) = (board(0.75), board(1.0));
    let row: Vec<u8> = (0..WIDTH)
        .flat_map(|u| if u < WIDTH / 2 { dim } else { lit })
        .collect();
    buf.clear();
    for _ in 0..HEIGHT {
        buf.extend_from_slice(&row);
    }
    let depth = vec![700u16; PIXELS];
    let frame = FrameRef::new(buf, &depth).expect("a frame");
    WhiteReader::new().at(frame, (480.0, 240.0))
}

/// A cube of `color` with paint `paint` under `light`: its top face's pixels and the board's
/// white beside it.
fn cube(
    color: BlockColor,
    paint: [f64; 3],
    light: [f64; 3],
    rng: &mut Rng,
    buf: &mut Vec<u8>,
) -> (Vec<[u8; 3]>, [f64; 3]) {
    let base = PAINT[usize::from(color.code())];
    let factors = [0, 1, 2].map(|c| paint[c] * light[c]);
    let pixels = (0..16).map(|_| reading(base, factors, rng)).collect();
    (pixels, white_beside(light, buf))
}

/// The median of a face's pixels, channel by channel (as the detector reads a face).
fn median(pixels: &[[u8; 3]]) -> [u8; 3] {
    [0, 1, 2].map(|c| {
        let mut v: Vec<u8> = pixels.iter().map(|p| p[c]).collect();
        v.sort_unstable();
        v[v.len() / 2]
    })
}

/// The lab's model: labelled cubes per colour (`rexarm eval stack --seed 8`'s lab had these
/// counts), each under a light of its own.
fn lab_model(rng: &mut Rng, violet: Option<([f64; 3], [f64; 3])>, buf: &mut Vec<u8>) -> ColorModel {
    let counts = [6, 15, 16, 8, 8, 7, 1, 4];
    let mut samples = Vec::new();
    for (color, n) in BlockColor::ALL.into_iter().zip(counts) {
        for _ in 0..n {
            let (paint, light) = match (color, violet) {
                (BlockColor::Violet, Some(v)) => v,
                _ => (random_paint(rng), random_light(rng)),
            };
            let (rgb, white) = cube(color, paint, light, rng, buf);
            samples.push(LabelledFeatures { color, rgb, white });
        }
    }
    ColorModel::train(&samples, "test".into(), vec![]).expect("a model")
}

#[test]
fn a_violet_labelled_once_in_dim_light_is_violet_not_pink_in_bright_warm_light() {
    let mut rng = Rng(8);
    // The one violet the lab labelled: a dim spot (0.6 of the middle's light), neutral light,
    // nominal paint. The one it must read: a bright warm spot (1.3, 6 % warmer: the board
    // beside it clips) on a cube whose paint leans 1 sd toward pink (red up, blue down).
    let mut buf = Vec::new();
    let model = lab_model(&mut rng, Some(([1.0; 3], [0.6; 3])), &mut buf);
    let paint = [1.042, 1.0, 0.958];
    let light = [1.3 * 1.06, 1.3, 1.3 * 0.94];
    let (rgb, white) = cube(BlockColor::Violet, paint, light, &mut rng, &mut buf);
    let (got, p) = model.classify_dimmed(features(median(&rgb), white), slack_ln(white));
    assert_eq!(got, BlockColor::Violet, "{:?}: {p}", median(&rgb));
}

#[test]
fn cubes_under_any_light_keep_their_colours() {
    let mut wrong = [[0usize; 8]; 8];
    let mut buf = Vec::new();
    for seed in 1..=5 {
        let mut rng = Rng(seed);
        let model = lab_model(&mut rng, None, &mut buf);
        for _ in 0..200 {
            for color in BlockColor::ALL {
                let (paint, light) = (random_paint(&mut rng), random_light(&mut rng));
                let (rgb, white) = cube(color, paint, light, &mut rng, &mut buf);
                let (got, _) =
                    model.classify_dimmed(features(median(&rgb), white), slack_ln(white));
                wrong[usize::from(color.code())][usize::from(got.code())] += 1;
            }
        }
    }
    let errors: Vec<String> = (0..8)
        .flat_map(|t| (0..8).map(move |d| (t, d)))
        .filter(|&(t, d)| t != d && wrong[t][d] > 0)
        .map(|(t, d)| {
            format!(
                "{} as {}: {}",
                BlockColor::ALL[t].name(),
                BlockColor::ALL[d].name(),
                wrong[t][d]
            )
        })
        .collect();
    let total: usize = (0..8)
        .flat_map(|t| (0..8).map(move |d| (t, d)))
        .filter(|&(t, d)| t != d)
        .map(|(t, d)| wrong[t][d])
        .sum();
    println!("{total} wrong of 8000: {errors:?}");
    // 1000 cubes of each colour under five labs: at most 1 % of the violets read as pink, at
    // most 0.2 % of all cubes wrong (the model over the absolute reading, one Gaussian per
    // glare level and no spread between cubes, read 15.8 % of the violets as pink and 2.3 % of
    // all cubes wrong).
    assert!(wrong[6][7] <= 10, "{errors:?}");
    assert!(total <= 16, "{errors:?}");
}
