//! Block detection: the seed's pipeline (VI) made robust.
//!
//! 1. Depth layers (seed Eq. 11) measured from the fitted board plane: every depth pixel's height
//!    above the board, in block units; a pixel belongs to layer `L` when within `layer_tolerance`
//!    of it.
//! 2. Connected regions of one layer; each region's boundary gives `minAreaRect` (OpenCV).
//! 3. The rectangle filter, scaled by the layer's height: side and fill against the top face's
//!    expected size in the depth image at that height; squareness.
//! 4. The top face mapped into the RGB image (registration with the region's own disparity), its
//!    colour sampled inside and classified by the learned colour model.
//! 5. World position on the plane `z = layer * block` (the 3D calibration the seed lacked), yaw
//!    from the rectangle's edges in the world, modulo 90 degrees.
//! 6. Robot masking: candidates under the arm's links, projected from the joint state, are
//!    dropped; without a joint state the seed's fallback masks the base.
//!
//! [`Detector::detect`] is pure: frame, calibration, optional arm state and parameters in,
//! blocks out; its buffers are kept between calls so a frame allocates next to nothing.

use kinematics::{Arm, Joints};
use opencv::core::{Point2f, Vector};
use opencv::imgproc;
use serde::Serialize;
use shared_types::{BlockColor, BlockV1};

use crate::arm_mask::{arm_segments, masked};
use crate::calibration::Calibration;
use crate::color::{ColorModel, features};
use crate::error::{CvContext, VisionError};
use crate::frame::{FrameRef, HEIGHT, NO_DEPTH, PIXELS, WIDTH};
use crate::white::{WhiteReader, slack_ln};

/// Highest layer reported (eight blocks stacked).
pub const MAX_LAYER: u8 = 8;

/// Tuning of the detector.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectParams {
    /// Cube edge, mm (`[blocks] size_mm`: 35 in the virtual cell, 38.1 in the real frames).
    pub block_mm: f64,
    /// Eq. 11's epsilon: a pixel is in layer `L` when its height is within this many block
    /// heights of `L`.
    pub layer_tolerance: f64,
    /// Least region area, as a fraction of the top face's expected area at its height.
    pub min_fill: f64,
    /// Greatest rectangle side, as a multiple of the expected side.
    pub max_side: f64,
    /// Least rectangle side, as a multiple of the expected side.
    pub min_side: f64,
    /// Greatest long/short side ratio of the rectangle.
    pub max_aspect: f64,
    /// Side of the board, mm: detections whose centre is off it are dropped.
    pub board_mm: f64,
    /// Radius around the base axis where nothing is reported (the arm's base; the seed's
    /// "park the arm upright and mask the centre"), mm.
    pub base_mask_radius_mm: f64,
    /// Radius of the arm's links for masking, mm.
    pub link_radius_mm: f64,
}

impl DetectParams {
    /// Defaults for a block size.
    pub fn for_block(block_mm: f64, board_mm: f64) -> Self {
        Self {
            block_mm,
            layer_tolerance: 0.3,
            min_fill: 0.35,
            max_side: 1.5,
            min_side: 0.55,
            max_aspect: 1.6,
            board_mm,
            base_mask_radius_mm: 0.0,
            link_radius_mm: 30.0,
        }
    }

    fn check(&self) -> Result<(), VisionError> {
        let bad = |name: &'static str, value: f64, reason: &str| {
            Err(VisionError::Param {
                name,
                value: value.to_string(),
                reason: reason.into(),
            })
        };
        if !(self.block_mm > 5.0 && self.block_mm < 200.0) {
            return bad("block_mm", self.block_mm, "between 5 and 200 mm");
        }
        if !(self.layer_tolerance > 0.0 && self.layer_tolerance <= 0.5) {
            return bad("layer_tolerance", self.layer_tolerance, "in (0, 0.5]");
        }
        if self.board_mm.is_nan() || self.board_mm <= 0.0 {
            return bad("board_mm", self.board_mm, "positive");
        }
        Ok(())
    }
}

