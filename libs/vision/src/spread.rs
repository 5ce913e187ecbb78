//! How much one cube's paint differs from another's of the same colour, learned from the
//! labelled blocks, so that a colour labelled on one or two cubes is not taken for the exact
//! paint of those cubes.
//!
//! The pixels of one labelled block show only the sensor's noise about that cube's paint; the
//! next cube of the colour is painted a little differently (on the real frames each channel's
//! share of the brightness varies by ~4 % from cube to cube, `libs/render/src/paint.rs`). That
//! spread is the same kind of thing for every colour, a per-channel factor, so it is learned
//! once from all the colours together: the between-block covariance `S`, pooled over the
//! colours, of each block's log channels (relative to the board's white beside it) with the
//! brightness taken out (the exposure replays cover brightness). A new cube of a colour
//! learned from `n` blocks differs from their mean by `S (1 + 1 / n)` (the predictive spread of
//! a Gaussian hierarchy). The blocks' own scatter about their mean already holds
//! `S (n - 1) / n` of it, so each block is replayed at the sigma points of `S 2 / n` about
//! itself: together `S (1 + 1 / n)`, for one block as for many.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::color::LabelledFeatures;
use crate::white::linear;

/// Channels darker than this share of the board's white carry noise, not paint (the real
/// frames' spread was measured on channels above ~40 of 255): they are read as this.
const DARK_FLOOR: f64 = 0.03;

/// Per-channel factors (linear light) each block's pixels are replayed at.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PaintReplays {
    /// Per labelled sample, in the order given: the factors at each replay (the sigma points;
    /// just the block itself when nothing can be learned about the spread).
    pub per_sample: Vec<Vec<[f64; 3]>>,
}

/// The log channels of a block, relative to its white, with the brightness taken out.
fn log_chroma(s: &LabelledFeatures) -> Vector3<f64> {
    let mut per_channel: [Vec<f64>; 3] = Default::default();
    for px in &s.rgb {
        for c in 0..3 {
            per_channel[c].push((linear(px[c]) / s.white[c]).max(DARK_FLOOR).ln());
        }
    }
    let m = per_channel.map(|mut v| {
        v.sort_unstable_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    });
    let mean = (m[0] + m[1] + m[2]) / 3.0;
    Vector3::new(m[0] - mean, m[1] - mean, m[2] - mean)
}

/// Each colour's count of labelled blocks, and the pooled covariance (`None` when no colour
/// has two blocks).
struct Pooled {
    counts: [usize; 8],
    cov: Option<Matrix3<f64>>,
}

fn pooled(samples: &[LabelledFeatures]) -> Pooled {
    let chroma: Vec<Vector3<f64>> = samples.iter().map(log_chroma).collect();
    let mut keep = vec![true; samples.len()];
    let (centres, counts) = centres_of(samples, &chroma, &keep);
    // A block far off its colour (a label on the wrong face, a face washed out by glare) must
    // not widen every colour: blocks more than three times the median deviation (in norm; for
    // two degrees of freedom about 1 in 500 by chance) are left out of the spread.
    let dev: Vec<f64> = samples
        .iter()
        .zip(&chroma)
        .map(|(s, c)| (c - centres[usize::from(s.color.code())]).norm_squared())
        .collect();
    let mut sorted: Vec<f64> = dev
        .iter()
        .zip(samples)
        .filter(|(_, s)| counts[usize::from(s.color.code())] > 1)
        .map(|(d, _)| *d)
        .collect();
    sorted.sort_unstable_by(f64::total_cmp);
    if let Some(&median) = sorted.get(sorted.len() / 2) {
        for (k, d) in keep.iter_mut().zip(&dev) {
            *k = *d <= 9.0 * median;
        }
    }
    let (kept_centres, kept_counts) = centres_of(samples, &chroma, &keep);
    let mut scatter = Matrix3::zeros();
    for ((s, c), _) in samples.iter().zip(&chroma).zip(&keep).filter(|(_, k)| **k) {
        let d = c - kept_centres[usize::from(s.color.code())];
        scatter += d * d.transpose();
    }
    let dof: usize = kept_counts.iter().map(|&n| n.saturating_sub(1)).sum();
    Pooled {
        counts,
        cov: (dof > 0).then(|| scatter / dof as f64),
    }
}

/// Each colour's centre (the mean log chroma of its blocks marked in `keep`) and count.
fn centres_of(
    samples: &[LabelledFeatures],
    chroma: &[Vector3<f64>],
    keep: &[bool],
) -> ([Vector3<f64>; 8], [usize; 8]) {
    let mut centres = [Vector3::zeros(); 8];
    let mut counts = [0usize; 8];
    for ((s, c), _) in samples.iter().zip(chroma).zip(keep).filter(|(_, k)| **k) {
        let k = usize::from(s.color.code());
        centres[k] += c;
        counts[k] += 1;
    }
    for (centre, &n) in centres.iter_mut().zip(&counts) {
        if n > 0 {
            *centre /= n as f64;
        }
    }
    (centres, counts)
}

