//! Scenes: which blocks stand where when the world starts, and seeded random scenes.

use std::f64::consts::{FRAC_PI_4, PI};

use kinematics::{grasp, ik};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::BlockColor;

use crate::config::WorldConfig;
use crate::error::WorldError;

/// A block is reachable if the cup also reaches this far above its top face, straight down (a
/// grasp needs a vertical approach), mm.
const APPROACH_MM: f64 = 25.0;
/// ... with the cup pressed this far into the top face (the planner presses in to seal), mm.
const REACH_PRESS_MM: f64 = 1.0;
/// ... and also this much nearer the base axis and further out, mm.
const REACH_MARGIN_MM: f64 = 3.0;
/// The elbow stays this far off a column it reaches down to (the link's radius and a margin), mm.
const ELBOW_CLEARANCE_MM: f64 = 30.0;
/// Index of the elbow joint's origin in the arm's upright frames.
const ELBOW_FRAME: usize = 2;

/// One block of a scene, resting upright (only its yaw is free).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockSpec {
    /// Colour class.
    pub color: BlockColor,
    /// Centre of the cube, world, mm (on the board: z = size / 2).
    pub centre_mm: [f64; 3],
    /// Rotation about world z, rad.
    pub yaw_rad: f64,
}

/// The blocks at the start; ids in the world are the indices here.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// The blocks.
    pub blocks: Vec<BlockSpec>,
}

/// What [`Scene::random`] draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneOptions {
    /// Whether some blocks start stacked (task 3: "inputs may already be stacked").
    pub pre_stacked: bool,
    /// Tallest pre-stack, 1..=3.
    pub max_stack: usize,
    /// Extra single blocks of repeated colours.
    pub distractors: usize,
    /// Least gap between two sites' footprints, mm.
    pub clearance_mm: f64,
    /// Whether every block must also be reachable by a top-down grasp of its top face
    /// and of the approach pose 25 mm above it (analytical IK inside the joint limits, for some
    /// quarter turn); the seed's arm reaches top-down only to about 230 mm.
    pub top_down_reachable: bool,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self {
            pre_stacked: false,
            max_stack: 3,
            distractors: 0,
            clearance_mm: 10.0,
            top_down_reachable: true,
        }
    }
}

impl SceneOptions {
    fn check(&self) -> Result<(), WorldError> {
        let bad = |what, value: f64, reason| {
            Err(WorldError::BadOption {
                what,
                value,
                reason,
            })
        };
        if !(1..=3).contains(&self.max_stack) {
            return bad("max_stack", self.max_stack as f64, "must be 1..=3");
        }
        if self.distractors > 24 {
            return bad("distractors", self.distractors as f64, "must be 0..=24");
        }
        if !(0.0..=100.0).contains(&self.clearance_mm) {
            return bad("clearance_mm", self.clearance_mm, "must be 0..=100 mm");
        }
        Ok(())
    }
}

/// Corners of a square of half side `h` at `c`, turned by `yaw`.
pub(crate) fn square(c: [f64; 2], h: f64, yaw: f64) -> [[f64; 2]; 4] {
    let (s, co) = yaw.sin_cos();
    [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
        .map(|[a, b]| [c[0] + h * (a * co - b * s), c[1] + h * (a * s + b * co)])
}

/// Separating-axis test of two convex quads (touching counts as overlapping).
pub(crate) fn quads_overlap(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> bool {
    for poly in [a, b] {
        for k in 0..4 {
            let p = poly[k];
            let q = poly[(k + 1) % 4];
            let n = [q[1] - p[1], p[0] - q[0]];
            let range = |r: &[[f64; 2]; 4]| {
                r.iter()
                    .map(|v| n[0] * v[0] + n[1] * v[1])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                        (lo.min(x), hi.max(x))
                    })
            };
            let (a0, a1) = range(a);
            let (b0, b1) = range(b);
            if a1 < b0 || b1 < a0 {
                return false;
            }
        }
    }
    true
}

