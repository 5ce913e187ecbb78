//! What the arm hides: blocks the last picture showed under the hand, and relays for blocks
//! that cannot be carried to their place directly.

use super::{HIDDEN_RADIUS_MM, Planner, RELAY_SPOTS};
use crate::motion::{MotionPlanner, Planned};
use crate::scene::{Scene, Seen};
use crate::task::{Dest, Move, Purpose};

impl Planner {
    /// Blocks the previous picture showed under the hand where this one shows nothing (the
    /// arm hides them, and the detector drops what is under the arm): they stay obstacles.
    pub(super) fn remember_hidden(&mut self, q: &[f64; 6], scene: &Scene) {
        let cup = self.cfg.arm.fk(q).position_mm();
        let s = self.cfg.block_size_mm;
        let under_hand = |b: &Seen| b.distance_xy([cup[0], cup[1]]) < HIDDEN_RADIUS_MM;
        let unseen = |b: &Seen| scene.blocks.iter().all(|o| o.distance_xy(b.xy()) > 0.5 * s);
        let mut hidden: Vec<Seen> = self
            .hidden
            .iter()
            .chain(self.last_scene.iter().flat_map(|sc| sc.blocks.iter()))
            .filter(|b| under_hand(b) && unseen(b))
            .copied()
            .collect();
        hidden.dedup_by(|a, b| {
            a.distance_xy(b.xy()) < 1.0 && (a.top_mm[2] - b.top_mm[2]).abs() < 1.0
        });
        self.hidden = hidden;
        self.last_scene = Some(scene.clone());
    }

    /// A block the arm cannot carry to its place hanging safely (the two ends need the arm on
    /// different IK branches) is set down on a free spot first, from where it can: the first
    /// spot both legs can be planned to.
    pub(super) fn relay(
        &self,
        motion: &MotionPlanner<'_>,
        q: &[f64; 6],
        scene: &Scene,
        m: &Move,
    ) -> Option<(Planned, Move)> {
        let s = self.cfg.block_size_mm;
        let avoid: Vec<[f64; 2]> = self.slots.iter().map(|sl| sl.xy_mm).collect();
        let hold = motion.to_hold(q, false).ok()?.end_q;
        // Of the spots from which the block can then be carried to its place, the one where
        // both picks together take least time.
        let mut best: Option<(f64, Planned, Move)> = None;
        for xy in scene
            .free_spots(&self.cfg, &avoid)
            .into_iter()
            .take(RELAY_SPOTS)
        {
            let spot = Dest {
                xy_mm: xy,
                layer: 1,
                support_z_mm: 0.0,
                yaw_rad: 0.0,
            };
            let Ok(first) = motion.pick(q, &m.block, &spot) else {
                continue;
            };
            let there = Seen {
                top_mm: [xy[0], xy[1], s],
                yaw_rad: 0.0,
                ..m.block
            };
            if let Ok(second) = motion.pick(&hold, &there, &m.dest) {
                let total_s = first.plan.duration_s() + second.plan.duration_s();
                if best.as_ref().is_none_or(|(b, _, _)| total_s < *b) {
                    let relay = Move {
                        dest: spot,
                        purpose: Purpose::Clear,
                        ..*m
                    };
                    best = Some((total_s, first, relay));
                }
            }
        }
        best.map(|(_, first, relay)| (first, relay))
    }
}

impl Planner {
    /// Sets a block the cup holds (the planner restarted mid-carry) down on a free spot, then
    /// observes. What stands under the cup is hidden by the held block: it is taken as a column
    /// up to just below the block, which the route keeps clear of.
    pub(super) fn set_down(
        &mut self,
        q: &[f64; 6],
        scene: &Scene,
        events: &mut Vec<crate::events::LogEvent>,
    ) -> Option<crate::core::PlanOut> {
        let s = self.cfg.block_size_mm;
        let pose = self.cfg.arm.fk(q);
        let cup = pose.position_mm();
        let mut hidden = self.hidden.clone();
        hidden.push(Seen {
            color: shared_types::BlockColor::Black,
            top_mm: [cup[0], cup[1], (cup[2] - 1.2 * s).max(0.0)],
            yaw_rad: 0.0,
        });
        let motion = MotionPlanner::with_hidden(&self.cfg, scene, &hidden);
        let mut avoid: Vec<[f64; 2]> = self.slots.iter().map(|sl| sl.xy_mm).collect();
        avoid.push([cup[0], cup[1]]);
        let planned = scene
            .free_spots(&self.cfg, &avoid)
            .into_iter()
            .take(RELAY_SPOTS)
            .map(|xy| Dest {
                xy_mm: xy,
                layer: 1,
                support_z_mm: 0.0,
                yaw_rad: 0.0,
            })
            .find_map(|dest| motion.set_down(q, &dest).ok());
        match planned {
            Some(planned) => {
                self.message = "setting the held block down".to_owned();
                Some(self.send(planned, super::MotionKind::ToHold, events))
            }
            None => {
                self.fail(
                    "holding a block and no way to set it down".to_owned(),
                    events,
                );
                None
            }
        }
    }
}
