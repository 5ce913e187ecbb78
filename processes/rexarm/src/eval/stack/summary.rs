//! The figures of a run over its scenes: one function for a run on one machine and for `eval
//! merge` of its shards, so the two give the same bytes.
//!
//! Everything order-dependent is computed here from the scenes in index order: the medians and
//! p90s from every scene's duration and bound ratio (never from the shards' own medians), the
//! tracking quantiles from every scene's histogram, the sums in scene order.

use serde::{Deserialize, Serialize};

use super::run::SceneOutcome;
use super::tracking::{TrackingHistogram, TrackingSummary};
use super::{StackEvalReport, bound, score};

/// The figures of a run over its scenes (a report's keys from `scenes` to `frames_rendered`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SceneTotals {
    /// Scenes run.
    pub scenes: usize,
    /// Scenes that succeeded.
    pub successes: usize,
    /// Median duration of the successful scenes, s (`null` if none).
    pub median_duration_s: Option<f64>,
    /// 90th percentile (nearest rank) of the successful scenes' durations, s.
    pub p90_duration_s: Option<f64>,
    /// Blocks dropped, over all scenes.
    pub dropped_blocks: u32,
    /// Blocks knocked, over all scenes.
    pub knocked_blocks: u32,
    /// Blocks moved by the arm while the cup came down on them to grip them, over all scenes.
    pub nudged_blocks: u32,
    /// Crashes of the arm into the board, the base or itself, over all scenes.
    pub crashes: u32,
    /// Overload alarms of the servos, over all scenes.
    pub overloads: u32,
    /// The largest offset between neighbours of any scene's final stack, mm (`null` for the
    /// line).
    pub max_misalignment_mm: Option<f64>,
    /// The largest tilt from upright of a block of any scene's final stack (line: of the
    /// line's blocks), deg.
    pub max_tilt_deg: f64,
    /// The servos' tracking error over every scene's cycles while following a plan, rad.
    pub tracking_error_rad: TrackingSummary,
    /// The planner's task time over the scene's lower bound (`bound_s`), median and p90 over
    /// the scenes that succeeded.
    pub bound_ratio: Option<bound::BoundRatio>,
    /// Scenes that started pre-stacked.
    pub pre_stacked_scenes: usize,
    /// Simulated time, over all scenes, s.
    pub simulated_s: f64,
    /// Frames rendered, over all scenes.
    pub frames_rendered: u64,
    /// The sky: the towers' heights, blocks, over every scene (failed ones too).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tower_height: Option<TowerHeights>,
}

/// The sky's towers over a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TowerHeights {
    /// Median height, blocks.
    pub median: f64,
    /// Lowest height, blocks.
    pub min: usize,
    /// Highest height, blocks.
    pub max: usize,
    /// Scenes per limit that stopped the tower (`reach`, `blocks`, `stability`, `time`,
    /// `failed`), in that order, the ones that occurred.
    pub limits: Vec<(String, usize)>,
}

impl TowerHeights {
    fn of(outcomes: &[SceneOutcome]) -> Option<Self> {
        let mut heights: Vec<usize> = outcomes.iter().filter_map(|o| o.tower_height).collect();
        if heights.is_empty() {
            return None;
        }
        heights.sort_unstable();
        let n = heights.len();
        let median = if n % 2 == 1 {
            heights[n / 2] as f64
        } else {
            0.5 * (heights[n / 2 - 1] + heights[n / 2]) as f64
        };
        let limits = ["reach", "blocks", "stability", "time", "failed"]
            .into_iter()
            .filter_map(|name| {
                let count = outcomes
                    .iter()
                    .filter(|o| o.sky_limit.as_deref() == Some(name))
                    .count();
                (count > 0).then(|| (name.to_owned(), count))
            })
            .collect();
        Some(Self {
            median,
            min: heights[0],
            max: heights[n - 1],
            limits,
        })
    }
}

impl SceneTotals {
    /// The figures of `outcomes`, in scene order (the sums are taken in that order).
    pub fn of(outcomes: &[SceneOutcome]) -> Self {
        let mut durations: Vec<f64> = outcomes
            .iter()
            .filter(|o| o.success)
            .map(|o| o.duration_s)
            .collect();
        durations.sort_by(f64::total_cmp);
        let mut tracking = TrackingHistogram::default();
        for o in outcomes {
            tracking.merge(&o.tracking);
        }
        Self {
            scenes: outcomes.len(),
            successes: durations.len(),
            median_duration_s: score::quantile(&durations, 0.5),
            p90_duration_s: score::quantile(&durations, 0.9),
            dropped_blocks: outcomes.iter().map(|o| o.dropped).sum(),
            knocked_blocks: outcomes.iter().map(|o| o.knocked).sum(),
            nudged_blocks: outcomes.iter().map(|o| o.nudged).sum(),
            crashes: outcomes.iter().map(|o| o.crashes).sum(),
            overloads: outcomes.iter().map(|o| o.overloads).sum(),
            max_misalignment_mm: outcomes
                .iter()
                .filter_map(|o| o.max_misalignment_mm)
                .reduce(f64::max),
            max_tilt_deg: outcomes.iter().map(|o| o.max_tilt_deg).fold(0.0, f64::max),
            tracking_error_rad: tracking.summary(),
            bound_ratio: bound::summarise(
                &outcomes
                    .iter()
                    .filter_map(|o| o.bound_ratio)
                    .collect::<Vec<_>>(),
            ),
            pre_stacked_scenes: outcomes.iter().filter(|o| o.pre_stacked).count(),
            simulated_s: outcomes.iter().map(|o| o.simulated_s).sum(),
            frames_rendered: outcomes.iter().map(|o| o.frames).sum(),
            tower_height: TowerHeights::of(outcomes),
        }
    }
}

impl StackEvalReport {
    /// This report with `outcomes` (in any order: they are put in scene order) as its scenes
    /// and their figures as its own.
    pub fn with_scenes(mut self, mut outcomes: Vec<SceneOutcome>) -> Self {
        outcomes.sort_by_key(|o| o.index);
        self.totals = SceneTotals::of(&outcomes);
        self.per_scene = outcomes;
        self
    }
}
