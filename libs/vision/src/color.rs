//! Block colour classification: a Gaussian mixture per colour, learned from labelled samples (not the
//! seed's dominant-channel rule, which confused pink and red), over features that separate the
//! light from the paint: each face's reading divided by the board's white beside it
//! ([`crate::white`]: the exposure, the light's gradient and colour drop out), then the natural
//! log of the luminance and the chromaticity in linear light ([`features`]). A change of
//! exposure moves a sample along the first axis only, so a class's spread in brightness (the
//! training replays each sample from half to twice as bright) never widens it into its
//! neighbours' hues, as it did in CIE L*a*b*, where a* and b* scale with the lightness. Glare
//! (a wash toward white) is the other way a colour moves; each colour is a mixture of one
//! Gaussian per level of it. Each labelled block is also replayed with the spread of paint
//! between cubes ([`crate::spread`]), so a colour labelled on one cube is not taken for that
//! cube's exact paint: before both, a violet labelled once in a dim spot read as pink (a washed
//! pink's Gaussian) in a bright one, 2 to 3 % of the violets of `rexarm eval detect`.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use shared_types::BlockColor;

use crate::error::VisionError;
use crate::white::linear;

/// The version of the colour-model file format (3: mixtures over [`features`] relative to the
/// board's white next to each face; 2 was the same over the absolute reading, 1 one Gaussian
/// per colour in CIE L*a*b*).
pub const COLOR_MODEL_VERSION: u32 = 3;

/// Linear light (clamped to 0 ..= 1) to an sRGB byte.
fn encode(l: f64) -> u8 {
    let l = l.clamp(0.0, 1.0);
    let s = if l <= 0.003_130_8 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round() as u8
}

/// The darkest luminance the features tell apart (a 1-level sRGB grey is 3e-4).
const MIN_LUMINANCE: f64 = 1e-3;

/// The classifier's features of an sRGB sample seen under the light `white` (the board's white
/// next to it, linear light per channel: [`crate::white::WhiteReader`]; [`crate::white::NO_WHITE`] for the
/// absolute reading): each channel in linear light divided by the white's, then `ln Y` (Y the
/// luminance, floored at [`MIN_LUMINANCE`]; 0 for the board itself) and the chromaticity
/// `r / (r + g + b)`, `g / (r + g + b)` (a third each for a grey, and for black).
pub fn features(rgb: [u8; 3], white: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = [0, 1, 2].map(|c| linear(rgb[c]) / white[c]);
    let y = 0.212_672_9 * r + 0.715_152_2 * g + 0.072_175 * b;
    let sum = r + g + b;
    let (cr, cg) = if sum > 3.0 * MIN_LUMINANCE {
        (r / sum, g / sum)
    } else {
        (1.0 / 3.0, 1.0 / 3.0)
    };
    [y.max(MIN_LUMINANCE).ln(), cr, cg]
}

/// One Gaussian of a colour's mixture: the colour at one level of glare.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorComponent {
    /// Mean of the [`features`]: `ln Y`, red and green chromaticity.
    pub mean: [f64; 3],
    /// Covariance, rows.
    pub cov: [[f64; 3]; 3],
    /// Samples it was learned from (its weight in the mixture).
    pub samples: u32,
}

/// One colour's mixture: a Gaussian per level of glare ([`WHITE_MIX`]). Glare draws every colour
/// toward white along a line, and one Gaussian over the whole line would reach past white into
/// the colours opposite (a washed-out yellow read as blue).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorClass {
    /// The colour's name (`black` .. `pink`).
    pub color: String,
    /// The mixture's Gaussians.
    pub components: Vec<ColorComponent>,
}

/// The colour model file (`config/colors.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorModelFile {
    /// [`COLOR_MODEL_VERSION`].
    pub version: u32,
    /// When it was learned, UTC.
    pub created_utc: String,
    /// From what (label files, frames).
    pub sources: Vec<String>,
    /// One class per colour.
    pub classes: Vec<ColorClass>,
}

/// A component ready to score: mean, inverse covariance and `ln(weight) - ln(det) / 2`.
#[derive(Debug, Clone)]
struct Prepared {
    mean: Vector3<f64>,
    inv_cov: Matrix3<f64>,
    log_norm: f64,
}

