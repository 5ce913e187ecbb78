//! The task's lower bound per scene (`task_planner::bound`) and how far above it the planner
//! is: `bound_s` and `bound_ratio` per scene, `bound_ratio` {median, p90} over the successes.

use kinematics::JOINTS;
use serde::{Deserialize, Serialize};
use task_planner::bound::{BoundError, TaskBound, task_bound};
use task_planner::scene::Seen;
use task_planner::{PlannerConfig, Task};

use super::score;

/// Where the arm starts in every scene: every joint at 0 (`LockstepCell::new`, the virtual
/// cell's default `--start-deg`).
pub const START_Q: [f64; JOINTS] = [0.0; JOINTS];

/// The bound of `task` on the world scene `scene` as it starts (the blocks as drawn).
///
/// # Errors
///
/// [`BoundError`] for a colour missing or a block or slot out of reach.
pub fn scene_bound(
    cfg: &PlannerConfig,
    task: Task,
    scene: &world::Scene,
) -> Result<TaskBound, BoundError> {
    let half = 0.5 * cfg.block_size_mm;
    let blocks: Vec<Seen> = scene
        .blocks
        .iter()
        .map(|b| Seen {
            color: b.color,
            top_mm: [b.centre_mm[0], b.centre_mm[1], b.centre_mm[2] + half],
            yaw_rad: b.yaw_rad,
        })
        .collect();
    task_bound(cfg, task, &blocks, &START_Q)
}

/// The planner's task time over the bound, over the scenes that succeeded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoundRatio {
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
}

/// The ratio's median and p90 of `ratios` (`None` for none).
pub fn summarise(ratios: &[f64]) -> Option<BoundRatio> {
    let mut sorted = ratios.to_vec();
    sorted.sort_by(f64::total_cmp);
    Some(BoundRatio {
        median: score::quantile(&sorted, 0.5)?,
        p90: score::quantile(&sorted, 0.9)?,
    })
}
