//! Scoring detections against a scene's truth: one-to-one matching by world distance, and the
//! running totals the evaluation reports (precision, recall, colour and layer accuracy, position
//! and yaw error). Pure: values in, values out.

use serde::Serialize;
use shared_types::BlockColor;

/// A block the camera can see (the top of its stack), as the truth has it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthBlock {
    /// Colour of the block.
    pub color: BlockColor,
    /// Centre of its top face, world x and y, mm.
    pub xy_mm: [f64; 2],
    /// Layer as the detector counts it: 1 on the board ..= 8.
    pub layer: u8,
    /// Rotation about z, rad (any value; compared modulo 90 degrees).
    pub yaw_rad: f64,
}

/// What a detector reported, in the same terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Colour reported.
    pub color: BlockColor,
    /// Centre of the top face, world x and y, mm.
    pub xy_mm: [f64; 2],
    /// Layer reported, 1 ..= 8.
    pub layer: u8,
    /// Yaw reported, rad.
    pub yaw_rad: f64,
}

impl From<&vision::Block> for Detection {
    fn from(b: &vision::Block) -> Self {
        Self {
            color: b.color,
            xy_mm: [b.x_mm, b.y_mm],
            layer: b.layer,
            yaw_rad: b.yaw_rad,
        }
    }
}

/// One matched pair: indices into the detections and the truth, and their differences.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// Index of the detection.
    pub detection: usize,
    /// Index of the truth block.
    pub truth: usize,
    /// Horizontal distance between the two centres, mm.
    pub position_error_mm: f64,
    /// Detection minus truth, x and y, mm.
    pub offset_xy_mm: [f64; 2],
    /// Yaw difference modulo 90 degrees (a cube looks the same turned a quarter), rad, >= 0.
    pub yaw_error_rad: f64,
    /// Whether the colours agree.
    pub color_right: bool,
    /// Whether the layers agree.
    pub layer_right: bool,
}

/// The yaw difference of two square faces, modulo a quarter turn, in `[0, pi/4]`.
pub fn yaw_difference_rad(a_rad: f64, b_rad: f64) -> f64 {
    vision::detect::wrap_quarter(a_rad - b_rad).abs()
}

/// Matches detections to truth one to one, greedily by horizontal distance (closest pair
/// first), pairs farther than `max_distance_mm` never matched. Ties break by index, so the
/// result does not depend on anything but the inputs.
pub fn match_blocks(
    detections: &[Detection],
    truth: &[TruthBlock],
    max_distance_mm: f64,
) -> Vec<Match> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (di, d) in detections.iter().enumerate() {
        for (ti, t) in truth.iter().enumerate() {
            let dist = (d.xy_mm[0] - t.xy_mm[0]).hypot(d.xy_mm[1] - t.xy_mm[1]);
            if dist <= max_distance_mm {
                pairs.push((dist, di, ti));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut used_d = vec![false; detections.len()];
    let mut used_t = vec![false; truth.len()];
    let mut out = Vec::new();
    for (dist, di, ti) in pairs {
        if used_d[di] || used_t[ti] {
            continue;
        }
        used_d[di] = true;
        used_t[ti] = true;
        let (d, t) = (&detections[di], &truth[ti]);
        out.push(Match {
            detection: di,
            truth: ti,
            position_error_mm: dist,
            offset_xy_mm: [d.xy_mm[0] - t.xy_mm[0], d.xy_mm[1] - t.xy_mm[1]],
            yaw_error_rad: yaw_difference_rad(d.yaw_rad, t.yaw_rad),
            color_right: d.color == t.color,
            layer_right: d.layer == t.layer,
        });
    }
    out
}

/// One frame scored: what counts, after blocks the arm hides are set aside.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameScore {
    /// Detections that count (all but those matched to a hidden block).
    pub detections: usize,
    /// Visible truth blocks that count (all but the hidden ones).
    pub blocks: usize,
    /// Truth blocks the arm hides (not scored: neither a miss nor, if found, a hit).
    pub hidden: usize,
    /// Matches of counted detections to counted truth.
    pub matches: Vec<Match>,
}

/// Matches `detections` to all of `truth` (see [`match_blocks`]), then sets aside the truth
/// blocks flagged in `hidden` and the detections matched to them.
pub fn score_frame(
    detections: &[Detection],
    truth: &[TruthBlock],
    hidden: &[bool],
    max_distance_mm: f64,
) -> FrameScore {
    let all = match_blocks(detections, truth, max_distance_mm);
    let is_hidden = |t: usize| hidden.get(t).copied().unwrap_or(false);
    let hidden_matched = all.iter().filter(|m| is_hidden(m.truth)).count();
    let hidden_count = (0..truth.len()).filter(|&t| is_hidden(t)).count();
    FrameScore {
        detections: detections.len() - hidden_matched,
        blocks: truth.len() - hidden_count,
        hidden: hidden_count,
        matches: all.into_iter().filter(|m| !is_hidden(m.truth)).collect(),
    }
}

/// Mean and maximum of a quantity.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct MeanMax {
    /// Mean (0 when there is no sample).
    pub mean: f64,
    /// Maximum (0 when there is no sample).
    pub max: f64,
}