/// A loaded colour model, ready to classify.
#[derive(Debug, Clone)]
pub struct ColorModel {
    file: ColorModelFile,
    colors: Vec<BlockColor>,
    mixtures: Vec<Vec<Prepared>>,
}

/// The floor of each component's standard deviation (`ln Y`, the two chromaticities): brightness
/// varies with the lighting more than the training frames show.
const SIGMA_FLOOR: [f64; 3] = [0.3, 0.01, 0.01];

/// A labelled training sample: pixels of one block's top face.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledFeatures {
    /// The colour.
    pub color: BlockColor,
    /// RGB of the pixels sampled on it.
    pub rgb: Vec<[u8; 3]>,
    /// The board's white next to it (linear light per channel, [`crate::white::WhiteReader`]).
    pub white: [f64; 3],
}

/// Exposure gains (in linear light) the training samples are replayed at, so each class learns
/// how it looks darker and brighter, up to clipping, than in the training frames.
const GAINS: [f64; 7] = [0.5, 0.65, 0.8, 1.0, 1.25, 1.55, 1.9];
/// Mixes with white (sRGB) the samples are replayed at: over-exposure and glare wash colours out
/// toward white before they clip.
const WHITE_MIX: [f64; 4] = [0.0, 0.25, 0.5, 0.75];
/// White-balance tints (red, blue factors) the samples are replayed at.
const TINTS: [(f64, f64); 3] = [(1.0, 1.0), (1.07, 0.93), (0.93, 1.07)];

/// The [`features`] of an RGB sample seen under `white`, its paint changed by the factors
/// `paint` (linear light), replayed under every exposure gain and tint of the augmentation,
/// mixed with white by `mix`.
fn augmented_features(
    rgb: [u8; 3],
    mix: f64,
    white: [f64; 3],
    paint: [f64; 3],
) -> impl Iterator<Item = [f64; 3]> {
    let [r, g, b] = [0, 1, 2].map(|c| linear(rgb[c]) * paint[c]);
    GAINS.into_iter().flat_map(move |gain| {
        TINTS.into_iter().map(move |(tr, tb)| {
            let px = [
                encode(r * gain * tr),
                encode(g * gain),
                encode(b * gain * tb),
            ];
            features(
                px.map(|c| (f64::from(c) + mix * (255.0 - f64::from(c))).round() as u8),
                white,
            )
        })
    })
}

/// The Gaussian of `pts` (at least one), its variances floored at [`SIGMA_FLOOR`].
fn fit_gaussian(pts: &[[f64; 3]]) -> ColorComponent {
    let n = pts.len() as f64;
    let mut mean = Vector3::zeros();
    for p in pts {
        mean += Vector3::from(*p);
    }
    mean /= n;
    let mut cov = Matrix3::zeros();
    for p in pts {
        let d = Vector3::from(*p) - mean;
        cov += d * d.transpose();
    }
    cov /= n.max(2.0) - 1.0;
    for (i, floor) in SIGMA_FLOOR.iter().enumerate() {
        cov[(i, i)] = cov[(i, i)].max(floor * floor);
    }
    ColorComponent {
        mean: [mean.x, mean.y, mean.z],
        cov: [
            [cov[(0, 0)], cov[(0, 1)], cov[(0, 2)]],
            [cov[(1, 0)], cov[(1, 1)], cov[(1, 2)]],
            [cov[(2, 0)], cov[(2, 1)], cov[(2, 2)]],
        ],
        samples: pts.len() as u32,
    }
}

