//! "To the sky": one tower at the stack location, as high as the arm can place, of any colours.
//!
//! The sky is a stack whose layers' colours are not given: before each decision the layers
//! above the ones already standing are bound to the loose blocks in view, nearest the tower
//! first, up to the highest layer the arm can set a block on at the site (the planner's own
//! placements, top or side, by IK inside the joint limits). The rest is the stack task: the
//! same decisions, checks, retries and rebuilds. It ends when every bound layer stands, and
//! says why it stopped there: the arm's reach, or no loose block left.

use serde::Serialize;

use super::Planner;
use crate::config::PlannerConfig;
use crate::motion::MotionPlanner;
use crate::scene::{Scene, Seen};
use crate::task::{Dest, Slot, assess};

/// The tallest tower looked for, layers (a 38 mm block: 0.6 m, beyond any Rexarm's reach).
const MAX_SKY_LAYERS: u32 = 16;

/// Why the tower stopped where it did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SkyLimit {
    /// The next layer is beyond the arm's reach at the site.
    Reach,
    /// No loose block was left in view.
    Blocks,
}

impl SkyLimit {
    /// The name in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Reach => "reach",
            Self::Blocks => "blocks",
        }
    }
}

/// The highest layer the arm can set a block on at the stack location (every layer up to it
/// too), by the planner's own placements on an empty board; 0 if not even the first.
pub fn reachable_layers(cfg: &PlannerConfig) -> u32 {
    let empty = Scene {
        frame_stamp_ns: 0,
        blocks: Vec::new(),
    };
    let motion = MotionPlanner::new(cfg, &empty);
    let s = cfg.block_size_mm;
    let q0 = [0.0; 6];
    (1..=MAX_SKY_LAYERS)
        .take_while(|&layer| {
            let dest = Dest {
                xy_mm: cfg.stack_xy_mm,
                layer,
                support_z_mm: f64::from(layer - 1) * s,
                yaw_rad: 0.0,
            };
            motion.place_poses(&q0, &dest).is_ok()
        })
        .last()
        .unwrap_or(0)
}

/// The sky's slots: `standing` (the layers already in place, kept) and above them the loose
/// blocks of `scene` (not at the site, not within half a block of a position in `skip`),
/// nearest the site first, up to `max_layers` in all.
pub fn sky_slots(
    standing: &[Slot],
    scene: &Scene,
    cfg: &PlannerConfig,
    max_layers: u32,
    skip: &[[f64; 2]],
) -> Vec<Slot> {
    let s = cfg.block_size_mm;
    let site = cfg.stack_xy_mm;
    // The tower's footprint and a margin: what stands there is the tower, not a loose block.
    let at_site = 1.15 * s + cfg.tuning.place_tolerance_mm;
    let mut loose: Vec<&Seen> = scene
        .blocks
        .iter()
        .filter(|b| b.distance_xy(site) > at_site)
        // A block left out may have been nudged by the tries: within half a block is it.
        .filter(|b| skip.iter().all(|p| b.distance_xy(*p) > 0.5 * s))
        .collect();
    loose.sort_by(|a, b| a.distance_xy(site).total_cmp(&b.distance_xy(site)));
    let mut slots = standing.to_vec();
    for b in loose {
        if slots.len() >= max_layers as usize {
            break;
        }
        slots.push(Slot {
            color: b.color,
            xy_mm: site,
            // At most `MAX_SKY_LAYERS`: the cast cannot truncate.
            layer: slots.len() as u32 + 1,
            yaw_rad: 0.0,
        });
    }
    slots
}

impl Planner {
    /// The sky's layers above the standing ones bound again to the loose blocks in view.
    pub(super) fn bind_sky(&mut self, scene: &Scene, skip: &[[f64; 2]]) {
        let max = *self
            .sky_max_layers
            .get_or_insert_with(|| reachable_layers(&self.cfg));
        let standing = assess(&self.slots, true, scene, &self.cfg, self.satisfied, &[])
            .satisfied
            .min(self.slots.len());
        let mut left_out = self.sky_skip.clone();
        left_out.extend_from_slice(skip);
        let slots = sky_slots(&self.slots[..standing], scene, &self.cfg, max, &left_out);
        self.slot_offsets.resize(slots.len(), None);
        self.sky_limit = Some(if slots.len() >= max as usize {
            SkyLimit::Reach
        } else {
            SkyLimit::Blocks
        });
        self.slots = slots;
    }

    /// For the sky at its end: how high and why it stopped, in words.
    pub(super) fn sky_stop_note(&self) -> Option<String> {
        let (max, limit) = self.sky()?;
        Some(format!(
            "{} layers, stopped by {} (the arm places up to layer {max} here)",
            self.slots.len(),
            limit.name()
        ))
    }

    /// For the sky: the highest layer the arm can place at the site, and why the tower stops
    /// where its slots end (`None` before the first picture, and for the other tasks).
    pub fn sky(&self) -> Option<(u32, SkyLimit)> {
        Some((self.sky_max_layers?, self.sky_limit?))
    }
}