/// The arm, for masking: its kinematics and the current motor-frame joints.
#[derive(Debug, Clone, Copy)]
pub struct ArmState<'a> {
    /// The arm's kinematics.
    pub arm: &'a Arm,
    /// Motor-frame joint angles, rad.
    pub q_rad: &'a Joints,
}

/// One detected block (the top one of a stack).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Block {
    /// Colour of its top face.
    #[serde(serialize_with = "ser_color")]
    pub color: BlockColor,
    /// Centre of the top face, world x, mm.
    pub x_mm: f64,
    /// World y, mm.
    pub y_mm: f64,
    /// Height of the top face above the board, mm (`layer * block_mm`).
    pub z_mm: f64,
    /// Rotation about z, rad, in `-pi/4 .. pi/4`.
    pub yaw_rad: f64,
    /// Layer, 1 (on the board) ..= 8.
    pub layer: u8,
    /// Centre in the RGB image, px.
    pub u_px: f64,
    /// Centre row in the RGB image, px.
    pub v_px: f64,
    /// 0 ..= 1.
    pub confidence: f64,
    /// Top face corners in the RGB image, px (for overlays).
    #[serde(skip)]
    pub corners_px: [(f64, f64); 4],
    /// Measured height, mm (before rounding to the layer).
    #[serde(skip)]
    pub measured_z_mm: f64,
}

fn ser_color<S: serde::Serializer>(c: &BlockColor, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(c.name())
}