impl ColorModel {
    /// Learns each colour's mixture (a Gaussian per level of glare) from labelled samples; every
    /// colour needs at least one labelled block.
    pub fn train(
        samples: &[LabelledFeatures],
        created_utc: String,
        sources: Vec<String>,
    ) -> Result<Self, VisionError> {
        let replays = crate::spread::paint_replays(samples);
        let mut classes = Vec::new();
        for color in BlockColor::ALL {
            // Each pixel with its block's white and each of its block's paint replays.
            let rgb: Vec<([u8; 3], [f64; 3], [f64; 3])> = samples
                .iter()
                .zip(&replays.per_sample)
                .filter(|(s, _)| s.color == color)
                .flat_map(|(s, paints)| {
                    s.rgb
                        .iter()
                        .flat_map(move |&c| paints.iter().map(move |&p| (c, s.white, p)))
                })
                .collect();
            if rgb.is_empty() {
                return Err(VisionError::Fit {
                    step: "colour model",
                    reason: format!("no labelled sample of {}", color.name()),
                });
            }
            let components = WHITE_MIX
                .iter()
                .map(|&mix| {
                    let pts: Vec<[f64; 3]> = rgb
                        .iter()
                        .flat_map(|&(c, white, paint)| augmented_features(c, mix, white, paint))
                        .collect();
                    fit_gaussian(&pts)
                })
                .collect();
            classes.push(ColorClass {
                color: color.name().to_owned(),
                components,
            });
        }
        Self::from_file(ColorModelFile {
            version: COLOR_MODEL_VERSION,
            created_utc,
            sources,
            classes,
        })
        .map_err(|reason| VisionError::Fit {
            step: "colour model",
            reason,
        })
    }

    /// Checks a model file and prepares it.
    pub fn from_file(file: ColorModelFile) -> Result<Self, String> {
        if file.version != COLOR_MODEL_VERSION {
            return Err(format!(
                "version = {}: this build reads version {COLOR_MODEL_VERSION}",
                file.version
            ));
        }
        let mut colors = Vec::new();
        let mut mixtures = Vec::new();
        for (i, c) in file.classes.iter().enumerate() {
            let color: BlockColor = c
                .color
                .parse()
                .map_err(|_| format!("classes[{i}].color = {:?}: not a block colour", c.color))?;
            if colors.contains(&color) {
                return Err(format!("classes[{i}].color = {:?}: listed twice", c.color));
            }
            let total: f64 = c.components.iter().map(|k| f64::from(k.samples)).sum();
            if c.components.is_empty() || total <= 0.0 {
                return Err(format!(
                    "classes[{i}].components ({}): none, or no samples",
                    c.color
                ));
            }
            let mut mixture = Vec::new();
            for (j, k) in c.components.iter().enumerate() {
                let cov = Matrix3::from_fn(|r, col| k.cov[r][col]);
                let det = cov.determinant();
                let inv = cov
                    .try_inverse()
                    .filter(|_| {
                        det > 0.0 && det.is_finite() && k.mean.iter().all(|m| m.is_finite())
                    })
                    .ok_or_else(|| {
                        format!(
                            "classes[{i}].components[{j}] ({}): covariance not positive definite",
                            c.color
                        )
                    })?;
                mixture.push(Prepared {
                    mean: Vector3::from(k.mean),
                    inv_cov: inv,
                    log_norm: (f64::from(k.samples) / total).ln() - 0.5 * det.ln(),
                });
            }
            colors.push(color);
            mixtures.push(mixture);
        }
        if colors.is_empty() {
            return Err("classes: empty".into());
        }
        Ok(Self {
            file,
            colors,
            mixtures,
        })
    }

