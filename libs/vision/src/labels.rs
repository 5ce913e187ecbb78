//! Labelled block samples for learning the colour model: a TOML file listing frames and, per
//! frame, the RGB pixel of each block's top-face centre and its colour (determined by looking at
//! the images). Frame paths are relative to a data directory given at load time.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use shared_types::BlockColor;

use crate::color::LabelledFeatures;
use crate::error::VisionError;
use crate::frame::{FrameRef, HEIGHT, WIDTH};

/// One labelled block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelledBlock {
    /// Top-face centre, RGB column, px.
    pub u_px: f64,
    /// Top-face centre, RGB row, px.
    pub v_px: f64,
    /// Colour name.
    pub color: String,
    /// Stack layer of the top face (1 = on the board).
    #[serde(default = "one")]
    pub layer: u8,
}

fn one() -> u8 {
    1
}

/// One labelled frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelledFrame {
    /// Short name (`ex0`).
    pub name: String,
    /// RGB file, relative to the data directory.
    pub rgb: String,
    /// Depth file, relative to the data directory.
    pub depth: String,
    /// Whether the colour model is trained on it (`false`: held out for evaluation).
    pub train: bool,
    /// Every block in the frame.
    pub blocks: Vec<LabelledBlock>,
}

/// The label file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelFile {
    /// Where the frames come from (free text).
    pub source: String,
    /// Cube edge of the blocks in these frames, mm.
    pub block_mm: f64,
    /// Board side in these frames, mm.
    pub board_mm: f64,
    /// The frames.
    pub frames: Vec<LabelledFrame>,
}

impl LabelFile {
    /// Loads and checks a label file (colour names, pixels inside the image).
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let text = crate::error::read_text(path)?;
        let file: LabelFile = toml::from_str(&text).map_err(|e| VisionError::BadFile {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
        for (fi, f) in file.frames.iter().enumerate() {
            for (bi, b) in f.blocks.iter().enumerate() {
                let bad = |reason: String| VisionError::BadFile {
                    path: path.to_owned(),
                    reason: format!("frames[{fi}] ({}).blocks[{bi}]: {reason}", f.name),
                };
                b.color
                    .parse::<BlockColor>()
                    .map_err(|_| bad(format!("color = {:?} is not a block colour", b.color)))?;
                if !(0.0..WIDTH as f64).contains(&b.u_px) || !(0.0..HEIGHT as f64).contains(&b.v_px)
                {
                    return Err(bad(format!(
                        "({}, {}) is outside the image",
                        b.u_px, b.v_px
                    )));
                }
            }
        }
        Ok(file)
    }

    /// The RGB and depth paths of a frame under `data_dir`.
    pub fn paths(&self, frame: &LabelledFrame, data_dir: &Path) -> (PathBuf, PathBuf) {
        (data_dir.join(&frame.rgb), data_dir.join(&frame.depth))
    }
}

/// RGB samples of a labelled block: a 7x7 window around its centre, every other pixel.
pub fn sample_block(
    frame: FrameRef<'_>,
    block: &LabelledBlock,
) -> Result<LabelledFeatures, VisionError> {
    let color: BlockColor = block.color.parse().map_err(|_| VisionError::Param {
        name: "color",
        value: block.color.clone(),
        reason: "a block colour".into(),
    })?;
    let (u0, v0) = (block.u_px.round() as i64, block.v_px.round() as i64);
    let mut rgb = Vec::with_capacity(16);
    for dv in (-3..=3).step_by(2) {
        for du in (-3..=3).step_by(2) {
            let (u, v) = (u0 + du, v0 + dv);
            if (0..WIDTH as i64).contains(&u) && (0..HEIGHT as i64).contains(&v) {
                rgb.push(frame.rgb_at(u as usize, v as usize));
            }
        }
    }
    let white = crate::white::WhiteReader::new().at(frame, (block.u_px, block.v_px));
    Ok(LabelledFeatures { color, rgb, white })
}

/// How detections compare with labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Score {
    /// Labelled blocks.
    pub labelled: usize,
    /// Detections.
    pub detected: usize,
    /// Detections matched to a label (within the pixel tolerance).
    pub matched: usize,
    /// Matched with the right colour.
    pub color_correct: usize,
    /// Matched with the right layer.
    pub layer_correct: usize,
}

impl Score {
    /// Adds another frame's score.
    pub fn add(&mut self, other: &Score) {
        self.labelled += other.labelled;
        self.detected += other.detected;
        self.matched += other.matched;
        self.color_correct += other.color_correct;
        self.layer_correct += other.layer_correct;
    }
}

/// Matches detections to labels greedily by RGB distance (at most `max_px`), one to one.
pub fn score(detected: &[crate::detect::Block], labelled: &[LabelledBlock], max_px: f64) -> Score {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (di, d) in detected.iter().enumerate() {
        for (li, l) in labelled.iter().enumerate() {
            let dist = (d.u_px - l.u_px).hypot(d.v_px - l.v_px);
            if dist <= max_px {
                pairs.push((dist, di, li));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut used_d = vec![false; detected.len()];
    let mut used_l = vec![false; labelled.len()];
    let mut s = Score {
        labelled: labelled.len(),
        detected: detected.len(),
        ..Score::default()
    };
    for (_, di, li) in pairs {
        if used_d[di] || used_l[li] {
            continue;
        }
        used_d[di] = true;
        used_l[li] = true;
        s.matched += 1;
        if detected[di].color.name() == labelled[li].color {
            s.color_correct += 1;
        }
        if detected[di].layer == labelled[li].layer {
            s.layer_correct += 1;
        }
    }
    s
}