impl Scene {
    /// A seeded random scene (rand_chacha: the same seed gives the same scene):
    ///
    /// - the eight colours of `config.colors` once each, as singles or (with `pre_stacked`) in
    ///   stacks of up to `max_stack` (at least one stack of two or more when `max_stack >= 2`);
    /// - `distractors` more singles of colours drawn from the set (repeats);
    /// - every site at a random yaw in `[-pi/4, pi/4)`, its centre `reach_min_mm..=reach_max_mm`
    ///   from the base axis, on the board, no two footprints closer than `clearance_mm`, clear of
    ///   the stack location (a circle of 1.5 block sizes plus the clearance) and of the buffer
    ///   rectangle (grown by the footprint's half diagonal and the clearance);
    /// - with `top_down_reachable`, every block's top face is reachable from the top.
    pub fn random(
        seed: u64,
        options: &SceneOptions,
        config: &WorldConfig,
    ) -> Result<Scene, WorldError> {
        options.check()?;
        config.check()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut colors = config.colors.clone();
        colors.shuffle(&mut rng);
        let mut sites: Vec<Vec<BlockColor>> = Vec::new();
        let mut left = colors.as_slice();
        let mut stacked_one = false;
        while !left.is_empty() {
            let tall = left.len().min(options.max_stack);
            let height = if options.pre_stacked && tall >= 2 {
                let want_stack = !stacked_one || rng.gen_bool(0.5);
                if want_stack {
                    rng.gen_range(2..=tall)
                } else {
                    1
                }
            } else {
                1
            };
            stacked_one |= height >= 2;
            let (site, rest) = left.split_at(height);
            sites.push(site.to_vec());
            left = rest;
        }
        for _ in 0..options.distractors {
            let color = config.colors[rng.gen_range(0..config.colors.len())];
            sites.push(vec![color]);
        }
        let mut scene = Scene::default();
        let mut placed: Vec<[[f64; 2]; 4]> = Vec::new();
        let half = config.block_size_mm / 2.0;
        for (index, site) in sites.iter().enumerate() {
            let mut spot = None;
            for _ in 0..2000 {
                let (r0, r1) = (config.reach_min_mm, config.reach_max_mm);
                let r = rng.gen_range(r0 * r0..=r1 * r1).sqrt();
                let theta = rng.gen_range(-PI..PI);
                let c = [r * theta.cos(), r * theta.sin()];
                let yaw = rng.gen_range(-FRAC_PI_4..FRAC_PI_4);
                if site_free(c, yaw, site.len(), config, options, &placed) {
                    spot = Some((c, yaw));
                    break;
                }
            }
            let Some((c, yaw)) = spot else {
                return Err(WorldError::NoRoom {
                    wanted: sites.len(),
                    placed: index,
                    seed,
                });
            };
            placed.push(square(c, half + options.clearance_mm / 2.0, yaw));
            for (layer, &color) in site.iter().enumerate() {
                scene.blocks.push(BlockSpec {
                    color,
                    centre_mm: [c[0], c[1], (layer as f64 + 0.5) * config.block_size_mm],
                    yaw_rad: yaw,
                });
            }
        }
        Ok(scene)
    }