    /// Loads `config/colors.toml` (or another path).
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let text = crate::error::read_text(path)?;
        let file: ColorModelFile = toml::from_str(&text).map_err(|e| VisionError::BadFile {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
        Self::from_file(file).map_err(|reason| VisionError::BadFile {
            path: path.to_owned(),
            reason,
        })
    }

    /// The model as TOML.
    pub fn to_toml(&self) -> Result<String, String> {
        let body = toml::to_string(&self.file).map_err(|e| e.to_string())?;
        Ok(format!(
            "# rexarm block colour model (a Gaussian mixture per colour over ln Y and linear chromaticity\n# relative to the board's white beside each face, one Gaussian per level of glare), written by\n# `rexarm calibrate colors`.\n{body}"
        ))
    }

    /// The file contents.
    pub fn file(&self) -> &ColorModelFile {
        &self.file
    }

    /// The most likely colour of a sample's [`features`] and its posterior probability (equal
    /// priors).
    pub fn classify(&self, features: [f64; 3]) -> (BlockColor, f64) {
        self.classify_dimmed(features, 0.0)
    }

    /// As [`classify`](Self::classify), for a sample whose white is known only as a lower bound
    /// (the board beside it clipped): the light may be up to `max_ln` brighter (in `ln Y`) than
    /// the white says, so each colour is scored at its likeliest `ln Y` in
    /// `features[0] - max_ln ..= features[0]`.
    pub fn classify_dimmed(&self, features: [f64; 3], max_ln: f64) -> (BlockColor, f64) {
        // At most eight classes: `from_file` takes each colour once.
        let mut scores = [f64::NEG_INFINITY; 8];
        let steps = (max_ln.max(0.0) / DIM_STEP).ceil() as usize;
        for k in 0..=steps {
            let x = Vector3::new(
                features[0] - (k as f64 * DIM_STEP).min(max_ln.max(0.0)),
                features[1],
                features[2],
            );
            for (score, mixture) in scores.iter_mut().zip(&self.mixtures) {
                let s = log_sum_exp(mixture.iter().map(|c| {
                    let d = x - c.mean;
                    c.log_norm - 0.5 * (d.transpose() * c.inv_cov * d)[(0, 0)]
                }));
                *score = score.max(s);
            }
        }
        let (best, top) =
            scores
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |b, (i, s)| if s > b.1 { (i, s) } else { b },
                );
        let total: f64 = scores.iter().map(|s| (s - top).exp()).sum();
        (self.colors[best], 1.0 / total.max(1.0))
    }
}

/// The grid step of [`ColorModel::classify_dimmed`] in `ln Y` (the classes' spread in `ln Y` is
/// 0.3 or more).
const DIM_STEP: f64 = 0.1;

