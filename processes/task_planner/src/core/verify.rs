//! The checks after a motion: is the block gone from where it was (a pick), is it where it was
//! set down (a place).

use super::{MotionKind, PlanOut, Planner};
use crate::events::LogEvent;
use crate::motion::MotionPlanner;
use crate::scene::Scene;
use crate::task::{Move, Purpose, Task, placement_offset, still_there};
use shared_types::TaskStep;

impl Planner {
    pub(super) fn verify_pick(
        &mut self,
        now_ns: u64,
        q: &[f64; 6],
        scene: &Scene,
        m: Move,
        events: &mut Vec<LogEvent>,
    ) -> Option<PlanOut> {
        let t = &self.cfg.tuning;
        if still_there(scene, &m.block, t.same_place_mm, self.cfg.block_size_mm) {
            self.attempts += 1;
            events.push(LogEvent::GraspFailed {
                color: m.block.color,
                attempt: self.attempts,
            });
            if self.attempts >= t.max_attempts && self.task == Task::Sky {
                // The sky needs no particular block: leave this one, take another.
                let [x, y, _] = m.block.top_mm;
                events.push(LogEvent::Unplannable {
                    color: m.block.color,
                    reason: format!(
                        "not grasped at ({x:.0}, {y:.0}) mm in {} attempts; the sky takes \
                         another block",
                        self.attempts
                    ),
                });
                self.sky_skip.push(m.block.xy());
                self.attempts = 0;
                self.attempt_key = None;
            } else if self.attempts >= t.max_attempts {
                let [x, y, _] = m.block.top_mm;
                self.fail(
                    format!(
                        "could not grasp {} at ({x:.0}, {y:.0}) mm in {} attempts",
                        m.block.color, self.attempts
                    ),
                    events,
                );
                return None;
            }
            self.step = TaskStep::Recovering;
            // The pick ended over the stack (where the block would have gone), which the arm
            // hides there: look again from the observing pose before deciding.
            if !self.cfg.tuning.observe_cup_down
                && let Ok(planned) =
                    MotionPlanner::with_hidden(&self.cfg, scene, &self.hidden).to_hold(q, false)
            {
                return Some(self.send(planned, MotionKind::ToHold, events));
            }
            return self.decide(now_ns, q, scene, events);
        }
        events.push(LogEvent::PickVerified {
            color: m.block.color,
        });
        // The block in the cup is seen where it hangs: it is no obstacle to its own placement.
        let s = self.cfg.block_size_mm;
        let cup = self.cfg.arm.fk(q);
        let held = cup.translation_mm + cup.rotation * nalgebra::Vector3::z() * (0.5 * s);
        let mut scene = scene.clone();
        scene.blocks.retain(|b| {
            b.distance_xy([held.x, held.y]) > 0.6 * s
                || (b.top_mm[2] - 0.5 * s - held.z).abs() > 0.6 * s
        });
        match MotionPlanner::with_hidden(&self.cfg, &scene, &self.hidden).place(q, &m.dest) {
            Ok(planned) => {
                self.step = TaskStep::Placing;
                self.message = format!("placing {} at layer {}", m.block.color, m.dest.layer);
                Some(self.send(planned, MotionKind::Place(m), events))
            }
            Err(e) => {
                self.fail(format!("cannot place {}: {e}", m.block.color), events);
                None
            }
        }
    }

    pub(super) fn verify_place(&mut self, scene: &Scene, m: &Move, events: &mut Vec<LogEvent>) {
        let s = self.cfg.block_size_mm;
        self.transfers
            .placed(scene, m, s, self.cfg.top_place_layers);
        let tolerance = match m.purpose {
            Purpose::Clear => 3.0 * self.cfg.tuning.place_tolerance_mm,
            _ => crate::task::slot_tolerance_mm(&self.cfg, m.dest.layer),
        };
        match placement_offset(scene, m.block.color, &m.dest, s) {
            Some(offset) if offset <= tolerance => {
                if let Purpose::Place { slot } | Purpose::Fix { slot } = m.purpose
                    && let Some(o) = self.slot_offsets.get_mut(slot)
                {
                    *o = Some(offset);
                }
                self.attempts = 0;
                self.attempt_key = None;
                events.push(LogEvent::Placed {
                    color: m.block.color,
                    layer: m.dest.layer,
                    offset_mm: offset,
                    purpose: m.purpose,
                });
            }
            offset => {
                if offset.is_none() {
                    self.dropped += 1;
                }
                self.attempts += 1;
                events.push(LogEvent::PlaceFailed {
                    color: m.block.color,
                    offset_mm: offset,
                    attempt: self.attempts,
                });
                if self.attempts >= self.cfg.tuning.max_attempts {
                    self.fail(
                        format!(
                            "could not place {} at layer {} in {} attempts",
                            m.block.color, m.dest.layer, self.attempts
                        ),
                        events,
                    );
                }
            }
        }
    }
}
