//! Pick 'n sort: every block in view to a spot of its colour's zone (`[sort]`), flat and square.
//!
//! Like the sky, its slots are bound to what the camera sees before each decision: a block
//! already on a spot of its own zone, square to the grid, keeps it (one turned keeps it from
//! the others and goes to another); every other block (pre-stacked tops too: the
//! ones below show once it is gone) gets the free spot of its zone nearest to it, the blocks
//! nearest a free spot first. The rest is the line's machinery: a block of the wrong zone on a
//! spot is moved to its own, one in the way of a spot is cleared. It ends when every block in
//! view stands on a spot of its zone; a zone with no spot left for a block fails the task.

use super::{Check, MotionKind, PlanOut, Planner};
use crate::config::PlannerConfig;
use crate::events::LogEvent;
use crate::motion::MotionPlanner;
use crate::scene::{Scene, Seen, dist};
use crate::task::{Move, Purpose, Slot};

/// The sort tries a block on this many spots of its zone before it skips the block.
const SPOTS_TRIED: usize = 2;

/// After `m` could not be planned: whether its block is to be tried on another spot of its
/// zone (the pair is then added to `bad`) rather than skipped this decision.
pub(super) fn another_spot(bad: &mut Vec<([f64; 2], [f64; 2])>, m: &Move) -> bool {
    let to_spot = matches!(m.purpose, Purpose::Place { .. } | Purpose::Fix { .. });
    let tried = bad
        .iter()
        .filter(|(b, _)| dist(*b, m.block.xy()) < 1.0)
        .count();
    if to_spot && tried < SPOTS_TRIED {
        bad.push((m.block.xy(), m.dest.xy_mm));
        true
    } else {
        false
    }
}

/// The sort's slots for `scene`, and how many blocks are out of their zone with no slot: no
/// free spot left there, or within half a block of a position in `skip` (their moves could not
/// be planned this time). A block is not bound to a spot it is paired with in `bad` (block,
/// spot: that move could not be planned). The task is not done while any is left out.
pub fn sort_slots(
    scene: &Scene,
    cfg: &PlannerConfig,
    skip: &[[f64; 2]],
    bad: &[([f64; 2], [f64; 2])],
) -> (Vec<Slot>, usize) {
    let s = cfg.block_size_mm;
    let tol = cfg.tuning.place_tolerance_mm;
    let on_board = |b: &Seen| (b.top_mm[2] - s).abs() < s / 3.0;
    let mut slots: Vec<Slot> = Vec::new();
    let mut taken: Vec<[f64; 2]> = Vec::new();
    let mut loose: Vec<&Seen> = Vec::new();
    let mut skipped = 0;
    for b in &scene.blocks {
        let spot = cfg
            .sort
            .spots_of(b.color)
            .iter()
            .find(|p| b.distance_xy(**p) <= tol && !taken.contains(p));
        match spot {
            Some(p) if on_board(b) && square(b) => {
                taken.push(*p);
                slots.push(slot(b, *p));
            }
            // On a spot but turned: the spot is not free, and the block goes to another.
            Some(p) => {
                taken.push(*p);
                loose.push(b);
            }
            _ if skip.iter().any(|p| b.distance_xy(*p) <= 0.5 * s) => skipped += 1,
            None => loose.push(b),
        }
    }
    // Greedily, the block nearest a free spot of its zone first.
    let mut unplaced = 0;
    while !loose.is_empty() {
        let best = loose
            .iter()
            .enumerate()
            .filter_map(|(i, b)| {
                cfg.sort
                    .spots_of(b.color)
                    .iter()
                    .filter(|p| !taken.contains(p))
                    .filter(|p| {
                        !bad.iter()
                            .any(|(at, spot)| b.distance_xy(*at) < 1.0 && spot == *p)
                    })
                    .map(|p| (i, *p, b.distance_xy(*p)))
                    .min_by(|x, y| x.2.total_cmp(&y.2))
            })
            .min_by(|x, y| x.2.total_cmp(&y.2));
        let Some((i, p, _)) = best else {
            unplaced = loose.len();
            break;
        };
        taken.push(p);
        slots.push(slot(loose.swap_remove(i), p));
    }
    (slots, unplaced + skipped)
}

/// A block's yaw is square to the grid within this, rad (5 deg: issue 17's "square").
pub const SQUARE_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Whether `b` is turned square to the zones' grid (within [`SQUARE_RAD`], any quarter turn).
fn square(b: &Seen) -> bool {
    let q = std::f64::consts::FRAC_PI_2;
    ((b.yaw_rad + q / 2.0).rem_euclid(q) - q / 2.0).abs() <= SQUARE_RAD
}

fn slot(b: &Seen, spot: [f64; 2]) -> Slot {
    Slot {
        color: b.color,
        xy_mm: spot,
        layer: 1,
        // Square to the zone's grid.
        yaw_rad: 0.0,
    }
}

impl Planner {
    /// The sort's slots bound again to the blocks in view.
    pub(super) fn bind_sort(
        &mut self,
        scene: &Scene,
        skip: &[[f64; 2]],
        bad: &[([f64; 2], [f64; 2])],
    ) {
        let (slots, unplaced) = sort_slots(scene, &self.cfg, skip, bad);
        self.slot_offsets.resize(slots.len(), None);
        self.slots = slots;
        self.sort_unplaced = unplaced;
    }

    /// Before the sort ends: one look from the leaning observing pose for blocks the arm
    /// itself hid (the sort knows no count of blocks), and a failure while a block in view is
    /// out of its zone with no slot. `Some(out)`: the decision returns `out`; `None`: done.
    pub(super) fn sort_before_done(
        &mut self,
        q: &[f64; 6],
        scene: &Scene,
        events: &mut Vec<LogEvent>,
    ) -> Option<Option<PlanOut>> {
        if !self.sort_looked_round {
            self.sort_looked_round = true;
            self.observe(Check::Decide, "looking round once more for hidden blocks");
            let motion = MotionPlanner::with_hidden(&self.cfg, scene, &self.hidden);
            let planned = motion.to_look_around(q, 1).ok();
            return Some(planned.map(|p| self.send(p, MotionKind::ToHold, events)));
        }
        if self.sort_unplaced > 0 {
            self.fail(
                format!(
                    "{} block(s) in view are out of their zone and cannot be put there (no free \
                     spot, or no move planned)",
                    self.sort_unplaced
                ),
                events,
            );
            return Some(None);
        }
        None
    }
}