/// `ln Σ exp(x)` in one pass, without overflow.
fn log_sum_exp(xs: impl Iterator<Item = f64>) -> f64 {
    let (mut top, mut sum) = (f64::NEG_INFINITY, 0.0);
    for x in xs {
        if x > top {
            // Rescale what is summed so far to the new top (0 before the first term).
            sum = sum * (top - x).exp() + 1.0;
            top = x;
        } else {
            sum += (x - top).exp();
        }
    }
    if top.is_finite() { top + sum.ln() } else { top }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::white::NO_WHITE;

    #[test]
    fn features_separate_the_light_from_the_paint() {
        let grey = features([128, 128, 128], NO_WHITE);
        assert!((grey[1] - 1.0 / 3.0).abs() < 1e-12 && (grey[2] - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(
            features([0, 0, 0], NO_WHITE),
            [MIN_LUMINANCE.ln(), 1.0 / 3.0, 1.0 / 3.0]
        );
        let white = features([255, 255, 255], NO_WHITE);
        assert!(white[0].abs() < 1e-6, "{white:?}");
        // Half the light (in linear terms) moves ln Y by ln 2 and leaves the chromaticity.
        let bright = features([200, 120, 60], NO_WHITE);
        let dim = |c: u8| encode(linear(c) / 2.0);
        let half = features([dim(200), dim(120), dim(60)], NO_WHITE);
        assert!(
            (bright[0] - half[0] - 2f64.ln()).abs() < 0.02,
            "{bright:?} {half:?}"
        );
        assert!((bright[1] - half[1]).abs() < 0.005 && (bright[2] - half[2]).abs() < 0.005);
        // Relative to the board beside it, the light's level and colour drop out: the board
        // reads as (0, 1/3, 1/3), and a face under a dimmer, warmer light reads as before.
        let board = [217, 209, 210];
        let b = features(board, crate::white::white_of_reading(board));
        assert!(
            b[0].abs() < 1e-6 && (b[1] - 1.0 / 3.0).abs() < 1e-9,
            "{b:?}"
        );
        let light = [0.6, 0.5, 0.42];
        let lit = |px: [u8; 3]| [0, 1, 2].map(|c| encode(linear(px[c]) * light[c]));
        let face = [132, 83, 116];
        let a = features(face, crate::white::white_of_reading(board));
        let w = features(lit(face), crate::white::white_of_reading(lit(board)));
        for (x, y) in a.iter().zip(w) {
            assert!((x - y).abs() < 0.02, "{a:?} {w:?}");
        }
    }

    /// The eight colours as one real frame reads them (ex4, labelled clean faces).
    fn ex4_model() -> ColorModel {
        let base: [(BlockColor, [u8; 3]); 8] = [
            (BlockColor::Black, [54, 47, 49]),
            (BlockColor::Red, [186, 40, 60]),
            (BlockColor::Orange, [201, 91, 2]),
            (BlockColor::Yellow, [254, 254, 73]),
            (BlockColor::Green, [74, 123, 75]),
            (BlockColor::Blue, [42, 67, 143]),
            (BlockColor::Violet, [118, 67, 105]),
            (BlockColor::Pink, [191, 39, 84]),
        ];
        let samples: Vec<LabelledFeatures> = base
            .iter()
            .map(|(c, rgb)| LabelledFeatures {
                color: *c,
                rgb: (0..9)
                    .map(|k| rgb.map(|v| v.saturating_add(k % 3).saturating_sub(k / 3)))
                    .collect(),
                white: NO_WHITE,
            })
            .collect();
        ColorModel::train(&samples, "t".into(), vec![]).expect("train")
    }

    #[test]
    fn a_dim_warm_violet_and_a_glare_washed_yellow_keep_their_colours() {
        let model = ex4_model();
        // A violet face under a warm, dim light in the virtual cell (blue down 6 %), which one
        // Gaussian in L*a*b* gave to pink; and the glare-washed yellow face of ex4 (both
        // channels clipped, blue up from 73 to 189). tests/real_frames.rs holds the model
        // learned from the real training frames to the held-out frames, where three glare
        // levels gave that yellow to black.
        for (rgb, want) in [
            ([133, 81, 103], BlockColor::Violet),
            ([110, 62, 88], BlockColor::Violet),
            ([254, 254, 189], BlockColor::Yellow),
            ([230, 120, 150], BlockColor::Pink),
        ] {
            let (got, p) = model.classify(features(rgb, NO_WHITE));
            assert_eq!(got, want, "{rgb:?}: {p}");
        }
    }

    #[test]
    fn a_bad_model_file_names_the_class_and_component() {
        let mut file = ex4_model().file().clone();
        file.classes[3].components[1].cov[0][0] = -1.0;
        let err = ColorModel::from_file(file.clone()).unwrap_err();
        assert!(
            err.contains("classes[3].components[1] (yellow)") && err.contains("positive definite"),
            "{err}"
        );
        file.classes[3].components.clear();
        let err = ColorModel::from_file(file.clone()).unwrap_err();
        assert!(err.contains("classes[3].components (yellow)"), "{err}");
        file.version = 1;
        let err = ColorModel::from_file(file).unwrap_err();
        assert!(err.contains("version = 1"), "{err}");
    }

    #[test]
    fn a_trained_model_separates_its_classes() {
        let base: [(BlockColor, [u8; 3]); 8] = [
            (BlockColor::Black, [40, 40, 45]),
            (BlockColor::Red, [190, 30, 40]),
            (BlockColor::Orange, [230, 110, 30]),
            (BlockColor::Yellow, [240, 210, 40]),
            (BlockColor::Green, [60, 140, 70]),
            (BlockColor::Blue, [40, 80, 190]),
            (BlockColor::Violet, [120, 60, 150]),
            (BlockColor::Pink, [240, 70, 130]),
        ];
        let samples: Vec<LabelledFeatures> = base
            .iter()
            .map(|(c, rgb)| LabelledFeatures {
                color: *c,
                rgb: (0..20)
                    .map(|k| {
                        let s = 0.85 + 0.015 * f64::from(k);
                        rgb.map(|v| (f64::from(v) * s).min(255.0) as u8)
                    })
                    .collect(),
                white: NO_WHITE,
            })
            .collect();
        let model = ColorModel::train(&samples, "t".into(), vec![]).expect("train");
        for (c, rgb) in base {
            let (got, p) = model.classify(features(rgb, NO_WHITE));
            assert_eq!(got, c);
            assert!(p > 0.5);
        }
        let text = model.to_toml().expect("toml");
        let file: ColorModelFile = toml::from_str(&text).expect("parse");
        assert!(ColorModel::from_file(file).is_ok());
        assert!(ColorModel::train(&samples[..7], "t".into(), vec![]).is_err());
    }
}