    /// Checks the scene against the cell: finite numbers, on the board, not sunk into it (a block
    /// may start in the air and fall), no two blocks overlapping.
    pub fn validate(&self, config: &WorldConfig) -> Result<(), WorldError> {
        let size = config.block_size_mm;
        let edge = config.board_size_mm / 2.0;
        for (index, b) in self.blocks.iter().enumerate() {
            let bad = |what, value: f64, reason| {
                Err(WorldError::BadBlock {
                    index,
                    what,
                    value,
                    reason,
                })
            };
            for (what, v) in [
                ("centre_mm[0]", b.centre_mm[0]),
                ("centre_mm[1]", b.centre_mm[1]),
                ("centre_mm[2]", b.centre_mm[2]),
                ("yaw_rad", b.yaw_rad),
            ] {
                if !v.is_finite() {
                    return bad(what, v, "must be finite");
                }
            }
            if b.centre_mm[0].abs() > edge || b.centre_mm[1].abs() > edge {
                return bad("centre_mm", b.centre_mm[0], "must lie on the board");
            }
            if b.centre_mm[2] < size / 2.0 - 0.5 {
                return bad(
                    "centre_mm[2]",
                    b.centre_mm[2],
                    "must be at least size / 2: not inside the board",
                );
            }
        }
        for (i, a) in self.blocks.iter().enumerate() {
            for (j, b) in self.blocks.iter().enumerate().skip(i + 1) {
                if (a.centre_mm[2] - b.centre_mm[2]).abs() >= size - 0.5 {
                    continue;
                }
                // Shrink by a hair so blocks placed face to face are not refused.
                let qa = square(
                    [a.centre_mm[0], a.centre_mm[1]],
                    size / 2.0 - 0.01,
                    a.yaw_rad,
                );
                let qb = square(
                    [b.centre_mm[0], b.centre_mm[1]],
                    size / 2.0 - 0.01,
                    b.yaw_rad,
                );
                if quads_overlap(&qa, &qb) {
                    return Err(WorldError::Overlap {
                        first: i,
                        second: j,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Whether some IK solution of the grasp pose `at` (within the joint limits) keeps the elbow off
/// the column it grips, whose top face is at `top_z_mm` over `xy`: near the base only a folded,
/// elbow-down arm reaches a high top, and its elbow then sinks into the column.
fn clear_grasp(config: &WorldConfig, at: &kinematics::Se3, xy: [f64; 2], top_z_mm: f64) -> bool {
    let Ok(solutions) = ik::solve(&config.arm, at, &config.start_joints_rad) else {
        return false;
    };
    let reach_mm = ELBOW_CLEARANCE_MM + config.block_size_mm * std::f64::consts::FRAC_1_SQRT_2;
    solutions.iter().any(|s| {
        let frames = config
            .arm
            .fk_frames(kinematics::FrameSet::Upright, &s.q_rad);
        let elbow = frames.frames[ELBOW_FRAME].translation_mm;
        let beside = (elbow.x - xy[0]).hypot(elbow.y - xy[1]) >= reach_mm;
        beside || elbow.z >= top_z_mm + ELBOW_CLEARANCE_MM
    })
}

/// Whether a site of `height` blocks at `c`, `yaw` is free and reachable.
fn site_free(
    c: [f64; 2],
    yaw: f64,
    height: usize,
    config: &WorldConfig,
    options: &SceneOptions,
    placed: &[[[f64; 2]; 4]],
) -> bool {
    let size = config.block_size_mm;
    let clearance = options.clearance_mm;
    let quad = square(c, size / 2.0 + clearance / 2.0, yaw);
    let edge = config.board_size_mm / 2.0 - 2.0;
    if quad.iter().any(|p| p[0].abs() > edge || p[1].abs() > edge) {
        return false;
    }
    let [sx, sy] = config.stack_xy_mm;
    let half_diagonal = size / 2.0 * 2f64.sqrt();
    if (c[0] - sx).hypot(c[1] - sy) < 1.5 * size + half_diagonal + clearance {
        return false;
    }
    let [x0, x1, y0, y1] = config.buffer_mm;
    let grow = half_diagonal + clearance;
    if c[0] > x0 - grow && c[0] < x1 + grow && c[1] > y0 - grow && c[1] < y1 + grow {
        return false;
    }
    if placed.iter().any(|q| quads_overlap(&quad, q)) {
        return false;
    }
    if options.top_down_reachable {
        let r = c[0].hypot(c[1]);
        for layer in 0..height {
            // The top face pressed into by a little, and the approach above it, at the same
            // quarter turn; also a few millimetres nearer and further out (a detection is off
            // by that much), so that no block lies on the very edge of the reach.
            let reachable_at = |dr_mm: f64| {
                let k = if r > 0.0 { (r + dr_mm) / r } else { 1.0 };
                let xy = [c[0] * k, c[1] * k];
                let top = [xy[0], xy[1], (layer as f64 + 1.0) * size - REACH_PRESS_MM];
                let above = [xy[0], xy[1], top[2] + APPROACH_MM];
                grasp::top_down_quarter_turns(top, yaw)
                    .iter()
                    .zip(grasp::top_down_quarter_turns(above, yaw).iter())
                    .any(|(at, over)| {
                        clear_grasp(config, at, xy, top[2])
                            && ik::solve(&config.arm, over, &config.start_joints_rad).is_ok()
                    })
            };
            if ![-REACH_MARGIN_MM, 0.0, REACH_MARGIN_MM]
                .into_iter()
                .all(reachable_at)
            {
                return false;
            }
        }
    }
    true
}