impl Block {
    /// The wire form.
    pub fn to_wire(&self) -> BlockV1 {
        BlockV1 {
            color: self.color.code(),
            layer: self.layer,
            x_mm: self.x_mm,
            y_mm: self.y_mm,
            z_mm: self.z_mm,
            yaw_rad: self.yaw_rad,
            u_px: self.u_px,
            v_px: self.v_px,
            confidence: self.confidence,
            ..BlockV1::default()
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Region {
    layer: u8,
    count: u32,
    sum_u: f64,
    sum_v: f64,
    sum_raw: f64,
    sum_h: f64,
    min_u: u16,
    min_v: u16,
    max_u: u16,
    max_v: u16,
}

/// Half width (block units) of the height band around a region's most common height whose
/// pixels' centroid is the top face's centre. The layer tolerance also takes in the upper part
/// of the side faces the depth camera sees off its axis, which pulls a plain centroid toward the
/// image centre (~3 mm at the board's edge, more on a tall stack); the top face is the region's
/// one flat part, so its height is the mode.
const TOP_BAND: f64 = 0.1;
/// Bins of the height histogram per block height.
const TOP_BINS_PER_BLOCK: f64 = 35.0;
/// Half width (block units) of the band around the mode in which a top face's pixels lie.
const FLAT_BAND: f64 = 0.15;
/// Least share of a region's pixels in [`FLAT_BAND`] for it to be a top face: a strip of a tall
/// stack's side face at another layer's height is a slope, its heights spread evenly over the
/// layer tolerance (about half in the band), while a top face is flat (nearly all).
const MIN_FLAT_SHARE: f64 = 0.7;

/// The detector: the colour model and reusable buffers.
#[derive(Debug)]
pub struct Detector {
    colors: ColorModel,
    layer: Vec<u8>,
    height_mm: Vec<f32>,
    labels: Vec<u32>,
    parent: Vec<u32>,
    regions: Vec<Region>,
    points: Vector<Point2f>,
    /// Reads the board's white next to each face.
    white: WhiteReader,
    /// The rightmost depth column with any reading in the last frame (a Kinect v1's last
    /// columns never hold data).
    last_valid_u: usize,
}

impl Detector {
    /// A detector with a colour model.
    pub fn new(colors: ColorModel) -> Self {
        Self {
            colors,
            layer: vec![0; PIXELS],
            height_mm: vec![0.0; PIXELS],
            labels: vec![0; PIXELS],
            parent: Vec::with_capacity(4096),
            regions: Vec::with_capacity(1024),
            points: Vector::new(),
            white: WhiteReader::new(),
            last_valid_u: WIDTH - 1,
        }
    }

    /// The colour model.
    pub fn colors(&self) -> &ColorModel {
        &self.colors
    }

    /// The per-pixel layer image of the last frame (depth image coordinates, 0 = none).
    pub fn layers(&self) -> &[u8] {
        &self.layer
    }

    /// Finds the blocks in a frame. Errors only on bad parameters or a frame without depth.
    pub fn detect(
        &mut self,
        frame: FrameRef<'_>,
        cal: &Calibration,
        arm: Option<ArmState<'_>>,
        params: &DetectParams,
    ) -> Result<Vec<Block>, VisionError> {
        params.check()?;
        self.white.new_frame();
        let valid = self.layers_of(frame, cal, params);
        if valid == 0 {
            return Err(VisionError::NoDepth {
                what: "frame".into(),
                valid,
                total: PIXELS,
            });
        }
        self.label();
        let links = arm.map(|a| arm_segments(a, cal));
        let mut blocks = Vec::with_capacity(64);
        for r in 0..self.regions.len() {
            let region = self.regions[r];
            if region.count < 12 {
                continue;
            }
            let first = blocks.len();
            self.block_of(r as u32 + 1, &region, frame, cal, params, &mut blocks)?;
            let mut k = first;
            while k < blocks.len() {
                if masked(&blocks[k], links.as_deref(), cal, params) {
                    blocks.swap_remove(k);
                } else {
                    k += 1;
                }
            }
        }
        blocks.sort_by(|a, b| a.v_px.total_cmp(&b.v_px).then(a.u_px.total_cmp(&b.u_px)));
        Ok(blocks)
    }

    /// Eq. 11 over the depth image; returns the number of valid depth pixels.
    fn layers_of(
        &mut self,
        frame: FrameRef<'_>,
        cal: &Calibration,
        params: &DetectParams,
    ) -> usize {
        let p = cal.file().depth.plane_raw;
        let inv_block = 1.0 / params.block_mm;
        let eps = params.layer_tolerance;
        // A reading less than `min_delta` below the board cannot reach the lowest accepted height
        // anywhere in the image (the height model is monotonic): most pixels stop there.
        let lowest_mm = (1.0 - eps) * params.block_mm;
        let corners = [
            (0.0, 0.0),
            (WIDTH as f64, 0.0),
            (0.0, HEIGHT as f64),
            (WIDTH as f64, HEIGHT as f64),
        ];
        let min_delta = corners
            .iter()
            .map(|&(u, v)| cal.plane_raw(u, v) - raw_at_height(cal, u, v, lowest_mm))
            .fold(f64::INFINITY, f64::min)
            - 1.0;
        let mut valid = 0;
        let mut last_valid_u = 0;
        for v in 0..HEIGHT {
            let row_plane = p[1] * v as f64 + p[2];
            let row = &frame.depth_raw[v * WIDTH..(v + 1) * WIDTH];
            let layer = &mut self.layer[v * WIDTH..(v + 1) * WIDTH];
            let heights = &mut self.height_mm[v * WIDTH..(v + 1) * WIDTH];
            for (u, ((&raw, l_out), h_out)) in row
                .iter()
                .zip(layer.iter_mut())
                .zip(heights.iter_mut())
                .enumerate()
            {
                *l_out = 0;
                if raw >= NO_DEPTH {
                    continue;
                }
                valid += 1;
                last_valid_u = last_valid_u.max(u);
                let plane = row_plane + p[0] * u as f64;
                if plane - f64::from(raw) < min_delta {
                    continue;
                }
                let h = cal.height_mm(plane, raw);
                *h_out = h as f32;
                let q = h * inv_block;
                let l = q.round();
                if (1.0..=f64::from(MAX_LAYER)).contains(&l) && (q - l).abs() <= eps {
                    *l_out = l as u8;
                }
            }
        }
        self.last_valid_u = last_valid_u;
        valid
    }

    /// Two-pass 4-connected labelling of equal layer values, with region statistics.
    fn label(&mut self) {
        self.parent.clear();
        self.parent.push(0);
        for v in 0..HEIGHT {
            for u in 0..WIDTH {
                let i = v * WIDTH + u;
                let l = self.layer[i];
                if l == 0 {
                    self.labels[i] = 0;
                    continue;
                }
                let left = if u > 0 && self.layer[i - 1] == l {
                    self.labels[i - 1]
                } else {
                    0
                };
                let up = if v > 0 && self.layer[i - WIDTH] == l {
                    self.labels[i - WIDTH]
                } else {
                    0
                };
                self.labels[i] = match (left, up) {
                    (0, 0) => {
                        let n = self.parent.len() as u32;
                        self.parent.push(n);
                        n
                    }
                    (a, 0) | (0, a) => a,
                    (a, b) => {
                        let (ra, rb) = (find(&mut self.parent, a), find(&mut self.parent, b));
                        if ra != rb {
                            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                            self.parent[hi as usize] = lo;
                        }
                        a.min(b)
                    }
                };
            }
        }
        // Compact the roots to 1..=n and gather statistics.
        let mut compact = vec![0u32; self.parent.len()];
        let mut n = 0u32;
        for k in 1..self.parent.len() as u32 {
            let r = find(&mut self.parent, k);
            if r == k {
                n += 1;
                compact[k as usize] = n;
            }
        }
        self.regions.clear();
        self.regions.resize(
            n as usize,
            Region {
                min_u: u16::MAX,
                min_v: u16::MAX,
                ..Region::default()
            },
        );
        for i in 0..PIXELS {
            let l = self.labels[i];
            if l == 0 {
                continue;
            }
            let root = find(&mut self.parent, l);
            let id = compact[root as usize];
            self.labels[i] = id;
            let (u, v) = ((i % WIDTH) as u16, (i / WIDTH) as u16);
            let r = &mut self.regions[id as usize - 1];
            r.layer = self.layer[i];
            r.count += 1;
            r.sum_u += f64::from(u);
            r.sum_v += f64::from(v);
            r.sum_raw += 0.0;
            r.sum_h += f64::from(self.height_mm[i]);
            r.min_u = r.min_u.min(u);
            r.min_v = r.min_v.min(v);
            r.max_u = r.max_u.max(u);
            r.max_v = r.max_v.max(v);
        }
    }

    /// One region to a block, or `None` if the rectangle filter or the board rejects it.
    fn block_of(
        &mut self,
        id: u32,
        region: &Region,
        frame: FrameRef<'_>,
        cal: &Calibration,
        params: &DetectParams,
        out: &mut Vec<Block>,
    ) -> Result<(), VisionError> {
        let n = f64::from(region.count);
        // A face cut by the edge of the depth image cannot be located (its centroid is off).
        if region.min_u == 0
            || region.min_v == 0
            || usize::from(region.max_v) >= HEIGHT - 1
            || usize::from(region.max_u) >= self.last_valid_u
        {
            return Ok(());
        }
        let Some((cu, cv)) = self.top_centre(id, region, params) else {
            return Ok(());
        };
        let layer = region.layer;
        let z_mm = f64::from(layer) * params.block_mm;
        let measured_z_mm = region.sum_h / n;
        // The raw reading of the top face at the centroid, from its height above the plane.
        let raw_top = raw_at_height(cal, cu, cv, z_mm);
        let (u, v) = cal.depth_to_rgb(cu, cv, raw_top);
        let Some((x_mm, y_mm)) = cal.rgb_to_world(u, v, z_mm) else {
            return Ok(());
        };
        let half = params.board_mm / 2.0;
        if x_mm.abs() > half || y_mm.abs() > half {
            return Ok(());
        }
        // Expected side of the top face in the depth image at this height.
        let k = cal.intrinsics();
        let depth_cam = cal
            .pose()
            .to_camera(&nalgebra::Vector3::new(x_mm, y_mm, z_mm))
            .z;
        let m = cal.file().registration.m;
        let reg_scale = (m[0][0] * m[1][1] - m[0][1] * m[1][0])
            .abs()
            .sqrt()
            .max(1e-6);
        let side_rgb = params.block_mm * 0.5 * (k.fx + k.fy) / depth_cam;
        let side = side_rgb / reg_scale;
        if n < params.min_fill * side * side {
            return Ok(());
        }
        // The region's boundary pixels -> minAreaRect.
        self.points.clear();
        for v in region.min_v..=region.max_v {
            for u in region.min_u..=region.max_u {
                let i = usize::from(v) * WIDTH + usize::from(u);
                if self.labels[i] != id {
                    continue;
                }
                let edge = u == 0
                    || v == 0
                    || usize::from(u) == WIDTH - 1
                    || usize::from(v) == HEIGHT - 1
                    || self.labels[i - 1] != id
                    || self.labels[i + 1] != id
                    || self.labels[i - WIDTH] != id
                    || self.labels[i + WIDTH] != id;
                if edge {
                    self.points.push(Point2f::new(f32::from(u), f32::from(v)));
                }
            }
        }
        if self.points.len() < 4 {
            return Ok(());
        }
        let rect = imgproc::min_area_rect(&self.points).cv("minAreaRect")?;
        // Pixel centres: a region of w pixels spans w, its boundary centres w - 1.
        let (w, h) = (
            f64::from(rect.size.width) + 1.0,
            f64::from(rect.size.height) + 1.0,
        );
        let (long, short) = (w.max(h), w.min(h));
        let short_ok = short >= params.min_side * side && short <= params.max_side * side;
        // One face, or k faces of one layer touching in a row (a k x 1 rectangle).
        let count = if long <= params.max_side * side
            && short_ok
            && long / short <= params.max_aspect
        {
            1
        } else {
            let k = (long / side).round();
            let fill = n / (w * h);
            if short_ok && (2.0..=4.0).contains(&k) && (long / side - k).abs() < 0.3 && fill > 0.6 {
                k as usize
            } else {
                return Ok(());
            }
        };
        let mut pts = [Point2f::default(); 4];
        rect.points(&mut pts).cv("RotatedRect::points")?;
        let p = pts.map(|q| (f64::from(q.x), f64::from(q.y)));
        let ea = (p[1].0 - p[0].0, p[1].1 - p[0].1);
        let eb = (p[2].0 - p[1].0, p[2].1 - p[1].1);
        let (el, es) = if ea.0.hypot(ea.1) >= eb.0.hypot(eb.1) {
            (ea, eb)
        } else {
            (eb, ea)
        };
        let centre = (f64::from(rect.center.x), f64::from(rect.center.y));
        let kf = count as f64;
        for j in 0..count {
            let off = (j as f64 + 0.5) / kf - 0.5;
            // The face's centre: the region's centroid for a lone face (robust to a ragged
            // boundary), the rectangle's k-th part otherwise.
            let c = if count == 1 {
                (cu, cv)
            } else {
                (centre.0 + off * el.0, centre.1 + off * el.1)
            };
            let rc = (centre.0 + off * el.0, centre.1 + off * el.1);
            let (hl, hs) = (
                (el.0 / (2.0 * kf), el.1 / (2.0 * kf)),
                (es.0 / 2.0, es.1 / 2.0),
            );
            let corners_d = [
                (rc.0 - hl.0 - hs.0, rc.1 - hl.1 - hs.1),
                (rc.0 + hl.0 - hs.0, rc.1 + hl.1 - hs.1),
                (rc.0 + hl.0 + hs.0, rc.1 + hl.1 + hs.1),
                (rc.0 - hl.0 + hs.0, rc.1 - hl.1 + hs.1),
            ];
            let (u, v) = cal.depth_to_rgb(c.0, c.1, raw_top);
            let Some((x_mm, y_mm)) = cal.rgb_to_world(u, v, z_mm) else {
                continue;
            };
            if x_mm.abs() > half || y_mm.abs() > half {
                continue;
            }
            let corners_px = corners_d.map(|q| cal.depth_to_rgb(q.0, q.1, raw_top));
            // Yaw from the face's first edge in the world, modulo 90 degrees.
            let yaw_rad = match (
                cal.rgb_to_world(corners_px[0].0, corners_px[0].1, z_mm),
                cal.rgb_to_world(corners_px[1].0, corners_px[1].1, z_mm),
            ) {
                (Some(a), Some(b)) => wrap_quarter((b.1 - a.1).atan2(b.0 - a.0)),
                _ => 0.0,
            };
            // Colour: the per-channel median of a 5x5 grid on the inner half of the top face.
            let (color, p_color) = self.classify_face(frame, (u, v), &corners_px);
            let fill = (n / (w * h)).min(1.0);
            let layer_err =
                ((measured_z_mm - z_mm) / params.block_mm).abs() / params.layer_tolerance;
            let split = if count == 1 { 1.0 } else { 0.9 };
            let confidence =
                (split * p_color * (0.5 + 0.5 * fill) * (1.0 - 0.5 * layer_err.min(1.0)))
                    .clamp(0.0, 1.0);
            out.push(Block {
                color,
                x_mm,
                y_mm,
                z_mm,
                yaw_rad,
                layer,
                u_px: u,
                v_px: v,
                confidence,
                corners_px,
                measured_z_mm,
            });
        }
        Ok(())
    }

    /// The centroid of a region's pixels within [`TOP_BAND`] of its most common height (the top
    /// face), or `None` when fewer than 12 pixels are in the band or the region is not flat (less
    /// than [`MIN_FLAT_SHARE`] of it within [`FLAT_BAND`] of the mode).
    fn top_centre(&self, id: u32, region: &Region, params: &DetectParams) -> Option<(f64, f64)> {
        let eps = params.layer_tolerance;
        let lo = (f64::from(region.layer) - eps) * params.block_mm;
        let bin_mm = params.block_mm / TOP_BINS_PER_BLOCK;
        let bins = (2.0 * eps * TOP_BINS_PER_BLOCK).ceil() as usize + 1;
        let mut hist = [0u32; 64];
        let bins = bins.min(hist.len());
        let bin_of = |h: f32| {
            ((f64::from(h) - lo) / bin_mm)
                .floor()
                .clamp(0.0, (bins - 1) as f64) as usize
        };
        let pixels = |f: &mut dyn FnMut(usize, usize, f32)| {
            for v in usize::from(region.min_v)..=usize::from(region.max_v) {
                for u in usize::from(region.min_u)..=usize::from(region.max_u) {
                    let i = v * WIDTH + u;
                    if self.labels[i] == id {
                        f(u, v, self.height_mm[i]);
                    }
                }
            }
        };
        pixels(&mut |_, _, h| hist[bin_of(h)] += 1);
        // The mode of the histogram smoothed over three bins.
        let smooth = |k: usize| {
            hist[k] + if k > 0 { hist[k - 1] } else { 0 } + hist.get(k + 1).copied().unwrap_or(0)
        };
        let mode = (0..bins).max_by_key(|&k| (smooth(k), std::cmp::Reverse(k)))?;
        let top_mm = lo + (mode as f64 + 0.5) * bin_mm;
        let band = TOP_BAND * params.block_mm;
        let flat_band = FLAT_BAND * params.block_mm;
        let (mut count, mut flat, mut su, mut sv) = (0u32, 0u32, 0.0, 0.0);
        pixels(&mut |u, v, h| {
            let d = (f64::from(h) - top_mm).abs();
            if d <= flat_band {
                flat += 1;
            }
            if d <= band {
                count += 1;
                su += u as f64;
                sv += v as f64;
            }
        });
        let flat_share = f64::from(flat) / f64::from(region.count.max(1));
        (count >= 12 && flat_share >= MIN_FLAT_SHARE)
            .then(|| (su / f64::from(count), sv / f64::from(count)))
    }

    fn classify_face(
        &mut self,
        frame: FrameRef<'_>,
        centre: (f64, f64),
        corners: &[(f64, f64); 4],
    ) -> (BlockColor, f64) {
        let e1 = (corners[1].0 - corners[0].0, corners[1].1 - corners[0].1);
        let e2 = (corners[3].0 - corners[0].0, corners[3].1 - corners[0].1);
        let mut r = [0u8; 25];
        let mut g = [0u8; 25];
        let mut b = [0u8; 25];
        let mut k = 0;
        for i in 0..5 {
            for j in 0..5 {
                let s = -0.25 + 0.125 * f64::from(i);
                let t = -0.25 + 0.125 * f64::from(j);
                let x = centre.0 + s * e1.0 + t * e2.0;
                let y = centre.1 + s * e1.1 + t * e2.1;
                let px = frame.rgb_at(
                    x.round().clamp(0.0, (WIDTH - 1) as f64) as usize,
                    y.round().clamp(0.0, (HEIGHT - 1) as f64) as usize,
                );
                r[k] = px[0];
                g[k] = px[1];
                b[k] = px[2];
                k += 1;
            }
        }
        r.sort_unstable();
        g.sort_unstable();
        b.sort_unstable();
        let white = self.white.at(frame, centre);
        self.colors
            .classify_dimmed(features([r[12], g[12], b[12]], white), slack_ln(white))
    }
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

/// An angle reduced modulo 90 degrees into `[-pi/4, pi/4)`.
pub fn wrap_quarter(a: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    let mut r = (a + q / 2.0).rem_euclid(q) - q / 2.0;
    if r >= q / 2.0 {
        r -= q;
    }
    r
}

/// The raw reading of a surface `z_mm` above the board at depth pixel (`u_d`, `v_d`), by
/// bisection on the height model.
fn raw_at_height(cal: &Calibration, u_d: f64, v_d: f64, z_mm: f64) -> f64 {
    let plane = cal.plane_raw(u_d, v_d);
    // Search the readings up to 450 below the board (eight 38 mm layers are ~190), and below
    // the apex of a fitted quadratic, where the height model is monotonic.
    let mut span = 450.0;
    if let crate::calibration::HeightModel::Quadratic { c1, c2 } = cal.file().depth.height
        && c2 < 0.0
    {
        span = f64::min(span, -c1 / (2.0 * c2));
    }
    let (mut lo, mut hi) = (plane - span, plane);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        // height_mm takes integer raws; interpolate between neighbours.
        let f = mid.floor();
        let frac = mid - f;
        let h0 = cal.height_mm(plane, f.clamp(0.0, 2046.0) as u16);
        let h1 = cal.height_mm(plane, (f + 1.0).clamp(0.0, 2046.0) as u16);
        let h = h0 + (h1 - h0) * frac;
        if h > z_mm {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_wraps_to_a_quarter_turn() {
        use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
        assert!((wrap_quarter(0.1) - 0.1).abs() < 1e-12);
        assert!((wrap_quarter(0.1 + FRAC_PI_2) - 0.1).abs() < 1e-12);
        assert!((wrap_quarter(-0.1 - 3.0 * FRAC_PI_2) + 0.1).abs() < 1e-12);
        let w = wrap_quarter(FRAC_PI_4);
        assert!((-FRAC_PI_4..FRAC_PI_4).contains(&w));
    }
}
