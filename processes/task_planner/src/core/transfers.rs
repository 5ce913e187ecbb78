//! What each move tells about the arm, kept for an arm calibration: the block as seen before the
//! pick, the joints at which the cup sealed and let go, and the block as seen after the place
//! ([`kinematics::calibration::Transfer`]).
//!
//! The joints are the servos' readings when the pump switched (the arm rests there), else the
//! plan's knot. Only top placements count: the point the cup holds is the top face's centre
//! (the seal pulls that face flush to the cup), which a side placement turns to the side.

use kinematics::Joints;
use kinematics::calibration::{BlockPose, Transfer};
use trajectory::Plan;

use super::{MotionKind, Planner};
use crate::scene::{Scene, Seen};
use crate::task::Move;

/// The joints of the move in progress and the transfers completed.
#[derive(Debug, Clone, Default)]
pub(super) struct TransferLog {
    /// Where the pick plan turns the pump on.
    grip_q: Option<Joints>,
    /// Where the place plan turns it off.
    release_q: Option<Joints>,
    /// The servos' pump state at the previous step, to see it switch.
    pump_was_on: Option<bool>,
    done: Vec<Transfer>,
}

/// The knot at which `plan` switches the pump to `on` first.
fn pump_edge(plan: &Plan, on: bool) -> Option<Joints> {
    plan.knots()
        .windows(2)
        .find(|k| k[0].pump_on != on && k[1].pump_on == on)
        .map(|k| k[1].q_rad)
}

/// The pose of a block seen: the centre of its top face, the point the cup holds.
fn pose(seen: &Seen) -> BlockPose {
    BlockPose {
        centre_mm: seen.top_mm,
        yaw_rad: seen.yaw_rad,
    }
}

impl TransferLog {
    /// A plan goes out: a pick's seal and a place's release are where the block rode the cup.
    pub(super) fn sent(&mut self, kind: &MotionKind, plan: &Plan) {
        match kind {
            MotionKind::Pick(_) => {
                self.grip_q = pump_edge(plan, true);
                self.release_q = None;
            }
            MotionKind::Place(_) => self.release_q = pump_edge(plan, false),
            MotionKind::ToHold => {}
        }
    }

    /// The arm as the servos read it: where the pump switches on (the seal) or off (the
    /// release), the readings replace the plan's knot.
    pub(super) fn observe(&mut self, state: &shared_types::ArmStateV1) {
        let on = state.pump_on != 0;
        match (self.pump_was_on, on) {
            (Some(false), true) if self.grip_q.is_some() => self.grip_q = Some(state.position_rad),
            (Some(true), false) if self.release_q.is_some() => {
                self.release_q = Some(state.position_rad);
            }
            _ => {}
        }
        self.pump_was_on = Some(on);
    }

    /// The place of `m` was checked in `scene`: the block of its colour at the destination's
    /// height nearest the destination is where it went.
    pub(super) fn placed(&mut self, scene: &Scene, m: &Move, size_mm: f64, top_layers: u32) {
        let (Some(grip), Some(release)) = (self.grip_q.take(), self.release_q.take()) else {
            return;
        };
        if m.dest.layer > top_layers {
            return;
        }
        let want_top = m.dest.support_z_mm + size_mm;
        let after = scene
            .blocks
            .iter()
            .filter(|b| b.color == m.block.color && (b.top_mm[2] - want_top).abs() < size_mm / 3.0)
            .filter(|b| b.distance_xy(m.dest.xy_mm) < 1.5 * size_mm)
            .min_by(|a, b| {
                a.distance_xy(m.dest.xy_mm)
                    .total_cmp(&b.distance_xy(m.dest.xy_mm))
            });
        if let Some(after) = after {
            self.done.push(Transfer {
                pick_q_rad: grip,
                place_q_rad: release,
                before: pose(&m.block),
                after: pose(after),
            });
        }
    }
}

impl Planner {
    /// Every block moved so far that the camera found again where it was set down, with the
    /// joints that moved it: the data of an arm calibration.
    pub fn transfers(&self) -> &[Transfer] {
        &self.transfers.done
    }

    /// What the task is, on the wire.
    pub fn task_kind(&self) -> shared_types::TaskKind {
        self.task.kind()
    }

    /// The id the next plan will carry.
    pub fn next_plan_id(&self) -> u64 {
        self.next_plan_id
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajectory::{Knot, Plan, TimeScaling};

    #[test]
    fn the_pump_edges_are_the_seal_and_the_release() {
        let q = |v: f64| [v; 6];
        let knot = |t_s: f64, v: f64, pump_on: bool| Knot {
            t_s,
            q_rad: q(v),
            pump_on,
            ramp_s: 0.0,
        };
        let plan = Plan::from_knots(
            &[
                knot(0.0, 0.0, false),
                knot(1.0, 0.1, false),
                knot(2.0, 0.2, true),
                knot(3.0, 0.3, true),
                knot(4.0, 0.4, false),
            ],
            TimeScaling::Linear,
        )
        .unwrap();
        assert_eq!(pump_edge(&plan, true), Some(q(0.2)));
        assert_eq!(pump_edge(&plan, false), Some(q(0.4)));
    }
}