/// Running totals over frames.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Totals {
    /// Frames scored.
    pub frames: usize,
    /// Visible truth blocks (stack tops).
    pub blocks: usize,
    /// Detections reported.
    pub detections: usize,
    /// Detections matched to a truth block.
    pub matched: usize,
    /// Matched with the right colour.
    pub color_right: usize,
    /// Matched with the right layer.
    pub layer_right: usize,
    /// Truth blocks the arm hid (not scored).
    pub hidden: usize,
    position_sum_mm: f64,
    position_max_mm: f64,
    offset_sum_mm: [f64; 2],
    yaw_sum_rad: f64,
    yaw_max_rad: f64,
}

/// The metrics of a set of frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Matched / detections (1 when nothing was detected).
    pub precision: f64,
    /// Matched / visible truth blocks (1 when there were none).
    pub recall: f64,
    /// Right colour / matched.
    pub color_accuracy: f64,
    /// Right layer / matched.
    pub layer_accuracy: f64,
    /// Horizontal position error of matched blocks, mm.
    pub position_error_mm: MeanMax,
    /// Mean detection minus truth, x and y, mm: the part of the error that is the same for
    /// every block (a camera pose off), which a planner cannot average away.
    pub position_bias_mm: [f64; 2],
    /// Yaw error of matched blocks, modulo 90 degrees, rad.
    pub yaw_error_rad: MeanMax,
    /// Frames scored.
    pub frames: usize,
    /// Visible truth blocks.
    pub blocks: usize,
    /// Detections reported.
    pub detections: usize,
    /// Matched pairs.
    pub matched: usize,
    /// Stack tops the arm hid from a camera or the projector (not scored).
    pub hidden_blocks: usize,
}

fn ratio(num: usize, den: usize) -> f64 {
    if den == 0 {
        1.0
    } else {
        num as f64 / den as f64
    }
}

impl Totals {
    /// Adds one scored frame.
    pub fn add_scored(&mut self, f: &FrameScore) {
        self.add_frame(f.detections, f.blocks, &f.matches);
        self.hidden += f.hidden;
    }

    /// Adds one frame: its detections, truth and matches (from [`match_blocks`]).
    pub fn add_frame(&mut self, detections: usize, truth: usize, matches: &[Match]) {
        self.frames += 1;
        self.blocks += truth;
        self.detections += detections;
        for m in matches {
            self.matched += 1;
            self.color_right += usize::from(m.color_right);
            self.layer_right += usize::from(m.layer_right);
            self.position_sum_mm += m.position_error_mm;
            self.position_max_mm = self.position_max_mm.max(m.position_error_mm);
            self.offset_sum_mm[0] += m.offset_xy_mm[0];
            self.offset_sum_mm[1] += m.offset_xy_mm[1];
            self.yaw_sum_rad += m.yaw_error_rad;
            self.yaw_max_rad = self.yaw_max_rad.max(m.yaw_error_rad);
        }
    }

    /// Adds another set of totals.
    pub fn merge(&mut self, o: &Totals) {
        self.frames += o.frames;
        self.blocks += o.blocks;
        self.detections += o.detections;
        self.matched += o.matched;
        self.hidden += o.hidden;
        self.color_right += o.color_right;
        self.layer_right += o.layer_right;
        self.position_sum_mm += o.position_sum_mm;
        self.position_max_mm = self.position_max_mm.max(o.position_max_mm);
        self.offset_sum_mm[0] += o.offset_sum_mm[0];
        self.offset_sum_mm[1] += o.offset_sum_mm[1];
        self.yaw_sum_rad += o.yaw_sum_rad;
        self.yaw_max_rad = self.yaw_max_rad.max(o.yaw_max_rad);
    }

