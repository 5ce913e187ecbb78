//! A lower bound on a task's time for a scene: the least time any planner could take under the
//! same motor model (`rexarm bound stack`, and the `bound_s` column of `rexarm eval stack`).
//!
//! Each transfer is a time-optimal move from rest to rest along the straight joint path
//! ([`TorqueModel::fastest_s`](crate::motion::torque::TorqueModel::fastest_s): the arm's
//! dynamics and the motors at their largest duty), the seal's and the release's dwells are
//! kept, and everything else is left out: vision (no observing pose, no picture waited for),
//! collisions (no lift, no approach, no way round a block), the servos' lag and the planner's
//! checks. The arm goes from its start to the first block's grip, to that block's placing pose,
//! to the next block's grip, and so on; of every grip and placing pose the planner knows (each
//! quarter turn of the cube, each IK branch, top and side placements) the cheapest chain is
//! chosen (a shortest path through the layers of poses). A block of a slot's colour that is not
//! the one the planner would take may serve: the bound takes whichever is cheaper.

use kinematics::Joints;

use crate::config::PlannerConfig;
use crate::error::MotionError;
use crate::motion::MotionPlanner;
use crate::scene::{Scene, Seen};
use crate::task::{Dest, Task};

/// The bound of one task on one scene.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TaskBound {
    /// The least time, s: moves and dwells.
    pub total_s: f64,
    /// Of which moving, s.
    pub moving_s: f64,
    /// Of which the seal's and the release's dwells, s.
    pub dwell_s: f64,
    /// Transfers (blocks placed).
    pub transfers: usize,
}

/// Why no bound.
#[derive(Debug, thiserror::Error)]
pub enum BoundError {
    /// No block of a slot's colour in the scene.
    #[error("no {color} block in the scene for slot {slot}")]
    Missing {
        /// The colour's name.
        color: &'static str,
        /// Index of the slot.
        slot: usize,
    },
    /// A block or a slot out of the arm's reach.
    #[error("slot {slot}: {error}")]
    Unreachable {
        /// Index of the slot.
        slot: usize,
        /// What the motion planner said.
        error: MotionError,
    },
}

/// The lower bound of `task` on the blocks `blocks` (as they stand at the start), the arm
/// starting at `start_q`.
///
/// # Errors
///
/// [`BoundError`] for a colour missing or a pose out of reach.
pub fn task_bound(
    cfg: &PlannerConfig,
    task: Task,
    blocks: &[Seen],
    start_q: &Joints,
) -> Result<TaskBound, BoundError> {
    let s = cfg.block_size_mm;
    let scene = Scene {
        frame_stamp_ns: 0,
        blocks: Vec::new(),
    };
    let motion = MotionPlanner::new(cfg, &scene);
    // Cheapest time to reach each pose of the last layer, and the poses.
    let mut layer: Vec<(f64, Joints)> = vec![(0.0, *start_q)];
    // The sky's layers: the blocks in view nearest the site, as high as the arm reaches.
    let slots = if task == Task::Sky {
        let seen = Scene {
            frame_stamp_ns: 0,
            blocks: blocks.to_vec(),
        };
        crate::core::sky_slots(&[], &seen, cfg, crate::core::reachable_layers(cfg), &[])
    } else if task == Task::Sort {
        let seen = Scene {
            frame_stamp_ns: 0,
            blocks: blocks.to_vec(),
        };
        crate::core::sort_slots(&seen, cfg, &[], &[]).0
    } else {
        task.slots(cfg)
    };
    let mut dwell_s = 0.0;
    for (index, slot) in slots.iter().enumerate() {
        let dest = Dest {
            xy_mm: slot.xy_mm,
            layer: slot.layer,
            support_z_mm: f64::from(slot.layer.saturating_sub(1)) * s,
            yaw_rad: slot.yaw_rad,
        };
        let unreachable = |error| BoundError::Unreachable { slot: index, error };
        let places = motion.place_poses(start_q, &dest).map_err(unreachable)?;
        let mut grips = Vec::new();
        let mut error = None;
        for block in blocks.iter().filter(|b| b.color == slot.color) {
            match motion.grip_poses(start_q, block) {
                Ok(g) => grips.extend(g),
                Err(e) => error = Some(e),
            }
        }
        if grips.is_empty() {
            return Err(match error {
                Some(e) => unreachable(e),
                None => BoundError::Missing {
                    color: slot.color.name(),
                    slot: index,
                },
            });
        }
        layer = step(cfg, &layer, &grips, false);
        layer = step(cfg, &layer, &places, true);
        dwell_s += cfg.plan_options.pump_dwell_s + cfg.plan_options.release_dwell_s;
    }
    let moving_s = layer.iter().map(|(t, _)| *t).fold(f64::INFINITY, f64::min);
    Ok(TaskBound {
        total_s: moving_s + dwell_s,
        moving_s,
        dwell_s,
        transfers: slots.len(),
    })
}

/// The cheapest arrival at each of `next` from the poses of `from` (`loaded`: a block on the
/// cup on the way).
fn step(
    cfg: &PlannerConfig,
    from: &[(f64, Joints)],
    next: &[Joints],
    loaded: bool,
) -> Vec<(f64, Joints)> {
    next.iter()
        .map(|q| {
            let t = from
                .iter()
                .map(|(t0, q0)| t0 + cfg.torque.fastest_s(q0, q, loaded))
                .fold(f64::INFINITY, f64::min);
            (t, *q)
        })
        .collect()
}