/// The replays of every sample (see the module docs).
pub(crate) fn paint_replays(samples: &[LabelledFeatures]) -> PaintReplays {
    let p = pooled(samples);
    let Some(cov) = p.cov else {
        return PaintReplays {
            per_sample: vec![vec![[1.0; 3]]; samples.len()],
        };
    };
    let eigen = SymmetricEigen::new(cov);
    let per_sample = samples
        .iter()
        .map(|s| {
            let n = p.counts[usize::from(s.color.code())].max(1) as f64;
            // Two sigma points per axis carry a covariance at sqrt(2) times its root.
            let scale = 2.0 * 2.0 / n;
            let mut out = Vec::with_capacity(6);
            for (i, &lambda) in eigen.eigenvalues.iter().enumerate() {
                // The brightness direction (1, 1, 1) has no spread by construction.
                if lambda <= 1e-12 {
                    continue;
                }
                let axis = eigen.eigenvectors.column(i) * (scale * lambda).sqrt();
                for sign in [1.0, -1.0] {
                    let d = sign * axis;
                    out.push([d.x.exp(), d.y.exp(), d.z.exp()]);
                }
            }
            if out.is_empty() {
                out.push([1.0; 3]);
            }
            out
        })
        .collect();
    PaintReplays { per_sample }
}

/// The pooled between-block covariance of the blocks' log chroma (see the module docs; zero
/// when no colour has two blocks).
pub fn pooled_paint_covariance(samples: &[LabelledFeatures]) -> [[f64; 3]; 3] {
    let cov = pooled(samples).cov.unwrap_or_else(Matrix3::zeros);
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| cov[(r, c)]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::BlockColor;

    /// Blocks of three colours, each cube's channels off its colour's paint by a known spread
    /// (`sd` in linear light; a fixed pattern of +-1, +-2 sd), read under the same white.
    fn blocks(sd: f64, per_color: usize) -> Vec<LabelledFeatures> {
        let encode = |l: f64| (255.0 * l.clamp(0.0, 1.0).powf(1.0 / 2.2)).round() as u8;
        let paints = [[0.5, 0.1, 0.2], [0.1, 0.3, 0.6], [0.6, 0.4, 0.05]];
        let offsets = [
            [1.0, -1.0, 0.0],
            [-1.0, 0.0, 1.0],
            [0.0, 1.0, -1.0],
            [2.0, -2.0, 0.0],
        ];
        let mut out = Vec::new();
        for (k, paint) in paints.iter().enumerate() {
            for i in 0..per_color {
                let o = offsets[(i + k) % offsets.len()];
                let px = [0, 1, 2].map(|c| encode(paint[c] * (sd * o[c]).exp()));
                out.push(LabelledFeatures {
                    color: BlockColor::ALL[k + 1],
                    rgb: vec![px; 4],
                    white: [1.0; 3],
                });
            }
        }
        out
    }

    #[test]
    fn the_spread_between_cubes_is_learned_once_for_all_colours() {
        // No colour with two blocks: nothing to learn, each block replayed as it is.
        let one = blocks(0.08, 1);
        assert_eq!(pooled_paint_covariance(&one), [[0.0; 3]; 3]);
        assert!(
            paint_replays(&one)
                .per_sample
                .iter()
                .all(|r| r == &[[1.0; 3]])
        );
        // Four cubes of each colour, 8 % apart: the pooled spread's trace (two chroma axes of
        // the three channels) is of that size, whatever the colour.
        let four = blocks(0.08, 4);
        let cov = pooled_paint_covariance(&four);
        let trace = cov[0][0] + cov[1][1] + cov[2][2];
        assert!((0.01..0.05).contains(&trace), "{cov:?}");
        // Brightness (the same factor on every channel) is not part of it.
        let row_sum: f64 = cov[0].iter().sum();
        assert!(row_sum.abs() < 1e-9, "{cov:?}");
        // Four sigma points per block, wider for a colour of fewer blocks.
        let mut mixed = blocks(0.08, 4);
        mixed.truncate(9);
        let replays = paint_replays(&mixed);
        assert!(replays.per_sample.iter().all(|r| r.len() == 4));
        let width = |r: &[[f64; 3]]| r.iter().map(|f| f[0].ln().abs()).fold(0.0, f64::max);
        let (many, few) = (&replays.per_sample[0], &replays.per_sample[8]);
        assert!(width(few) > 1.9 * width(many), "{many:?} {few:?}");
    }

    #[test]
    fn a_block_far_off_its_colour_does_not_widen_the_others() {
        let mut samples = blocks(0.04, 4);
        let clean = pooled_paint_covariance(&samples);
        // A mislabelled face: pink pixels labelled orange.
        samples.push(LabelledFeatures {
            color: BlockColor::Orange,
            rgb: vec![[230, 60, 120]; 4],
            white: [1.0; 3],
        });
        let with = pooled_paint_covariance(&samples);
        let trace = |c: [[f64; 3]; 3]| c[0][0] + c[1][1] + c[2][2];
        assert!(trace(with) < 1.5 * trace(clean), "{clean:?} {with:?}");
    }
}