    /// The metrics so far.
    pub fn metrics(&self) -> Metrics {
        let mean = |s: f64| {
            if self.matched == 0 {
                0.0
            } else {
                s / self.matched as f64
            }
        };
        Metrics {
            precision: ratio(self.matched, self.detections),
            recall: ratio(self.matched, self.blocks),
            color_accuracy: ratio(self.color_right, self.matched),
            layer_accuracy: ratio(self.layer_right, self.matched),
            position_error_mm: MeanMax {
                mean: mean(self.position_sum_mm),
                max: self.position_max_mm,
            },
            position_bias_mm: self.offset_sum_mm.map(mean),
            yaw_error_rad: MeanMax {
                mean: mean(self.yaw_sum_rad),
                max: self.yaw_max_rad,
            },
            frames: self.frames,
            blocks: self.blocks,
            detections: self.detections,
            matched: self.matched,
            hidden_blocks: self.hidden,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(color: BlockColor, x: f64, y: f64, layer: u8, yaw: f64) -> TruthBlock {
        TruthBlock {
            color,
            xy_mm: [x, y],
            layer,
            yaw_rad: yaw,
        }
    }

    fn det(color: BlockColor, x: f64, y: f64, layer: u8, yaw: f64) -> Detection {
        Detection {
            color,
            xy_mm: [x, y],
            layer,
            yaw_rad: yaw,
        }
    }

    #[test]
    fn a_known_frame_gives_known_metrics() {
        use BlockColor::*;
        let t = [
            truth(Red, 100.0, 0.0, 1, 0.1),
            truth(Blue, 0.0, 150.0, 3, -0.2),
            truth(Pink, -120.0, -40.0, 1, 0.0),
            // Missed: nothing detected near it.
            truth(Green, 200.0, 200.0, 2, 0.3),
        ];
        let d = [
            // Right, 3 mm off, yaw a quarter turn plus 0.05 away.
            det(Red, 103.0, 0.0, 1, 0.15 + std::f64::consts::FRAC_PI_2),
            // Wrong layer, 4 mm off.
            det(Blue, 0.0, 146.0, 2, -0.2),
            // Wrong colour (pink read as red), exact.
            det(Red, -120.0, -40.0, 1, 0.0),
            // False positive: 30 mm from the nearest truth, beyond half a block.
            det(Yellow, 130.0, 0.0, 1, 0.0),
        ];
        let matches = match_blocks(&d, &t, 17.5);
        assert_eq!(matches.len(), 3);
        let mut totals = Totals::default();
        totals.add_frame(d.len(), t.len(), &matches);
        let m = totals.metrics();
        assert_eq!((m.frames, m.blocks, m.detections, m.matched), (1, 4, 4, 3));
        assert!((m.precision - 0.75).abs() < 1e-12);
        assert!((m.recall - 0.75).abs() < 1e-12);
        assert!((m.color_accuracy - 2.0 / 3.0).abs() < 1e-12);
        assert!((m.layer_accuracy - 2.0 / 3.0).abs() < 1e-12);
        assert!((m.position_error_mm.mean - 7.0 / 3.0).abs() < 1e-12);
        assert!((m.position_error_mm.max - 4.0).abs() < 1e-12);
        assert!((m.yaw_error_rad.max - 0.05).abs() < 1e-9);
        assert!((m.yaw_error_rad.mean - 0.05 / 3.0).abs() < 1e-9);
    }

    #[test]
    fn matching_is_one_to_one_and_closest_first() {
        use BlockColor::*;
        let t = [truth(Red, 0.0, 0.0, 1, 0.0)];
        let d = [det(Red, 5.0, 0.0, 1, 0.0), det(Red, 1.0, 0.0, 1, 0.0)];
        let matches = match_blocks(&d, &t, 17.5);
        assert_eq!(matches.len(), 1);
        assert_eq!(matches[0].detection, 1);
        let mut totals = Totals::default();
        totals.add_frame(d.len(), t.len(), &matches);
        assert!((totals.metrics().precision - 0.5).abs() < 1e-12);
        assert!((totals.metrics().recall - 1.0).abs() < 1e-12);
    }

    #[test]
    fn empty_frames_and_merging() {
        let mut a = Totals::default();
        a.add_frame(0, 0, &[]);
        let m = a.metrics();
        assert_eq!(
            (m.precision, m.recall, m.position_error_mm.max),
            (1.0, 1.0, 0.0)
        );
        let mut b = Totals::default();
        let t = [truth(BlockColor::Black, 0.0, 0.0, 1, 0.0)];
        b.add_frame(0, 1, &match_blocks(&[], &t, 17.5));
        a.merge(&b);
        let m = a.metrics();
        assert_eq!((m.frames, m.blocks), (2, 1));
        assert_eq!(m.recall, 0.0);
    }

    #[test]
    fn blocks_the_arm_hides_are_set_aside() {
        use BlockColor::*;
        let t = [
            truth(Red, 0.0, 0.0, 1, 0.0),
            truth(Blue, 100.0, 0.0, 1, 0.0),
            truth(Green, 200.0, 0.0, 1, 0.0),
        ];
        // The hidden red one found anyway, the hidden green one missed, the blue one found.
        let d = [det(Red, 1.0, 0.0, 1, 0.0), det(Blue, 100.0, 2.0, 1, 0.0)];
        let f = score_frame(&d, &t, &[true, false, true], 17.5);
        assert_eq!(
            (f.detections, f.blocks, f.hidden, f.matches.len()),
            (1, 1, 2, 1)
        );
        let mut totals = Totals::default();
        totals.add_scored(&f);
        let m = totals.metrics();
        assert_eq!((m.precision, m.recall, m.hidden_blocks), (1.0, 1.0, 2));
    }

    #[test]
    fn yaw_differences_wrap_a_quarter_turn() {
        assert!(yaw_difference_rad(0.78, -0.78) < 0.02);
        assert!((yaw_difference_rad(0.1, 0.0) - 0.1).abs() < 1e-12);
    }
}
